"""The replay's window table on its own: slots in release order, removal by age, growth, guarded write-backs."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_rd2.rd2.window_table import WindowTable


def flat(row: int, env: int, n_envs: int) -> int:
    return row * n_envs + env


def test_windows_take_slots_in_release_order_with_their_priorities():
    table = WindowTable(rows=100, n_envs=2, horizon=8, min_slots=5)
    assert len(table) == 8  # rounded up to a power of two
    slots = table.add([flat(0, 0, 2), flat(0, 1, 2), flat(4, 0, 2)], np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(slots, [0, 1, 2])
    assert table.live == 3 and table.tree.total == pytest.approx(6.0)
    np.testing.assert_array_equal(table.add([flat(8, 1, 2)], 0.5), [3])
    np.testing.assert_array_equal(table.live_slots(), [0, 1, 2, 3])


def test_only_the_windows_starting_in_the_overwritten_row_die_and_the_tail_is_reclaimed():
    # rows are overwritten in storage order, as the replay's ring does
    table = WindowTable(rows=50, n_envs=2, horizon=8, min_slots=8)
    table.add([flat(0, 0, 2), flat(0, 1, 2), flat(4, 0, 2), flat(8, 1, 2)], 1.0)
    table.kill_starting_at(0)  # both windows of row 0 die; their slots are reclaimed
    np.testing.assert_array_equal(table.live_slots(), [2, 3])
    assert table.tail == 2 and table.used == 2 and table.live == 2
    for row in (1, 2, 3):
        table.kill_starting_at(row)
    assert table.live == 2
    table.kill_starting_at(4)
    np.testing.assert_array_equal(table.live_slots(), [3])
    assert table.tail == 3 and table.used == 1 and table.live == 1
    assert table.tree.total == pytest.approx(1.0) and table.tree[np.array([2])][0] == 0.0


def test_the_ring_doubles_and_keeps_the_live_windows_in_order():
    table = WindowTable(rows=1000, n_envs=1, horizon=4, min_slots=4)
    table.add([0, 1, 2, 3], np.array([1.0, 2.0, 3.0, 4.0]))
    table.kill_starting_at(0)
    table.add([5, 6, 7], np.array([5.0, 6.0, 7.0]))  # 3 live + 3 new > 4 slots: grows to 8
    assert len(table) == 8 and table.tail == 0
    np.testing.assert_array_equal(table.first[:6], [1, 2, 3, 5, 6, 7])
    np.testing.assert_allclose(table.tree[np.arange(6)], [2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    assert table.live == table.used == 6


def test_a_write_back_to_a_slot_that_now_holds_another_window_is_dropped():
    table = WindowTable(rows=10, n_envs=1, horizon=2, min_slots=2)
    table.add([0, 1], 1.0)
    sampled = np.array([0, 1])
    table.kill_starting_at(0)
    table.kill_starting_at(1)
    table.add([2, 3], 1.0)  # the ring reuses slots 0 and 1 for other windows
    table.update(sampled, np.array([0, 1]), np.array([9.0, 9.0]))
    np.testing.assert_allclose(table.tree[sampled], [1.0, 1.0])
    table.update(sampled, np.array([2, 3]), np.array([9.0, 4.0]))  # the current windows take theirs
    np.testing.assert_allclose(table.tree[sampled], [9.0, 4.0])


def test_against_a_set_of_windows_over_a_long_random_run():
    # The storage is a ring of `rows` rows; a window is released within `horizon` steps of its first row and
    # dies when that row is overwritten. The table must hold exactly the released windows that did not die.
    rows, n_envs, horizon = 40, 3, 6
    rng = np.random.default_rng(0)
    table = WindowTable(rows, n_envs, horizon, min_slots=2)
    expected: dict[int, float] = {}
    pending: list[tuple[int, int]] = []  # (release step, first transition)
    for step in range(2000):
        row = step % rows
        table.kill_starting_at(row)
        for first in [f for f in expected if f // n_envs == row]:
            del expected[first]
        pending = [(release, first) for release, first in pending if first // n_envs != row]
        for env in range(n_envs):
            if rng.random() < 0.4:
                pending.append((step + int(rng.integers(0, horizon)), flat(row, env, n_envs)))
        due = [first for release, first in pending if release <= step]
        pending = [(release, first) for release, first in pending if release > step]
        priorities = rng.random(len(due)) + 0.1
        table.add(due, priorities)
        expected.update(zip(due, priorities.tolist(), strict=True))
        live = table.live_slots()
        assert table.live == len(live) == len(expected)
        got = dict(zip(table.first[live].tolist(), table.tree[live].tolist(), strict=True))
        assert got == pytest.approx(expected, rel=1e-6)
    assert len(table) > 2  # it grew


def test_sampling_follows_the_priorities():
    table = WindowTable(rows=100, n_envs=1, horizon=4, min_slots=4)
    table.add([0, 10, 20], np.array([1.0, 0.0, 3.0]))
    counts = np.bincount(table.sample(4000), minlength=4)
    assert counts[1] == 0 and counts[3] == 0
    assert counts[2] / counts[0] == pytest.approx(3.0, rel=0.15)
