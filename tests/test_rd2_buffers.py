"""RecurrentPrioritizedReplayBuffer: windows inside episodes, look-ahead, overwrite, priorities, IS weights."""

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl

from sb3_rd2.common.segmentation import window_starts
from sb3_rd2.rd2.buffers import RecurrentPrioritizedReplayBuffer

OBS_SPACE = spaces.Box(-np.inf, np.inf, (3,), dtype=np.float32)
ACTION_SPACE = spaces.Box(-1, 1, (2,), dtype=np.float32)


def make_buffer(buffer_size=4000, n_envs=2, m=8, n=3, **kwargs):
    return RecurrentPrioritizedReplayBuffer(
        buffer_size, OBS_SPACE, ACTION_SPACE, device="cpu", n_envs=n_envs, sequence_length=m, n_step=n, **kwargs
    )


def fill(buffer, steps, seed=0, p_end=0.08, labelled_actions=False, first_episode=0):
    """Feed synthetic episodes: observation = (episode id, t, env); reward = t; half of the ends are time-outs.

    :param labelled_actions: actions ``(episode id, t + 1)`` instead of random ones (never zero)
    :param first_episode: the first episode id (ids count up from it)

    :return: {episode id: (length, truncated)} of the finished episodes
    """
    rng = np.random.default_rng(seed)
    n_envs = buffer.n_envs
    episode = first_episode + np.arange(n_envs)
    next_id = first_episode + n_envs
    t = np.zeros(n_envs, dtype=int)
    finished = {}
    for _ in range(steps):
        obs = np.stack([episode, t, np.arange(n_envs)], axis=1).astype(np.float32)
        next_obs = obs + np.array([0, 1, 0], dtype=np.float32)
        done = rng.random(n_envs) < p_end
        truncated = done & (rng.random(n_envs) < 0.5)
        infos = [{"TimeLimit.truncated": bool(truncated[i])} for i in range(n_envs)]
        actions = np.stack([episode, t + 1], axis=1) if labelled_actions else rng.uniform(-1, 1, (n_envs, 2))
        buffer.add(obs, next_obs, actions, t.astype(np.float32), done, infos)
        for i in range(n_envs):
            if done[i]:
                finished[int(episode[i])] = (int(t[i]) + 1, bool(truncated[i]))
                episode[i], t[i] = next_id, 0
                next_id += 1
            else:
                t[i] += 1
    return finished


def live_windows(buffer):
    """The slots of the live windows."""
    return np.flatnonzero(buffer.windows.first >= 0)


def windows_of(buffer, window_indices):
    return buffer._get_windows(window_indices, beta=0.4, vec_env=None)


@pytest.mark.parametrize("m,n", [(2, 1), (8, 3), (16, 5)])
def test_windows_are_the_segmentation_of_each_episode(m, n):
    buffer = make_buffer(buffer_size=6000, m=m, n=n)
    finished = fill(buffer, 2500, seed=m)
    batch = windows_of(buffer, live_windows(buffer))
    obs = batch.observations.numpy()
    mask = batch.mask.numpy() > 0
    found: dict[int, list[tuple[int, int]]] = {}
    for b in range(len(mask)):
        valid = obs[b, :m][mask[b]]
        assert mask[b, 0] and np.all(mask[b, : mask[b].sum()]), "mask is a prefix"
        assert np.all(valid[:, 0] == valid[0, 0]), "a window crosses an episode boundary"
        np.testing.assert_array_equal(valid[:, 1], valid[0, 1] + np.arange(len(valid)))
        found.setdefault(int(valid[0, 0]), []).append((int(valid[0, 1]), len(valid)))
    for episode, (length, _) in finished.items():
        expected = [(int(s), int(min(m, length - s))) for s in window_starts(length, m)]
        assert sorted(found[episode]) == expected


