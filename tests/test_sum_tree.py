"""The sum tree (and the flat priority sum) against a brute-force reference; sampling frequencies against priorities."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_rd2.common.sum_tree import LogPrioritySum, PrioritySum, SumTree


def brute_force_prefix(priorities: np.ndarray, value: float) -> int:
    """First leaf (in slot order) whose cumulative sum exceeds value, skipping zero leaves."""
    cumulative = np.cumsum(priorities)
    return int(np.searchsorted(cumulative, value, side="right"))


@settings(max_examples=60, deadline=None)
@given(
    capacity=st.integers(1, 70),
    updates=st.lists(st.tuples(st.integers(0, 69), st.floats(0.0, 100.0)), min_size=1, max_size=60),
    batch=st.integers(1, 4),
)
def test_totals_and_leaves_match_brute_force(capacity, updates, batch):
    tree = SumTree(capacity)
    reference = np.zeros(capacity)
    for start in range(0, len(updates), batch):
        chunk = [(i % capacity, p) for i, p in updates[start : start + batch]]
        indices = np.array([i for i, _ in chunk])
        values = np.array([p for _, p in chunk])
        tree.update(indices, values)
        for i, p in chunk:  # sequential semantics: the last write wins
            reference[i] = p
        assert tree.total == pytest.approx(reference.sum(), rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(tree.leaves(), reference)
        # every internal node is the sum of its children
        inner = np.arange(1, len(tree.nodes) // 2)
        np.testing.assert_allclose(tree.nodes[inner], tree.nodes[2 * inner] + tree.nodes[2 * inner + 1])


@settings(max_examples=60, deadline=None)
@given(
    priorities=st.lists(st.one_of(st.just(0.0), st.floats(0.01, 10.0)), min_size=1, max_size=50),
    fractions=st.lists(st.floats(0.0, 0.999999), min_size=1, max_size=20),
)
def test_prefix_search_returns_a_leaf_whose_interval_holds_the_value(priorities, fractions):
    priorities = np.array(priorities)
    if priorities.sum() == 0:
        priorities[0] = 1.0
    tree = SumTree(len(priorities))
    tree.update(np.arange(len(priorities)), priorities)
    values = np.array(fractions) * tree.total
    found = tree.find_prefix_sum(values)
    assert np.all(priorities[found] > 0), "a zero-priority leaf was returned"
    expected = [brute_force_prefix(priorities, v) for v in values]
    assert list(found) == expected


def chi_square_critical(df: int, z: float = 3.09) -> float:
    """Upper quantile of chi-square(df) by Wilson-Hilferty; z = 3.09 is the 0.999 normal quantile."""
    return df * (1 - 2 / (9 * df) + z * np.sqrt(2 / (9 * df))) ** 3


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_sampling_frequencies_match_priorities_chi_square(dtype):
    rng = np.random.default_rng(0)
    priorities = np.array([0.0, 1.0, 2.0, 3.0, 0.0, 4.0, 10.0, 0.5, 0.5, 7.0, 1.0])
    tree = SumTree(len(priorities), dtype=dtype)
    tree.update(np.arange(len(priorities)), priorities)
    draws = tree.sample(200_000, rng)
    counts = np.bincount(draws, minlength=len(priorities))
    assert counts[priorities == 0].sum() == 0
    positive = priorities > 0
    expected = priorities[positive] / priorities.sum() * draws.size
    statistic = ((counts[positive] - expected) ** 2 / expected).sum()
    assert statistic < chi_square_critical(positive.sum() - 1)


def test_float32_tree_and_bad_input():
    tree = SumTree(1000, dtype=np.float32)
    tree.update(np.arange(1000), np.full(1000, 0.1))
    assert tree.total == pytest.approx(100.0, rel=1e-5)
    with pytest.raises(ValueError, match="capacity"):
        SumTree(0)
    with pytest.raises(ValueError, match="priorities"):
        tree.update([0], [-1.0])
    with pytest.raises(IndexError):
        tree.update([1000], [1.0])
    with pytest.raises(ValueError, match="all zero"):
        SumTree(3).sample(2)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_a_large_batch_with_repeats_equals_one_update_per_item(dtype):
    # large enough that the top levels are refreshed whole and the lower ones leaf by leaf
    rng = np.random.default_rng(1)
    batched, one_by_one = SumTree(3000, dtype=dtype), SumTree(3000, dtype=dtype)
    for _ in range(3):
        indices = rng.integers(0, 3000, 1500)  # many repeats
        priorities = rng.random(1500) * (rng.random(1500) < 0.8)
        batched.update(indices, priorities)
        for index, priority in zip(indices, priorities, strict=True):
            one_by_one.update(index, priority)
        np.testing.assert_array_equal(batched.nodes, one_by_one.nodes)
    inner = np.arange(1, len(batched.nodes) // 2)
    np.testing.assert_array_equal(batched.nodes[inner], batched.nodes[2 * inner] + batched.nodes[2 * inner + 1])


def test_priority_sum_keeps_values_and_total_of_a_sum_tree():
    rng = np.random.default_rng(2)
    flat, tree = PrioritySum(500, dtype=np.float32), SumTree(500, dtype=np.float32)
    for _ in range(400):  # more writes than slots: the total is summed afresh on the way
        size = int(rng.integers(1, 300))
        indices = rng.integers(0, 500, size)
        priorities = rng.random(size) * (rng.random(size) < 0.9)
        flat.update(indices, priorities)
        tree.update(indices, priorities)
        np.testing.assert_array_equal(flat.leaves(), tree.leaves())
        np.testing.assert_array_equal(flat[indices], tree[indices])
        assert flat.total == pytest.approx(float(flat.leaves().sum(dtype=np.float64)), rel=1e-12)
    flat.update(np.arange(500), 0.0)  # a total that collapses is summed afresh, not left as rounding noise
    assert flat.total == 0.0
    with pytest.raises(ValueError, match="priorities"):
        flat.update([0], [np.nan])
    with pytest.raises(IndexError):
        flat.update([500], [1.0])
    with pytest.raises(ValueError, match="capacity"):
        PrioritySum(0)


def test_prefix_search_of_a_deep_tree_matches_brute_force():
    # deeper than the depth found by one search, so both parts of the search run
    rng = np.random.default_rng(3)
    priorities = rng.random(5000) * (rng.random(5000) < 0.6)
    priorities[-300:] = 0.0  # an empty tail: rounding past the last sum must not land there
    tree = SumTree(len(priorities))
    assert tree.depth > 10
    tree.update(np.arange(len(priorities)), priorities)
    values = rng.random(2000) * tree.total
    found = tree.find_prefix_sum(values)
    assert list(found) == [brute_force_prefix(priorities, v) for v in values]
    edges = tree.find_prefix_sum(np.array([-1.0, 0.0, tree.total, 2 * tree.total]))
    assert np.all(priorities[edges] > 0)
    assert edges[0] == edges[1] == np.flatnonzero(priorities)[0]
    assert edges[2] == edges[3] == np.flatnonzero(priorities)[-1]


@settings(max_examples=60, deadline=None)
@given(
    updates=st.lists(st.tuples(st.integers(0, 39), st.one_of(st.just(0.0), st.floats(1e-15, 1e15))), min_size=1, max_size=80),
    batch=st.integers(1, 5),
)
def test_log_priority_sum_keeps_each_value_within_its_bound(updates, batch):
    coded = LogPrioritySum(40)
    reference = np.zeros(40)
    for start in range(0, len(updates), batch):
        chunk = updates[start : start + batch]
        coded.update(np.array([i for i, _ in chunk]), np.array([p for _, p in chunk]))
        for i, p in chunk:  # the last write of a slot wins
            reference[i] = p
        stored = coded.leaves()
        assert np.all((stored == 0) == (reference == 0))
        np.testing.assert_allclose(stored, reference, rtol=LogPrioritySum.RELATIVE_ERROR, atol=0)
        assert coded.total == pytest.approx(float(stored.sum()), rel=1e-9)


def test_log_priority_sum_codes_two_bytes_and_clamps_its_range():
    coded = LogPrioritySum(4)
    assert coded.values.dtype == np.uint16 and coded.values.nbytes == 8
    coded.update(np.arange(4), [1e-30, LogPrioritySum.LOWEST, 1e30, 1.0])
    lowest, highest = LogPrioritySum.LOWEST, LogPrioritySum.HIGHEST
    assert 2.0**-64 < lowest < 2.0**-63.9 and 2.0**63.9 < highest < 2.0**64
    np.testing.assert_array_equal(coded.leaves(), [lowest, lowest, highest, 1.0])
    # the bound is tight: a value halfway between two codes is off by about RELATIVE_ERROR
    coded.update([3], [2 ** (1 / 1024)])
    assert abs(coded[3] / 2 ** (1 / 1024) - 1) == pytest.approx(LogPrioritySum.RELATIVE_ERROR, rel=1e-3)
    with pytest.raises(ValueError, match="priorities"):
        coded.update([0], [np.inf])
    with pytest.raises(ValueError, match="priorities"):
        coded.update([0], [-1.0])


@pytest.mark.parametrize("exponent", [1.0, 0.9, 0.3, 1e-3])
def test_log_priority_sum_raises_to_a_power_on_the_way_in(exponent):
    rng = np.random.default_rng(4)
    bases = np.concatenate([[0.0, 1e-300], 10.0 ** rng.uniform(-12, 12, 200)])
    powered, given = LogPrioritySum(bases.size), LogPrioritySum(bases.size)
    powered.update(np.arange(bases.size), bases, exponent)
    given.update(np.arange(bases.size), bases**exponent)
    # both round the same logarithm (computed two ways): at most one code apart, zero for zero
    assert np.abs(powered.values.astype(int) - given.values.astype(int)).max() <= 1
    assert powered.values[0] == 0 and powered.values[1] > 0
    with pytest.raises(ValueError, match="exponent"):
        powered.update([0], [1.0], 0.0)
