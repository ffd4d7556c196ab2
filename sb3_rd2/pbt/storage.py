"""The Optuna storage as PBT's shared state: opening it, leasing a segment to one worker, heartbeats.

Any SQLAlchemy URL works (SQLite for one machine, PostgreSQL for several); the study is a plain Optuna study, so
``optuna-dashboard <url>`` shows the population while it trains.
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import pathlib
import threading
import time
import warnings
from collections.abc import Iterator
from typing import Any

import optuna
from optuna.storages import RDBStorage
from optuna.trial import TrialState

try:  # Optuna >= 4.9 names the retry callback after what triggers it
    from optuna.storages import RetryHeartbeatStaleTrialCallback as _RetryCallback

    _CALLBACK_ARGUMENT = "heartbeat_stale_trial_callback"
except ImportError:  # pragma: no cover - older Optuna
    from optuna.storages import RetryFailedTrialCallback as _RetryCallback

    _CALLBACK_ARGUMENT = "failed_trial_callback"


#: What a lost race to create the tables of a new database looks like (SQLite, PostgreSQL).
_CREATION_RACE = ("already exists", "UNIQUE constraint failed", "duplicate key", "database is locked")


def _engine_kwargs(url: str) -> dict[str, Any]:
    if url.startswith("sqlite"):
        # Several workers and their heartbeat threads write to one file: wait for the lock instead of failing.
        return {"connect_args": {"timeout": 60}}
    if url.startswith("postgresql"):
        return {"pool_pre_ping": True, "connect_args": {"connect_timeout": 10}}
    return {"pool_pre_ping": True}


def _with_installed_driver(url: str) -> str:
    # SQLAlchemy 2.1 maps a bare ``postgresql://`` to psycopg 3; the ``postgres`` extra installs psycopg2.
    import importlib.util

    prefix = "postgresql://"
    if url.startswith(prefix) and importlib.util.find_spec("psycopg") is None and importlib.util.find_spec("psycopg2"):
        return "postgresql+psycopg2://" + url[len(prefix) :]
    return url


def _make_sqlite_directory(url: str) -> None:
    # SQLite creates the file but not its folder; ``sqlite:///runs/pbt.db`` should just work.
    prefix = "sqlite:///"
    if url.startswith(prefix) and url != prefix and ":memory:" not in url:
        pathlib.Path(url[len(prefix) :]).parent.mkdir(parents=True, exist_ok=True)


def open_storage(
    url: str, heartbeat_interval: int | None = None, grace_period: int | None = None, max_retry: int | None = None
) -> RDBStorage:
    """Open (and create the tables of) an RDB storage, with heartbeats and re-queueing of lost segments.

    :param url: SQLAlchemy URL, e.g. ``sqlite:///runs/pbt.db`` or ``postgresql://user:pw@host/db``
    :param heartbeat_interval: seconds between heartbeats; ``None`` disables failure detection
    :param grace_period: seconds without heartbeat before a running segment is failed (default 2 intervals)
    :param max_retry: re-queue a failed segment at most this often
    :raises ValueError: when the storage cannot be reached or created
    """
    if not isinstance(url, str) or "://" not in url:
        raise ValueError(f"storage must be a database URL such as sqlite:///runs/pbt.db, got {url!r}")
    heartbeat_kwargs: dict[str, Any] = {}
    if heartbeat_interval is not None:
        heartbeat_kwargs = {"heartbeat_interval": heartbeat_interval, "grace_period": grace_period}
    for attempt in range(3):
        try:
            _make_sqlite_directory(url)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                if heartbeat_interval is not None:
                    heartbeat_kwargs[_CALLBACK_ARGUMENT] = _RetryCallback(max_retry=max_retry)
                return RDBStorage(_with_installed_driver(url), engine_kwargs=_engine_kwargs(url), **heartbeat_kwargs)
        except Exception as error:  # SQLAlchemy, driver and OS errors all mean the same here
            # Two processes creating the tables of a new database at once: the loser's CREATE or INSERT fails.
            if any(text in str(error) for text in _CREATION_RACE) and attempt < 2:
                time.sleep(0.5)
                continue
            raise ValueError(f"cannot open the storage {url!r}: {type(error).__name__}: {error}") from error
    raise AssertionError("unreachable")


def claim(storage: RDBStorage, trial_id: int) -> bool:
    """Move a WAITING trial to RUNNING if nobody else did: the lease that keeps two workers off one member.

    ``RDBStorage.set_trial_state_values`` reads the state and then writes it, which SQLite does not isolate;
    a single conditional UPDATE is atomic on every database, and exactly one caller sees one changed row. The
    first heartbeat is written in the same transaction: a RUNNING trial without any heartbeat would never be
    detected as stale if the worker died right after leasing it.
    """
    from optuna.storages._rdb import models
    from sqlalchemy import insert, update

    trials = models.TrialModel.__table__
    now = datetime.datetime.now()  # Optuna's local naive time, as its datetime_complete
    lease = (
        update(trials)
        .where(trials.c.trial_id == trial_id, trials.c.state == TrialState.WAITING)
        .values(state=TrialState.RUNNING, datetime_start=now)
    )
    with storage.engine.begin() as connection:
        if connection.execute(lease).rowcount != 1:
            return False
        if storage.get_heartbeat_interval() is not None:
            connection.execute(insert(models.TrialHeartbeatModel.__table__).values(trial_id=trial_id))
    return True


def fail_stale_trials(study: optuna.Study) -> list[int]:
    """Fail the RUNNING trials whose worker stopped beating and run the retry callback once for each.

    ``optuna.storages.fail_stale_trials`` fails a trial through ``set_trial_state_values``, whose read-then-write
    SQLite does not isolate: two processes checking at once (two workers, or a worker and ``rd2 pbt``'s repair)
    could both fail the same trial and queue two retries of it. As in :func:`claim`, one conditional UPDATE per
    trial decides: only the caller that changed the row queues the retry.

    :return: the ids of the trials this call failed
    """
    from optuna.storages._rdb import models
    from sqlalchemy import update

    storage = study._storage
    backend = getattr(storage, "_backend", storage)  # load_study wraps an RDBStorage in a cache
    if not isinstance(backend, RDBStorage) or backend.get_heartbeat_interval() is None:
        return []
    trials = models.TrialModel.__table__
    failed = []
    for trial_id in backend._get_stale_trial_ids(study._study_id):
        fail = (
            update(trials)
            .where(trials.c.trial_id == trial_id, trials.c.state == TrialState.RUNNING)
            .values(state=TrialState.FAIL, datetime_complete=datetime.datetime.now())  # Optuna's local naive time
        )
        with backend.engine.begin() as connection:
            if connection.execute(fail).rowcount == 1:
                failed.append(trial_id)
    get_retry = getattr(backend, "get_heartbeat_stale_trial_callback", None) or backend.get_failed_trial_callback
    retry = get_retry()  # the first name is Optuna >= 4.9's
    if retry is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            for trial_id in failed:
                retry(study, copy.deepcopy(storage.get_trial(trial_id)))
    return failed


@contextlib.contextmanager
def heartbeat(storage: RDBStorage, trial_id: int) -> Iterator[None]:
    """Record a heartbeat for ``trial_id`` every interval while the block runs (a daemon thread)."""
    interval = storage.get_heartbeat_interval()
    if interval is None:
        yield
        return
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(interval):
            with contextlib.suppress(Exception):  # a missed beat is retried; the grace period covers a few
                storage.record_heartbeat(trial_id)

    thread = threading.Thread(target=beat, name=f"pbt-heartbeat-{trial_id}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def load_study(storage: RDBStorage, study_name: str) -> optuna.Study:
    """Load an existing study, with a clear error when there is none of that name."""
    try:
        return optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        names = [summary.study_name for summary in optuna.get_all_study_summaries(storage)]
        raise ValueError(f"no study {study_name!r} in the storage; studies there: {names or 'none'}") from None