def test_lookahead_targets_and_terminal_observations():
    gamma, m, n = 0.9, 8, 3
    buffer = make_buffer(m=m, n=n, gamma=gamma)
    finished = fill(buffer, 1500, seed=3)
    batch = windows_of(buffer, live_windows(buffer))
    obs = batch.observations.numpy()
    for b in range(obs.shape[0]):
        episode, start = int(obs[b, 0, 0]), int(obs[b, 0, 1])
        if episode not in finished:
            continue  # running episode: look-ahead checked through the finished ones
        length, truncated = finished[episode]
        for i in range(int(batch.mask[b].sum())):
            t = start + i
            steps = min(n, length - t)
            ends_here = t + steps == length
            expected_return = sum(gamma**k * (t + k) for k in range(steps))  # reward = t
            assert batch.returns[b, i].item() == pytest.approx(expected_return, rel=1e-5)
            expected_discount = 0.0 if ends_here and not truncated else gamma**steps
            assert batch.discounts[b, i].item() == pytest.approx(expected_discount, rel=1e-5)
            j = int(batch.bootstrap_index[b, i])
            assert j == i + steps
            # the bootstrap observation is o_{t+steps} of the same episode (the terminal one at the end)
            np.testing.assert_array_equal(obs[b, j, :2], [episode, t + steps])


@pytest.mark.parametrize("buffer_size", [4000, 2 * 60])
def test_previous_actions_are_the_actions_taken_before_each_step(buffer_size):
    m, n = 8, 3
    buffer = make_buffer(buffer_size=buffer_size, m=m, n=n)
    finished = fill(buffer, 500, seed=5, labelled_actions=True)  # the small buffer wraps
    batch = windows_of(buffer, live_windows(buffer))
    obs, previous = batch.observations.numpy(), batch.previous_actions.numpy()
    assert previous.shape == (obs.shape[0], m + n + 1, 2)
    checked_first = 0
    for b in range(obs.shape[0]):
        episode, start = obs[b, 0, 0], int(obs[b, 0, 1])
        rows, _ = divmod(int(batch.transition_indices[b, 0]), buffer.n_envs)
        predecessor_stored = not (buffer.full and rows == buffer.pos)
        if start == 0 or predecessor_stored:
            # a_{t-1} of the window's first step: zero at the episode's start, else the action taken (episode, t)
            expected = [0.0, 0.0] if start == 0 else [episode, start]
            np.testing.assert_array_equal(previous[b, 0], expected)
            checked_first += start > 0
        for j in range(1, m + n + 1):
            length = finished.get(int(episode), (np.inf, False))[0]
            # o_{j-1} is a step of the episode (not its terminal observation) when t = start + j - 1 < length
            step_before_in_episode = obs[b, j - 1, 0] == episode and obs[b, j - 1, 1] == start + j - 1 < length
            expected = [episode, start + j] if step_before_in_episode else [0.0, 0.0]
            np.testing.assert_array_equal(previous[b, j], expected)
    assert checked_first > 0


@pytest.mark.parametrize("buffer_size,burn_in", [(4000, 12), (300, 12), (300, 40)])
def test_burn_in_is_what_came_before_each_window_in_its_episode(buffer_size, burn_in):
    m, n = 8, 3
    buffer = make_buffer(buffer_size=buffer_size, m=m, n=n, burn_in=burn_in)
    fill(buffer, 700, seed=7, p_end=0.03, labelled_actions=True)  # the small buffer wraps
    batch = windows_of(buffer, live_windows(buffer))
    prefix = batch.burn_in
    obs, actions, previous = (a.numpy() for a in (prefix.observations, prefix.actions, prefix.previous_actions))
    lengths = prefix.lengths.numpy()
    assert obs.shape == (len(lengths), burn_in, 3) and actions.shape == previous.shape == (len(lengths), burn_in, 2)
    stored = {tuple(row) for row in buffer.observations.reshape(-1, 3)[: buffer.stored_transitions()].tolist()}
    cut_short = 0
    for b, length in enumerate(lengths.tolist()):
        episode, start, env = batch.observations[b, 0].tolist()
        # as many of the episode's steps before the window as it had, up to K, unless older ones are overwritten
        assert length <= min(burn_in, start)
        if length < min(burn_in, start):
            assert (episode, start - length - 1, env) not in stored
            cut_short += 1
        t = start - length + np.arange(length)
        np.testing.assert_array_equal(obs[b, :length], np.stack([np.full(length, episode), t, np.full(length, env)], 1))
        np.testing.assert_array_equal(actions[b, :length], np.stack([np.full(length, episode), t + 1], 1))
        # a_{t-1}: (episode, t) where step t - 1 is of the episode and stored
        before = [(episode, u) if u > 0 and (episode, u - 1, env) in stored else (0.0, 0.0) for u in t.tolist()]
        np.testing.assert_array_equal(previous[b, :length], np.array(before, dtype=np.float32).reshape(-1, 2))
        assert not obs[b, length:].any() and not actions[b, length:].any() and not previous[b, length:].any()
    assert (lengths == burn_in).any() and (lengths < burn_in).any()
    if buffer.full:
        assert cut_short > 0  # the wrapped buffer has windows whose episode began in overwritten rows


