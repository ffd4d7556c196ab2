"""The learner side of asynchronous Ape-X collection, shared by RD2 and Ape-X DDPG.

``learn`` with ``actors="async"`` starts the actors (:mod:`~sb3_rd2.common.actors.local` processes or
:mod:`~sb3_rd2.common.actors.ray_backend` Ray actors: the messages are the same), then loops until
``total_timesteps`` env steps have arrived:

1. take the actors' chunks; steps become replay rows of one step per actor env (the replay keeps SB3's layout of
   one column per env, so the adder, the segmenter that cuts windows, runs unchanged in the buffer);
2. train while the replay ratio, learner updates per env transition since ``learning_starts``, is below
   ``replay_ratio_cap``. When it falls below ``replay_ratio_floor`` the learner stops reading until it has
   caught up, and the actors wait at the full queue;
3. publish the actor's weights every ``actor_update_interval`` updates.

A row needs a step of every actor, so rows advance at the slowest actor's rate. The learner tells the actors how
many rows it has taken, and an actor more than ``MAX_CHUNKS_AHEAD`` chunks ahead of them waits: a faster actor's
steps cannot pile up in the learner's memory.

Callbacks run on the learner: ``on_step`` once per ``env.num_envs`` transitions ingested, as SB3's loop calls it
once per step of its VecEnv, so ``EvalCallback(eval_freq=...)``, checkpoints and the progress bar mean the same
as in the synchronous loop. ``on_rollout_start`` and ``on_rollout_end`` bracket each batch of rows the learner
stores, what SB3's loop collects between two trainings.

Episodes. The actors' envs are rebuilt from the env's spec, so a Monitor file of the learner's env records none of
them. :meth:`AsyncActorsMixin.record_actor_episodes` has the learner write them, one SB3 Monitor file per actor
(``actor_<i>.monitor.csv``, columns ``r,l,t,is_success``), each when its last step is stored.

Faults. Ctrl-C (SIGINT) or an exception in the learner stops every actor before it propagates. An exception in
an actor ends the run with an ``ActorFailedError`` that names the actor and carries its traceback. An actor
process that disappears (SIGKILL, out of memory) also fails the run, naming it: it is not restarted, because its
open episodes cannot be completed and a replacement's steps would have to be spliced into its replay columns.
"""

from __future__ import annotations

import csv
import json
import os
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import MaybeCallback, TrainFrequencyUnit
from torch import nn

from sb3_rd2.common.actors.protocol import (
    ActingNetwork,
    ActorSpec,
    EnvFactory,
    ObservationNormalization,
    cpu_copy,
    env_spec_of,
    published_vector,
)
from sb3_rd2.common.exploration import actor_noise_scales, episode_horizon
from sb3_rd2.common.validation import check_int, check_non_negative

ACTOR_MODES = ("sync", "async")
ACTOR_BACKENDS = ("process", "ray")
#: gradient steps between two looks at the actors' queue
_TRAIN_BLOCK = 4
#: rows stored into the replay per call (then the callbacks run once per row)
_STORE_BLOCK = 32
#: seconds the learner waits for data when it may not train
_WAIT_S = 0.05

_ROW_KEYS = ("obs", "next_obs", "actions", "rewards", "dones", "timeouts")
_TIMEOUT_INFO = ({"TimeLimit.truncated": False}, {"TimeLimit.truncated": True})


class ActorFailedError(RuntimeError):
    """An actor raised or disappeared; the run was stopped."""


def check_actor_settings(
    actors: str,
    n_actors: int,
    actor_backend: str,
    actor_update_interval: int,
    replay_ratio_cap: float | None,
    replay_ratio_floor: float,
) -> None:
    """Raise a ``ValueError`` naming the first actor setting outside its allowed values."""
    if actors not in ACTOR_MODES:
        raise ValueError(f"actors must be one of {ACTOR_MODES}, got {actors!r}")
    check_int("n_actors", n_actors, meaning="actor processes")
    if actor_backend not in ACTOR_BACKENDS:
        raise ValueError(f"actor_backend must be one of {ACTOR_BACKENDS}, got {actor_backend!r}")
    check_int("actor_update_interval", actor_update_interval, meaning="learner updates between weight publications")
    check_non_negative("replay_ratio_floor", replay_ratio_floor)
    if replay_ratio_cap is not None:
        check_non_negative("replay_ratio_cap", replay_ratio_cap)
        if not replay_ratio_cap > 0 or replay_ratio_cap < replay_ratio_floor:
            raise ValueError(
                f"replay_ratio_cap must be > 0 and >= replay_ratio_floor ({replay_ratio_floor}), got {replay_ratio_cap!r}"
            )
    if actors == "async" and actor_backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError as error:
            raise ImportError('actor_backend="ray" needs Ray: pip install "sb3-rd2[ray]"') from error


