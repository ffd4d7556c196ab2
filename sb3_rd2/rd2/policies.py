"""RD2's networks (Table I of the paper) and the policy that holds them with their targets.

Actor: FC(obs -> 256, ReLU) -> LSTM(256) -> ReLU -> FC(256 -> actions, tanh); with
``actor_previous_action=True`` the FC layer reads ``concat(observation, previous action)`` (see RecurrentActor).
Critic: the same trunk on ``concat(observation, action)`` -> FC(256 -> 1); ``critic_action_input="head"`` joins
the action after the LSTM instead, and ``"history"`` also feeds the previous action to the LSTM (see
RecurrentCritic).
Both consume whole sequences ``(batch, time, features)`` and return their final LSTM state, so the same module
steps one observation at a time while acting and unrolls a sampled window from a zero state while learning.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_rd2.common.asymmetric import AsymmetricObservationMixin, check_actor_observation_dims

#: (h, c), each of shape (num_layers = 1, batch, lstm_hidden_size)
LSTMState = tuple[th.Tensor, th.Tensor]


def mlp(
    input_dim: int,
    output_dim: int,
    net_arch: list[int],
    activation_fn: type[nn.Module],
    squash_output: bool = False,
    layer_norm: bool = False,
) -> list[nn.Module]:
    """SB3's ``create_mlp``; with ``layer_norm``, a LayerNorm between each hidden layer and its activation.

    A layer-normalised critic keeps its Q-values from extrapolating wildly to actions it has not seen, the
    usual cause of a deterministic actor climbing into a corner of the action box (Ball et al. 2023; Nauman et
    al. 2024, "Bigger, Regularized, Optimistic").
    """
    if not layer_norm:
        return create_mlp(input_dim, output_dim, net_arch, activation_fn, squash_output)
    modules: list[nn.Module] = []
    for size in net_arch:
        modules += [nn.Linear(input_dim, size), nn.LayerNorm(size), activation_fn()]
        input_dim = size
    if output_dim > 0:
        modules.append(nn.Linear(input_dim, output_dim))
    if squash_output:
        modules.append(nn.Tanh())
    return modules


def burned_in_state(encoder: nn.Module, lstm: nn.LSTM, inputs: th.Tensor, lengths: th.Tensor) -> LSTMState:
    """The LSTM state after each sequence's first ``lengths[b]`` steps of ``inputs``, from a zero state.

    R2D2's burn-in: the learner unrolls its networks over what came before a sampled window, so that the window
    starts from a state that has seen its episode's past instead of from zeros. Rows of equal length are unrolled
    together, one plain LSTM call per distinct length (windows deep in an episode all have the full K, the few
    near its start a handful of shorter ones): a third of the cost of a packed sequence on one CPU core. Rows of
    length 0 keep the zero state.

    :param encoder: the per-step layers before the LSTM
    :param lstm: the LSTM (``batch_first``)
    :param inputs: (batch, K, features), left-aligned: row b's steps are its first ``lengths[b]``
    :param lengths: (batch,) int64 in [0, K]
    """
    latent = encoder(inputs)
    batch = latent.shape[0]
    if bool((lengths == latent.shape[1]).all()):
        return lstm(latent)[1]
    h = latent.new_zeros(lstm.num_layers, batch, lstm.hidden_size)
    c = th.zeros_like(h)
    for length in th.unique(lengths).tolist():
        if length == 0:
            continue
        rows = (lengths == length).nonzero().squeeze(1)
        _, (h_rows, c_rows) = lstm(latent[rows, :length])
        h[:, rows], c[:, rows] = h_rows, c_rows
    return h, c


class RecurrentNetwork(nn.Module):
    """FC layers -> LSTM -> ReLU -> linear head (optionally squashed), applied to sequences.

    :param input_dim: features per time step
    :param output_dim: outputs per time step
    :param net_arch: sizes of the fully-connected layers before the LSTM (the paper: ``[256]``)
    :param lstm_hidden_size: LSTM units (the paper: 256)
    :param activation_fn: activation after each fully-connected layer and after the LSTM
    :param squash_output: a tanh on the output (the actor)
    :param head_net_arch: fully-connected layers between the LSTM and the output layer (Table I: none)
    :param layer_norm: LayerNorm in the fully-connected hidden layers (see :func:`mlp`)
    """

    optimizer: th.optim.Optimizer  # set on the trained networks by LSTMPolicy

    def __init__(
        self,
        input_dim: int,
        output_dim: int,
        net_arch: list[int],
        lstm_hidden_size: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        squash_output: bool = False,
        head_net_arch: list[int] | None = None,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        self.encoder = nn.Sequential(*mlp(input_dim, -1, net_arch, activation_fn, layer_norm=layer_norm))
        self.lstm = nn.LSTM(net_arch[-1] if net_arch else input_dim, lstm_hidden_size, batch_first=True)
        hidden = mlp(lstm_hidden_size, output_dim, head_net_arch or [], activation_fn, squash_output, layer_norm)
        head = [activation_fn(), *hidden]
        self.head = nn.Sequential(*head)

    def forward(self, inputs: th.Tensor, state: LSTMState | None = None) -> tuple[th.Tensor, LSTMState]:
        """Unroll over ``inputs`` of shape (batch, time, input_dim) from ``state`` (zeros when ``None``)."""
        latent, state = self.lstm(self.encoder(inputs), state)
        return self.head(latent), state

    def burned_in_state(self, inputs: th.Tensor, lengths: th.Tensor) -> LSTMState:
        """The state after each row's first ``lengths[b]`` steps of ``inputs`` (see :func:`burned_in_state`)."""
        return burned_in_state(self.encoder, self.lstm, inputs, lengths)