def test_no_burn_in_samples_without_the_option():
    buffer = make_buffer()
    fill(buffer, 200)
    assert buffer.sample(4).burn_in is None


def test_importance_weights_equal_the_formula():
    alpha, beta = 0.7, 0.4
    buffer = make_buffer(n_envs=1, priority_alpha=alpha)
    fill(buffer, 400, seed=1)
    rng = np.random.default_rng(0)
    n_stored = buffer.stored_transitions()
    priorities = rng.uniform(0.1, 5.0, n_stored)
    buffer.transition_priorities.update(np.arange(n_stored), priorities**alpha)
    batch = buffer.sample(16, beta=beta)
    probabilities = priorities**alpha / np.sum(priorities**alpha)
    mask = batch.mask.numpy() > 0
    raw = (n_stored * probabilities[batch.transition_indices]) ** -beta
    expected = np.where(mask, raw / raw[mask].max(), 0.0)
    # the stored priorities are log-coded: each weight is within a factor 2^(beta / 512) of the exact one
    np.testing.assert_allclose(batch.weights.numpy(), expected, rtol=2 ** (beta / 512) - 1)
    assert not np.allclose(batch.weights.numpy(), expected, rtol=1e-7), "weights should carry the coding error"
    assert batch.weights.max().item() == pytest.approx(1.0)


def test_priority_write_back_and_new_items_at_max_priority():
    alpha, eta = 0.9, 0.9
    buffer = make_buffer(n_envs=1, priority_alpha=alpha, priority_eta=eta)
    fill(buffer, 300, seed=2)
    batch = buffer.sample(8)
    td = np.random.default_rng(0).normal(size=batch.mask.shape) * 3
    buffer.update_priorities(batch, td)
    mask = batch.mask.numpy() > 0
    errors = np.abs(td) + buffer.priority_epsilon
    for b, window in enumerate(batch.window_indices):
        e = errors[b][mask[b]]
        expected = (eta * e.max() + (1 - eta) * e.mean()) ** alpha
        last = np.nonzero(batch.window_indices == window)[0][-1]  # a window drawn twice keeps its last write
        if last == b:
            assert buffer.windows.tree[window] == pytest.approx(expected)
    # overlapping windows share transitions: the last write of a transition is kept
    last_error = dict(zip(batch.transition_indices[mask].tolist(), errors[mask].tolist(), strict=True))
    indices = np.array(list(last_error))
    np.testing.assert_allclose(
        buffer.transition_priorities[indices],
        np.array(list(last_error.values())) ** alpha,
        rtol=buffer.transition_priorities.RELATIVE_ERROR,
    )
    assert buffer.max_priority == pytest.approx(errors[mask].max())
    before = set(live_windows(buffer))
    fill(buffer, 40, seed=9)
    new = [w for w in live_windows(buffer) if w not in before]
    assert new and np.allclose(buffer.windows.tree[np.array(new)], buffer.max_priority**alpha)


