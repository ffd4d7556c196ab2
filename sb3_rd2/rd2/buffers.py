"""Recurrent prioritised sequence replay: transitions stored once, windows as index ranges, a sum tree.

Layout (SB3's): every array is ``(buffer_size // n_envs, n_envs, ...)``, one column per actor, so consecutive
rows of a column are consecutive steps of that actor. A transition's flat index is ``row * n_envs + env``.

- **Transitions** are stored once: observation, action, reward, done, time-out. The next observation is the
  next row's observation, except at the end of an episode, where the terminal observation (needed to bootstrap
  past a time-limit truncation) is kept aside, one per episode.
- **Windows** are ranges of ``m = sequence_length`` rows of one column, cut by :class:`OnlineSegmenter` (the
  paper's segmentation with the dynamic last overlap), so overlapping windows cost no memory. A window is
  released once ``n_step`` transitions follow it (its targets need them) or its episode has ended, and it dies
  when its first transition is overwritten. Its length is not stored: the episode ends (``dones``) give its mask.
- **Window table** (:class:`~sb3_rd2.rd2.window_table.WindowTable`): a ring of slots, one per released window,
  holding the flat index of its first transition (int32; -1 once dead) and its priority. Slots are taken in
  release order; a window is released at most ``m + n`` steps after its start, so the windows dying at a row are
  found by scanning the oldest slots only. Episodes of at least ``m`` transitions give at most ``2 T / m``
  windows, so the ring starts with room for ``2 N / m`` (rounded up to a power of two, the sum tree's padding)
  and doubles when shorter episodes need more.

- **Priorities**: a float32 sum tree over the window slots for sampling, ``P(w) ∝ p_w^alpha`` (each node is
  summed afresh from its children, so rounding does not build up; the top 10 levels are searched through float64
  running sums, so rounding moves a window's probability by at most ~4 * 2^-24 times the share of its depth-10
  subtree: a few 1e-5 of an average window's probability with 2^17 slots). Over transitions, their values and
  total in 2-byte log codes (:class:`LogPrioritySum`), for importance weights ``w_i = (N P(i))^-beta``
  normalised by the batch maximum (no prefix search needed; a weight is within a factor ``2^(beta/512)`` of the
  exact one). New windows and transitions get the largest priority seen so far; after each update the learner
  writes back ``p_w = eta * max|delta| + (1 - eta) * mean|delta|`` per window and ``|delta|`` per transition.

The parts in Acme's terms: the storage is this class's arrays, the adder is one ``OnlineSegmenter`` per actor,
the table is the ``WindowTable``, and batch assembly is :meth:`RecurrentPrioritizedReplayBuffer.sample`.

Memory per transition beyond the raw arrays (observation, action, reward, two flags): the terminal observation of
each episode, 2 bytes of transition priority and 12 bytes per window slot (start, and two float32 tree nodes).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize

from sb3_rd2.common.n_step import n_step_returns
from sb3_rd2.common.segmentation import OnlineSegmenter, check_sequence_length
from sb3_rd2.common.sum_tree import LogPrioritySum
from sb3_rd2.common.validation import check_fraction, check_int
from sb3_rd2.rd2.window_table import WindowTable


class BurnInSamples(NamedTuple):
    """The up to ``K`` steps before each window in its episode, left-aligned: step j of window b is the
    transition ``lengths[b] - j`` steps before the window's first one, for ``j < lengths[b]``; zeros after."""

    #: (B, K, obs_dim)
    observations: th.Tensor
    #: (B, K, action_dim): the actions taken at those steps
    actions: th.Tensor
    #: (B, K, action_dim): the action taken before each of them (zero at an episode start)
    previous_actions: th.Tensor
    #: (B,) int64: steps of the episode stored before the window, at most K (0: the window starts its episode,
    #: or what came before it has been overwritten)
    lengths: th.Tensor


