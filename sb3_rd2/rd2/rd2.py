"""RD2: Recurrent Distributed DDPG (the paper, section III-B), as an SB3 off-policy algorithm.

Ape-X DDPG with an LSTM in actor, critic and their targets. Parallel actors (any VecEnv; SubprocVecEnv runs them
in processes) each carry their own LSTM state and their own exploration scale. Their episodes are cut into
windows that never cross an episode boundary and replayed by priority; the learner unrolls each window from a
zero LSTM state, fits the critic to n-step targets of the target networks with importance weights, improves the
actor through the critic, and writes the new priorities back.

CPU regime. One gradient step on 32 windows of 16 (+5 look-ahead) costs about 100 ms on one core with Table I's
256-unit networks and about 11 ms with 64 units (``benchmarks/bench_rd2_learner.py``). The defaults keep the
paper's networks; for learning in minutes on a laptop or a 2-core CI machine use
``policy_kwargs=dict(net_arch=[64], lstm_hidden_size=64, head_net_arch=[64])`` with the default
``train_freq=4`` (steps per env) and ``gradient_steps=1``, one gradient step per 4 steps of each actor:
PendulumNoVel-v1 then
reaches a mean return of about -200 within 10 000 to 30 000 steps (``benchmarks/studies/pendulum_novel.py``).
"""

from __future__ import annotations

import os
import pickle
import zipfile
from concurrent.futures import ThreadPoolExecutor
from typing import Any, ClassVar, NamedTuple, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule

from sb3_rd2.common.actors.learner import AsyncActorsMixin, check_actor_settings
from sb3_rd2.common.asymmetric import check_critic_state
from sb3_rd2.common.exploration import ApeXExplorationMixin, add_exploration_noise
from sb3_rd2.common.learner_options import (
    LearnerOptionsMixin,
    check_learner_options,
    policy_gradient_loss,
    smoothed_target_actions,
)
from sb3_rd2.common.validation import check_fraction, check_int, check_non_negative
from sb3_rd2.rd2.buffers import RecurrentPrioritizedReplayBuffer, RecurrentReplaySamples, check_replay_parameters
from sb3_rd2.rd2.policies import LSTMPolicy, LSTMState, RecurrentActor, RecurrentCritic, RecurrentCritics

SelfRD2 = TypeVar("SelfRD2", bound="RD2")


class StartStates(NamedTuple):
    """The LSTM states each network starts a batch's windows from (``None``: zeros; a list per critic)."""

    actor: LSTMState | None = None
    actor_target: LSTMState | None = None
    critic: LSTMState | list[LSTMState] | None = None
    critic_target: LSTMState | list[LSTMState] | None = None

    def of_critic(self, index: int, target: bool = False) -> LSTMState | None:
        """Critic ``index``'s state (a single critic is critic 0)."""
        state = self.critic_target if target else self.critic
        return state[index] if isinstance(state, list) else state


def demonstration_buffer(model: Any, steps: list[tuple[Any, ...]]) -> Any:
    """A buffer of the model's replay class and settings holding exactly ``steps`` (as recorded by
    :func:`sb3_rd2.rd2.demonstrations.add_demonstrations`: one row per step of all the demonstrating envs), with
    windows only from them.

    RD2 saves the steps, not this buffer, and rebuilds it at set-up, so a model loaded with another
    ``sequence_length`` or ``n_step`` (PBT) cuts its demonstration windows like its replay's.
    """
    n_envs = len(steps[0][-1])  # the recording's env count, which need not be the model's now
    buffer = model.replay_buffer_class(
        len(steps) * n_envs,
        model.observation_space,
        model.action_space,
        device=model.device,
        n_envs=n_envs,
        **model.replay_buffer_kwargs,
    )
    for step in steps:
        buffer.add(*step)
    buffer.truncate_open_episodes()
    return buffer