#: half range of the uniform initial weights of the actor's output layer (DDPG, Lillicrap et al. 2016: 3e-3)
ACTOR_OUTPUT_INIT = 3e-3


class RecurrentActor(RecurrentNetwork):
    """The deterministic policy mu(h_t): observations (and, optionally, the previous actions) -> actions in [-1, 1].

    The output layer starts near zero (:data:`ACTOR_OUTPUT_INIT`), as in DDPG, so that the first policy commands
    almost no motion rather than a random twist the critic knows nothing about.

    With ``previous_action_input`` every step reads ``concat(o_t, a_{t-1})``, the action taken before it (with its
    exploration noise; zero at an episode start), as R2D2's agent does. On a flat surface the F/T reading is the
    same wherever the piece is; what tells the policy where its search has taken it is the sum of the twists it
    commanded, which it can only integrate if it sees them (Ni et al. 2022, "Recurrent model-free RL can be a
    strong baseline for many POMDPs").

    With ``observation_dims`` the actor reads only the first ``observation_dims`` features of every observation
    it is given; the rest are for the critics (asymmetric actor-critic, see :class:`LSTMPolicy`).

    :param obs_dim: observation features
    :param action_dim: action features
    :param net_arch: fully-connected layers before the LSTM
    :param lstm_hidden_size: LSTM units
    :param previous_action_input: read the previous action beside the observation
    :param observation_dims: read only this many leading observation features (``None``: all ``obs_dim``)
    :param kwargs: the remaining arguments of :class:`RecurrentNetwork`
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        net_arch: list[int],
        lstm_hidden_size: int,
        previous_action_input: bool = False,
        observation_dims: int | None = None,
        **kwargs: Any,
    ) -> None:
        read = obs_dim if observation_dims is None else int(observation_dims)
        input_dim = read + action_dim if previous_action_input else read
        super().__init__(input_dim, action_dim, net_arch, lstm_hidden_size, squash_output=True, **kwargs)
        self.observation_dims = read
        self.previous_action_input = bool(previous_action_input)
        self.action_dim = action_dim
        output_layer = [module for module in self.head if isinstance(module, nn.Linear)][-1]
        nn.init.uniform_(output_layer.weight, -ACTOR_OUTPUT_INIT, ACTOR_OUTPUT_INIT)
        nn.init.uniform_(output_layer.bias, -ACTOR_OUTPUT_INIT, ACTOR_OUTPUT_INIT)

    def forward(  # type: ignore[override]
        self,
        inputs: th.Tensor,
        state: LSTMState | None = None,
        previous_actions: th.Tensor | None = None,
    ) -> tuple[th.Tensor, LSTMState]:
        """Unroll over observations of shape (batch, time, obs_dim) from ``state`` (zeros when ``None``).

        :param previous_actions: (batch, time, action_dim), the normalised action taken before each step (zero at
            an episode start); required with ``previous_action_input``, ignored otherwise
        """
        return super().forward(self._inputs(inputs, previous_actions), state)

    def _inputs(self, observations: th.Tensor, previous_actions: th.Tensor | None) -> th.Tensor:
        """What the LSTM's encoder reads: the actor's observation features, and the previous actions."""
        inputs = observations[..., : self.observation_dims]
        if not self.previous_action_input:
            return inputs
        if previous_actions is None:
            raise ValueError("actor_previous_action=True: the actor needs the previous actions (previous_actions=...)")
        return th.cat([inputs, previous_actions], dim=-1)

    def burned_in_state(  # type: ignore[override]
        self, inputs: th.Tensor, lengths: th.Tensor, previous_actions: th.Tensor | None = None
    ) -> LSTMState:
        """The state after each row's first ``lengths[b]`` observations (see :func:`burned_in_state`).

        :param previous_actions: as in :meth:`forward`
        """
        return super().burned_in_state(self._inputs(inputs, previous_actions), lengths)


#: where the critic reads the action: with the observation at the LSTM's input (Table I), after the LSTM, or after
#: the LSTM with the previous action at the LSTM's input
CRITIC_ACTION_INPUTS = ("lstm", "head", "history")


class RecurrentCritic(nn.Module):
    """Q(h_t, a_t) over sequences.

    ``action_input="lstm"``: the action joins the observation at the input of every step (Table I). A query with
    the policy's actions (targets, actor loss) then replaces the actions of the whole window, so the history the
    critic summarises is not the one that produced the observations.

    ``action_input="head"``: the LSTM reads the observations and the action joins its output,
    ``Q = MLP([lstm(o_1..o_t), a_t])``. A query changes only that step's action, and the action reaches Q through
    fully-connected layers only; but the history holds no actions, so where the observations say nothing (a
    piece in free space reads zero force) the critic cannot tell where the past actions have taken it.

    ``action_input="history"``: as "head", with the previous action taken joining the observation at the LSTM's
    input, ``Q = MLP([lstm((o_1, a_0)..(o_t, a_{t-1})), a_t])`` (as in R2D2 and recurrent off-policy baselines
    for memory-based control). The history is the one that happened and the current action has a direct path.

    Measured in benchmarks/RESULTS.md (section "Learnability of the assembly tasks").

    :param obs_dim: observation features
    :param action_dim: action features
    :param net_arch: fully-connected layers before the LSTM
    :param lstm_hidden_size: LSTM units
    :param activation_fn: activation of the fully-connected layers
    :param head_net_arch: fully-connected layers between the LSTM and the Q output; with "head" or "history" and
        none given, one layer of ``lstm_hidden_size`` units (a Q linear in the action would drive the actor to the
        bounds of the action space)
    :param action_input: ``"lstm"``, ``"head"`` or ``"history"``
    :param layer_norm: LayerNorm in the fully-connected hidden layers (see :func:`mlp`)
    """

    optimizer: th.optim.Optimizer  # set on the trained critic by LSTMPolicy

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        net_arch: list[int],
        lstm_hidden_size: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        head_net_arch: list[int] | None = None,
        action_input: str = "lstm",
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        if action_input not in CRITIC_ACTION_INPUTS:
            raise ValueError(f"action_input must be one of {CRITIC_ACTION_INPUTS}, got {action_input!r}")
        self.action_input = action_input
        if action_input == "lstm":
            self.trunk = RecurrentNetwork(
                obs_dim + action_dim, 1, net_arch, lstm_hidden_size, activation_fn, False, head_net_arch, layer_norm
            )
            return
        lstm_input_dim = obs_dim + action_dim if action_input == "history" else obs_dim
        self.encoder = nn.Sequential(*mlp(lstm_input_dim, -1, net_arch, activation_fn, layer_norm=layer_norm))
        self.lstm = nn.LSTM(net_arch[-1] if net_arch else lstm_input_dim, lstm_hidden_size, batch_first=True)
        hidden = list(head_net_arch) if head_net_arch else [lstm_hidden_size]
        self.q_net = nn.Sequential(*mlp(lstm_hidden_size + action_dim, 1, hidden, activation_fn, layer_norm=layer_norm))

    def forward(
        self,
        observations: th.Tensor,
        actions: th.Tensor,
        state: LSTMState | None = None,
        previous_actions: th.Tensor | None = None,
    ) -> tuple[th.Tensor, LSTMState]:
        """Q-values of shape (batch, time, 1) for the (observation, action) sequence.

        :param previous_actions: (batch, time, action_dim), the action taken before each step (zero at an
            episode start); required by ``action_input="history"``, ignored otherwise
        """
        if self.action_input == "lstm":
            return self.trunk(th.cat([observations, actions], dim=-1), state)
        latent, state = self.lstm(self.encoder(self._lstm_inputs(observations, previous_actions)), state)
        return self.q_net(th.cat([latent, actions], dim=-1)), state

    def _lstm_inputs(self, observations: th.Tensor, previous_actions: th.Tensor | None) -> th.Tensor:
        if self.action_input != "history":
            return observations
        if previous_actions is None:
            raise ValueError('critic_action_input="history" needs the previous actions (previous_actions=...)')
        return th.cat([observations, previous_actions], dim=-1)

    def burned_in_state(
        self,
        observations: th.Tensor,
        actions: th.Tensor,
        lengths: th.Tensor,
        previous_actions: th.Tensor | None = None,
    ) -> LSTMState:
        """The state after each row's first ``lengths[b]`` steps (see :func:`burned_in_state`), over the
        actions taken there (they reach the LSTM only with ``action_input="lstm"``)."""
        if self.action_input == "lstm":
            return self.trunk.burned_in_state(th.cat([observations, actions], dim=-1), lengths)
        return burned_in_state(self.encoder, self.lstm, self._lstm_inputs(observations, previous_actions), lengths)


class RecurrentCritics(nn.Module):
    """Several independent :class:`RecurrentCritic` (TD3's clipped double Q); Q-values stacked on the last axis.

    :param n_critics: number of critics (>= 2; one critic is a plain :class:`RecurrentCritic`)
    :param kwargs: the arguments of :class:`RecurrentCritic`
    """

    optimizer: th.optim.Optimizer

    def __init__(self, n_critics: int, **kwargs: Any) -> None:
        super().__init__()
        self.critics = nn.ModuleList(RecurrentCritic(**kwargs) for _ in range(n_critics))

    def forward(
        self,
        observations: th.Tensor,
        actions: th.Tensor,
        state: list[LSTMState] | None = None,
        previous_actions: th.Tensor | None = None,
    ) -> tuple[th.Tensor, list[LSTMState]]:
        """Q-values of shape (batch, time, n_critics), and each critic's final state."""
        states: list[LSTMState | None] = list(state) if state is not None else [None] * len(self.critics)
        outputs = [
            critic(observations, actions, critic_state, previous_actions=previous_actions)
            for critic, critic_state in zip(self.critics, states, strict=True)
        ]
        return th.cat([q for q, _ in outputs], dim=-1), [critic_state for _, critic_state in outputs]

    def burned_in_state(
        self,
        observations: th.Tensor,
        actions: th.Tensor,
        lengths: th.Tensor,
        previous_actions: th.Tensor | None = None,
    ) -> list[LSTMState]:
        """Each critic's :meth:`RecurrentCritic.burned_in_state`."""
        critics: list[RecurrentCritic] = list(self.critics)  # type: ignore[arg-type]  # ModuleList is untyped
        return [critic.burned_in_state(observations, actions, lengths, previous_actions) for critic in critics]


def make_critic(n_critics: int, **kwargs: Any) -> RecurrentCritic | RecurrentCritics:
    """One critic, or ``n_critics`` of them behind one module; Q-values have ``n_critics`` columns either way."""
    if not isinstance(n_critics, int) or n_critics < 1:
        raise ValueError(f"n_critics must be an integer >= 1 (2: TD3's clipped double Q), got {n_critics!r}")
    return RecurrentCritic(**kwargs) if n_critics == 1 else RecurrentCritics(n_critics, **kwargs)


class LSTMPolicy(AsymmetricObservationMixin, BasePolicy):
    """Actor and critic of RD2 with their target networks and optimisers.

    :param observation_space: a flat ``Box``
    :param action_space: a ``Box``
    :param lr_schedule: learning rate schedule (actor and critic)
    :param net_arch: fully-connected layers before the LSTM, for actor and critic (default ``[256]``)
    :param lstm_hidden_size: LSTM units (default 256)
    :param head_net_arch: fully-connected layers between the LSTM and the output layers (default none, as
        Table I). The LSTM's output is bounded in [-1, 1], so with no such layer the critic's last layer must
        grow large weights to reach returns of a few hundred; one layer lets it do so much sooner.
    :param critic_action_input: where the critic reads the action: ``"lstm"`` (with the observation at the
        LSTM's input, Table I, default), ``"head"`` (after the LSTM) or ``"history"`` (after the LSTM, the previous
        action at the LSTM's input); see :class:`RecurrentCritic`
    :param n_critics: number of critics; with 2 or more the targets take their minimum and the actor follows the
        first (TD3's clipped double Q; the paper's DDPG has one)
    :param critic_layer_norm: LayerNorm in the critics' fully-connected hidden layers (not in the paper; see
        :func:`mlp`); the actor is unchanged
    :param actor_previous_action: the actor reads the previous action taken beside each observation (not in the
        paper; see :class:`RecurrentActor`). Its recurrent state in :meth:`predict` is then ``(h, c, a_prev)``
    :param actor_observation_dims: the actor reads only the first this many observation features, the critics
        all of them: an asymmetric actor-critic (Pinto et al. 2018), where the rest is simulator state that only
        training has (``AssemblyEnv(critic_state=True)`` appends the true pose error to the 6 F/T components).
        ``None`` (default, the paper): both read everything. :meth:`predict` then also takes observations of just
        these features, as the deployed policy gets them
    :param activation_fn: activation function
    :param optimizer_class: optimiser (Adam)
    :param optimizer_kwargs: extra optimiser arguments
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        lstm_hidden_size: int = 256,
        head_net_arch: list[int] | None = None,
        critic_action_input: str = "lstm",
        n_critics: int = 1,
        critic_layer_norm: bool = False,
        actor_previous_action: bool = False,
        actor_observation_dims: int | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=True,
            normalize_images=False,
        )
        self.net_arch = [256] if net_arch is None else list(net_arch)
        self.actor: RecurrentActor
        self.critic: RecurrentCritic | RecurrentCritics
        self.lstm_hidden_size = lstm_hidden_size
        self.head_net_arch = list(head_net_arch or [])
        self.activation_fn = activation_fn
        obs_dim = int(np.prod(observation_space.shape or ()))
        action_dim = int(np.prod(action_space.shape or ()))
        sizes = (obs_dim, action_dim, self.net_arch, lstm_hidden_size)
        head = self.head_net_arch
        self.actor_previous_action = bool(actor_previous_action)
        self.actor_observation_dims = check_actor_observation_dims(actor_observation_dims, observation_space)
        actor_kwargs: dict[str, Any] = dict(
            activation_fn=activation_fn, head_net_arch=head, previous_action_input=self.actor_previous_action,
            observation_dims=self.actor_observation_dims,
        )  # fmt: skip
        self.actor = RecurrentActor(*sizes, **actor_kwargs)
        self.actor_target = RecurrentActor(*sizes, **actor_kwargs)
        if critic_action_input not in CRITIC_ACTION_INPUTS:
            raise ValueError(f"critic_action_input must be one of {CRITIC_ACTION_INPUTS}, got {critic_action_input!r}")
        self.critic_action_input = critic_action_input
        self.n_critics = n_critics
        self.critic_layer_norm = bool(critic_layer_norm)
        critic_kwargs: dict[str, Any] = dict(
            obs_dim=obs_dim, action_dim=action_dim, net_arch=self.net_arch, lstm_hidden_size=lstm_hidden_size,
            activation_fn=activation_fn, head_net_arch=head, action_input=critic_action_input,
            layer_norm=self.critic_layer_norm,
        )  # fmt: skip
        self.critic = make_critic(n_critics, **critic_kwargs)
        self.critic_target = make_critic(n_critics, **critic_kwargs)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.actor_target.requires_grad_(False)
        self.critic_target.requires_grad_(False)
        self.actor.optimizer = optimizer_class(self.actor.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]
        self.critic.optimizer = optimizer_class(self.critic.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            net_arch=self.net_arch,
            lstm_hidden_size=self.lstm_hidden_size,
            head_net_arch=self.head_net_arch,
            critic_action_input=self.critic_action_input,
            n_critics=self.n_critics,
            critic_layer_norm=self.critic_layer_norm,
            actor_previous_action=self.actor_previous_action,
            actor_observation_dims=self.actor_observation_dims,
            activation_fn=self.activation_fn,
            optimizer_class=self.optimizer_class,
            optimizer_kwargs=self.optimizer_kwargs,
            lr_schedule=self._dummy_schedule,  # SB3's placeholder; the algorithm sets the real rate
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        # predict() calls this on every step; nn.Module.train walks every submodule, so skip it when nothing changes
        if self.training == mode and self.actor.training == mode and self.critic.training == mode:
            return
        self.actor.train(mode)
        self.critic.train(mode)
        self.training = mode

    def initial_state(self, n_envs: int) -> tuple[np.ndarray, ...]:
        """Zero recurrent state for ``n_envs`` actors: LSTM (h, c), each (1, n_envs, lstm_hidden_size), and with
        ``actor_previous_action`` the previous normalised action, (1, n_envs, action_dim)."""
        zeros = np.zeros((1, n_envs, self.lstm_hidden_size), dtype=np.float32)
        if not self.actor_previous_action:
            return zeros, zeros.copy()
        return zeros, zeros.copy(), np.zeros((1, n_envs, self.actor.action_dim), dtype=np.float32)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        # One step from a zero state (and no previous action): what a memoryless caller of BasePolicy.predict gets.
        inputs = observation.float().reshape(observation.shape[0], 1, -1)  # type: ignore[union-attr]
        previous = None
        if self.actor_previous_action:
            previous = th.zeros(inputs.shape[0], 1, self.actor.action_dim, device=inputs.device)
        actions, _ = self.actor(inputs, previous_actions=previous)
        return actions[:, 0]

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Action for the observation(s) and the recurrent state after it (sb3-contrib's recurrent convention).

        :param observation: one observation or a batch (one per env); with ``actor_observation_dims`` also just the
            actor's leading features
        :param state: the state returned by the previous call, ``(h, c)`` or with ``actor_previous_action``
            ``(h, c, a_prev)``; zeros when ``None``. The returned ``a_prev`` is the action just predicted
            (normalised); a caller that then executes another action (exploration noise) writes that one there
        :param episode_start: per env, True where a new episode starts (its state is reset to zero first)
        :param deterministic: ignored: the policy is deterministic; exploration noise is added by the algorithm
        :return: actions in the env's action space, and the new state
        """
        self.set_training_mode(False)
        observation = self.full_observation(observation)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        n_envs = obs_tensor.shape[0]  # type: ignore[union-attr]
        if state is None:
            state = self.initial_state(n_envs)
        if self.actor_previous_action and len(state) != 3:
            raise ValueError(f"actor_previous_action=True: state must be (h, c, previous_action), got {len(state)} arrays")
        if episode_start is None:
            episode_start = np.zeros(n_envs, dtype=bool)
        keep = th.as_tensor(1.0 - np.asarray(episode_start, dtype=np.float32), device=self.device).view(1, -1, 1)
        with th.no_grad():
            hidden = (
                th.as_tensor(state[0], dtype=th.float32, device=self.device) * keep,
                th.as_tensor(state[1], dtype=th.float32, device=self.device) * keep,
            )
            previous = None
            if self.actor_previous_action:
                previous = (th.as_tensor(state[2], dtype=th.float32, device=self.device) * keep).transpose(0, 1)
            inputs = obs_tensor.float().reshape(n_envs, 1, -1)  # type: ignore[union-attr]
            actions, new_state = self.actor(inputs, hidden, previous_actions=previous)
        scaled = actions[:, 0].cpu().numpy()
        actions_np = self.unscale_action(scaled.reshape((-1, *(self.action_space.shape or ()))))
        if not vectorized_env:
            actions_np = actions_np.squeeze(axis=0)
        new_numpy_state: tuple[np.ndarray, ...] = (new_state[0].cpu().numpy(), new_state[1].cpu().numpy())
        if self.actor_previous_action:
            new_numpy_state += (scaled.reshape(1, n_envs, -1).astype(np.float32),)
        return actions_np, new_numpy_state
