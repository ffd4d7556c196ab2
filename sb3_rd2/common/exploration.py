"""Per-actor exploration, Ape-X style: each parallel actor explores at its own, fixed scale.

Ape-X (Horgan et al., 2018) gives actor ``i`` of ``N`` the exploration rate ``eps^(1 + alpha * i / (N - 1))``
(``eps = 0.4``, ``alpha = 7`` there). For a deterministic policy the same schedule sets the standard deviation
of the Gaussian noise added to the action (in the normalised ``[-1, 1]`` action space): actor 0 explores the
most, the last actor almost follows the greedy policy, and the replay mixes both. A single actor uses ``sigma``.

The noise is white by default (the paper's Gaussian). ``color`` > 0 draws it from a 1/f^beta process instead
(pink-noise-rl's ``ColoredNoiseProcess``): temporally correlated exploration, which moves a velocity-controlled
piece further than white noise of the same scale (beta 1 is pink noise, Eberhard et al., ICLR 2023; beta 2 has
the spectrum of a random walk, like Ornstein-Uhlenbeck noise at long times).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from stable_baselines3.common.noise import VectorizedActionNoise

#: length of one sampled colored-noise series (its longest correlation) when the env's horizon is unknown
DEFAULT_NOISE_LENGTH = 1000


def actor_noise_scales(n_actors: int, sigma: float = 0.4, alpha: float = 7.0) -> np.ndarray:
    """Noise scale of every actor: ``sigma ** (1 + alpha * i / (N - 1))`` for ``i = 0 .. N-1``.

    :param n_actors: number of parallel actors (envs), >= 1
    :param sigma: the largest scale, in (0, 1] for the schedule to decrease (actor 0 gets it)
    :param alpha: how fast the scale falls across actors (0: every actor gets ``sigma``)
    :return: array of shape (n_actors,)
    """
    if n_actors < 1:
        raise ValueError(f"n_actors must be >= 1, got {n_actors}")
    if sigma < 0:
        raise ValueError(f"sigma must be >= 0, got {sigma}")
    if alpha < 0:
        raise ValueError(f"alpha must be >= 0, got {alpha}")
    if n_actors == 1:
        return np.array([sigma], dtype=np.float64)
    exponents = 1.0 + alpha * np.arange(n_actors) / (n_actors - 1)
    return np.power(sigma, exponents)


class PerActorGaussianNoise(VectorizedActionNoise):
    """Gaussian action noise with one standard deviation per actor (row).

    A :class:`VectorizedActionNoise` so that SB3 uses it as it is for several envs instead of copying it per
    env. Draws come from numpy's global random state, which ``set_random_seed`` seeds, like SB3's own noises.

    :param scales: one standard deviation per actor, shape (n_envs,)
    :param action_dim: size of the (flat) action
    """

    def __init__(self, scales: np.ndarray, action_dim: int) -> None:
        self.scales = np.asarray(scales, dtype=np.float64).reshape(-1)
        self.n_envs = self.scales.size
        self.action_dim = int(action_dim)

    def __call__(self) -> np.ndarray:
        # numpy's global state on purpose: SB3's set_random_seed seeds it, as for SB3's own noises
        draws = np.random.normal(size=(self.n_envs, self.action_dim))  # noqa: NPY002
        return (draws * self.scales[:, None]).astype(np.float32)

    def reset(self, indices: Iterable[int] | None = None) -> None:
        """Gaussian noise has no state to reset."""

    def __repr__(self) -> str:
        return f"PerActorGaussianNoise(scales={np.array2string(self.scales, precision=4)}, action_dim={self.action_dim})"


class PerActorColoredNoise(VectorizedActionNoise):
    """Colored (1/f^beta) action noise with one scale per actor (row), each action component its own series.

    A new series of ``length`` steps starts every ``length`` steps (set it to the episode horizon); the series
    runs on across episode ends.

    :param scales: one standard deviation per actor, shape (n_envs,)
    :param action_dim: size of the (flat) action
    :param color: the exponent beta of the power spectrum (> 0)
    :param length: steps per sampled series
    :param rng: the generator of the series
    """

    def __init__(self, scales: np.ndarray, action_dim: int, color: float, length: int, rng: np.random.Generator) -> None:
        from pink.cnrl import ColoredNoiseProcess

        if not color > 0:
            raise ValueError(f"color must be > 0 for colored noise (0 is white: PerActorGaussianNoise), got {color}")
        self.scales = np.asarray(scales, dtype=np.float64).reshape(-1)
        self.n_envs, self.action_dim, self.color = self.scales.size, int(action_dim), float(color)
        size = (self.n_envs, self.action_dim, int(length))
        self.process = ColoredNoiseProcess(beta=self.color, size=size, scale=self.scales[:, None, None], rng=rng)

    def __call__(self) -> np.ndarray:
        return np.asarray(self.process.sample(), dtype=np.float32).reshape(self.n_envs, self.action_dim)

    def reset(self, indices: Iterable[int] | None = None) -> None:
        """The series runs on across episodes: nothing to reset."""

    def __repr__(self) -> str:
        scales = np.array2string(self.scales, precision=4)
        return f"PerActorColoredNoise(scales={scales}, action_dim={self.action_dim}, color={self.color})"


def make_exploration_noise(
    scales: np.ndarray, action_dim: int, color: float = 0.0, length: int = DEFAULT_NOISE_LENGTH, rng: Any = None
) -> VectorizedActionNoise:
    """White Gaussian noise (``color`` 0, numpy's global state) or colored noise from ``rng`` (a seed or generator)."""
    if color == 0:
        return PerActorGaussianNoise(scales, action_dim)
    return PerActorColoredNoise(scales, action_dim, color, length, np.random.default_rng(rng))


def per_actor_noise(
    n_actors: int, action_dim: int, sigma: float, alpha: float, color: float = 0.0, env: Any = None
) -> VectorizedActionNoise | None:
    """The exploration noise of ``n_actors`` lock-step actors: Ape-X's scales, white or colored (``None`` for sigma 0).

    A colored series is seeded from numpy's global state (which SB3's ``set_random_seed`` seeds) and is as long as
    ``env``'s episodes.
    """
    if sigma <= 0:
        return None
    scales = actor_noise_scales(n_actors, sigma, alpha)
    seed = None if color == 0 else int(np.random.randint(2**31))  # noqa: NPY002
    length = episode_horizon(env) if env is not None else DEFAULT_NOISE_LENGTH
    return make_exploration_noise(scales, action_dim, color, length, seed)


def episode_horizon(env: Any) -> int:
    """The episode length of ``env`` (an env or a VecEnv) from its gymnasium spec, else :data:`DEFAULT_NOISE_LENGTH`."""
    try:
        spec = env.get_attr("spec", indices=[0])[0] if hasattr(env, "get_attr") else env.spec
    except Exception:  # an env without a spec attribute
        spec = None
    steps = getattr(spec, "max_episode_steps", None)
    return int(steps) if steps else DEFAULT_NOISE_LENGTH


def add_exploration_noise(scaled_action: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """Add noise to actions in the normalised ``[-1, 1]`` space and clip them back into it."""
    return np.clip(scaled_action + noise, -1.0, 1.0)


class ApeXExplorationMixin:
    """The exploration set-up of RD2 and Ape-X DDPG: rebuilt from the settings whenever the model is set up or
    starts learning, so that it follows the number of envs (``set_env``, ``load`` with another env) and the settings
    (changed by load keywords or PBT). An ``action_noise`` given to the constructor is kept as it is."""

    _noise_from_settings: bool
    action_noise: Any
    action_space: Any
    env: Any
    n_envs: int
    exploration_sigma: float
    exploration_alpha: float

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        self._setup_exploration()
        return super()._setup_learn(*args, **kwargs)  # type: ignore[misc]

    def _setup_exploration(self) -> None:
        if not getattr(self, "_noise_from_settings", True):
            return
        action_dim = int(np.prod(self.action_space.shape or ()))
        color = getattr(self, "exploration_noise_color", 0.0)  # models saved before the option have white noise
        self.action_noise = per_actor_noise(
            self.n_envs, action_dim, self.exploration_sigma, self.exploration_alpha, color, self.env
        )