def test_overwritten_transitions_kill_their_windows():
    m, n = 8, 3
    buffer = make_buffer(buffer_size=2 * 60, n_envs=2, m=m, n=n)
    fill(buffer, 500, seed=4)  # wraps the 60-row columns several times
    assert buffer.full
    windows = live_windows(buffer)
    assert len(windows) == buffer.n_windows > 0
    assert buffer.windows.tree.total == pytest.approx(buffer.windows.tree[windows].sum())
    batch = windows_of(buffer, windows)
    obs = batch.observations.numpy()
    for b in range(len(windows)):
        valid = obs[b, :m][batch.mask[b].numpy() > 0]
        assert np.all(valid[:, 0] == valid[0, 0])
        np.testing.assert_array_equal(valid[:, 1], valid[0, 1] + np.arange(len(valid)))
    # terminal observations are kept for stored rows only
    assert len(buffer.terminal_observations) <= buffer.buffer_size * buffer.n_envs
    sampled = buffer.sample(64)
    assert set(sampled.window_indices) <= set(windows)


def test_truncate_open_episodes_releases_their_windows():
    buffer = make_buffer(n_envs=1, m=4, n=2)
    fill(buffer, 3, p_end=0.0)  # one open episode, too short for any window yet
    assert buffer.n_windows == 0
    buffer.truncate_open_episodes()
    assert buffer.n_windows == 1
    batch = buffer.sample(1)
    assert batch.mask.sum().item() == 3
    assert batch.discounts[0, 2].item() > 0  # truncated: bootstrap from the last next observation
    np.testing.assert_array_equal(batch.observations[0, 3, :2].numpy(), [0, 3])


def test_save_and_load_keep_priorities(tmp_path):
    buffer = make_buffer()
    fill(buffer, 300)
    batch = buffer.sample(8)
    buffer.update_priorities(batch, np.random.default_rng(1).normal(size=batch.mask.shape))
    save_to_pkl(tmp_path / "buffer.pkl", buffer)
    loaded = load_from_pkl(tmp_path / "buffer.pkl")
    np.testing.assert_array_equal(loaded.windows.tree.nodes, buffer.windows.tree.nodes)
    np.testing.assert_array_equal(loaded.transition_priorities.values, buffer.transition_priorities.values)
    assert loaded.max_priority == buffer.max_priority and loaded.n_windows == buffer.n_windows


def test_a_buffer_pickled_before_the_window_table_class_resumes(tmp_path):
    buffer = make_buffer(buffer_size=2 * 150, m=8, n=3)
    fill(buffer, 400, seed=6, p_end=0.05)
    batch = buffer.sample(8)
    buffer.update_priorities(batch, np.random.default_rng(1).normal(size=batch.mask.shape))
    # that layout kept the table's fields on the buffer itself
    old = RecurrentPrioritizedReplayBuffer.__new__(RecurrentPrioritizedReplayBuffer)
    old.__dict__.update({k: v for k, v in buffer.__dict__.items() if k != "windows"})
    old.__dict__.update(
        window_first=buffer.windows.first.copy(), window_tree=buffer.windows.tree, _slot_tail=buffer.windows.tail,
        _slots_used=buffer.windows.used, n_windows=buffer.windows.live,
    )  # fmt: skip
    save_to_pkl(tmp_path / "buffer.pkl", old)
    loaded = load_from_pkl(tmp_path / "buffer.pkl")
    assert "window_first" not in vars(loaded)
    np.testing.assert_array_equal(loaded.windows.first, buffer.windows.first)
    assert loaded.n_windows == buffer.n_windows and loaded.windows.tail == buffer.windows.tail
    fill(buffer, 300, seed=7, p_end=0.05)
    fill(loaded, 300, seed=7, p_end=0.05)
    np.testing.assert_array_equal(loaded.windows.first, buffer.windows.first)
    np.testing.assert_array_equal(loaded.windows.tree.leaves(), buffer.windows.tree.leaves())


