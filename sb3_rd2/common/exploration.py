"""Per-actor exploration, Ape-X style: each parallel actor explores at its own, fixed scale.

Ape-X (Horgan et al., 2018) gives actor ``i`` of ``N`` the exploration rate ``eps^(1 + alpha * i / (N - 1))``
(``eps = 0.4``, ``alpha = 7`` there). For a deterministic policy the same schedule sets the standard deviation
of the Gaussian noise added to the action (in the normalised ``[-1, 1]`` action space): actor 0 explores the
most, the last actor almost follows the greedy policy, and the replay mixes both. A single actor uses ``sigma``.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from stable_baselines3.common.noise import VectorizedActionNoise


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


def add_exploration_noise(scaled_action: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """Add noise to actions in the normalised ``[-1, 1]`` space and clip them back into it."""
    return np.clip(scaled_action + noise, -1.0, 1.0)
