"""A vectorised sum tree: priorities, their total and sampling proportional to them in O(log n) per item.

The tree lives in one flat array of ``2 * capacity`` nodes: leaf ``i`` is node ``capacity + i`` and node ``k``
holds ``node[2k] + node[2k + 1]``, so node 1 is the total. Any capacity works (no padding to a power of two):
leaves then sit at two depths, which changes the order in which a prefix sum visits them but not the
probability of each leaf, and that is all sampling needs. Every operation takes arrays of indices or values
and walks the tree one level at a time for the whole batch, so a batch costs ``log2(capacity)`` numpy calls.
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
        self.nodes = np.zeros(2 * self.capacity, dtype=dtype)
        #: depth of the deepest leaf (node 1 is at depth 0)
        self.depth = int(np.floor(np.log2(2 * self.capacity - 1)))

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(self.nodes[1])

    def __getitem__(self, indices: np.ndarray | int) -> np.ndarray:
        """Priorities of the given leaves."""
        return self.nodes[self.capacity + np.asarray(indices)]

    def leaves(self) -> np.ndarray:
        """A view of all leaf priorities, in slot order."""
        return self.nodes[self.capacity :]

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
        nodes = self.capacity + indices
        # Keep the last value per leaf deterministically (numpy does not specify it for repeated fancy indices).
        _, last = np.unique(nodes[::-1], return_index=True)
        keep = nodes.size - 1 - last
        self.nodes[nodes[keep]] = priorities[keep]
        # Climb one level per pass for the whole batch. Leaves sit at two depths, so a node can be refreshed more
        # than once (and the root is refreshed again once reached); its last refresh follows the last change of
        # its children. Repeated parents get the same value, so no deduplication is needed.
        for _ in range(self.depth):
            nodes = np.maximum(nodes // 2, 1)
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
        while True:
            inner = node < self.capacity
            if not inner.any():
                break
            parent = node[inner]
            left_sum = self.nodes[2 * parent]
            right_sum = self.nodes[2 * parent + 1]
            value = values[inner]
            go_right = ((value >= left_sum) & (right_sum > 0)) | (left_sum <= 0)
            values[inner] = np.where(go_right, value - left_sum, value)
            node[inner] = 2 * parent + go_right
        return node - self.capacity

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