class RowAssembler:
    """Per actor, the steps not stored yet; rows of one step of every actor as soon as each has one."""

    def __init__(self, n_actors: int) -> None:
        self.pending: list[deque[dict[str, Any]]] = [deque() for _ in range(n_actors)]
        self.offsets = [0] * n_actors  # steps of each actor's first pending chunk already taken
        #: rows handed out so far: the steps of each actor that have left its pending chunks
        self.rows_taken = 0

    def push(self, message: dict[str, Any]) -> None:
        self.pending[message["actor"]].append(message)

    def pop_rows(self) -> dict[str, np.ndarray] | None:
        """As many whole rows as every actor has steps for, keys as in the messages, envs of actor 0 first."""
        available = [
            sum(len(m["versions"]) for m in chunks) - offset for chunks, offset in zip(self.pending, self.offsets, strict=True)
        ]
        count = min(available)
        if count == 0:
            return None
        self.rows_taken += count
        parts: dict[str, list[np.ndarray]] = {
            key: [] for key in ("obs", "next_obs", "actions", "rewards", "dones", "timeouts")
        }
        versions = []
        for actor in range(len(self.pending)):
            taken = self._take(actor, count)
            for key, values in parts.items():
                values.append(np.concatenate([chunk[key] for chunk in taken], axis=0))
            versions.append(np.concatenate([chunk["versions"] for chunk in taken]))
        rows = {key: np.concatenate(values, axis=1) for key, values in parts.items()}
        rows["versions"] = np.stack(versions, axis=1)  # (count, n_actors)
        return rows

    def _take(self, actor: int, count: int) -> list[dict[str, np.ndarray]]:
        chunks, taken = self.pending[actor], []
        while count:
            chunk, offset = chunks[0], self.offsets[actor]
            size = len(chunk["versions"])
            n = min(count, size - offset)
            taken.append({key: value[offset : offset + n] for key, value in chunk.items() if isinstance(value, np.ndarray)})
            count -= n
            if offset + n == size:
                chunks.popleft()
                self.offsets[actor] = 0
            else:
                self.offsets[actor] = offset + n
        return taken


if TYPE_CHECKING:
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm as _Algorithm
else:
    _Algorithm = object


