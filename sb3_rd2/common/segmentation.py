"""Cutting episodes into fixed-length windows that never cross an episode boundary (the paper, section III-B).

Windows of ``m`` transitions (``m`` even) start at ``0, m/2, m, ...`` while they fit in the episode of ``T``
transitions; if that leaves a tail, one more window ends exactly at ``T``, so its overlap with the window before
is ``O = m - (T mod m/2)`` (``m/2`` when ``T mod m/2 == 0``). Every transition is in a window, no window leaves
its episode, and no transition at the end of an episode is lost. An episode shorter than ``m`` is one window
of length ``T`` (the learner pads and masks it).

:func:`window_starts` gives the windows of a finished episode; :class:`OnlineSegmenter` gives the same windows
while the episode is still running, each as soon as its data (and a look-ahead after it) is there.
"""

from __future__ import annotations

import numpy as np


def check_sequence_length(sequence_length: int) -> None:
    """Raise a ``ValueError`` unless ``sequence_length`` is an even integer >= 2."""
    if not isinstance(sequence_length, (int, np.integer)) or sequence_length < 2 or sequence_length % 2:
        raise ValueError(f"sequence_length must be an even integer >= 2 (m = 2k), got {sequence_length!r}")


def window_starts(episode_length: int, sequence_length: int) -> np.ndarray:
    """Start offsets of the windows of a finished episode.

    :param episode_length: T, number of transitions in the episode (>= 1)
    :param sequence_length: m, the window length (even, >= 2)
    :return: increasing start offsets; window ``j`` covers ``[start_j, min(start_j + m, T))``
    """
    check_sequence_length(sequence_length)
    if episode_length < 1:
        raise ValueError(f"episode_length must be >= 1, got {episode_length}")
    m, half = sequence_length, sequence_length // 2
    if episode_length <= m:
        return np.zeros(1, dtype=np.int64)
    regular = np.arange(0, episode_length - m + 1, half, dtype=np.int64)
    if episode_length % half:
        regular = np.append(regular, episode_length - m)
    return regular


def last_overlap(episode_length: int, sequence_length: int) -> int:
    """The paper's ``O``: overlap of the last window with the one before (``T > m``)."""
    remainder = episode_length % (sequence_length // 2)
    return sequence_length - remainder if remainder else sequence_length // 2


class OnlineSegmenter:
    """The windows of one actor's running episode, released as soon as they are final and their data is there.

    A regular window ``[s, s + m)`` is final once it fits; it is released when ``lookahead`` more transitions
    follow it (data its targets need) or when the episode ends. At the end of the episode the remaining windows
    of :func:`window_starts` are released, the last one ending at ``T``.

    :param sequence_length: m (even, >= 2)
    :param lookahead: transitions needed after a window before it is released while the episode runs
    """

    def __init__(self, sequence_length: int, lookahead: int = 0) -> None:
        check_sequence_length(sequence_length)
        if lookahead < 0:
            raise ValueError(f"lookahead must be >= 0, got {lookahead}")
        self.sequence_length = sequence_length
        self.lookahead = lookahead
        self.length = 0  # transitions of the running episode so far
        self.next_start = 0  # first window start not released yet

    def step(self) -> list[int]:
        """Count one more transition; return the starts of the regular windows released by it."""
        self.length += 1
        released = []
        while self.next_start + self.sequence_length + self.lookahead <= self.length:
            released.append(self.next_start)
            self.next_start += self.sequence_length // 2
        return released

    def end_episode(self) -> list[tuple[int, int]]:
        """Close the episode: return ``(start, length)`` of every window not released yet; start a new episode."""
        if self.length == 0:
            return []
        windows = [
            (int(start), int(min(self.sequence_length, self.length - start)))
            for start in window_starts(self.length, self.sequence_length)
            # released so far: the regular starts (multiples of m/2) below next_start; the extra last window
            # (start T - m, not a multiple of m/2) is only ever released here
            if start >= self.next_start or start % (self.sequence_length // 2)
        ]
        self.length = 0
        self.next_start = 0
        return windows
