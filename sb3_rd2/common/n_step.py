"""n-step returns over rows of consecutive transitions, with termination and time-limit truncation.

Each row of the inputs is a run of consecutive transitions of one actor (a sampled window with its look-ahead
for RD2, or a transition with the ``n - 1`` that follow it for a transition-level buffer). For every start
``t`` the return sums at most ``n`` rewards and stops after the transition that ends the episode:

``G_t = sum_{k < n_t} gamma^k r_{t+k}``,  target ``y_t = G_t + discount_t * Q'(o_{t + n_t})``

with ``discount_t = gamma^{n_t}`` if the last summed transition did not terminate the episode (a truncation by a
time limit, or simply the n-th step) and ``0`` after a termination, so there is no bootstrap past a terminal
state and a bootstrap from the last observation past a truncation (SB3's ``handle_timeout_termination``).
``n_t`` is also cut where the row (the stored data) ends.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class NStepReturns(NamedTuple):
    """What a learner needs to form ``y = returns + discounts * Q'(observation[bootstrap_index])``."""

    #: discounted sum of the n (or fewer) rewards, shape (batch, length)
    returns: np.ndarray
    #: gamma**n_t, or 0 after a termination, shape (batch, length)
    discounts: np.ndarray
    #: index ``t + n_t`` of the observation to bootstrap from (``o_{t+k}`` is the observation before
    #: transition ``t + k``; index ``length`` is the next observation of the row's last transition)
    bootstrap_index: np.ndarray
    #: n_t, the number of rewards summed, shape (batch, length)
    n_steps: np.ndarray


def n_step_returns(
    rewards: np.ndarray,
    episode_ends: np.ndarray,
    terminations: np.ndarray,
    gamma: float,
    n_step: int,
    starts: int | None = None,
) -> NStepReturns:
    """n-step returns for every start position of every row.

    :param rewards: shape (batch, length), ``r_t`` of consecutive transitions
    :param episode_ends: shape (batch, length), True where the transition is the last of its episode
        (terminated or truncated); anything after it in the row belongs to another episode and is never summed
    :param terminations: shape (batch, length), True where the episode ended in a terminal state
        (``done and not truncated``); must imply ``episode_ends``
    :param gamma: discount factor
    :param n_step: number of rewards to sum at most (>= 1)
    :param starts: compute for the first ``starts`` positions only (RD2: the window, not its look-ahead);
        all positions when ``None``
    """
    if n_step < 1:
        raise ValueError(f"n_step must be >= 1, got {n_step}")
    rewards = np.asarray(rewards, dtype=np.float32)
    if rewards.ndim != 2:
        raise ValueError(f"rewards must have shape (batch, length), got {rewards.shape}")
    episode_ends = np.asarray(episode_ends, dtype=bool)
    terminations = np.asarray(terminations, dtype=bool)
    batch, length = rewards.shape
    starts = length if starts is None else starts
    # Step k of every start is the column slice [k, k + starts): pad the row so that it always exists; padding
    # counts as "not stored" and closes the sum where the row ends.
    padding = max(0, starts + n_step - 1 - length)
    stored = np.ones((batch, length + padding), dtype=bool)
    if padding:
        stored[:, length:] = False
        rewards, episode_ends, terminations = (
            np.concatenate([array, np.zeros((batch, padding), dtype=array.dtype)], axis=1)
            for array in (rewards, episode_ends, terminations)
        )

    returns = np.zeros((batch, starts), dtype=np.float32)
    n_steps = np.zeros((batch, starts), dtype=np.int64)
    terminated = np.zeros((batch, starts), dtype=bool)
    open_ = np.ones((batch, starts), dtype=bool)  # still summing for this start
    for k in range(n_step):
        step = slice(k, k + starts)
        open_ &= stored[:, step]
        returns += np.float32(gamma**k) * rewards[:, step] * open_
        n_steps += open_
        terminated |= open_ & terminations[:, step]
        open_ &= ~episode_ends[:, step]
    discounts = np.where(terminated, 0.0, gamma**n_steps).astype(np.float32)
    return NStepReturns(returns, discounts, np.arange(starts)[None, :] + n_steps, n_steps)
