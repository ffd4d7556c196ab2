"""Transition-level prioritised replay with n-step returns (Ape-X; Schaul et al. 2016, Horgan et al. 2018).

Transitions are stored as in SB3's :class:`ReplayBuffer` (one column per actor, ``pos`` shared); a
:class:`~sb3_rd2.common.sum_tree.SumTree` over the ``buffer_size * n_envs`` slots holds ``priority ** alpha``.
A sample draws slots in proportion to it, forms the n-step return of each drawn transition from the ones that
follow it in its actor's column (:func:`~sb3_rd2.common.n_step.n_step_returns`: no bootstrap past a termination,
bootstrap past a truncation, cut at the newest stored transition) and returns importance-sampling weights
``(N * P(i)) ** -beta`` normalised by the batch maximum. Parameter names follow
:class:`~sb3_rd2.rd2.buffers.RecurrentPrioritizedReplayBuffer`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize

from sb3_rd2.common.n_step import n_step_returns
from sb3_rd2.common.sum_tree import SumTree
from sb3_rd2.common.validation import check_fraction, check_int


class PrioritizedNStepSamples(NamedTuple):
    """A batch for the n-step TD target ``returns + discounts * Q'(next_observations, mu'(next_observations))``."""

    observations: th.Tensor
    actions: th.Tensor
    #: the observation to bootstrap from: after the last summed transition
    next_observations: th.Tensor
    #: discounted sum of the (at most n) rewards, shape (batch, 1)
    returns: th.Tensor
    #: gamma ** n_t, 0 after a termination, shape (batch, 1)
    discounts: th.Tensor
    #: importance-sampling weights normalised by the batch maximum, shape (batch, 1)
    weights: th.Tensor
    #: flat slot indices (``position * n_envs + env``), for :meth:`PrioritizedNStepReplayBuffer.update_priorities`
    indices: np.ndarray


def importance_weights(probabilities: np.ndarray, n_stored: int, beta: float) -> np.ndarray:
    """``w_i = (N * P(i)) ** -beta`` normalised by ``max_i w_i`` over the batch (Schaul et al., Algorithm 1)."""
    weights = (n_stored * np.asarray(probabilities, dtype=np.float64)) ** -beta
    return weights / weights.max()


class PrioritizedNStepReplayBuffer(ReplayBuffer):
    """SB3 replay buffer with proportional prioritised sampling and n-step returns.

    :param buffer_size: transitions per actor column (SB3's convention: the total is split over ``n_envs``)
    :param observation_space: observation space
    :param action_space: action space
    :param device: torch device of the samples
    :param n_envs: number of actors
    :param n_step: number of rewards in a return (>= 1)
    :param gamma: discount factor
    :param priority_alpha: priority exponent (0: uniform sampling; Ape-X: 0.6)
    :param priority_epsilon: added to ``|delta|`` so that no stored transition gets priority zero
    :param handle_timeout_termination: treat time-limit truncations as non-terminal (bootstrap past them)
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        n_step: int = 3,
        gamma: float = 0.99,
        priority_alpha: float = 0.6,
        priority_epsilon: float = 1e-6,
        handle_timeout_termination: bool = True,
        optimize_memory_usage: bool = False,
    ) -> None:
        if optimize_memory_usage:
            raise ValueError("optimize_memory_usage is not supported: n-step targets read next_observations")
        check_int("n_step", n_step)
        check_fraction("priority_alpha", priority_alpha)
        check_fraction("gamma", gamma)
        super().__init__(
            buffer_size, observation_space, action_space, device=device, n_envs=n_envs,
            handle_timeout_termination=handle_timeout_termination,
        )  # fmt: skip
        self.n_step = int(n_step)
        self.gamma = gamma
        self.priority_alpha = priority_alpha
        self.priority_epsilon = priority_epsilon
        self.tree = SumTree(self.buffer_size * self.n_envs)
        self.max_priority = 1.0

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: np.ndarray,
            done: np.ndarray, infos: list[dict[str, Any]]) -> None:  # fmt: skip
        """Store one step of every actor; new transitions get the largest priority seen so far."""
        slots = self.pos * self.n_envs + np.arange(self.n_envs)
        super().add(obs, next_obs, action, reward, done, infos)
        self.tree.update(slots, self.max_priority**self.priority_alpha)

    def n_stored(self) -> int:
        """Number of stored transitions (all actors)."""
        return self.size() * self.n_envs

    def sample(self, batch_size: int, env: VecNormalize | None = None, beta: float = 0.4) -> PrioritizedNStepSamples:  # type: ignore[override]
        """Draw ``batch_size`` transitions in proportion to their priority.

        :param batch_size: number of transitions
        :param env: the VecNormalize wrapper whose statistics normalise observations and rewards, if any
        :param beta: importance-sampling exponent in [0, 1] (0: no correction, 1: full)
        """
        slots = self.tree.sample(batch_size)
        probabilities = self.tree[slots] / self.tree.total
        weights = importance_weights(probabilities, self.n_stored(), beta)
        return self._get_prioritized_samples(slots, weights, env)

    def _get_prioritized_samples(
        self, slots: np.ndarray, weights: np.ndarray, env: VecNormalize | None
    ) -> PrioritizedNStepSamples:
        positions, env_indices = np.divmod(slots, self.n_envs)
        ahead = (positions[:, None] + np.arange(self.n_step)[None, :]) % self.buffer_size
        columns = env_indices[:, None]
        dones = self.dones[ahead, columns].astype(bool)
        terminations = dones & ~self.timeouts[ahead, columns].astype(bool)
        # The newest stored transition ends every row that reaches it: what follows is not written yet.
        stored_ahead = (self.pos - 1 - positions) % self.buffer_size if self.full else self.pos - 1 - positions
        newest = np.arange(self.n_step)[None, :] == stored_ahead[:, None]
        rewards = self._normalize_reward(self.rewards[ahead, columns], env)
        n_step = n_step_returns(rewards, dones | newest, terminations, self.gamma, self.n_step, starts=1)
        last = ahead[np.arange(len(slots)), n_step.n_steps[:, 0] - 1]
        to_tensor = self.to_torch
        return PrioritizedNStepSamples(
            observations=to_tensor(self._normalize_obs(self.observations[positions, env_indices], env)),  # type: ignore[arg-type]
            actions=to_tensor(self.actions[positions, env_indices]),
            next_observations=to_tensor(self._normalize_obs(self.next_observations[last, env_indices], env)),  # type: ignore[arg-type]
            returns=to_tensor(n_step.returns[:, :1]),
            discounts=to_tensor(n_step.discounts[:, :1]),
            weights=to_tensor(weights.reshape(-1, 1).astype(np.float32)),
            indices=slots,
        )

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Write ``|delta| + epsilon`` back for the sampled slots (raised to ``priority_alpha`` in the tree)."""
        priorities = np.abs(np.asarray(td_errors, dtype=np.float64).reshape(-1)) + self.priority_epsilon
        self.tree.update(indices, priorities**self.priority_alpha)
        self.max_priority = max(self.max_priority, float(priorities.max()))