class RecurrentReplaySamples(NamedTuple):
    """A batch of ``B`` windows of ``m`` transitions with their ``n``-step look-ahead (``L = m + n``)."""

    #: (B, L + 1, obs_dim): o_s .. o_{s+L}; zero after the episode's terminal observation
    observations: th.Tensor
    #: (B, m, action_dim): the actions taken in the window (normalised), zero on padding
    actions: th.Tensor
    #: (B, L + 1, action_dim): the action taken before each of ``observations`` (zero at an episode start and
    #: after the episode's end)
    previous_actions: th.Tensor
    #: (B, m): 1 for transitions of the window, 0 for the padding of a window longer than its episode
    mask: th.Tensor
    #: (B, m): n-step discounted reward sums
    returns: th.Tensor
    #: (B, m): gamma**n_t, 0 after a termination
    discounts: th.Tensor
    #: (B, m): index into ``observations`` of the state to bootstrap from
    bootstrap_index: th.Tensor
    #: (B, m): importance weights normalised by the batch maximum, 0 on padding
    weights: th.Tensor
    #: (B,): window slots, for :meth:`update_priorities`
    window_indices: np.ndarray
    #: (B, m): flat transition indices (only meaningful where ``mask`` is 1)
    transition_indices: np.ndarray
    #: with ``burn_in`` K > 0, what came before each window in its episode, for the learner to unroll its LSTMs
    #: over (without gradients) into the window's start state (R2D2's burn-in); ``None`` without burn-in
    burn_in: BurnInSamples | None = None


