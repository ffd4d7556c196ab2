"""PBT's storage: exactly one worker leases a queued segment; bad storage input fails before any training."""

from __future__ import annotations

import json
import multiprocessing
import os
import pathlib
import uuid

import optuna
import pytest
from optuna.trial import TrialState

from sb3_rd2.cli import main
from sb3_rd2.pbt.storage import claim, open_storage

POSTGRES_URL = os.environ.get("RD2_TEST_POSTGRES_URL")
BACKENDS = [
    "sqlite",
    pytest.param(
        "postgres",
        marks=[
            pytest.mark.postgres,
            pytest.mark.skipif(POSTGRES_URL is None, reason="RD2_TEST_POSTGRES_URL is not set (no PostgreSQL server)"),
        ],
    ),
]


def storage_url(backend: str, tmp_path: pathlib.Path) -> str:
    return f"sqlite:///{tmp_path / 'pbt.db'}" if backend == "sqlite" else str(POSTGRES_URL)


def _race(url: str, trial_ids: list[int], barrier, results) -> None:
    storage = open_storage(url)
    won = []
    barrier.wait()
    for trial_id in trial_ids:
        if claim(storage, trial_id):
            won.append(trial_id)
    results.put(won)


@pytest.mark.parametrize("backend", BACKENDS)
def test_exactly_one_process_leases_each_segment(backend: str, tmp_path: pathlib.Path) -> None:
    url = storage_url(backend, tmp_path)
    study = optuna.create_study(study_name=f"race-{uuid.uuid4().hex}", storage=open_storage(url))
    for value in range(6):
        study.enqueue_trial({"x": value})
    trial_ids = [trial._trial_id for trial in study.get_trials()]
    context = multiprocessing.get_context("fork")
    barrier, results = context.Barrier(4), context.Queue()
    processes = [context.Process(target=_race, args=(url, trial_ids, barrier, results)) for _ in range(4)]
    for process in processes:
        process.start()
    won = [trial_id for _ in processes for trial_id in results.get(timeout=60)]
    for process in processes:
        process.join(timeout=60)
    assert sorted(won) == sorted(trial_ids)  # every segment leased once, none twice
    assert all(trial.state == TrialState.RUNNING for trial in study.get_trials())
    assert not claim(open_storage(url), trial_ids[0])  # a running segment cannot be leased again


def _pbt(tmp_path: pathlib.Path, *extra: str, storage: str | None = None) -> list[str]:
    return [
        "pbt",
        "--algo",
        "ddpg",
        "--env",
        "Pendulum-v1",
        "--storage",
        storage or f"sqlite:///{tmp_path / 'pbt.db'}",
        "--checkpoint-dir",
        str(tmp_path / "ck"),
        "--budget",
        "200",
        "--workers",
        "0",
        *extra,
    ]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--population", "1"], "population must be an integer >= 2"),
        (["--quantile", "0"], r"quantile must be in \(0, 0.5\]"),
        (["--quantile", "0.75"], r"quantile must be in \(0, 0.5\]"),
        (["--env", "NoSuchEnv-v9"], "unknown env id 'NoSuchEnv-v9'"),
        (["--space", "ddpg", "--algo", "ppo_lstm"], "RecurrentPPO does not accept"),
        (["--algo-kwargs", '{"tau": 0.1}'], "fix tau, which the space 'ddpg' mutates"),
    ],
)
def test_bad_input_fails_before_training(extra, message, tmp_path: pathlib.Path, capsys) -> None:
    assert main(_pbt(tmp_path, *extra)) == 2
    error = capsys.readouterr().err
    assert error.startswith("rd2 pbt: error:")
    assert __import__("re").search(message, error), error
    assert not list((tmp_path / "ck").glob("member_*"))


def test_unreachable_storage(tmp_path: pathlib.Path, capsys) -> None:
    assert main(_pbt(tmp_path, storage="postgresql://rd2:rd2@127.0.0.1:1/nothing")) == 2
    assert "cannot open the storage 'postgresql://rd2:rd2@127.0.0.1:1/nothing'" in capsys.readouterr().err
    assert main(_pbt(tmp_path, storage="not-a-url")) == 2
    assert "storage must be a database URL" in capsys.readouterr().err


def test_unwritable_checkpoint_dir(tmp_path: pathlib.Path, capsys) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    args = _pbt(tmp_path)
    args[args.index("--checkpoint-dir") + 1] = str(blocker / "ck")
    assert main(args) == 2
    assert f"checkpoint directory '{blocker / 'ck'}' is not writable" in capsys.readouterr().err


