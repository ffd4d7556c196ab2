"""A vectorised sum tree: priorities, their total and sampling proportional to them in O(log n) per item.

The tree lives in one flat array: the leaves are padded to a power of two ``2^d`` (padding leaves stay zero),
leaf ``i`` is node ``2^d + i`` and node ``k`` holds ``node[2k] + node[2k + 1]``, so node 1 is the total and every
leaf is at depth ``d``. Every operation takes arrays of indices or values and works on the whole batch a level
at a time (the top 10 levels of a search in one ``searchsorted``), so a batch costs at most ``d`` numpy passes,
not ``d`` Python steps per item.

:class:`PrioritySum` is the same without the prefix search: values and their total, for readers of nothing else;
:class:`LogPrioritySum` stores its values in 2 bytes each, as log-scale codes.
"""

from __future__ import annotations

import numpy as np

#: :meth:`SumTree.update` refreshes whole levels from the one with at most this many nodes per updated leaf up
_DENSE_LEVEL_FACTOR = 8
_LEFT_RIGHT = np.array([[0], [1]])
#: :meth:`SumTree.find_prefix_sum` finds the node at this depth by one search instead of a descent
_SEARCH_DEPTH = 10


class SumTree:
    """Non-negative priorities over ``capacity`` slots with batched update and prefix-sum search.

    :param capacity: number of leaves (slots)
    :param dtype: float dtype of the nodes; ``float64`` keeps prefix sums exact enough for sampling over
        millions of leaves; ``float32`` halves the memory: each node is summed afresh from its children on every
        update (no drift), the top levels are searched through float64 running sums, and below them rounding
        moves a leaf's probability by at most about ``4 * 2^-24`` times the share of its depth-10 subtree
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
        slots, values = last_value_per_slot(indices, priorities, self.capacity, self.nodes.dtype)
        if slots.size == 0:
            return
        nodes = slots + self._first_leaf
        self.nodes[nodes] = values
        # Climb one level per pass for the whole batch (all leaves share one depth). Far from the root the
        # ancestors are scattered: their indices for all those levels come from two array operations, and shared
        # parents repeat and get the same value, which is cheaper than deduplicating them. Near the root a level
        # has few nodes per updated leaf: one contiguous pass refreshes all of it (untouched nodes keep their sums).
        dense_levels = self.depth
        while dense_levels > 0 and (1 << (dense_levels - 1)) > _DENSE_LEVEL_FACTOR * nodes.size:
            dense_levels -= 1
        if dense_levels < self.depth:
            parents = nodes >> np.arange(1, self.depth - dense_levels + 1)[:, None]
            children = (parents << 1)[:, None, :] + _LEFT_RIGHT
            for parent, pair in zip(parents, children, strict=True):
                sums = self.nodes.take(pair)
                self.nodes[parent] = sums[0] + sums[1]
        for level in range(dense_levels - 1, -1, -1):
            first = 1 << level
            level_children = self.nodes[2 * first : 4 * first]
            np.add(level_children[0::2], level_children[1::2], out=self.nodes[first : 2 * first])

    def find_prefix_sum(self, values: np.ndarray) -> np.ndarray:
        """Leaf index for each value: the leaf where the running sum of priorities passes the value.

        Values should lie in ``[0, total)``. A leaf of priority zero is never returned while the total is
        positive (the descent never enters an empty subtree, which also absorbs float rounding).

        :param values: prefix sums in ``[0, total)``
        :return: leaf indices, same shape as ``values``
        """
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        if not self.nodes[1] > 0:
            # every node is empty: the descent goes right all the way
            return np.full(values.shape, self._first_leaf - 1, dtype=np.int64)
        # From here on values >= 0 and the descent only visits non-empty nodes, where an empty left child
        # always sends it right (values >= 0 = its sum): a value below zero is the first leaf's.
        values = np.maximum(values, 0.0)
        node, levels = np.ones(values.shape, dtype=np.int64), self.depth
        if self.depth > _SEARCH_DEPTH:
            # The top levels in one search over the running sums of the nodes at depth _SEARCH_DEPTH, which
            # costs about one pass where the descent costs one per level. Only non-empty nodes raise the running
            # sum, so the first running sum above a value ends at a non-empty node; a value at or past the last
            # one (rounding) goes to the last non-empty node.
            first = 1 << _SEARCH_DEPTH
            before = np.zeros(first + 1)  # before[i]: the sum of the first i nodes of that depth
            np.cumsum(self.nodes[first : 2 * first], dtype=np.float64, out=before[1:])
            found = np.searchsorted(before[1:], values, side="right")
            np.minimum(found, np.searchsorted(before[1:], before[-1], side="left"), out=found)
            values -= before[found]
            node, levels = first + found, self.depth - _SEARCH_DEPTH
        children = self.nodes.reshape(-1, 2)  # row k: the children 2k and 2k + 1 of node k
        for _ in range(levels):
            pair = children.take(node, axis=0)
            left_sum = pair[:, 0]
            go_right = (values >= left_sum) & (pair[:, 1] > 0)
            np.subtract(values, left_sum, out=values, where=go_right)
            node += node + go_right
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


def last_value_per_slot(
    indices: np.ndarray | int, priorities: np.ndarray | float, capacity: int, dtype: np.dtype
) -> tuple[np.ndarray, np.ndarray]:
    """Check a batch of priority writes; return its distinct slots, sorted, each with the last value given for it.

    :param indices: slots in ``[0, capacity)``
    :param priorities: non-negative finite values, one per index (or a scalar for all)
    :param capacity: number of slots
    :param dtype: dtype of the stored priorities
    :raises IndexError: for a slot outside ``[0, capacity)``
    :raises ValueError: for a negative or non-finite priority
    """
    indices = np.asarray(indices, dtype=np.int64).reshape(-1)
    priorities = np.asarray(priorities, dtype=dtype)
    if priorities.shape != indices.shape:
        priorities = np.broadcast_to(priorities, indices.shape)
    if indices.size == 0:
        return indices, priorities
    if indices.min() < 0 or indices.max() >= capacity:
        raise IndexError(f"leaf indices must be in [0, {capacity}), got {indices.min()}..{indices.max()}")
    # min >= 0 is False for NaN too
    if not (priorities.min() >= 0 and priorities.max() < np.inf):
        raise ValueError("priorities must be finite and >= 0")
    # Sort by slot with the position in the batch breaking ties (no stable argsort needed): the last of each run
    # of one slot is the last value given for it (numpy leaves repeated fancy-index assignment with different
    # values unspecified).
    position_bits = (indices.size - 1).bit_length()
    keys = np.sort((indices << position_bits) | np.arange(indices.size))
    slots = keys >> position_bits
    last = np.empty(slots.size, dtype=bool)
    last[-1] = True
    np.not_equal(slots[1:], slots[:-1], out=last[:-1])
    return slots[last], priorities[(keys & ((1 << position_bits) - 1))[last]]


class PrioritySum:
    """Non-negative priorities over ``capacity`` slots with their total, for readers of values and total only.

    What importance weights need from a sum tree without its prefix search: a write costs one array store and a
    float64 correction of the total instead of a climb to the root. The total is summed afresh after every
    ``capacity`` writes and whenever it drops below a millionth of its last value, so rounding cannot build up.

    :param capacity: number of slots
    :param dtype: float dtype of the stored priorities
    """

    def __init__(self, capacity: int, dtype: type[np.floating] | np.dtype = np.float64) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.values = np.zeros(self.capacity, dtype=dtype)
        self._total = 0.0
        self._writes_since_sum = 0

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return self._total

    def __getitem__(self, indices: np.ndarray | int) -> np.ndarray:
        """Priorities of the given slots."""
        return self.values[indices]

    def leaves(self) -> np.ndarray:
        """A view of all priorities, in slot order."""
        return self.values

    def update(self, indices: np.ndarray | int, priorities: np.ndarray | float) -> None:
        """Set the priorities of some slots and correct the total.

        :param indices: slots; with duplicates, the last priority given for a slot is kept
        :param priorities: non-negative values, one per index (or a scalar for all)
        """
        slots, values = last_value_per_slot(indices, priorities, self.capacity, self.values.dtype)
        if slots.size == 0:
            return
        self._store(slots, values, values.sum(dtype=np.float64) - self.values[slots].sum(dtype=np.float64))

    def _store(self, slots: np.ndarray, stored: np.ndarray, change: float) -> None:
        # change: the new values' sum minus the old ones'
        self.values[slots] = stored
        previous = self._total
        self._total = previous + float(change)
        self._writes_since_sum += slots.size
        if self._writes_since_sum >= self.capacity or (previous > 0 and self._total <= 1e-6 * previous):
            self._total = self._fresh_total()
            self._writes_since_sum = 0

    def _fresh_total(self) -> float:
        return float(self.values.sum(dtype=np.float64))


#: :class:`LogPrioritySum` codes: ``round(log2(p) * _LOG_STEPS) + _LOG_ZERO``; code 0 is priority 0
_LOG_STEPS = 512
_LOG_ZERO = 1 << 15
_LOG_MAX_CODE = (1 << 16) - 1
#: the priority of every code (512 KiB, once per process): a take is cheaper than an exp2 per read
_LOG_DECODED = np.exp2((np.arange(_LOG_MAX_CODE + 1) - _LOG_ZERO) / _LOG_STEPS)
_LOG_DECODED[0] = 0.0


class LogPrioritySum(PrioritySum):
    """:class:`PrioritySum` storing each priority in 2 bytes, as a 16-bit code of its base-2 logarithm.

    Codes step by ``2^(1/512)`` from about ``2^-64`` to ``2^64`` (values outside are clamped to the ends; 0 stays 0), so
    a stored value is within a factor ``2^(1/1024)`` of the one written: relative error <= 6.8e-4 everywhere in
    that range (float16 has a similar step but overflows above 65504 and loses precision below 6e-5). Reads
    return the decoded float64 values; the total is the float64 sum of the decoded values.

    For importance weights ``w_i ∝ p_i^-beta`` normalised by the batch maximum, two such factors meet, so a weight
    is off by a factor of at most ``2^(beta/512)``: relative error <= 5.4e-4 at ``beta = 0.4``, 1.4e-3 at 1.

    :param capacity: number of slots
    """

    #: bound on the relative error of a stored priority
    RELATIVE_ERROR = 2 ** (0.5 / _LOG_STEPS) - 1
    #: the smallest and the largest non-zero priority stored (about 2^-64 and 2^64)
    LOWEST, HIGHEST = float(_LOG_DECODED[1]), float(_LOG_DECODED[-1])

    def __init__(self, capacity: int) -> None:
        super().__init__(capacity, dtype=np.dtype(np.uint16))

    @staticmethod
    def encode(priorities: np.ndarray, exponent: float = 1.0) -> np.ndarray:
        """The codes of non-negative priorities raised to ``exponent`` (> 0; a power is a product in log scale)."""
        priorities = np.asarray(priorities, dtype=np.float64)
        # in place, and no log of 0 (zeros are set apart below)
        codes = np.maximum(priorities, np.finfo(np.float64).tiny, out=np.empty(priorities.shape))
        np.log2(codes, out=codes)
        codes *= _LOG_STEPS * exponent
        codes += _LOG_ZERO
        np.rint(codes, out=codes)
        np.clip(codes, 1, _LOG_MAX_CODE, out=codes)
        if priorities.size and not priorities.min() > 0:
            codes[priorities <= 0] = 0
        return codes.astype(np.uint16)

    @staticmethod
    def decode(codes: np.ndarray) -> np.ndarray:
        """The float64 priorities of codes."""
        return _LOG_DECODED.take(codes)

    def __getitem__(self, indices: np.ndarray | int) -> np.ndarray:
        return self.decode(self.values.take(indices))

    def log2(self, indices: np.ndarray | int) -> np.ndarray:
        """Base-2 logarithms of the priorities of the given slots (exact for the stored values; -inf for 0)."""
        codes = self.values.take(indices)
        logs = codes.astype(np.float64)
        logs -= _LOG_ZERO
        logs *= 1 / _LOG_STEPS
        if not codes.all():
            logs[codes == 0] = -np.inf
        return logs

    def leaves(self) -> np.ndarray:
        """All priorities, in slot order (a decoded copy)."""
        return self.decode(self.values)

    def update(self, indices: np.ndarray | int, priorities: np.ndarray | float, exponent: float = 1.0) -> None:
        """Set the priorities of some slots to ``priorities ** exponent`` and correct the total.

        :param indices: slots; with duplicates, the last priority given for a slot is kept
        :param priorities: non-negative values, one per index (or a scalar for all)
        :param exponent: a power (> 0) to raise them to, cheaper here than beforehand
        """
        if not exponent > 0:
            raise ValueError(f"exponent must be > 0, got {exponent}")
        slots, values = last_value_per_slot(indices, priorities, self.capacity, np.dtype(np.float64))
        if slots.size == 0:
            return
        codes = self.encode(values, exponent)
        self._store(slots, codes, self.decode(codes).sum() - self[slots].sum())

    def _fresh_total(self) -> float:
        return float(self.leaves().sum())