class RecurrentPrioritizedReplayBuffer(ReplayBuffer):
    """Prioritised replay of fixed-length windows that never cross an episode boundary.

    :param buffer_size: capacity in transitions (all actors together)
    :param observation_space: observation space (a flat ``Box``)
    :param action_space: action space (a ``Box``)
    :param device: torch device of the sampled tensors
    :param n_envs: number of actors (columns)
    :param optimize_memory_usage: accepted for SB3's signature; this buffer always stores each observation once
    :param handle_timeout_termination: bootstrap past time-limit truncations (SB3's meaning); when False a
        truncation is treated as a termination
    :param sequence_length: m, transitions per window (even, >= 2)
    :param n_step: n, rewards per target (1 <= n < m); also the look-ahead sampled after each window
    :param gamma: discount of the n-step returns
    :param priority_alpha: exponent of the priorities in the sampling probabilities, in [0, 1]
    :param priority_eta: the mix of max and mean TD error in a window's priority, in [0, 1]
    :param priority_epsilon: added to every |TD error| so that no stored transition gets probability zero
    :param burn_in: K, steps of each window's episode before it that :meth:`sample` returns as well
        (:class:`BurnInSamples`, for R2D2's burn-in; 0: none). They cost no memory: they are the stored rows
        before the window
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        sequence_length: int = 16,
        n_step: int = 5,
        gamma: float = 0.99,
        priority_alpha: float = 0.9,
        priority_eta: float = 0.9,
        priority_epsilon: float = 1e-6,
        burn_in: int = 0,
    ) -> None:
        check_replay_parameters(sequence_length, n_step, priority_alpha, priority_eta)
        check_int("burn_in", burn_in, minimum=0, meaning="steps before each window")
        if not isinstance(observation_space, spaces.Box) or not isinstance(action_space, spaces.Box):
            raise TypeError(
                "RecurrentPrioritizedReplayBuffer needs Box observation and action spaces, got "
                f"{type(observation_space).__name__} and {type(action_space).__name__}"
            )
        # SB3 keeps next observations in the next row when optimize_memory_usage is set; time-outs are handled
        # here, so the parent must not reject the combination.
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=True,
            handle_timeout_termination=False,
        )
        self.handle_timeout_termination = handle_timeout_termination
        if self.buffer_size < 2 * (sequence_length + n_step):
            raise ValueError(
                f"buffer_size must hold at least 2 * (sequence_length + n_step) = {2 * (sequence_length + n_step)} "
                f"transitions per env, got {self.buffer_size} per env"
            )
        # One byte per flag instead of SB3's float32.
        self.dones = np.zeros((self.buffer_size, self.n_envs), dtype=bool)
        self.timeouts = np.zeros((self.buffer_size, self.n_envs), dtype=bool)
        self.sequence_length = sequence_length
        self.n_step = n_step
        self.gamma = gamma
        self.priority_alpha = priority_alpha
        self.priority_eta = priority_eta
        self.priority_epsilon = priority_epsilon
        self.burn_in = int(burn_in)

        capacity = self.buffer_size * self.n_envs
        self.windows = WindowTable(self.buffer_size, self.n_envs, sequence_length + n_step, self._initial_window_slots())
        # Transition priorities only feed their total and their values (importance weights): no prefix search.
        self.transition_priorities = LogPrioritySum(capacity)
        self.max_priority = 1.0
        self.terminal_observations: dict[int, np.ndarray] = {}
        self.segmenters = [OnlineSegmenter(sequence_length, lookahead=n_step) for _ in range(self.n_envs)]
        self.episode_start_rows = np.zeros(self.n_envs, dtype=np.int64)
        self.last_next_observations = np.zeros((self.n_envs, *self.obs_shape), dtype=observation_space.dtype)

    # ------------------------------------------------------------------ storing
    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store one step of every actor; release the windows it completes."""
        row = self.pos
        self._forget_row(row)
        self.observations[row] = np.array(obs).reshape((self.n_envs, *self.obs_shape))
        self.actions[row] = np.array(action).reshape((self.n_envs, self.action_dim))
        self.rewards[row] = np.array(reward)
        self.dones[row] = np.array(done, dtype=bool)
        if self.handle_timeout_termination:
            self.timeouts[row] = [info.get("TimeLimit.truncated", False) for info in infos]
        else:
            self.timeouts[row] = False
        flat = row * self.n_envs + np.arange(self.n_envs)
        self.transition_priorities.update(flat, self.max_priority**self.priority_alpha)
        next_obs = np.array(next_obs).reshape((self.n_envs, *self.obs_shape))
        self.last_next_observations[:] = next_obs

        self.pos += 1
        if self.pos == self.buffer_size:
            self.full = True
            self.pos = 0

        released = []
        for env in range(self.n_envs):
            released += [self._window_start(env, start) for start in self.segmenters[env].step()]
            if self.dones[row, env]:
                self.terminal_observations[int(flat[env])] = next_obs[env].copy()
                released += self._end_episode(env)
        self._add_windows(released)

    def add_rows(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        dones: np.ndarray,
        timeouts: np.ndarray,
    ) -> None:
        """Store ``k`` steps of every actor at once, each array with a leading axis of ``k`` rows.

        The buffer ends as after ``k`` calls of :meth:`add` (the same rows, windows, slots and priorities; the
        float64 running total of the priorities may differ in its last bits), at a fraction of the cost: the
        asynchronous learner stores the actors' steps this way.

        :param timeouts: (k, n_envs) time-limit truncations (what ``add`` reads from the infos)
        """
        k = len(dones)
        start = 0
        while start < k:  # in blocks that end at the end of the ring, where rows wrap to 0, and that it can take
            count = min(k - start, self.buffer_size - self.pos, self._largest_block())
            block = slice(start, start + count)
            self._add_block(obs[block], next_obs[block], actions[block], rewards[block], dones[block], timeouts[block])
            start += count

    def _largest_block(self) -> int:
        """The most rows :meth:`_add_block` stores at once: a window it releases must not start in a row the same
        block overwrites later (one row at a time, as :meth:`add`, always works)."""
        return max(1, self.buffer_size - 2 * (self.sequence_length + self.n_step))

    def _add_block(self, obs, next_obs, actions, rewards, dones, timeouts) -> None:
        count, first_row = len(dones), self.pos
        if count > self._largest_block():
            raise ValueError(f"a block holds at most {self._largest_block()} rows, got {count}")
        rows = slice(first_row, first_row + count)
        for row in range(first_row, first_row + count):
            self._forget_row(row)  # the windows released below start in newer rows than these
        self.observations[rows] = np.asarray(obs).reshape((count, self.n_envs, *self.obs_shape))
        self.actions[rows] = np.asarray(actions).reshape((count, self.n_envs, self.action_dim))
        self.rewards[rows] = rewards
        self.dones[rows] = dones
        self.timeouts[rows] = timeouts if self.handle_timeout_termination else False
        flat = np.arange(first_row * self.n_envs, (first_row + count) * self.n_envs).reshape(count, self.n_envs)
        self.transition_priorities.update(flat.reshape(-1), self.max_priority**self.priority_alpha)
        next_obs = np.asarray(next_obs).reshape((count, self.n_envs, *self.obs_shape))
        self.last_next_observations[:] = next_obs[-1]

        released: list[int] = []
        ended = np.asarray(dones, dtype=bool)
        for t in range(count):
            self.pos += 1
            if self.pos == self.buffer_size:
                self.full = True
                self.pos = 0
            for env in range(self.n_envs):
                released += [self._window_start(env, start) for start in self.segmenters[env].step()]
                if ended[t, env]:
                    self.terminal_observations[int(flat[t, env])] = next_obs[t, env].copy()
                    released += self._end_episode(env)
        self._add_windows(released)

    #: the settings :meth:`relaid_out` can change: how the stored transitions are cut into windows and scored
    LAYOUT_SETTINGS = ("sequence_length", "n_step", "gamma", "priority_alpha", "priority_eta", "priority_epsilon", "burn_in")

    def relaid_out(self, **settings: Any) -> RecurrentPrioritizedReplayBuffer:
        """A buffer of the same capacity holding the same transitions, cut into windows with other ``settings``
        (any of :attr:`LAYOUT_SETTINGS`; the others are this buffer's). The transitions are stored again oldest
        first, so the windows, n-step returns and priorities are those of the new settings (every priority starts
        at the maximum); an episode whose start was overwritten begins at the oldest stored row.

        :raises ValueError: for a setting outside :attr:`LAYOUT_SETTINGS`
        """
        unknown = sorted(set(settings) - set(self.LAYOUT_SETTINGS))
        if unknown:
            raise ValueError(f"relaid_out changes only {', '.join(self.LAYOUT_SETTINGS)}, got {', '.join(unknown)}")
        values = {name: settings.get(name, getattr(self, name)) for name in self.LAYOUT_SETTINGS}
        new = type(self)(
            self.buffer_size * self.n_envs, self.observation_space, self.action_space, device=self.device,
            n_envs=self.n_envs, handle_timeout_termination=self.handle_timeout_termination, **values,
        )  # fmt: skip
        rows = np.arange(self.pos, self.pos + self.buffer_size) % self.buffer_size if self.full else np.arange(self.pos)
        if len(rows) == 0:
            return new
        next_obs = self.observations[(rows + 1) % self.buffer_size].copy()
        next_obs[-1] = self.last_next_observations
        for flat, terminal in self.terminal_observations.items():  # a done row's next row is another episode's
            row, env = divmod(flat, self.n_envs)
            if self.dones[row, env]:
                next_obs[np.flatnonzero(rows == row)[0], env] = terminal
        new.add_rows(
            self.observations[rows], next_obs, self.actions[rows], self.rewards[rows], self.dones[rows], self.timeouts[rows]
        )
        return new

    def truncate_open_episodes(self) -> None:
        """End every running episode here as a time-limit truncation (the env is about to be reset).

        The last stored step of each actor becomes the episode's end, its next observation the terminal one, so
        the episode's windows are released and its targets bootstrap from that observation.
        """
        last_row = (self.pos - 1) % self.buffer_size
        released = []
        for env in range(self.n_envs):
            if self.segmenters[env].length == 0:
                continue
            self.dones[last_row, env] = True
            self.timeouts[last_row, env] = self.handle_timeout_termination
            flat = last_row * self.n_envs + env
            self.terminal_observations[flat] = self.last_next_observations[env].copy()
            released += self._end_episode(env)
        self._add_windows(released)

    def _end_episode(self, env: int) -> list[int]:
        """Close ``env``'s episode; return the first transitions of the windows it releases."""
        released = [self._window_start(env, start) for start, _ in self.segmenters[env].end_episode()]
        self.episode_start_rows[env] = self.pos
        return released

    def _window_start(self, env: int, offset: int) -> int:
        """Flat index of the transition ``offset`` steps into ``env``'s running episode."""
        return int((self.episode_start_rows[env] + offset) % self.buffer_size) * self.n_envs + env

    def _forget_row(self, row: int) -> None:
        # The windows starting here die with their first transition; later rows of a window are newer.
        self.windows.kill_starting_at(row)
        for index in range(row * self.n_envs, (row + 1) * self.n_envs):
            self.terminal_observations.pop(index, None)

    # ------------------------------------------------------------- window table
    def _initial_window_slots(self) -> int:
        # The windows of episodes of >= m transitions (<= 2 T / m each), one more per actor for its partly
        # overwritten and its open episode, and the dead slots not reclaimed yet (at most m + n rows per actor).
        m = self.sequence_length
        return 2 * self.buffer_size * self.n_envs // m + self.n_envs * (4 + 2 * (m + self.n_step) // m)

    def _add_windows(self, first_transitions: list[int]) -> None:
        """Enter released windows in the table at the current maximum priority."""
        self.windows.add(first_transitions, self.max_priority**self.priority_alpha)

    @property
    def n_windows(self) -> int:
        """Live windows: what :meth:`sample` draws from."""
        return self.windows.live

    # ----------------------------------------------------------------- sampling
    def sample(self, batch_size: int, env: VecNormalize | None = None, beta: float = 0.4) -> RecurrentReplaySamples:  # type: ignore[override]
        """Sample ``batch_size`` windows by priority, with their look-ahead, n-step returns and weights.

        :param batch_size: number of windows B
        :param env: a ``VecNormalize`` to normalise observations and rewards with, as in SB3
        :param beta: importance-sampling exponent in [0, 1]
        :raises ValueError: when no window has been released yet
        """
        if self.n_windows == 0:
            raise ValueError("no complete window in the replay buffer yet; collect more steps before sampling")
        window_indices = self.windows.sample(batch_size)
        return self._get_windows(window_indices, beta, env)

    def _get_windows(
        self,
        window_indices: np.ndarray,
        beta: float,
        vec_env: VecNormalize | None,
    ) -> RecurrentReplaySamples:
        m, horizon = self.sequence_length, self.sequence_length + self.n_step
        batch_size = len(window_indices)
        # Flat indices row * n_envs + env (1-D takes are the cheapest gathers) of the step before the window,
        # the window, its look-ahead and the step after: column k + 1 is o_{s+k}'s transition. k rows on is
        # k * n_envs on in flat indices, modulo the capacity.
        first = self.windows.first.take(window_indices)
        around = first[:, None] + np.arange(-self.n_envs, (horizon + 1) * self.n_envs, self.n_envs)
        around %= self.buffer_size * self.n_envs
        flat = around[:, 1:-1]
        dones = self.dones.reshape(-1).take(flat)
        # A step belongs to the window's episode while no episode end came before it.
        in_episode = np.empty((batch_size, horizon), dtype=bool)
        in_episode[:, 0] = True
        np.logical_not(np.logical_or.accumulate(dones[:, :-1], axis=1), out=in_episode[:, 1:])
        outside = ~in_episode
        episode_ends = dones & in_episode
        ends_b, ends_j = np.nonzero(episode_ends)
        end_indices = flat[ends_b, ends_j]
        # only an episode's end can be a termination: read the time-out flags there alone
        terminations = np.zeros_like(episode_ends)
        terminations[ends_b, ends_j] = ~self.timeouts.reshape(-1).take(end_indices)

        # Gather straight into the batch arrays, then zero what is not of the window's episode.
        observations = np.empty((batch_size, horizon + 1, *self.obs_shape), dtype=np.float32)
        if vec_env is None and self.observations.dtype == np.float32:
            self.observations.reshape(-1, *self.obs_shape).take(around[:, 1:], axis=0, out=observations, mode="wrap")
        else:
            stored = self.observations.reshape(-1, *self.obs_shape).take(around[:, 1:], axis=0)
            observations[:] = np.asarray(self._normalize_obs(stored, vec_env))
        observations[:, :horizon][outside] = 0.0
        observations[:, horizon] = 0.0
        if len(end_indices):
            terminal = np.array([self.terminal_observations[index] for index in end_indices.tolist()])
            observations[ends_b, ends_j + 1] = np.asarray(self._normalize_obs(terminal, vec_env))

        rewards = self._normalize_reward(self.rewards.reshape(-1).take(flat), vec_env) * in_episode
        targets = n_step_returns(rewards, episode_ends, terminations, self.gamma, self.n_step, starts=m)
        mask = in_episode[:, :m]
        transition_indices = flat[:, :m]
        # previous_actions[:, j] is a_{s+j-1}: the window's actions are previous_actions[:, 1 : m + 1]
        previous_actions = np.empty((batch_size, horizon + 1, self.action_dim), dtype=np.float32)
        all_actions = self.actions.reshape(-1, self.action_dim)
        if all_actions.dtype == np.float32:
            all_actions.take(around[:, :-1], axis=0, out=previous_actions, mode="wrap")
        else:
            previous_actions[:] = all_actions.take(around[:, :-1], axis=0)
        previous_actions[:, 1:][outside] = 0.0
        previous_actions[~self._previous_in_episode(first // self.n_envs, around[:, 0]), 0] = 0.0
        actions = np.ascontiguousarray(previous_actions[:, 1 : m + 1])
        weights = self._importance_weights(transition_indices, mask, beta)

        def to_tensor(array: np.ndarray, dtype: th.dtype = th.float32) -> th.Tensor:
            # shares the (fresh) array's memory where neither device nor dtype changes
            return th.from_numpy(array).to(device=self.device, dtype=dtype)

        burn_in = None
        if self.burn_in > 0:
            arrays = self._burn_in_arrays(first, vec_env)
            burn_in = BurnInSamples(
                observations=to_tensor(arrays[0]),
                actions=to_tensor(arrays[1]),
                previous_actions=to_tensor(arrays[2]),
                lengths=to_tensor(arrays[3], th.long),
            )
        return RecurrentReplaySamples(
            observations=to_tensor(observations),
            actions=to_tensor(actions),
            previous_actions=to_tensor(previous_actions),
            mask=to_tensor(mask),
            returns=to_tensor(targets.returns),
            discounts=to_tensor(targets.discounts),
            bootstrap_index=to_tensor(targets.bootstrap_index, th.long),
            weights=to_tensor(weights),
            window_indices=window_indices,
            transition_indices=transition_indices,
            burn_in=burn_in,
        )

    def _burn_in_arrays(
        self, first: np.ndarray, vec_env: VecNormalize | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The arrays of :class:`BurnInSamples` for the windows starting at the flat indices ``first``."""
        k, n_envs, capacity = self.burn_in, self.n_envs, self.buffer_size * self.n_envs
        batch_size = len(first)
        rows = first // n_envs
        # rows stored before each window's first (older ones): those not overwritten yet
        older = (rows - self.pos) % self.buffer_size if self.full else rows
        # walking back from the row before the window: a step is of the window's episode until a done (the end
        # of the episode before) or the oldest stored row; one step more tells whether the first burn-in step
        # has a previous action in the episode
        back = first[:, None] - np.arange(1, k + 2) * n_envs
        back %= capacity
        in_episode = ~self.dones.reshape(-1).take(back)
        in_episode &= np.arange(1, k + 2) <= older[:, None]
        np.logical_and.accumulate(in_episode, axis=1, out=in_episode)
        lengths = in_episode[:, :k].sum(axis=1)
        # left-aligned: step j is lengths - j steps before the window; j - 1 of them for the previous action
        j = np.arange(k)
        flat = (first[:, None] + (j - lengths[:, None]) * n_envs) % capacity
        valid = j < lengths[:, None]
        observations = np.asarray(
            self._normalize_obs(self.observations.reshape(-1, *self.obs_shape).take(flat, axis=0), vec_env),
            dtype=np.float32,
        )
        observations[~valid] = 0.0
        all_actions = self.actions.reshape(-1, self.action_dim)
        actions = all_actions.take(flat, axis=0).astype(np.float32)
        actions[~valid] = 0.0
        previous_actions = all_actions.take((flat - n_envs) % capacity, axis=0).astype(np.float32)
        previous_actions[~valid] = 0.0
        # the first step's previous action is of the episode only when the walk went one step beyond it
        starts_episode = ~in_episode[np.arange(batch_size), lengths]
        previous_actions[starts_episode, 0] = 0.0
        return observations, actions, previous_actions, lengths

    def _previous_in_episode(self, rows: np.ndarray, previous_flat: np.ndarray) -> np.ndarray:
        """Per window, whether the transition before its first one is stored and of the same episode.

        :param rows: the windows' first rows
        :param previous_flat: flat index of the transition before each window's first one (the row before)
        """
        if self.full:
            # the oldest row's predecessor is the newest row, overwritten since
            stored = rows != self.pos
        else:
            stored = rows > 0
        return stored & ~self.dones.reshape(-1).take(previous_flat)

    def __setstate__(self, state: dict[str, Any]) -> None:
        # A buffer pickled before the window table had its own class kept the table's fields on the buffer: move
        # them into a WindowTable (the same slots, priorities and order), so that a run saved then resumes.
        if "windows" not in state and "window_first" in state:
            windows = WindowTable.__new__(WindowTable)
            windows.rows, windows.n_envs = state["buffer_size"], state["n_envs"]
            windows.horizon = state["sequence_length"] + state["n_step"]
            windows.first, windows.tree = state.pop("window_first"), state.pop("window_tree")
            windows.tail, windows.used = state.pop("_slot_tail"), state.pop("_slots_used")
            windows.live = state.pop("n_windows")
            state["windows"] = windows
        state.setdefault("burn_in", 0)  # pickled before the option
        self.__dict__.update(state)

    def stored_transitions(self) -> int:
        """N: transitions currently stored, all actors together."""
        return (self.buffer_size if self.full else self.pos) * self.n_envs

    def _importance_weights(self, transition_indices: np.ndarray, mask: np.ndarray, beta: float) -> np.ndarray:
        # w_i = (N P(i))^-beta with P(i) = p_i / total (at least 1e-12), normalised by the batch maximum (Schaul et
        # al.); in log2, from the priorities' log codes: one exp2 instead of a power
        n_stored = self.stored_transitions()
        log_weights = self.transition_priorities.log2(transition_indices)
        log_weights += np.log2(n_stored / self.transition_priorities.total)
        np.maximum(log_weights, np.log2(n_stored * 1e-12), out=log_weights)
        log_weights *= -beta
        log_weights = np.where(mask, log_weights, -np.inf)
        log_weights -= log_weights.max()
        return np.exp2(log_weights, out=log_weights)

    # ------------------------------------------------------------ write-back
    def update_priorities(self, samples: RecurrentReplaySamples, td_errors: np.ndarray) -> float:
        """Write back the priorities of a sampled batch from its TD errors.

        :param samples: the batch as returned by :meth:`sample`
        :param td_errors: (B, m) TD errors of the window's transitions (padding ignored)
        :return: mean of the new window priorities (for logging)
        """
        mask = samples.mask.cpu().numpy() > 0
        errors = np.abs(np.asarray(td_errors, dtype=np.float64)) + self.priority_epsilon
        masked = np.where(mask, errors, 0.0)
        window_priorities = self.priority_eta * masked.max(axis=1) + (1 - self.priority_eta) * masked.sum(axis=1) / np.maximum(
            mask.sum(axis=1), 1
        )
        first = samples.transition_indices[:, 0]
        self.windows.update(samples.window_indices, first, window_priorities**self.priority_alpha)
        transition_errors = errors[mask]
        if self.priority_alpha > 0:
            self.transition_priorities.update(samples.transition_indices[mask], transition_errors, self.priority_alpha)
        else:
            self.transition_priorities.update(samples.transition_indices[mask], 1.0)
        self.max_priority = max(self.max_priority, float(transition_errors.max()))
        return float(window_priorities.mean())


def check_replay_parameters(sequence_length: int, n_step: int, priority_alpha: float, priority_eta: float) -> None:
    """Raise a ``ValueError`` naming the first parameter outside its allowed values."""
    check_sequence_length(sequence_length)
    if not isinstance(n_step, (int, np.integer)) or not 1 <= n_step < sequence_length:
        raise ValueError(f"n_step must be an integer with 1 <= n_step < sequence_length ({sequence_length}), got {n_step!r}")
    check_fraction("priority_alpha", priority_alpha)
    check_fraction("priority_eta", priority_eta)