def test_existing_study_with_other_configuration(tmp_path: pathlib.Path, capsys) -> None:
    # --workers 0 creates the population without training; the unfinished study then reports exit code 1.
    assert main(_pbt(tmp_path, "--study", "s", "--population", "3")) == 1
    study = optuna.load_study(study_name="s", storage=f"sqlite:///{tmp_path / 'pbt.db'}")
    assert [trial.state for trial in study.get_trials()] == [TrialState.WAITING] * 3
    assert json.loads(json.dumps(study.user_attrs["pbt_config"]))["population"] == 3
    capsys.readouterr()
    assert main(_pbt(tmp_path, "--study", "s", "--population", "4")) == 2
    assert "exists with another configuration (population: stored 3, given 4)" in capsys.readouterr().err
    assert main(["pbt", "worker", "--storage", f"sqlite:///{tmp_path / 'pbt.db'}", "--study", "other"]) == 2
    assert "no study 'other'" in capsys.readouterr().err


def test_a_study_resumes_with_its_config_from_another_checkout(tmp_path: pathlib.Path, capsys) -> None:
    """The same hyperparameter file at another path (a moved or second clone) resumes the study from there; a file
    with other contents is another configuration."""
    first, second = tmp_path / "clone_a" / "ddpg.yml", tmp_path / "clone_b" / "ddpg.yml"
    for path in (first, second):
        path.parent.mkdir()
        path.write_text("Pendulum-v1:\n  policy: MlpPolicy\n  learning_starts: 50\n")
    assert main(_pbt(tmp_path, "--study", "s", "--config", str(first))) == 1  # created, not trained (--workers 0)
    capsys.readouterr()
    assert main(_pbt(tmp_path, "--study", "s", "--config", str(second))) == 1
    study = optuna.load_study(study_name="s", storage=f"sqlite:///{tmp_path / 'pbt.db'}")
    assert study.user_attrs["pbt_config"]["config"] == str(second.resolve())
    first.write_text("Pendulum-v1:\n  policy: MlpPolicy\n  learning_starts: 60\n")
    assert main(_pbt(tmp_path, "--study", "s", "--config", str(first))) == 2
    assert "exists with another configuration (config: stored" in capsys.readouterr().err


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_lease_without_a_live_worker_is_requeued(backend: str, tmp_path: pathlib.Path) -> None:
    """A worker that dies right after leasing (no beat of its own) still loses its segment to the retry."""
    import time

    from sb3_rd2.pbt.storage import fail_stale_trials

    url = storage_url(backend, tmp_path)
    storage = open_storage(url, heartbeat_interval=1, grace_period=2, max_retry=1)
    study = optuna.create_study(study_name=f"stale-{uuid.uuid4().hex}", storage=storage)
    study.enqueue_trial({"x": 1.0}, user_attrs={"member": 3, "generation": 2})
    trial_id = study.get_trials()[0]._trial_id
    assert claim(storage, trial_id)
    fail_stale_trials(study)
    assert [trial.state for trial in study.get_trials()] == [TrialState.RUNNING]  # still inside the grace period
    time.sleep(3.5)
    fail_stale_trials(study)
    failed, retry = study.get_trials()
    assert failed.state == TrialState.FAIL and retry.state == TrialState.WAITING
    assert retry.user_attrs == {"member": 3, "generation": 2}
    assert retry.system_attrs["failed_trial"] == failed.number


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_stale_trial_checked_by_several_processes_at_once_is_retried_once(backend: str, tmp_path: pathlib.Path) -> None:
    """Workers and the supervisor all look for stale trials; however many look at once, one retry is queued."""
    import threading
    import time

    from sb3_rd2.pbt.storage import fail_stale_trials

    url = storage_url(backend, tmp_path)
    name = f"stale-{uuid.uuid4().hex}"
    storage = open_storage(url, heartbeat_interval=1, grace_period=2, max_retry=3)
    study = optuna.create_study(study_name=name, storage=storage)
    study.enqueue_trial({"x": 1.0}, user_attrs={"member": 0, "generation": 0})
    assert claim(storage, study.get_trials()[0]._trial_id)
    time.sleep(3.5)  # past the grace period: the trial is stale
    checkers = [
        optuna.load_study(study_name=name, storage=open_storage(url, heartbeat_interval=1, grace_period=2, max_retry=3))
        for _ in range(4)
    ]
    start, failed = threading.Barrier(len(checkers)), []

    def check(checker: optuna.Study) -> None:
        start.wait()
        failed.extend(fail_stale_trials(checker))

    threads = [threading.Thread(target=check, args=(checker,)) for checker in checkers]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    trials = study.get_trials()
    assert len(failed) == 1
    assert [trial.state for trial in trials] == [TrialState.FAIL, TrialState.WAITING]
    assert trials[1].system_attrs["failed_trial"] == trials[0].number


