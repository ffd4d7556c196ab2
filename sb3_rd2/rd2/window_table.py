"""The window table of the recurrent replay: a ring of slots, one per released window, with a priority sum tree.

A window is a range of ``m`` consecutive rows of one actor's column in the replay's storage (see
:mod:`sb3_rd2.rd2.buffers`); the table keeps, per slot, the flat index ``row * n_envs + env`` of the window's first
transition (-1 once the window is dead or the slot is free) and the window's sampling priority ``p_w^alpha`` in a
float32 :class:`~sb3_rd2.common.sum_tree.SumTree`.

- Slots are taken in release order, so the slots in use are a contiguous run of the ring from ``tail``.
- A window is released at most ``horizon = m + n`` steps after its first transition, so the windows whose first
  row is about to be overwritten are found by scanning the oldest slots only (:meth:`WindowTable.kill_starting_at`);
  dead slots at the tail are reclaimed.
- The ring doubles when the slots in use (live windows and dead ones not reclaimed yet) and the new windows
  exceed it (episodes shorter than ``m`` give more windows per transition); the live windows move to the front
  in their order.

This is the table of Acme/Reverb's shape (an item per sequence, a sampler over priorities, a remover by age) over
SB3-style storage; the adder is :class:`~sb3_rd2.common.segmentation.OnlineSegmenter`.
"""

from __future__ import annotations

import numpy as np

from sb3_rd2.common.sum_tree import SumTree

#: slots examined per pass of the scan for dying windows
SCAN_CHUNK = 64


class WindowTable:
    """Ring of window slots over storage of ``rows x n_envs`` transitions; see the module docstring.

    :param rows: rows of the storage (its capacity per actor)
    :param n_envs: actors (columns) of the storage
    :param horizon: most steps between a window's first transition and its release (``m + n``)
    :param min_slots: slots to start with (rounded up to a power of two, the sum tree's padding)
    """

    def __init__(self, rows: int, n_envs: int, horizon: int, min_slots: int) -> None:
        self.rows, self.n_envs, self.horizon = int(rows), int(n_envs), int(horizon)
        self._allocate(min_slots)

    def _allocate(self, min_slots: int) -> None:
        slots = 1 << max(int(min_slots) - 1, 1).bit_length()
        index_dtype = np.int32 if self.rows * self.n_envs < np.iinfo(np.int32).max else np.int64
        #: flat index of each slot's first transition; -1 for a dead or free slot
        self.first = np.full(slots, -1, dtype=index_dtype)
        #: ``p_w^alpha`` per slot (0 for a dead or free slot)
        self.tree = SumTree(slots, dtype=np.float32)
        self.tail = 0  # the oldest slot in use; slots in use follow it in release order
        self.used = 0
        #: live windows
        self.live = 0

    def __len__(self) -> int:
        """Slots in the ring (live, dead not yet reclaimed, and free)."""
        return len(self.first)

    def add(self, first_transitions: list[int] | np.ndarray, priorities: float | np.ndarray) -> np.ndarray:
        """Give released windows the next slots with ``priorities`` (already raised to alpha); return the slots."""
        count = len(first_transitions)
        if count == 0:
            return np.empty(0, dtype=np.int64)
        if self.used + count > len(self.first):
            self._grow(self.used + count)
        slots = (self.tail + self.used + np.arange(count)) % len(self.first)
        self.first[slots] = first_transitions
        self.used += count
        self.live += count
        self.tree.update(slots, priorities)
        return slots

    def _grow(self, needed: int) -> None:
        # A batch sampled before keeps its old slot numbers: write-backs check the window's first transition.
        size = len(self.first)
        in_use = (self.tail + np.arange(self.used)) % size
        in_use = in_use[self.first[in_use] >= 0]
        first, priorities = self.first[in_use], self.tree[in_use]
        while size < needed:
            size *= 2
        self._allocate(size)
        self.first[: len(first)] = first
        self.tree.update(np.arange(len(first)), priorities)
        self.used = self.live = len(first)

    def kill_starting_at(self, row: int) -> None:
        """Free the slots of the windows whose first transition is in ``row`` (about to be overwritten).

        Rows must come in the storage's overwrite order (``row`` after ``row - 1``, modulo ``rows``), as the
        replay's ring overwrites them: the scan relies on every older row having been passed already.

        A window starting at step ``s`` is released at a step in ``[s, s + horizon)``, and slots are taken in
        release order. So once a slot's window starts more than ``horizon`` rows after ``row``, every later slot's
        window starts after ``row``: the scan stops there, a few slots past the tail.
        """
        size = len(self.first)
        # most steps the oldest window starts well after ``row``: nothing to scan
        oldest = self.first[self.tail]
        if not self.used or (oldest >= 0 and (oldest // self.n_envs - row) % self.rows > self.horizon):
            return
        dying: list[np.ndarray] = []
        scanned = 0
        while scanned < self.used:
            slots = (self.tail + scanned + np.arange(min(SCAN_CHUNK, self.used - scanned))) % size
            first = self.first[slots]
            live = first >= 0
            rows_after = (first // self.n_envs - row) % self.rows  # 0: starts in ``row``
            beyond = np.flatnonzero(live & (rows_after > self.horizon))
            end = int(beyond[0]) if beyond.size else len(slots)
            dying.append(slots[:end][live[:end] & (rows_after[:end] == 0)])
            if beyond.size:
                break
            scanned += len(slots)
        dead = np.concatenate(dying) if dying else np.empty(0, dtype=np.int64)
        if dead.size:
            self.first[dead] = -1
            self.tree.update(dead, 0.0)
            self.live -= dead.size
        # reclaim the dead slots at the tail
        while self.used and self.first[self.tail] < 0:
            self.tail = (self.tail + 1) % size
            self.used -= 1

    def sample(self, batch_size: int) -> np.ndarray:
        """``batch_size`` slots drawn with probability proportional to their priority."""
        return self.tree.sample(batch_size)

    def update(self, slots: np.ndarray, first_transitions: np.ndarray, priorities: np.ndarray) -> None:
        """Set the priorities (already raised to alpha) of sampled ``slots`` whose window is still the one that
        starts at ``first_transitions`` (a window that died since, whose slot may hold another, keeps none)."""
        alive = self.first.take(slots) == first_transitions
        if alive.all():
            self.tree.update(slots, priorities)
        else:
            self.tree.update(slots[alive], priorities[alive])

    def live_slots(self) -> np.ndarray:
        """The slots that hold a live window."""
        return np.flatnonzero(self.first >= 0)


__all__ = ["SCAN_CHUNK", "WindowTable"]