class AsyncActorsMixin(_Algorithm):
    """``actors="async"``: Ape-X actors that step while the learner trains. For OffPolicyAlgorithm subclasses.

    The algorithm provides :meth:`_acting_module` (the network its actors copy) and
    :meth:`_end_open_episodes` (what its replay does with the episodes running when actors restart).
    """

    # class defaults: models saved before these settings existed load in the synchronous mode
    actors: str = "sync"
    n_actors: int = 1
    actor_backend: str = "process"
    actor_update_interval: int = 100
    replay_ratio_cap: float | None = None
    replay_ratio_floor: float = 0.0
    #: the running actors during an asynchronous learn() (their processes or Ray handles); not saved
    actor_pool: Any = None
    #: what the callbacks of this learn() asked the actors to call on their envs (:meth:`call_on_actor_envs`)
    _actor_env_calls: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    #: where :meth:`record_actor_episodes` has the actors' episodes written, and whether to append; not saved
    _actor_monitor: tuple[Path, bool] | None = None
    # the algorithm's Ape-X exploration settings
    exploration_sigma: float
    exploration_alpha: float

    def _init_actors(
        self,
        actors: str,
        n_actors: int,
        actor_backend: str,
        actor_update_interval: int,
        replay_ratio_cap: float | None,
        replay_ratio_floor: float,
    ) -> None:
        check_actor_settings(actors, n_actors, actor_backend, actor_update_interval, replay_ratio_cap, replay_ratio_floor)
        self.actors = actors
        self.n_actors = n_actors
        self.actor_backend = actor_backend
        self.actor_update_interval = actor_update_interval
        self.replay_ratio_cap = replay_ratio_cap
        self.replay_ratio_floor = replay_ratio_floor
        if actors == "async":
            freq = self.train_freq
            in_episodes = isinstance(freq, tuple) and TrainFrequencyUnit(freq[1]) != TrainFrequencyUnit.STEP
            if replay_ratio_cap is None and (in_episodes or self.gradient_steps < 0):
                raise ValueError(
                    'actors="async" with train_freq in episodes or gradient_steps=-1 needs an explicit replay_ratio_cap'
                )
            if self.env is not None:
                env_spec_of(self.env)
            if not getattr(self, "_noise_from_settings", self.action_noise is None):
                raise ValueError(
                    'action_noise is not used with actors="async": each actor explores with its own scale, '
                    "set by exploration_sigma and exploration_alpha"
                )

    @contextmanager
    def _n_envs_as_replay_columns(self) -> Iterator[None]:
        """Within: ``n_envs`` is the replay's number of columns (SB3 builds the buffer with ``n_envs`` columns)."""
        n_envs = self.n_envs
        self.n_envs = self.replay_columns
        try:
            yield
        finally:
            self.n_envs = n_envs

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "actor_pool", "_actor_env_calls", "_actor_monitor"]

    def record_actor_episodes(self, folder: str | Path | None, append: bool = False) -> None:
        """Have the asynchronous learner write each actor's training episodes to ``folder``.

        One SB3 Monitor file per actor, ``actor_<i>.monitor.csv`` (``r,l,t,is_success``; ``t`` in seconds since
        the ``learn`` call started). An episode is written and flushed when its last step is stored in the replay,
        before that step's callbacks, so a checkpoint's count of the lines matches its step. Without it the
        actors' episodes reach only the logger's ``rollout/`` means.

        :param folder: the folder of the files (created), or ``None`` to write none
        :param append: append to existing files (a resumed run, whose files were cut back to its checkpoint)
            instead of starting them again
        :raises ValueError: for ``actors="sync"``, whose envs are the learner's own (wrap them in SB3's Monitor)
        """
        if folder is not None and self.actors != "async":
            raise ValueError(
                'record_actor_episodes is for actors="async"; with actors="sync" the envs are the learner\'s own: '
                "wrap them in SB3's Monitor"
            )
        self._actor_monitor = None if folder is None else (Path(folder), append)

    def call_on_actor_envs(self, method: str, *args: Any) -> None:
        """Have every asynchronous actor call ``method(*args)`` on each of its envs, once built.

        For callbacks: call it from ``_on_training_start``, before the actors start; each ``learn`` starts
        without such calls. With the lock-step actors, call the training env's ``env_method`` instead.

        :param method: the name of an env method
        :param args: its arguments (picklable)
        """
        self._actor_env_calls = (*self._actor_env_calls, (method, tuple(args)))

    def _observation_normalization(self) -> ObservationNormalization | None:
        return ObservationNormalization.of(self._vec_normalize_env)

    def _store_transition(self, replay_buffer: Any, *args: Any, **kwargs: Any) -> None:
        # SB3's storing path writes one step of the learner's own VecEnv; the asynchronous replay has a column
        # per env of every actor (demonstrations recorded this way would land in the wrong columns)
        if self.actors == "async":
            raise ValueError(
                'actors="async" stores the actors\' steps itself; storing steps through the algorithm '
                '(add_demonstrations, SB3\'s collect_rollouts) needs actors="sync"'
            )
        super()._store_transition(replay_buffer, *args, **kwargs)

    # ----------------------------------------------------------- the algorithm's part
    def _acting_module(self) -> tuple[nn.Module, bool]:
        """The network the actors act with, and whether it is recurrent."""
        raise NotImplementedError

    def _end_open_episodes(self) -> None:
        """End the replay's running episodes as truncations: the actors start new ones."""
        raise NotImplementedError

    # ------------------------------------------------------------------ settings
    @property
    def replay_columns(self) -> int:
        """Replay columns: one per env of every actor in the asynchronous mode, else the VecEnv's envs."""
        if self.actors != "async":
            return self.n_envs
        return self.n_actors * self.n_envs

    def effective_replay_ratio_cap(self) -> float:
        """Learner updates per env transition at most: ``replay_ratio_cap``, or the synchronous loop's ratio."""
        if self.replay_ratio_cap is not None:
            return self.replay_ratio_cap
        frequency = self.train_freq.frequency  # type: ignore[union-attr]  # a TrainFreq after set-up
        return self.gradient_steps / (frequency * self.n_envs)

    # ----------------------------------------------------------------- the loop
    def _actor_specs(self) -> list[ActorSpec]:
        module, recurrent = self._acting_module()
        env_factory = EnvFactory(env_spec_of(self.env), self.n_envs, self._actor_env_calls)
        scales = actor_noise_scales(self.n_actors, self.exploration_sigma, self.exploration_alpha)
        # from numpy's global generator, which the model's seed seeded (set_random_seed) and training advances: a
        # second learn(), with reset_num_timesteps=True too, sees other episodes, and a seeded run stays reproducible
        base_seed = int(np.random.randint(0, 2**31 - 2**20))  # noqa: NPY002 (the generator SB3 seeds)
        remaining_warmup = max(0, self.learning_starts - self.num_timesteps)
        random_steps = -(-remaining_warmup // self.replay_columns)
        space = self.action_space
        assert isinstance(space, spaces.Box)
        return [
            ActorSpec(
                index=index,
                make_envs=env_factory,
                network=ActingNetwork(cpu_copy(module), recurrent),
                version=self._n_updates,
                noise_scale=float(scales[index]),
                random_steps=random_steps,
                seed=(base_seed + 10_007 * (index + 1)) % (2**31),
                action_low=np.asarray(space.low, dtype=np.float32),
                action_high=np.asarray(space.high, dtype=np.float32),
                parent_pid=None,
                noise_color=float(getattr(self, "exploration_noise_color", 0.0)),
                noise_length=episode_horizon(self.env),
                normalization=self._observation_normalization(),
            )
            for index in range(self.n_actors)
        ]

    def _make_actor_pool(self, specs: list[ActorSpec], n_parameters: int) -> Any:
        if self.actor_backend == "ray":
            from sb3_rd2.common.actors.ray_backend import RayActorPool

            return RayActorPool(specs, n_parameters)
        from sb3_rd2.common.actors.local import ProcessActorPool

        for spec in specs:
            spec.parent_pid = os.getpid()
        return ProcessActorPool(specs, n_parameters)

    def _learn_async(
        self,
        total_timesteps: int,
        callback: MaybeCallback,
        log_interval: int,
        tb_log_name: str,
        reset_num_timesteps: bool,
        progress_bar: bool,
    ) -> Any:
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        self._actor_env_calls = ()
        callback.on_training_start(locals(), globals())
        self._end_open_episodes()
        specs = self._actor_specs()
        module, _ = self._acting_module()
        pool = self._make_actor_pool(specs, published_vector(module, self._observation_normalization()).size)
        state = _LoopState(self, callback, log_interval, total_timesteps, pool.acknowledge)
        self.actor_pool = pool
        try:
            pool.start()
            self._run_learner(pool, state, total_timesteps)
        except KeyboardInterrupt:
            print(f"Interrupted: stopping {len(specs)} actors", file=sys.stderr)
            raise
        finally:
            pool.close()
            state.close()
            self.actor_pool = None
        callback.on_training_end()
        return self

    def _run_learner(self, pool: Any, state: _LoopState, total_timesteps: int) -> None:
        module, _ = self._acting_module()
        cap = self.effective_replay_ratio_cap()
        published = self._n_updates
        while self.num_timesteps < total_timesteps and state.running:
            allowed = state.updates_allowed(cap)
            below_floor = self.replay_ratio_floor > 0 and allowed > 0 and state.ratio() < self.replay_ratio_floor
            if not below_floor:
                state.ingest(pool.receive(timeout=0.0 if allowed > 0 else _WAIT_S))
            raise_if_an_actor_is_gone(pool, state)
            if allowed > 0 and state.running:
                before = self._n_updates
                self.train(gradient_steps=min(allowed, _TRAIN_BLOCK), batch_size=self.batch_size)
                if self._n_updates == before:  # nothing to sample yet
                    state.ingest(pool.receive(timeout=_WAIT_S))
                if self._n_updates - published >= self.actor_update_interval:
                    published = self._n_updates
                    pool.publish(published, published_vector(module, self._observation_normalization()))
        state.record()


def raise_if_an_actor_is_gone(pool: Any, state: _LoopState) -> None:
    """Raise ``ActorFailedError`` for an actor that has exited or died."""
    dead = pool.dead_actor()
    if dead is None:
        return
    # an actor that raised sent its traceback just before it exited: read what is left first
    state.ingest(pool.receive(timeout=0.5))
    raise ActorFailedError(f"{dead}; the run is stopped (actors are not restarted)")


class _LoopState:
    """Bookkeeping of one asynchronous learn(): rows into the replay, callbacks, episodes, ratio, lag."""

    def __init__(
        self,
        model: Any,
        callback: BaseCallback,
        log_interval: int,
        total_timesteps: int,
        acknowledge: Callable[[int], None] = lambda rows: None,
    ) -> None:
        self.model, self.callback, self.log_interval = model, callback, log_interval
        self.acknowledge = acknowledge  # tells the actors how many rows the learner has taken (their back-pressure)
        self.total_timesteps = total_timesteps
        self.assembler = RowAssembler(model.n_actors)
        #: per actor, its finished episodes ``(return, length, success)`` whose last step is not stored yet
        self.ended: list[deque[tuple[float, int, float]]] = [deque() for _ in range(model.n_actors)]
        self.running = True
        self.columns = model.replay_columns
        self.calls_per_row, self.call_remainder = 0, 0
        self.steps_per_call = model.n_envs
        self.ratio_start_steps = max(model.learning_starts, model.num_timesteps)
        self.ratio_start_updates = model._n_updates
        self.lag_sum, self.lag_count, self.lag_max = 0.0, 0, 0
        self.start_time, self.start_updates = time.time(), model._n_updates
        self.monitor_files: list[IO[str]] = []
        if model._actor_monitor is not None:
            folder, append = model._actor_monitor
            self.monitor_files = open_actor_monitors(folder, append, model.n_actors, self.start_time, model.env)

    def close(self) -> None:
        for file in self.monitor_files:
            file.close()
        self.monitor_files = []

    def transitions(self) -> int:
        return self.model.num_timesteps - self.ratio_start_steps

    def updates(self) -> int:
        return self.model._n_updates - self.ratio_start_updates

    def ratio(self) -> float:
        return self.updates() / max(self.transitions(), 1)

    def updates_allowed(self, cap: float) -> int:
        if self.model.num_timesteps < self.model.learning_starts or self.transitions() <= 0:
            return 0
        return int(cap * self.transitions()) - self.updates()

    def ingest(self, messages: list[dict[str, Any]]) -> None:
        model = self.model
        for message in messages:
            if message["kind"] == "error":
                raise ActorFailedError(
                    f"actor {message['actor']} failed; the run is stopped. Its traceback:\n{message['error']}"
                )
            self.assembler.push(message)
            self.ended[message["actor"]].extend(
                zip(message["episode_returns"], message["episode_lengths"], message["episode_successes"], strict=True)
            )
        rows = self.assembler.pop_rows() if self.running else None
        if rows is None:
            return
        self.acknowledge(self.assembler.rows_taken)
        lags = model._n_updates - rows["versions"]
        self.lag_sum += float(lags.sum())
        self.lag_count += lags.size
        self.lag_max = max(self.lag_max, int(lags.max()))
        # no row past total_timesteps
        count = min(len(lags), -(-(self.total_timesteps - model.num_timesteps) // self.columns))
        vec_normalize = model._vec_normalize_env
        if vec_normalize is not None and vec_normalize.norm_obs and vec_normalize.training and count > 0:
            # the statistics VecNormalize would have gathered stepping these envs itself (the actors send raw
            # observations; they follow the statistics through the published weights)
            obs = rows["obs"][:count]
            vec_normalize.obs_rms.update(obs.reshape(-1, *obs.shape[2:]))
        if count > 0:
            self.callback.on_rollout_start()
        for start in range(0, count, _STORE_BLOCK):
            block = {key: value[start : min(start + _STORE_BLOCK, count)] for key, value in rows.items()}
            infos_by_row = self._store(block)
            for t, infos in enumerate(infos_by_row):
                model.num_timesteps += self.columns
                # before the callbacks, as a Monitor file holds the episode of the step its on_step sees
                self._episodes(block["dones"][t])
                self.call_remainder += self.columns
                self.callback.update_locals({"dones": block["dones"][t], "infos": infos})
                while self.call_remainder >= self.steps_per_call:
                    self.call_remainder -= self.steps_per_call
                    if not self.callback.on_step():
                        self.running = False
                if not self.running:
                    break
            if not self.running:
                break
        if count > 0 and self.running:  # SB3's collection returns without it when a callback stopped training
            self.callback.on_rollout_end()
        if model.num_timesteps >= self.total_timesteps:
            self.running = False
        model._update_current_progress_remaining(model.num_timesteps, model._total_timesteps)

    def _store(self, block: dict[str, np.ndarray]) -> list[list[dict[str, bool]]]:
        """Put rows into the replay (RD2's in one call); return each row's infos (the time-outs) for the callbacks."""
        buffer = self.model.replay_buffer
        infos_by_row = [[_TIMEOUT_INFO[int(flag)] for flag in row] for row in block["timeouts"]]
        keys = _ROW_KEYS[:5]
        if hasattr(buffer, "add_rows"):
            buffer.add_rows(*(block[key] for key in keys), block["timeouts"])
        else:
            for t, infos in enumerate(infos_by_row):
                buffer.add(*(block[key][t] for key in keys), infos)
        return infos_by_row

    def _episodes(self, dones: np.ndarray) -> None:
        """Count the episodes whose last step is in the stored row ``dones`` (a flag per replay column, the columns
        of actor 0 first): an actor's episodes past ``total_timesteps``, never stored, are not counted."""
        if not dones.any():
            return
        model = self.model
        per_actor = dones.reshape(model.n_actors, -1).sum(axis=1)
        count = int(per_actor.sum())
        now = time.time() - self.start_time
        for actor, n in enumerate(per_actor):
            monitor = self.monitor_files[actor] if self.monitor_files else None
            # every done has its Monitor record (the actors wrap each env); min() guards a run's bookkeeping anyway
            for _ in range(min(int(n), len(self.ended[actor]))):
                r, length, success = self.ended[actor].popleft()
                model.ep_info_buffer.extend([{"r": float(r), "l": int(length), "t": now}])
                if not np.isnan(success):
                    model.ep_success_buffer.append(bool(success))
                if monitor is not None:
                    flag = "" if np.isnan(success) else str(bool(success))
                    monitor.write(f"{round(float(r), 6)},{int(length)},{round(now, 6)},{flag}\n")
            if monitor is not None and n:
                monitor.flush()
        before = model._episode_num
        model._episode_num += count
        if self.log_interval and before // self.log_interval != model._episode_num // self.log_interval:
            self.record()
            model.dump_logs()

    def record(self) -> None:
        logger = self.model.logger
        if self.lag_count:
            logger.record("async/policy_lag_mean", self.lag_sum / self.lag_count)
            logger.record("async/policy_lag_max", self.lag_max)
        logger.record("async/replay_ratio", self.ratio())
        elapsed = max(time.time() - self.start_time, 1e-9)
        logger.record("async/updates_per_s", (self.model._n_updates - self.start_updates) / elapsed)
        self.lag_sum, self.lag_count, self.lag_max = 0.0, 0, 0


def open_actor_monitors(folder: Path, append: bool, n_actors: int, start_time: float, env: Any) -> list[IO[str]]:
    """One SB3 Monitor file per actor in ``folder``, opened for writing rows (the header written unless a file
    is appended to)."""
    folder.mkdir(parents=True, exist_ok=True)
    env_id = env_spec_of(env).id
    files: list[IO[str]] = []
    for index in range(n_actors):
        path = folder / f"actor_{index}.monitor.csv"
        keep = append and path.exists() and path.stat().st_size > 0
        file = path.open("a" if keep else "w", newline="")
        if not keep:
            file.write("#" + json.dumps({"t_start": start_time, "env_id": env_id}) + "\n")
            csv.writer(file).writerow(["r", "l", "t", "is_success"])
            file.flush()
        files.append(file)
    return files
