"""n-step returns against a brute-force computation on toy episodes with termination and truncation."""

import numpy as np
import pytest

from sb3_rd2.common.n_step import n_step_returns


def brute_force(rewards, ends, terms, gamma, n, t):
    total, k = 0.0, 0
    while k < n and t + k < len(rewards):
        total += gamma**k * rewards[t + k]
        k += 1
        if ends[t + k - 1]:
            if terms[t + k - 1]:
                return total, 0.0, t + k
            break
    return total, gamma**k, t + k


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_against_brute_force(n):
    rng = np.random.default_rng(n)
    gamma = 0.9
    batch, length = 40, 12
    rewards = rng.normal(size=(batch, length)).astype(np.float32)
    ends = rng.random((batch, length)) < 0.2
    # about half of the episode ends are terminations, the others time-limit truncations
    terms = ends & (rng.random((batch, length)) < 0.5)
    out = n_step_returns(rewards, ends, terms, gamma, n)
    for b in range(batch):
        for t in range(length):
            g, d, idx = brute_force(rewards[b], ends[b], terms[b], gamma, n, t)
            assert out.returns[b, t] == pytest.approx(g, abs=1e-5)
            assert out.discounts[b, t] == pytest.approx(d, abs=1e-6)
            assert out.bootstrap_index[b, t] == idx


def test_toy_episode_by_hand():
    # r = 1, 2, 3 then termination; then a new episode 10, 20 truncated by the time limit
    rewards = np.array([[1, 2, 3, 10, 20]], dtype=np.float32)
    ends = np.array([[0, 0, 1, 0, 1]], dtype=bool)
    terms = np.array([[0, 0, 1, 0, 0]], dtype=bool)
    out = n_step_returns(rewards, ends, terms, gamma=0.5, n_step=2, starts=4)
    np.testing.assert_allclose(out.returns[0], [1 + 0.5 * 2, 2 + 0.5 * 3, 3, 10 + 0.5 * 20])
    # no bootstrap past the termination, bootstrap past the truncation from o_5 (the terminal observation)
    np.testing.assert_allclose(out.discounts[0], [0.25, 0.0, 0.0, 0.25])
    np.testing.assert_array_equal(out.bootstrap_index[0], [2, 3, 3, 5])


def test_bad_n_step():
    with pytest.raises(ValueError, match="n_step"):
        n_step_returns(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), 0.9, 0)
