"""A vectorised sum tree: priorities, their total and sampling proportional to them in O(log n) per item.

The tree lives in one flat array: the leaves are padded to a power of two ``2^d`` (padding leaves stay zero),
leaf ``i`` is node ``2^d + i`` and node ``k`` holds ``node[2k] + node[2k + 1]``, so node 1 is the total and every
leaf is at depth ``d``. Every operation takes arrays of indices or values and walks the tree one level at a
time for the whole batch, so a batch costs ``d`` numpy passes, not ``d`` Python steps per item.
"""

from __future__ import annotations

import numpy as np


class SumTree:
    """Non-negative priorities over ``capacity`` slots with batched update and prefix-sum search.

    :param capacity: number of leaves (slots)
    :param dtype: float dtype of the nodes; ``float64`` keeps prefix sums exact enough for sampling over
        millions of leaves, ``float32`` halves the memory where only totals and leaf values are read
    """

    def __init__(self, capacity: int, dtype: type[np.floating] | np.dtype = np.float64) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        #: depth of the leaves (node 1, the root, is at depth 0)
        self.depth = int(np.ceil(np.log2(self.capacity))) if self.capacity > 1 else 0
        self._first_leaf = 1 << self.depth
        self.nodes = np.zeros(2 * self._first_leaf, dtype=dtype)

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(self.nodes[1])

    def __getitem__(self, indices: np.ndarray | int) -> np.ndarray:
        """Priorities of the given leaves."""
        return self.nodes[self._first_leaf + np.asarray(indices)]

    def leaves(self) -> np.ndarray:
        """A view of all leaf priorities, in slot order."""
        return self.nodes[self._first_leaf : self._first_leaf + self.capacity]

    def update(self, indices: np.ndarray | int, priorities: np.ndarray | float) -> None:
        """Set the priorities of some leaves and refresh their ancestors.

        :param indices: leaf indices; with duplicates, the last priority given for a leaf is kept
        :param priorities: non-negative values, one per index (or a scalar for all)
        """
        indices = np.atleast_1d(np.asarray(indices, dtype=np.int64))
        priorities = np.broadcast_to(np.asarray(priorities, dtype=self.nodes.dtype), indices.shape)
        if indices.size == 0:
            return
        if np.any(indices < 0) or np.any(indices >= self.capacity):
            raise IndexError(f"leaf indices must be in [0, {self.capacity}), got {indices.min()}..{indices.max()}")
        if np.any(priorities < 0) or not np.all(np.isfinite(priorities)):
            raise ValueError("priorities must be finite and >= 0")
        # Unique leaves, each with the last value given for it (numpy leaves repeated fancy-index assignment
        # with different values unspecified).
        nodes, last = np.unique(self._first_leaf + indices[::-1], return_index=True)
        self.nodes[nodes] = priorities[::-1][last]
        # Climb one level per pass for the whole batch (all leaves share one depth). Shared parents repeat in
        # ``nodes`` and get the same value, which is cheaper than deduplicating them at every level.
        for _ in range(self.depth):
            nodes >>= 1
            self.nodes[nodes] = self.nodes[2 * nodes] + self.nodes[2 * nodes + 1]

    def find_prefix_sum(self, values: np.ndarray) -> np.ndarray:
        """Leaf index for each value: the leaf where the running sum of priorities passes the value.

        Values should lie in ``[0, total)``. A leaf of priority zero is never returned while the total is
        positive (the descent never enters an empty subtree, which also absorbs float rounding).

        :param values: prefix sums in ``[0, total)``
        :return: leaf indices, same shape as ``values``
        """
        values = np.array(values, dtype=np.float64, copy=True).reshape(-1)
        node = np.ones(values.shape, dtype=np.int64)
        for _ in range(self.depth):
            left_sum = self.nodes[2 * node]
            right_sum = self.nodes[2 * node + 1]
            go_right = ((values >= left_sum) & (right_sum > 0)) | (left_sum <= 0)
            values = np.where(go_right, values - left_sum, values)
            node = 2 * node + go_right
        return node - self._first_leaf

    def sample(self, batch_size: int, rng: np.random.Generator | None = None) -> np.ndarray:
        """Draw ``batch_size`` leaf indices independently, each with probability ``priority / total``.

        :param batch_size: number of draws
        :param rng: random generator; SB3's global numpy state when ``None`` (seeded by ``set_random_seed``)
        :raises ValueError: when every priority is zero
        """
        total = self.total
        if total <= 0:
            raise ValueError("cannot sample from a sum tree whose priorities are all zero")
        uniform = rng.random(batch_size) if rng is not None else np.random.random(batch_size)  # noqa: NPY002
        return self.find_prefix_sum(uniform * total)