class RD2(AsyncActorsMixin, ApeXExplorationMixin, LearnerOptionsMixin, OffPolicyAlgorithm):
    """Recurrent Distributed DDPG.

    Paper: "A Learning Approach to Robot-Agnostic Force-Guided High Precision Assembly" (Luo and Li, IROS 2021),
    built on Ape-X DDPG (Horgan et al., 2018) and R2D2's sequence replay (Kapturowski et al., 2019).

    :param policy: ``"LSTMPolicy"`` or a policy class
    :param env: the environment (a VecEnv for parallel actors); a flat ``Box`` observation and ``Box`` action space
    :param learning_rate: Adam learning rate of the critic, and of the actor unless ``actor_learning_rate`` is
        given (a constant or a schedule)
    :param actor_learning_rate: Adam learning rate of the actor (a constant or a schedule); ``None``: the same as
        ``learning_rate`` (why a slower actor can matter: benchmarks/RESULTS.md, "Learnability of the assembly
        tasks")
    :param buffer_size: replay capacity in transitions (all actors together)
    :param learning_starts: steps of uniformly random actions before learning starts
    :param batch_size: windows per gradient step (B)
    :param tau: soft target update coefficient; 1 with ``target_update_interval`` > 1 gives hard copies
    :param gamma: discount factor
    :param train_freq: collect this many steps (per env) between training phases, or ``(n, "episode")``
    :param gradient_steps: gradient steps per training phase (-1: as many as steps collected)
    :param action_noise: replaces the per-actor Gaussian exploration noise when given
    :param replay_buffer_class: a subclass of :class:`RecurrentPrioritizedReplayBuffer` (the default)
    :param replay_buffer_kwargs: extra keyword arguments for the buffer
    :param sequence_length: m, transitions per replayed window (even, >= 2; the paper tunes 16..128)
    :param n_step: n of the n-step targets, 1 <= n < m (the paper tunes 3..8)
    :param burn_in: K, steps of each sampled window's episode before it over which the learner unrolls every
        network (without gradients) to start the window from that state instead of from zeros (R2D2's burn-in
        with a zero start state; Kapturowski et al. 2019). With 16-step windows and 400-step episodes, a zero
        start state trains the policy on 16 steps of memory that it runs with 400. 0 (the paper): no burn-in
    :param priority_eta: eta in ``p = eta max|delta| + (1 - eta) mean|delta|``, in [0, 1] (the paper: 0.9)
    :param priority_alpha: exponent of the priorities in the sampling probabilities, in [0, 1]
        (not given by the paper; R2D2 uses 0.9)
    :param is_beta: importance-sampling exponent beta, in [0, 1] (the paper: 0.4)
    :param is_beta_final: when set, beta is annealed linearly from ``is_beta`` to this value over training
    :param exploration_sigma: largest std of the Gaussian action noise (normalised actions), given to actor 0
    :param exploration_alpha: Ape-X exponent: actor i of N gets ``sigma ** (1 + alpha * i / (N - 1))``
    :param exploration_noise_color: exponent beta of the exploration noise's 1/f^beta spectrum: 0 white Gaussian
        (the paper), 1 pink, 2 red (temporally correlated; :mod:`sb3_rd2.common.exploration`)
    :param target_update_interval: update the targets (by ``tau``) every this many gradient steps
    :param policy_delay: update the actor every this many critic updates (TD3: 2; DDPG and the paper: 1)
    :param target_policy_noise: std of the Gaussian noise on the target policy's actions (TD3's target policy
        smoothing: 0.2; DDPG and the paper: 0)
    :param target_noise_clip: bound of that noise
    :param demonstration_bc_weight: weight w of a behaviour-cloning term on demonstrated windows (Nair et al.,
        2018), used once demonstrations are stored with :func:`sb3_rd2.rd2.demonstrations.add_demonstrations`: the actor
        loss becomes ``-Q / mean|Q| + w * mean ||pi(h) - a_demo||^2`` (TD3+BC's normalisation; its alpha = 2.5 is
        w = 0.4). 0 (the paper): demonstrations reach the critic through the replay only
    :param demonstration_batch_size: demonstrated windows per actor update for that term
    :param demonstration_q_filter: clone a demonstrated action only where the critic rates it above the actor's
        own action (Nair et al.'s Q-filter, which lets the actor outgrow an imperfect demonstrator). Off by
        default: on LapJoint-L1 the critic, early on, rates the drifting actor above the demonstrations, the filter
        then switches the cloning off and the actor drifts away (benchmarks/RESULTS.md, "Learnability")
    :param action_l2_weight: weight c of a penalty on the actor's squared actions (normalised space): the actor
        loss becomes ``-Q / mean|Q| + c * mean ||pi(h)||^2`` (with the cloning term if there is one). A
        deterministic actor climbs along whatever action gradient the critic has; where that gradient is weak
        (the sideways and angular twists on a surface away from the entry) the penalty holds the action near
        zero, and only a gradient of the critic larger than ``2 c |a|`` moves it. 0 (the paper): no penalty
    :param parallel_critics: with several critics (``n_critics``), unroll each critic and its target on its own
        thread, and the actor's forward pass beside them: the same update bit for bit on up to two cores (in the
        lock-step loop the envs wait while the learner trains, so the second core is otherwise idle). ``False``:
        one thread
    :param actors: ``"sync"``: SB3's loop, the envs of ``env`` step in lock-step with the learner; ``"async"``:
        ``n_actors`` Ape-X actors, each with its own copies of ``env`` (rebuilt from its gymnasium spec, as many
        as ``env`` has envs, with their own seeds), a CPU copy of the actor and its own exploration scale, step
        while the learner trains (:mod:`sb3_rd2.common.actors`; an actor waits only at a full queue, or when it
        is 8 chunks ahead of the slowest actor)
    :param n_actors: actors in the asynchronous mode (actor i explores with ``exploration_sigma ** (1 + alpha i /
        (N - 1))``)
    :param actor_backend: how asynchronous actors are started: ``"process"`` (local processes) or ``"ray"`` (Ray
        actors on the running Ray cluster, or a local one; the ``ray`` extra)
    :param actor_update_interval: learner updates between two publications of the actor's weights
    :param replay_ratio_cap: asynchronous mode: learner updates per env transition at most; ``None``: the ratio of
        the synchronous loop, ``gradient_steps / (train_freq * n_envs)``
    :param replay_ratio_floor: asynchronous mode: when the learner falls below this many updates per transition
        it stops reading the actors' steps until it has caught up (0: never)
    :param policy_kwargs: ``net_arch`` (FC sizes before the LSTM, default ``[256]``), ``lstm_hidden_size`` (256),
        ``head_net_arch``, ``critic_action_input``, ``n_critics`` (2 with the two settings above: TD3's learner),
        ``critic_layer_norm``, ``actor_previous_action`` (the actor reads the action executed before each step),
        ``activation_fn``, ``optimizer_class``, ``optimizer_kwargs``
    :param stats_window_size: episodes averaged in the rollout logs
    :param tensorboard_log: TensorBoard log directory
    :param verbose: 0 silent, 1 info, 2 debug
    :param seed: random seed
    :param device: torch device
    :param _init_setup_model: build the networks and buffer now (False when loading)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"LSTMPolicy": LSTMPolicy}
    policy: LSTMPolicy
    actor: RecurrentActor
    actor_target: RecurrentActor
    critic: RecurrentCritic | RecurrentCritics
    critic_target: RecurrentCritic | RecurrentCritics
    replay_buffer: RecurrentPrioritizedReplayBuffer  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[LSTMPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 3e-4,
        actor_learning_rate: float | Schedule | None = None,
        buffer_size: int = 1_000_000,
        learning_starts: int = 1000,
        batch_size: int = 32,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 4,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        sequence_length: int = 16,
        n_step: int = 5,
        burn_in: int = 0,
        priority_eta: float = 0.9,
        priority_alpha: float = 0.9,
        is_beta: float = 0.4,
        is_beta_final: float | None = None,
        exploration_sigma: float = 0.3,
        exploration_alpha: float = 7.0,
        exploration_noise_color: float = 0.0,
        target_update_interval: int = 1,
        policy_delay: int = 1,
        target_policy_noise: float = 0.0,
        target_noise_clip: float = 0.5,
        demonstration_bc_weight: float = 0.0,
        demonstration_batch_size: int = 16,
        demonstration_q_filter: bool = False,
        action_l2_weight: float = 0.0,
        parallel_critics: bool = True,
        actors: str = "sync",
        n_actors: int = 2,
        actor_backend: str = "process",
        actor_update_interval: int = 100,
        replay_ratio_cap: float | None = None,
        replay_ratio_floor: float = 0.0,
        policy_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        check_replay_parameters(sequence_length, n_step, priority_alpha, priority_eta)
        check_actor_settings(actors, n_actors, actor_backend, actor_update_interval, replay_ratio_cap, replay_ratio_floor)
        _check_parameters(batch_size, is_beta, is_beta_final, exploration_sigma, exploration_alpha, target_update_interval)
        check_learner_options(actor_learning_rate, policy_delay, target_policy_noise, target_noise_clip)
        check_non_negative("exploration_noise_color", exploration_noise_color)
        check_non_negative("demonstration_bc_weight", demonstration_bc_weight)
        check_non_negative("action_l2_weight", action_l2_weight)
        check_int("demonstration_batch_size", demonstration_batch_size, meaning="windows per actor update")
        check_int("burn_in", burn_in, minimum=0, meaning="steps before each window")
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            support_multi_env=True,
        )
        self.actor_learning_rate = actor_learning_rate
        self.sequence_length = sequence_length
        self.n_step = n_step
        self.burn_in = burn_in
        self.priority_eta = priority_eta
        self.priority_alpha = priority_alpha
        self.is_beta = is_beta
        self.is_beta_final = is_beta_final
        self.exploration_sigma = exploration_sigma
        self.exploration_alpha = exploration_alpha
        self.exploration_noise_color = exploration_noise_color
        self.target_update_interval = target_update_interval
        self.policy_delay = policy_delay
        self.target_policy_noise = target_policy_noise
        self.target_noise_clip = target_noise_clip
        self.demonstration_bc_weight = demonstration_bc_weight
        self.demonstration_batch_size = demonstration_batch_size
        self.demonstration_q_filter = demonstration_q_filter
        self.action_l2_weight = action_l2_weight
        self.parallel_critics = bool(parallel_critics)
        #: demonstrated episodes only (small; saved with the model), see ``add_demonstrations``
        self.demonstration_buffer: RecurrentPrioritizedReplayBuffer | None = None
        self.demonstration_steps: list[tuple[Any, ...]] = []
        self._bc_stats: list[tuple[th.Tensor, th.Tensor]] = []
        # exploration comes from exploration_sigma / exploration_alpha unless an action noise was given
        self._noise_from_settings = action_noise is None
        self._last_lstm_states: tuple[np.ndarray, ...] | None = None
        if self.env is not None:
            _check_spaces(self.observation_space, self.action_space)
        self._init_actors(actors, n_actors, actor_backend, actor_update_interval, replay_ratio_cap, replay_ratio_floor)
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        if self.replay_buffer_class is None:
            self.replay_buffer_class = RecurrentPrioritizedReplayBuffer
        if issubclass(self.replay_buffer_class, RecurrentPrioritizedReplayBuffer):
            # RD2's own parameters win, also over kwargs saved with a model: RD2.load(path, sequence_length=32)
            # (as PBT does after a mutation) must build the buffer for the new value.
            self.replay_buffer_kwargs.update(self._replay_settings())
        with self._n_envs_as_replay_columns():
            super()._setup_model()
        if self.demonstration_steps:  # a loaded model: rebuilt for the current replay settings (not saved)
            self.demonstration_buffer = demonstration_buffer(self, self.demonstration_steps)
        self.actor, self.actor_target = self.policy.actor, self.policy.actor_target
        self.critic, self.critic_target = self.policy.critic, self.policy.critic_target
        check_critic_state(self.env, self.policy.actor_observation_dims)
        self._setup_exploration()

    def set_demonstrations(self, steps: list[tuple[Any, ...]]) -> None:
        """Keep demonstrated steps for the cloning term (``demonstration_bc_weight``): they are saved with the model
        and cut into windows at every set-up with the current replay settings.

        :param steps: the steps as :func:`sb3_rd2.rd2.demonstrations.add_demonstrations` records them (it calls this)
        """
        self.demonstration_steps = list(steps)
        self.demonstration_buffer = demonstration_buffer(self, self.demonstration_steps) if steps else None

    def _replay_settings(self) -> dict[str, Any]:
        return dict(
            sequence_length=self.sequence_length,
            n_step=self.n_step,
            burn_in=self.burn_in,
            gamma=self.gamma,
            priority_alpha=self.priority_alpha,
            priority_eta=self.priority_eta,
        )

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        envs_reset = reset_num_timesteps or self._last_obs is None
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        if envs_reset:
            # Fresh episodes: zero LSTM states, and the episodes left open in the replay end here.
            self._last_lstm_states = None
            if self.replay_buffer is not None:
                self.replay_buffer.truncate_open_episodes()
        return result

    # ------------------------------------------------------------- collection
    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        # The actor runs on every step, also during the random warm-up, so that each env's LSTM state follows
        # its episode (reset at episode starts) whatever chose the action.
        policy_action, self._last_lstm_states = self.policy.predict(
            self._last_obs,  # type: ignore[arg-type]
            state=self._last_lstm_states,
            episode_start=self._last_episode_starts,
        )
        if self.num_timesteps < learning_starts:
            scaled_action = self.policy.scale_action(np.array([self.action_space.sample() for _ in range(n_envs)]))
        else:
            scaled_action = self.policy.scale_action(policy_action)
            if action_noise is not None:
                scaled_action = add_exploration_noise(scaled_action, action_noise())
        if self.policy.actor_previous_action:
            # the actor's next step reads the action executed (noise or warm-up included), as the replay stores it
            h, c, _ = self._last_lstm_states
            self._last_lstm_states = (h, c, scaled_action.reshape(1, n_envs, -1).astype(np.float32))
        return self.policy.unscale_action(scaled_action), scaled_action

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        self._last_episode_starts = dones

    # ---------------------------------------------------------------- learner
    def train(self, gradient_steps: int, batch_size: int) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rates()
        _multi_tensor_steps([self.actor.optimizer, self.critic.optimizer])
        beta = self._current_is_beta()
        critic_losses, actor_losses, priorities, min_weights = [], [], [], []
        self._bc_stats = []
        for _ in range(gradient_steps):
            if self.replay_buffer.n_windows == 0:
                break  # no window has its look-ahead yet
            batch = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env, beta=beta)
            critic_loss, actor_loss, td_errors = self._update(batch)
            priorities.append(self.replay_buffer.update_priorities(batch, td_errors))
            critic_losses.append(critic_loss)
            if actor_loss is not None:
                actor_losses.append(actor_loss)
            min_weights.append(batch.weights[batch.mask > 0].min())

        if not critic_losses:
            return
        # the losses stay tensors until here: one conversion per train() call, not one per update
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/critic_loss", th.stack(critic_losses).mean().item())
        if actor_losses:
            self.logger.record("train/actor_loss", th.stack(actor_losses).mean().item())
        self.logger.record("train/priority_mean", np.mean(priorities))
        self.logger.record("train/is_weight_min", th.stack(min_weights).min().item())
        self.logger.record("train/is_beta", beta)
        if self._bc_stats:
            bc_losses, cloned = th.stack([th.stack(stats) for stats in self._bc_stats]).T
            self.logger.record("train/bc_loss", bc_losses.mean().item())
            self.logger.record("train/bc_cloned_fraction", cloned.mean().item())

    def _update(self, batch: RecurrentReplaySamples) -> tuple[th.Tensor, th.Tensor | None, np.ndarray]:
        """One gradient step on a batch of windows; returns the losses (detached tensors) and the TD errors (B, m).

        The critic is fitted on the actions taken; the targets and the actor loss query it with the (target)
        policy's action at every step of the window, one unroll of the LSTM per query. Where the critic reads
        the action (after its LSTM, or at its input as Table I) is the policy's choice, see ``RecurrentCritic``.
        """
        m = batch.mask.shape[1]
        observations = batch.observations[:, :m]
        previous_actions = batch.previous_actions[:, :m]
        n_valid = batch.mask.sum()
        actor_turn = (self._n_updates + 1) % self.policy_delay == 0
        twin = self.parallel_critics and isinstance(self.critic, RecurrentCritics)
        fit = self._fit_critics_in_threads if twin else self._fit_critics
        states = self._start_states(batch)
        critic_loss, td_all, actions_pi = fit(batch, observations, previous_actions, n_valid, actor_turn, states)
        td_errors = td_all[..., 0]  # the first critic's errors set the priorities

        # actor: deterministic policy gradient through the first critic, every policy_delay updates. Only that
        # critic is unrolled, and the backward pass accumulates into the actor's parameters alone: the critic's
        # weight gradients would be discarded (its optimiser zeroes them before its next step), so autograd skips
        # them. The forward pass is the critic's ordinary one (freezing its weights instead changes which CPU
        # kernels run, and with them the last bits of Q).
        actor_loss = None
        if actor_turn:
            if actions_pi is None:
                actions_pi, _ = self.actor(observations, states.actor, previous_actions=previous_actions)
            first_critic = self.critic.critics[0] if isinstance(self.critic, RecurrentCritics) else self.critic
            q_pi, _ = first_critic(observations, actions_pi, states.of_critic(0), previous_actions=previous_actions)
            cloning = self.demonstration_bc_weight > 0 and self.demonstration_buffer is not None
            actor_loss = policy_gradient_loss(
                q_pi[..., 0], actions_pi, getattr(self, "action_l2_weight", 0.0),  # saved before the option: none
                mean=lambda values: (values * batch.mask).sum() / n_valid, balance=cloning,
            )  # fmt: skip
            if cloning:
                actor_loss = actor_loss + self.demonstration_bc_weight * self._behaviour_cloning_loss()
            self.actor.optimizer.zero_grad()
            actor_loss.backward(inputs=self._actor_parameters())
            self.actor.optimizer.step()

        self._n_updates += 1
        if self._n_updates % self.target_update_interval == 0:
            soft_update(self._parameter_pairs(), self.tau)
        return (
            critic_loss.detach(),
            None if actor_loss is None else actor_loss.detach(),
            td_errors.detach().cpu().numpy(),
        )

    @th.no_grad()
    def _start_states(self, batch: RecurrentReplaySamples) -> StartStates:
        """Each network's state at the start of the batch's windows: zeros, or with ``burn_in`` the state after
        unrolling it over the steps of the episode before the window (no gradients flow into them)."""
        prefix = batch.burn_in
        if prefix is None:
            return StartStates()
        obs, actions, previous, lengths = prefix.observations, prefix.actions, prefix.previous_actions, prefix.lengths
        return StartStates(
            actor=self.actor.burned_in_state(obs, lengths, previous_actions=previous),
            actor_target=self.actor_target.burned_in_state(obs, lengths, previous_actions=previous),
            critic=self.critic.burned_in_state(obs, actions, lengths, previous_actions=previous),
            critic_target=self.critic_target.burned_in_state(obs, actions, lengths, previous_actions=previous),
        )

    def _target_q(self, batch: RecurrentReplaySamples, next_q: th.Tensor) -> th.Tensor:
        """n-step targets (B, m) from the target critics' Q-values (B, T, n_critics) along the whole window."""
        next_q = next_q.min(dim=-1).values  # one column per critic: clipped double Q when there are several
        bootstrap_q = next_q.gather(1, batch.bootstrap_index)
        return batch.returns + batch.discounts * bootstrap_q

    def _fit_critics(
        self,
        batch: RecurrentReplaySamples,
        observations: th.Tensor,
        previous_actions: th.Tensor,
        n_valid: th.Tensor,
        actor_turn: bool,
        states: StartStates,
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """The critic step, one network after the other; returns the loss, the TD errors (B, m, n_critics) and
        ``None`` (the actor's actions are left to the caller)."""
        # n-step targets: the target nets unroll the window and its look-ahead from the start state
        with th.no_grad():
            next_actions, _ = self.actor_target(
                batch.observations, states.actor_target, previous_actions=batch.previous_actions
            )
            next_actions = smoothed_target_actions(next_actions, self.target_policy_noise, self.target_noise_clip)
            next_q, _ = self.critic_target(
                batch.observations, next_actions, states.critic_target, previous_actions=batch.previous_actions
            )
            target_q = self._target_q(batch, next_q)

        # critic(s): importance-weighted squared TD error over the window (BPTT from the start state)
        q, _ = self.critic(observations, batch.actions, states.critic, previous_actions=previous_actions)
        td_all = target_q[..., None] - q
        critic_loss = (batch.weights[..., None] * td_all.pow(2)).sum() / n_valid
        self.critic.optimizer.zero_grad()
        critic_loss.backward()
        self.critic.optimizer.step()
        return critic_loss, td_all, None

    def _fit_critics_in_threads(
        self,
        batch: RecurrentReplaySamples,
        observations: th.Tensor,
        previous_actions: th.Tensor,
        n_valid: th.Tensor,
        actor_turn: bool,
        states: StartStates,
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """:meth:`_fit_critics` with the critics' unrolls spread over threads, the same arithmetic bit for bit.

        The critics share no parameters, so each one's forward and backward pass, and its target's, are
        independent of the others' until the targets take their minimum; torch releases the GIL inside its
        kernels, so the threads run on separate cores. Each critic's backward pass starts from the joint loss
        with the other critics' columns detached, which gives its gradient the joint pass's values and memory
        layout. The actor's forward pass (its weights do not change in the critic step) runs on
        the other thread while this one waits for the targets. The target policy's noise is drawn on this
        thread, so the random stream is the one-thread step's.
        """
        assert isinstance(self.critic, RecurrentCritics) and isinstance(self.critic_target, RecurrentCritics)
        online, targets = list(self.critic.critics), list(self.critic_target.critics)
        pool = self._critic_pool(len(online) - 1)

        def online_q(index: int) -> th.Tensor:
            with th.enable_grad():
                state = states.of_critic(index)
                return online[index](observations, batch.actions, state, previous_actions=previous_actions)[0]

        def next_q_of(index: int, next_actions: th.Tensor) -> th.Tensor:
            with th.no_grad():
                state = states.of_critic(index, target=True)
                return targets[index](batch.observations, next_actions, state, previous_actions=batch.previous_actions)[0]

        def fit(index: int, q: list[th.Tensor], target_q: th.Tensor) -> th.Tensor:
            # the joint loss with every other critic's column detached: this critic's gradient then arrives as
            # the same strided column of the same (B, m, n_critics) tensor as in the joint backward pass, and
            # its layers' backward kernels see the same memory layout (a contiguous column sums differently)
            td_all = target_q[..., None] - th.cat([q_j if j == index else q_j.detach() for j, q_j in enumerate(q)], -1)
            ((batch.weights[..., None] * td_all.pow(2)).sum() / n_valid).backward()
            return td_all.detach()

        def actor_actions() -> th.Tensor:
            with th.enable_grad():
                return self.actor(observations, states.actor, previous_actions=previous_actions)[0]

        q_jobs = [pool.submit(online_q, index) for index in range(1, len(online))]
        with th.no_grad():
            next_actions, _ = self.actor_target(
                batch.observations, states.actor_target, previous_actions=batch.previous_actions
            )
            next_actions = smoothed_target_actions(next_actions, self.target_policy_noise, self.target_noise_clip)
        next_q_jobs = [pool.submit(next_q_of, index, next_actions) for index in range(1, len(targets))]
        actor_job = pool.submit(actor_actions) if actor_turn else None
        next_q = [next_q_of(0, next_actions)]
        q = [online_q(0)]
        next_q += [job.result() for job in next_q_jobs]
        with th.no_grad():
            target_q = self._target_q(batch, th.cat(next_q, dim=-1))

        self.critic.optimizer.zero_grad()
        q += [job.result() for job in q_jobs]
        fit_jobs = [pool.submit(fit, index, q, target_q) for index in range(1, len(q))]
        td_all = fit(0, q, target_q)
        for job in fit_jobs:
            job.result()
        self.critic.optimizer.step()
        critic_loss = (batch.weights[..., None] * td_all.pow(2)).sum() / n_valid
        return critic_loss, td_all, None if actor_job is None else actor_job.result()

    def _critic_pool(self, workers: int) -> ThreadPoolExecutor:
        """The threads of :meth:`_fit_critics_in_threads` (not saved; made again after a load or in a copy)."""
        pool = self.__dict__.get("_cached_critic_threads")
        if pool is None or pool[1] != workers or pool[2] != os.getpid():
            pool = (ThreadPoolExecutor(workers, thread_name_prefix="rd2-critic"), workers, os.getpid())
            self.__dict__["_cached_critic_threads"] = pool
        return pool[0]

    def _actor_parameters(self) -> list[th.Tensor]:
        """The actor's trained parameters (what the actor loss's backward pass accumulates into)."""
        cached = self.__dict__.get("_cached_actor_parameters")
        if cached is None or cached[1] is not self.policy:
            trained: list[th.Tensor] = [parameter for parameter in self.actor.parameters() if parameter.requires_grad]
            cached = (trained, self.policy)
            self.__dict__["_cached_actor_parameters"] = cached
        return list(cached[0])

    def _parameter_pairs(self) -> tuple[list[th.Tensor], list[th.Tensor]]:
        """The trained networks' parameters and their targets', in matching order."""
        pairs = self.__dict__.get("_cached_parameter_pairs")
        if pairs is None or pairs[2] is not self.policy:
            online: list[th.Tensor] = [*self.critic.parameters(), *self.actor.parameters()]
            targets: list[th.Tensor] = [*self.critic_target.parameters(), *self.actor_target.parameters()]
            if len(online) != len(targets):
                raise ValueError("the target networks do not match the trained ones")
            pairs = (online, targets, self.policy)
            self.__dict__["_cached_parameter_pairs"] = pairs
        return pairs[0], pairs[1]

    def _behaviour_cloning_loss(self) -> th.Tensor:
        """Mean squared distance of the actor's actions to the demonstrated ones over demonstrated windows,
        where the (first) critic prefers the demonstration when ``demonstration_q_filter`` is set."""
        assert self.demonstration_buffer is not None
        demo = self.demonstration_buffer.sample(self.demonstration_batch_size, env=self._vec_normalize_env)
        m = demo.mask.shape[1]
        observations, previous_actions = demo.observations[:, :m], demo.previous_actions[:, :m]
        states = self._start_states(demo)
        actions_pi, _ = self.actor(observations, states.actor, previous_actions=previous_actions)
        keep = demo.mask
        if self.demonstration_q_filter:
            with th.no_grad():
                q_demo, _ = self.critic(observations, demo.actions, states.critic, previous_actions=previous_actions)
                q_pi, _ = self.critic(observations, actions_pi.detach(), states.critic, previous_actions=previous_actions)
                keep = keep * (q_demo[..., 0] > q_pi[..., 0]).float()
        squared = (actions_pi - demo.actions).pow(2).sum(dim=-1)
        loss = (squared * keep).sum() / demo.mask.sum()
        self._bc_stats.append((loss.detach(), keep.sum() / demo.mask.sum()))
        return loss

    def _current_is_beta(self) -> float:
        if self.is_beta_final is None:
            return self.is_beta
        # clipped: the last rollout may overshoot total_timesteps, which pushes SB3's progress below zero
        progress = float(np.clip(1.0 - self._current_progress_remaining, 0.0, 1.0))
        return self.is_beta + progress * (self.is_beta_final - self.is_beta)

    # ------------------------------------------------------------ persistence
    def learn(
        self: SelfRD2,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "RD2",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfRD2:
        if self.actors == "async":
            return self._learn_async(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)

    def _acting_module(self) -> tuple[th.nn.Module, bool]:
        return self.actor, True

    def _end_open_episodes(self) -> None:
        self.replay_buffer.truncate_open_episodes()

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            *("actor", "critic", "actor_target", "critic_target", "_bc_stats", "_cached_parameter_pairs"),
            "_cached_actor_parameters",
            "_cached_critic_threads",
            "demonstration_buffer",  # rebuilt from demonstration_steps at set-up
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "actor.optimizer", "critic.optimizer"], []

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfRD2],
        path: str | os.PathLike,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> SelfRD2:
        """Load a saved RD2 model; a missing, truncated or corrupt file gives a ``ValueError`` naming it."""
        from sb3_rd2.common.checkpoint import check_model_archive

        if isinstance(path, (str, os.PathLike)):
            path = check_model_archive(path)
        try:
            return super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
        except (zipfile.BadZipFile, EOFError, pickle.UnpicklingError, RuntimeError, KeyError) as error:
            raise ValueError(f"{str(path)!r} is not a loadable RD2 model ({type(error).__name__}: {error})") from error


def soft_update(pairs: tuple[list[th.Tensor], list[th.Tensor]], tau: float) -> None:
    """``target = (1 - tau) * target + tau * online`` for every pair, as SB3's ``polyak_update`` computes it (the
    same two operations per tensor), in two multi-tensor calls instead of two calls per tensor."""
    online, targets = pairs
    with th.no_grad():
        th._foreach_mul_(targets, 1.0 - tau)
        th._foreach_add_(targets, online, alpha=tau)


def _multi_tensor_steps(optimizers: list[th.optim.Optimizer]) -> None:
    """Adam's multi-tensor step (a handful of calls for all parameters, not a handful per parameter) where the
    choice is left to torch, which takes it on GPUs only; the arithmetic is the same, element by element."""
    for optimizer in optimizers:
        if isinstance(optimizer, th.optim.Adam):
            for group in optimizer.param_groups:
                if group.get("foreach") is None and not group.get("fused"):
                    group["foreach"] = True


def _check_parameters(
    batch_size: int,
    is_beta: float,
    is_beta_final: float | None,
    exploration_sigma: float,
    exploration_alpha: float,
    target_update_interval: int,
) -> None:
    check_int("batch_size", batch_size, meaning="windows per gradient step")
    check_fraction("is_beta", is_beta)
    if is_beta_final is not None:
        check_fraction("is_beta_final", is_beta_final)
    check_non_negative("exploration_sigma", exploration_sigma)
    check_non_negative("exploration_alpha", exploration_alpha)
    check_int("target_update_interval", target_update_interval, meaning="gradient steps")


def _check_spaces(observation_space: spaces.Space, action_space: spaces.Space) -> None:
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise TypeError(f"RD2 needs a flat Box observation space (no Dict, Discrete or images), got {observation_space}")
    if not isinstance(action_space, spaces.Box):
        raise TypeError(f"RD2 needs a continuous Box action space, got {action_space}")
