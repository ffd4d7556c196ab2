"""The actor side of asynchronous Ape-X collection, whatever starts the actors (local processes or Ray).

An actor holds its own envs (rebuilt from the env's spec, with its own seeds), a CPU copy of the acting network
(with its LSTM state when recurrent) and its own exploration scale, and steps while the learner trains: it waits
only at a full queue, or when it is more than :data:`MAX_CHUNKS_AHEAD` chunks ahead of the slowest actor.
It writes its steps into a :class:`ChunkWriter` (preallocated numpy arrays) and sends each full chunk, one
message of a few arrays, through its :class:`ActorChannel`; between chunks it asks the channel for newer weights.
Each step carries the version of the weights that chose its action.

A backend provides the channel: :mod:`sb3_rd2.common.actors.local` (a ``multiprocessing`` queue and shared
memory) or :mod:`sb3_rd2.common.actors.ray_backend` (a Ray queue and a Ray actor holding the weights).

Messages (plain dicts of numpy arrays and numbers):

- ``{"kind": "steps", "actor": i, "obs": (T, E, obs), "next_obs": ..., "actions": (T, E, act) normalised,
  "rewards": (T, E), "dones": (T, E), "timeouts": (T, E), "versions": (T,), "episode_returns": (k,),
  "episode_lengths": (k,), "episode_successes": (k,) (NaN where the env reports none)}``
- ``{"kind": "error", "actor": i, "error": traceback text}``: the actor failed and stops.

Observations are sent as the envs return them. A learner whose env is a ``VecNormalize`` sends its observation
statistics after the weights (:class:`ObservationNormalization`): the actor's policy reads normalised
observations, the replay keeps the raw ones and normalises them when it samples, as SB3 does in one process.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import traceback
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium.envs.registration import EnvSpec
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecNormalize
from torch import nn

from sb3_rd2.common.exploration import DEFAULT_NOISE_LENGTH, make_exploration_noise

#: steps of each actor per message: few enough messages that pickling costs nothing per step, small enough
#: that the learner sees fresh data within milliseconds
DEFAULT_CHUNK_STEPS = 32
#: how many chunks an actor may have sent beyond the replay rows the learner has taken. A row holds one step of
#: every actor, so a faster actor's extra steps wait in the learner's memory until the slowest catches up; past
#: this the faster actor waits instead (as many chunks as the queue holds per actor)
MAX_CHUNKS_AHEAD = 8


def too_far_ahead(sent_steps: int, rows_taken: int, chunk_steps: int) -> bool:
    """Whether an actor that has sent ``sent_steps`` steps must wait for the learner to take more rows."""
    return sent_steps - rows_taken > MAX_CHUNKS_AHEAD * chunk_steps


class ActorChannel(Protocol):
    """What an actor needs from its backend."""

    def put(self, message: dict[str, Any]) -> None:
        """Send a message to the learner (may block while the learner applies back-pressure: a full queue, or this
        actor more than :data:`MAX_CHUNKS_AHEAD` chunks ahead of the rows the learner has taken)."""

    def newer_weights(self, version: int) -> tuple[int, np.ndarray] | None:
        """The latest published ``(version, flat parameters)`` if newer than ``version``, else ``None``."""

    def stopped(self) -> bool:
        """True once the learner asked the actors to stop."""


def env_spec_of(env: Any) -> EnvSpec:
    """The gymnasium spec to rebuild ``env`` from: an id, an env or a VecEnv (its first env's spec).

    :raises ValueError: for an env that was not made from a registered id (nothing to rebuild it from), or a
        ``VecNormalize`` (its running statistics live in the learner's process)
    """
    if isinstance(env, str):
        return gym.spec(env)
    if isinstance(env, VecNormalize):
        if env.norm_reward:
            raise ValueError(
                'actors="async" normalises observations only: VecNormalize(norm_reward=True) would need the return '
                "statistics of every actor's episodes; use norm_reward=False"
            )
        env = env.venv  # the actors build the raw envs; the learner's statistics reach them with the weights
    if isinstance(env, VecEnvWrapper):
        raise ValueError(
            f'actors="async" rebuilds the envs in each actor and cannot rebuild the {type(env).__name__} around them: '
            "pass the VecEnv without it (VecNormalize, as the outermost wrapper, is supported)"
        )
    spec = env.get_attr("spec", indices=[0])[0] if isinstance(env, VecEnv) else getattr(env, "spec", None)
    if spec is None:
        raise ValueError(
            'actors="async" rebuilds the env in each actor from its gymnasium spec, but this env has none: '
            "register it (gymnasium.register) and pass its id, gymnasium.make(id), or a VecEnv of such envs"
        )
    # gymnasium.make rebuilds a wrapper from its recorded arguments; SB3's Monitor, which records none, the actors
    # add themselves. Any other wrapper without them would be dropped: the actors would run another env.
    # (an entry point that is itself a wrapper class shows up among them, and gymnasium.make builds it again)
    entry = spec.entry_point if isinstance(spec.entry_point, str) else _qualified_name(spec.entry_point)
    lost = [w.name for w in spec.additional_wrappers if w.kwargs is None and w.name != "Monitor" and w.entry_point != entry]
    if lost:
        raise ValueError(
            f'actors="async" rebuilds the env in each actor from its gymnasium spec, which cannot rebuild the '
            f"wrapper(s) {', '.join(lost)} (they record no constructor arguments): register an env id whose entry "
            "point applies them, or derive them from gymnasium.utils.RecordConstructorArgs"
        )
    kept = tuple(w for w in spec.additional_wrappers if w.kwargs is not None and w.name != "Monitor")
    return dataclasses.replace(spec, additional_wrappers=kept)


def _qualified_name(entry_point: Any) -> str:
    """``module:name`` of a class or function, as gymnasium writes a wrapper's entry point."""
    return f"{getattr(entry_point, '__module__', '')}:{getattr(entry_point, '__name__', '')}"


@dataclass
class EnvFactory:
    """Builds an actor's envs from a spec: ``gymnasium.make(spec)`` with SB3's Monitor, each with its own seed.

    :param spec: the env's gymnasium spec
    :param n_envs: envs per actor
    :param env_calls: ``(method, args)`` called on every env once built, before its first reset (what a callback
        of the learner asked for, e.g. :class:`~sb3_rd2.common.curriculum.StartRangeCallback`'s start range)
    """

    spec: EnvSpec
    n_envs: int = 1
    env_calls: tuple[tuple[str, tuple[Any, ...]], ...] = ()

    def __call__(self, seed: int) -> DummyVecEnv:
        def make(rank: int):
            def build() -> gym.Env:
                env = gym.make(self.spec)
                return Monitor(env)

            return build

        envs = DummyVecEnv([make(rank) for rank in range(self.n_envs)])
        envs.seed(seed)
        for method, args in self.env_calls:
            envs.env_method(method, *args)
        return envs


@dataclass
class ObservationNormalization:
    """A learner's ``VecNormalize`` observation scaling, as an actor applies it to what its policy reads.

    The published weight vector carries :meth:`vector` after the network's parameters, so the actors follow the
    learner's running statistics at every weight update.

    :param mean: the running mean of the observations
    :param var: their running variance
    :param clip_obs: VecNormalize's ``clip_obs``
    :param epsilon: VecNormalize's ``epsilon``
    """

    mean: np.ndarray
    var: np.ndarray
    clip_obs: float
    epsilon: float

    @classmethod
    def of(cls, env: VecNormalize | None) -> ObservationNormalization | None:
        """The observation scaling of ``env`` (``None`` when it normalises no observations)."""
        if env is None or not env.norm_obs:
            return None
        rms = env.obs_rms
        if isinstance(rms, dict):  # Dict observation spaces are refused by the algorithms before this
            raise ValueError("actors='async' normalises Box observations only")
        return cls(np.array(rms.mean, dtype=np.float32), np.array(rms.var, dtype=np.float32), env.clip_obs, env.epsilon)

    @property
    def size(self) -> int:
        return 2 * self.mean.size

    def vector(self) -> np.ndarray:
        return np.concatenate([self.mean.ravel(), self.var.ravel()]).astype(np.float32)

    def load(self, vector: np.ndarray) -> None:
        half = self.mean.size
        self.mean = vector[:half].reshape(self.mean.shape).astype(np.float32)
        self.var = vector[half : 2 * half].reshape(self.var.shape).astype(np.float32)

    def normalize(self, observations: np.ndarray) -> np.ndarray:
        """``VecNormalize.normalize_obs``: centred, scaled and clipped."""
        scaled = (observations - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(scaled, -self.clip_obs, self.clip_obs).astype(np.float32)


def published_vector(module: nn.Module, normalization: ObservationNormalization | None) -> np.ndarray:
    """What the learner publishes to its actors: the network's flat parameters, then the observation statistics."""
    flat = flat_parameters(module)
    return flat if normalization is None else np.concatenate([flat, normalization.vector()])


def cpu_copy(module: nn.Module) -> nn.Module:
    """A CPU copy of ``module`` for acting, without the optimiser SB3 and RD2 attach to trained networks."""
    optimizer = module.__dict__.pop("optimizer", None)
    try:
        clone = copy.deepcopy(module)
    finally:
        if optimizer is not None:
            module.optimizer = optimizer  # type: ignore[assignment]
    clone = clone.cpu().eval()
    clone.requires_grad_(False)
    return clone


def flat_parameters(module: nn.Module) -> np.ndarray:
    """The module's parameters as one float32 vector (what the learner publishes)."""
    with th.no_grad():
        return th.nn.utils.parameters_to_vector(module.parameters()).detach().cpu().numpy().astype(np.float32)


class ActingNetwork:
    """The actor's copy of the policy network; recurrent networks keep one LSTM state per env.

    Acting runs one observation per env per step, where torch's per-call overhead costs more than the arithmetic:
    networks made of Linear, ReLU, Tanh (and a one-layer LSTM) step in numpy, with the same float32 weights
    (equal to torch's outputs to rounding); any other layer makes the copy act through torch.

    :param module: a network mapping observations to normalised actions in [-1, 1]: RD2's
        :class:`~sb3_rd2.rd2.policies.RecurrentActor` (``recurrent=True``: ``encoder``, ``lstm``, ``head``) or
        SB3's TD3 actor (``recurrent=False``: ``features_extractor``, ``mu``)
    :param recurrent: whether ``module`` is recurrent
    :param use_numpy: step in numpy where the layers allow it
    """

    def __init__(self, module: nn.Module, recurrent: bool, use_numpy: bool = True) -> None:
        self.module = module
        self.recurrent = recurrent
        self.use_numpy = use_numpy
        self._state: tuple[th.Tensor, th.Tensor] | None = None
        self._numpy_state: tuple[np.ndarray, np.ndarray] | None = None
        self._compile()

    def __getstate__(self) -> dict[str, Any]:
        return {key: value for key, value in self.__dict__.items() if key != "_layers"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._compile()

    def _compile(self) -> None:
        """numpy copies of the weights: ``_layers`` is ``(encoder, lstm, head)``, or ``None`` (act through torch)."""
        self._layers: tuple[list[Any], tuple[np.ndarray, ...] | None, list[Any]] | None = None
        if not self.use_numpy:
            return
        module = self.module
        if self.recurrent:
            lstm = getattr(module, "lstm", None)
            encoder, head = _numpy_layers(getattr(module, "encoder", None)), _numpy_layers(getattr(module, "head", None))
            if not isinstance(lstm, nn.LSTM) or lstm.num_layers != 1 or lstm.bidirectional or lstm.proj_size:
                return
            if encoder is None or head is None:
                return
            parameters = dict(lstm.named_parameters())
            weights = (
                parameters["weight_ih_l0"].detach().numpy().T.copy(),
                parameters["weight_hh_l0"].detach().numpy().T.copy(),
                (parameters["bias_ih_l0"] + parameters["bias_hh_l0"]).detach().numpy() if lstm.bias else None,
            )
            self._layers = (encoder, weights, head)  # type: ignore[assignment]
        else:
            extractor = getattr(module, "features_extractor", None)
            mu = _numpy_layers(getattr(module, "mu", None))
            # an asymmetric actor's LeadingFeatures flattens what act() has already sliced
            if type(extractor).__name__ not in ("FlattenExtractor", "LeadingFeatures") or mu is None:
                return
            self._layers = ([], None, mu)

    def load_flat(self, flat: np.ndarray) -> None:
        th.nn.utils.vector_to_parameters(th.from_numpy(np.array(flat, dtype=np.float32)), self.module.parameters())
        self._compile()

    @th.no_grad()
    def act(
        self, observations: np.ndarray, episode_starts: np.ndarray, previous_actions: np.ndarray | None = None
    ) -> np.ndarray:
        """Normalised actions for one observation per env; a recurrent state restarts where an episode starts.

        :param previous_actions: (n_envs, action_dim), the normalised actions executed on the step before (zeroed
            here where an episode starts); read by an actor with ``previous_action_input``, ignored otherwise
        """
        observations = np.asarray(observations, dtype=np.float32)
        read = getattr(self.module, "observation_dims", None)  # an asymmetric actor-critic's actor: its features only
        if read is not None and observations.shape[-1] > read:
            observations = observations.reshape(observations.shape[0], -1)[:, :read]
        if getattr(self.module, "previous_action_input", False):
            if previous_actions is None:
                raise ValueError("this actor reads the previous actions: pass previous_actions=...")
            keep = (1.0 - np.asarray(episode_starts, dtype=np.float32))[:, None]
            previous = np.asarray(previous_actions, dtype=np.float32).reshape(observations.shape[0], -1) * keep
            if self._layers is not None:
                observations = np.concatenate([observations.reshape(observations.shape[0], -1), previous], axis=1)
                return self._act_numpy(observations, episode_starts)
            return self._act_torch(observations, episode_starts, th.as_tensor(previous)[:, None])
        if self._layers is not None:
            return self._act_numpy(observations, episode_starts)
        return self._act_torch(observations, episode_starts, None)

    def _act_torch(
        self, observations: np.ndarray, episode_starts: np.ndarray, previous_actions: th.Tensor | None
    ) -> np.ndarray:
        obs = th.as_tensor(observations, dtype=th.float32)
        if not self.recurrent:
            return self.module(obs).numpy()
        n_envs = obs.shape[0]
        if self._state is None:
            hidden = int(self.module.lstm.hidden_size)  # type: ignore[union-attr, arg-type]
            self._state = (th.zeros(1, n_envs, hidden), th.zeros(1, n_envs, hidden))
        keep = th.as_tensor(1.0 - np.asarray(episode_starts, dtype=np.float32)).view(1, -1, 1)
        state = (self._state[0] * keep, self._state[1] * keep)
        if previous_actions is None:
            actions, self._state = self.module(obs.reshape(n_envs, 1, -1), state)
        else:
            actions, self._state = self.module(obs.reshape(n_envs, 1, -1), state, previous_actions=previous_actions)
        return actions[:, 0].numpy()

    def _act_numpy(self, obs: np.ndarray, episode_starts: np.ndarray) -> np.ndarray:
        assert self._layers is not None
        encoder, lstm, head = self._layers
        x = _run_layers(encoder, obs.reshape(obs.shape[0], -1))
        if lstm is not None:
            w_ih, w_hh, bias = lstm
            hidden = w_hh.shape[0]
            if self._numpy_state is None:
                zeros = np.zeros((x.shape[0], hidden), dtype=np.float32)
                self._numpy_state = (zeros, zeros.copy())
            keep = (1.0 - np.asarray(episode_starts, dtype=np.float32))[:, None]
            h, c = self._numpy_state[0] * keep, self._numpy_state[1] * keep
            gates = x @ w_ih + h @ w_hh
            if bias is not None:
                gates += bias
            i, f, g, o = (gates[:, k * hidden : (k + 1) * hidden] for k in range(4))  # torch's gate order
            c = _sigmoid(f) * c + _sigmoid(i) * np.tanh(g)
            h = _sigmoid(o) * np.tanh(c)
            self._numpy_state = (h, c)
            x = h
        return _run_layers(head, x).astype(np.float32, copy=False)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _numpy_layers(sequential: Any) -> list[Any] | None:
    """``("linear", W^T, b)``, ``("relu",)``, ``("tanh",)`` per layer of an ``nn.Sequential``; None if another
    kind of layer is in it."""
    if not isinstance(sequential, nn.Sequential):
        return None
    layers: list[Any] = []
    for layer in sequential:
        if isinstance(layer, nn.Linear):
            bias = None if layer.bias is None else layer.bias.detach().numpy().copy()
            layers.append(("linear", layer.weight.detach().numpy().T.copy(), bias))
        elif isinstance(layer, nn.ReLU):
            layers.append(("relu",))
        elif isinstance(layer, nn.Tanh):
            layers.append(("tanh",))
        elif not isinstance(layer, (nn.Identity, nn.Flatten)):
            return None
    return layers


def _run_layers(layers: list[Any], x: np.ndarray) -> np.ndarray:
    for layer in layers:
        if layer[0] == "linear":
            x = x @ layer[1]
            if layer[2] is not None:
                x = x + layer[2]
        elif layer[0] == "relu":
            x = np.maximum(x, 0.0)
        else:
            x = np.tanh(x)
    return x


@dataclass
class ActorSpec:
    """Everything one actor needs, sent once when it starts (picklable).

    :param index: the actor's number (0 explores the most)
    :param make_envs: builds the actor's envs from a seed
    :param network: the acting network with the learner's weights at start
    :param version: the version of those weights (the learner's update count)
    :param noise_scale: std of the Gaussian noise on the normalised actions (0: none)
    :param noise_color: exponent of the noise's 1/f^beta spectrum (0: white; see :mod:`sb3_rd2.common.exploration`)
    :param noise_length: steps per sampled series of colored noise (the episode horizon)
    :param random_steps: steps (per env) of uniformly random actions first (the learner's ``learning_starts``)
    :param seed: seeds the envs (``seed + j`` for env j) and the actor's noise
    :param action_low: the action space's lower bounds
    :param action_high: the action space's upper bounds
    :param chunk_steps: steps per message
    :param parent_pid: the learner's process id: a local actor stops when that process is gone
    :param normalization: the learner's observation scaling at start (``None``: the policy reads raw observations)
    """

    index: int
    make_envs: EnvFactory
    network: ActingNetwork
    version: int
    noise_scale: float
    random_steps: int
    seed: int
    action_low: np.ndarray
    action_high: np.ndarray
    chunk_steps: int = DEFAULT_CHUNK_STEPS
    parent_pid: int | None = field(default=None)
    noise_color: float = 0.0
    noise_length: int = DEFAULT_NOISE_LENGTH
    normalization: ObservationNormalization | None = None


class ChunkWriter:
    """Preallocated arrays for ``chunk_steps`` steps of ``n_envs`` envs, handed over as one message."""

    def __init__(self, index: int, chunk_steps: int, n_envs: int, obs_shape: tuple[int, ...], action_dim: int) -> None:
        self.index = index
        self.chunk_steps, self.n_envs = chunk_steps, n_envs
        self.obs_shape, self.action_dim = obs_shape, action_dim
        self._new_arrays()

    def _new_arrays(self) -> None:
        steps, envs = self.chunk_steps, self.n_envs
        self.obs = np.empty((steps, envs, *self.obs_shape), dtype=np.float32)
        self.next_obs = np.empty_like(self.obs)
        self.actions = np.empty((steps, envs, self.action_dim), dtype=np.float32)
        self.rewards = np.empty((steps, envs), dtype=np.float32)
        self.dones = np.empty((steps, envs), dtype=bool)
        self.timeouts = np.empty((steps, envs), dtype=bool)
        self.versions = np.empty(steps, dtype=np.int64)
        self.episodes: list[tuple[float, int, float]] = []
        self.size = 0

    def add(self, obs, next_obs, actions, rewards, dones, timeouts, version: int) -> bool:
        """Store one step of every env; True when the chunk is full."""
        t = self.size
        self.obs[t], self.next_obs[t], self.actions[t] = obs, next_obs, actions
        self.rewards[t], self.dones[t], self.timeouts[t] = rewards, dones, timeouts
        self.versions[t] = version
        self.size += 1
        return self.size == self.chunk_steps

    def message(self) -> dict[str, Any]:
        """The filled part as a message; the writer starts a new chunk."""
        n = self.size
        episodes = np.array(self.episodes, dtype=np.float64).reshape(-1, 3)
        message = {
            "kind": "steps",
            "actor": self.index,
            "obs": self.obs[:n],
            "next_obs": self.next_obs[:n],
            "actions": self.actions[:n],
            "rewards": self.rewards[:n],
            "dones": self.dones[:n],
            "timeouts": self.timeouts[:n],
            "versions": self.versions[:n],
            "episode_returns": episodes[:, 0],
            "episode_lengths": episodes[:, 1].astype(np.int64),
            "episode_successes": episodes[:, 2],
        }
        self._new_arrays()  # the sent arrays may still be read by a queue's feeder thread
        return message


def run_actor(spec: ActorSpec, channel: ActorChannel) -> None:
    """The actor loop: step, write, send full chunks, take newer weights; until the channel says stop.

    An exception is sent to the learner as an ``"error"`` message naming the actor, then raised.
    """
    try:
        _actor_loop(spec, channel)
    except BaseException:
        try:
            channel.put({"kind": "error", "actor": spec.index, "error": traceback.format_exc()})
        finally:
            raise


def _actor_loop(spec: ActorSpec, channel: ActorChannel) -> None:
    th.set_num_threads(1)
    envs = spec.make_envs(spec.seed)
    rng = np.random.default_rng(spec.seed)
    low, high = spec.action_low.astype(np.float32), spec.action_high.astype(np.float32)
    n_envs, action_dim = envs.num_envs, int(np.prod(low.shape))
    writer = ChunkWriter(spec.index, spec.chunk_steps, n_envs, envs.observation_space.shape or (), action_dim)
    network, version, normalization = spec.network, spec.version, spec.normalization
    obs = np.asarray(envs.reset())
    episode_starts = np.ones(n_envs, dtype=bool)
    previous_actions = np.zeros((n_envs, action_dim), dtype=np.float32)  # executed on the step before
    steps = 0
    colored = None
    if spec.noise_color > 0 and spec.noise_scale > 0:
        colored = make_exploration_noise(
            np.full(n_envs, spec.noise_scale), action_dim, spec.noise_color, spec.noise_length, rng
        )
    try:
        while not channel.stopped():
            read = obs if normalization is None else normalization.normalize(obs)
            scaled = network.act(read, episode_starts, previous_actions)
            if steps < spec.random_steps:
                scaled = rng.uniform(-1.0, 1.0, size=(n_envs, action_dim)).astype(np.float32)
            elif spec.noise_scale > 0:
                noise = colored() if colored is not None else rng.normal(size=(n_envs, action_dim)) * spec.noise_scale
                scaled = np.clip(scaled + noise, -1.0, 1.0).astype(np.float32)
            stepped, rewards, dones, infos = envs.step(low + (0.5 * (scaled + 1.0)) * (high - low))
            new_obs = np.asarray(stepped)
            next_obs = new_obs.copy()
            timeouts = np.zeros(n_envs, dtype=bool)
            for env_index in np.flatnonzero(dones):
                info = infos[int(env_index)]
                next_obs[env_index] = info["terminal_observation"]
                timeouts[env_index] = info.get("TimeLimit.truncated", False)
                episode = info.get("episode")
                if episode is not None:
                    success = info.get("is_success")
                    writer.episodes.append((episode["r"], episode["l"], np.nan if success is None else float(success)))
            full = writer.add(obs, next_obs, scaled, rewards, dones, timeouts, version)
            obs, episode_starts, previous_actions = new_obs, dones, scaled
            steps += 1
            if full:
                channel.put(writer.message())
                update = channel.newer_weights(version)
                if update is not None:
                    version, flat = update
                    if normalization is not None:
                        normalization.load(flat[flat.size - normalization.size :])
                        flat = flat[: flat.size - normalization.size]
                    network.load_flat(flat)
                if spec.parent_pid is not None and not process_exists(spec.parent_pid):
                    return  # the learner is gone
    finally:
        envs.close()


def process_exists(pid: int) -> bool:
    """Whether a process ``pid`` exists (signal 0 probes it without signalling)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