@pytest.mark.parametrize(
    "m,n,n_envs,p_end,grows",
    [(8, 3, 2, 0.02, False), (8, 3, 2, 0.7, True), (2, 1, 1, 0.3, False), (4, 3, 3, 0.1, False), (16, 5, 2, 0.04, False)],
)
def test_live_windows_are_those_whose_first_transition_is_stored(m, n, n_envs, p_end, grows):
    # Brute force over the stored transitions, the episodes' ends read back from the flags. p_end 0.7 gives
    # episodes shorter than m and more windows than the table first has room for.
    buffer = make_buffer(buffer_size=n_envs * 10 * (m + n), n_envs=n_envs, m=m, n=n)
    slots_before = len(buffer.windows)
    for part in range(4):  # each part ends by truncating the open episodes
        fill(buffer, 150 + 50 * part, seed=20 + part, p_end=p_end, first_episode=10_000 * part)
        buffer.truncate_open_episodes()
    fill(buffer, 100, seed=30, p_end=p_end, first_episode=50_000)
    assert buffer.full
    obs = buffer.observations.reshape(-1, 3).astype(int)
    # an episode that ended has its last transition stored while any of it is
    lengths = {e: t + 1 for (e, t, _), done in zip(obs, buffer.dones.reshape(-1), strict=True) if done}
    expected = set()
    for flat, (episode, t, env) in enumerate(obs):
        if episode in lengths:
            starts = window_starts(lengths[episode], m)
        else:  # still open: the regular windows released with their look-ahead
            starts = np.arange(0, buffer.segmenters[env].length - m - n + 1, m // 2)
        if t in starts:
            expected.add(flat)
    slots = live_windows(buffer)
    assert sorted(buffer.windows.first[slots]) == sorted(expected)
    assert buffer.n_windows == len(expected)
    assert buffer.windows.tree.total == pytest.approx(buffer.windows.tree[slots].sum(), rel=1e-6)
    assert (len(buffer.windows) > slots_before) == grows


def test_a_write_back_after_the_window_died_is_dropped():
    buffer = make_buffer(buffer_size=2 * 60, m=8, n=3)
    fill(buffer, 200, seed=10)
    batch = buffer.sample(16)
    fill(buffer, 200, seed=11)  # every sampled window died; its slot may hold a newer window
    before = buffer.windows.tree.nodes.copy()
    buffer.update_priorities(batch, np.full(batch.mask.shape, 50.0))
    np.testing.assert_array_equal(buffer.windows.tree.nodes, before)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"m": 7}, "sequence_length"),
        ({"m": 8, "n": 8}, "n_step"),
        ({"n": 0}, "n_step"),
        ({"priority_alpha": 1.5}, "priority_alpha"),
        ({"priority_eta": -0.1}, "priority_eta"),
        ({"buffer_size": 10}, "buffer_size"),
        ({"burn_in": -1}, "burn_in"),
        ({"burn_in": 2.5}, "burn_in"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_buffer(**kwargs)


def test_sampling_an_empty_buffer_is_a_clear_error():
    with pytest.raises(ValueError, match="no complete window"):
        make_buffer().sample(4)


# the last two: rings of 30 rows and of the smallest, 2 (m + n) = 22, per column, given more rows at once than a block
# of them holds
@pytest.mark.parametrize("buffer_size,rows_per_call", [(240, 1), (240, 7), (240, 50), (30 * 3, 32), (22 * 3, 32)])
def test_add_rows_leaves_the_buffer_as_add_does(buffer_size, rows_per_call):
    # episodes of random lengths in 3 columns, across wraps of the ring
    rng = np.random.default_rng(0)
    obs_space = spaces.Box(-1, 1, (2,), np.float32)
    act_space = spaces.Box(-1, 1, (1,), np.float32)
    one, many = (
        RecurrentPrioritizedReplayBuffer(buffer_size, obs_space, act_space, n_envs=3, sequence_length=8, n_step=3)
        for _ in range(2)
    )
    steps = 200
    obs = rng.normal(size=(steps, 3, 2)).astype(np.float32)
    next_obs = rng.normal(size=(steps, 3, 2)).astype(np.float32)
    actions = rng.uniform(-1, 1, (steps, 3, 1)).astype(np.float32)
    rewards = rng.normal(size=(steps, 3)).astype(np.float32)
    dones = rng.random((steps, 3)) < 0.06
    timeouts = dones & (rng.random((steps, 3)) < 0.5)
    for t in range(steps):
        infos = [{"TimeLimit.truncated": bool(flag)} for flag in timeouts[t]]
        one.add(obs[t], next_obs[t], actions[t], rewards[t], dones[t], infos)
    for start in range(0, steps, rows_per_call):
        block = slice(start, start + rows_per_call)
        many.add_rows(obs[block], next_obs[block], actions[block], rewards[block], dones[block], timeouts[block])
    assert one.pos == many.pos and one.full == many.full and one.full
    for name in ("observations", "actions", "rewards", "dones", "timeouts", "episode_start_rows"):
        np.testing.assert_array_equal(getattr(one, name), getattr(many, name), err_msg=name)
    np.testing.assert_array_equal(one.windows.first, many.windows.first)
    np.testing.assert_array_equal(one.windows.tree.leaves(), many.windows.tree.leaves())
    np.testing.assert_array_equal(one.transition_priorities.values, many.transition_priorities.values)
    assert one.transition_priorities.total == pytest.approx(many.transition_priorities.total, rel=1e-12)
    assert one.n_windows == many.n_windows and one.terminal_observations.keys() == many.terminal_observations.keys()
    for key, value in one.terminal_observations.items():
        np.testing.assert_array_equal(value, many.terminal_observations[key])
    assert [(s.length, s.next_start) for s in one.segmenters] == [(s.length, s.next_start) for s in many.segmenters]


def test_a_buffer_relaid_out_is_the_buffer_filled_with_the_new_layout():
    old, direct = make_buffer(buffer_size=4000, m=8, n=3), make_buffer(buffer_size=4000, m=4, n=2, priority_alpha=0.5)
    fill(old, 700, seed=3)
    fill(direct, 700, seed=3)  # the same transitions, stored with the other layout from the start
    new = old.relaid_out(sequence_length=4, n_step=2, priority_alpha=0.5)
    assert (new.sequence_length, new.n_step, new.priority_alpha, new.pos) == (4, 2, 0.5, direct.pos)
    for name in ("observations", "actions", "rewards", "dones", "timeouts", "episode_start_rows", "last_next_observations"):
        np.testing.assert_array_equal(getattr(new, name), getattr(direct, name), err_msg=name)
    np.testing.assert_array_equal(new.windows.first, direct.windows.first)
    np.testing.assert_array_equal(new.windows.tree.leaves(), direct.windows.tree.leaves())
    assert new.terminal_observations.keys() == direct.terminal_observations.keys()
    batch = new.sample(8)
    assert tuple(batch.mask.shape) == (8, 4)  # windows of the new length
    with pytest.raises(ValueError, match="relaid_out changes only"):
        old.relaid_out(buffer_size=10)


def test_a_full_ring_relaid_out_keeps_its_transitions_in_windows_of_the_new_length():
    old = make_buffer(buffer_size=2 * 300, m=8, n=3)
    fill(old, 900, seed=4)  # wrapped: the oldest stored episode started before the oldest row
    new = old.relaid_out(sequence_length=16, n_step=5)
    assert new.full and new.pos == old.pos and new.n_windows > 0
    np.testing.assert_array_equal(new.observations[: old.pos], old.observations[: old.pos])
    batch = windows_of(new, live_windows(new))
    mask = batch.mask.numpy() > 0
    obs = batch.observations.numpy()[:, : mask.shape[1]]  # the window's own steps, before its look-ahead
    assert mask.shape[1] == 16
    for window, valid in zip(obs, mask, strict=True):  # one episode per window, its steps in order
        episode, t = window[valid][:, 0], window[valid][:, 1]
        assert len(set(episode)) == 1 and (np.diff(t) == 1).all()
