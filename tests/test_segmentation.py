"""Windows of the paper's segmentation: cover, stay inside, stride m/2, dynamic last overlap; online = offline."""

import numpy as np
import pytest

from sb3_rd2.common.segmentation import OnlineSegmenter, last_overlap, window_starts

SEQUENCE_LENGTHS = [2, 4, 8, 16, 32, 64, 128]


@pytest.mark.parametrize("m", SEQUENCE_LENGTHS)
def test_windows_for_every_episode_length(m):
    half = m // 2
    for episode_length in range(1, 301):
        starts = window_starts(episode_length, m)
        ends = np.minimum(starts + m, episode_length)
        covered = np.zeros(episode_length, dtype=int)
        for start, end in zip(starts, ends, strict=True):
            covered[start:end] += 1
        assert covered.min() >= 1, (episode_length, m)
        assert starts.min() >= 0 and ends.max() <= episode_length
        if episode_length <= m:
            assert list(starts) == [0] and ends[0] == episode_length
            continue
        assert np.all(ends - starts == m)  # full windows once the episode is long enough
        assert ends[-1] == episode_length
        steps = np.diff(starts)
        assert np.all(steps[:-1] == half)
        overlap = (starts[-2] + m) - starts[-1]
        remainder = episode_length % half
        assert overlap == (m - remainder if remainder else half) == last_overlap(episode_length, m)
        assert half <= overlap <= m - 1 or (m == 2 and overlap == 1)


@pytest.mark.parametrize("m,lookahead", [(2, 0), (4, 3), (8, 2), (16, 5)])
def test_online_segmenter_releases_the_offline_windows(m, lookahead):
    segmenter = OnlineSegmenter(m, lookahead)
    for episode_length in [*range(1, 70), 123]:
        released = []
        for t in range(episode_length):
            for start in segmenter.step():
                # released only when its data and look-ahead exist
                assert start + m + lookahead <= t + 1
                released.append((start, m))
        released += segmenter.end_episode()
        expected = [(int(s), int(min(m, episode_length - s))) for s in window_starts(episode_length, m)]
        assert released == expected


@pytest.mark.parametrize("bad", [0, 1, 3, 7, -2, 2.0])
def test_bad_sequence_length(bad):
    with pytest.raises(ValueError, match="sequence_length"):
        window_starts(10, bad)