def test_only_a_continuous_stall_stops_a_worker() -> None:
    # Between one worker's tell and its enqueue the queue is briefly empty; such gaps must not add up.
    from sb3_rd2.pbt.worker import StallClock

    clock = StallClock(grace=10.0)
    for start in (0.0, 20.0, 40.0):
        assert not clock.stalled(True, start)
        assert not clock.stalled(True, start + 5.0)
        assert not clock.stalled(False, start + 6.0)
    assert not clock.stalled(True, 100.0)
    assert not clock.stalled(True, 110.0)
    assert clock.stalled(True, 110.5)


def test_repair_leaves_a_just_finished_member_to_its_live_worker(tmp_path: pathlib.Path, monkeypatch) -> None:
    # A worker killed between telling a segment and queueing the next leaves its member with nothing queued; the
    # supervisor repairs that, but must not race a live worker that is about to queue the next segment itself.
    from sb3_rd2.pbt import coordinator
    from sb3_rd2.pbt.population import PBTConfig

    queued: list[int] = []
    monkeypatch.setattr(coordinator, "queue_next_segment", lambda study, config, done: queued.append(done.number))
    config = PBTConfig(algo="ddpg", env_id="Pendulum-v1", population=2, budget=200, checkpoint_dir=str(tmp_path))
    storage = open_storage(f"sqlite:///{tmp_path / 'pbt.db'}")
    study = optuna.create_study(storage=storage, direction="maximize")
    coordinator.create_population(study, config)
    first = next(t for t in study.get_trials() if t.user_attrs["member"] == 0)
    assert claim(storage, first._trial_id)
    storage.set_trial_user_attr(first._trial_id, "member_steps_end", 100)
    study.tell(first.number, 1.0)  # member 0 finished generation 0; its worker died before queueing generation 1

    assert coordinator.repair(study, config, settle_seconds=60.0) == []  # too recent: its worker may be queueing
    assert queued == []
    assert coordinator.repair(study, config, settle_seconds=0.0) == [0]  # member 1 still has its first segment
    assert queued == [first.number]


def test_a_segment_queued_twice_is_trained_once(tmp_path: pathlib.Path, monkeypatch) -> None:
    # The supervisor's repair and a slow live worker can both queue a member's next segment; the worker that
    # leases the second copy marks it and trains nothing.
    from sb3_rd2.pbt import coordinator, worker
    from sb3_rd2.pbt.population import PBTConfig

    trained: list[int] = []

    def fake_segment(study, storage, config, trial_id, verbose=1):  # 100 steps, then queue the next segment
        trial = storage.get_trial(trial_id)
        trained.append(trial.number)
        attrs = trial.user_attrs
        end = attrs["member_steps_start"] + 100
        storage.set_trial_user_attr(trial_id, "member_steps_end", end)
        study.tell(trial.number, 1.0)
        if end < config.budget:
            following = {"member": attrs["member"], "generation": attrs["generation"] + 1, "member_steps_start": end}
            study.enqueue_trial({}, user_attrs=following)

    monkeypatch.setattr(worker, "run_segment", fake_segment)
    url = f"sqlite:///{tmp_path / 'pbt.db'}"
    config = PBTConfig(algo="ddpg", env_id="Pendulum-v1", population=2, budget=200, checkpoint_dir=str(tmp_path))
    study = optuna.create_study(storage=open_storage(url), study_name="twice", direction="maximize")
    coordinator.create_population(study, config)
    copy = next(t for t in study.get_trials() if t.user_attrs["member"] == 1)
    study.enqueue_trial(copy.params, user_attrs=copy.user_attrs, skip_if_exists=False)

    worker.run_worker(url, "twice", poll_interval=0.01, verbose=0)
    trials = study.get_trials()
    assert trained == [0, 1, 3, 4]  # both generations of both members, the copy (trial 2) not
    assert trials[2].state == TrialState.FAIL and trials[2].user_attrs["duplicate_of"] == 1
