"""End to end: ``rd2 pbt`` with two worker processes, one SIGKILLed mid-segment; the population still finishes."""

from __future__ import annotations

import itertools
import json
import os
import pathlib
import signal
import subprocess
import sys
import time
import uuid

import numpy as np
import optuna
import pytest
from optuna.trial import FrozenTrial, TrialState
from stable_baselines3 import DDPG

from sb3_rd2.common.checkpoint import load_checkpoint
from sb3_rd2.pbt.storage import open_storage

POSTGRES_URL = os.environ.get("RD2_TEST_POSTGRES_URL")
POPULATION, GENERATIONS, SEGMENT = 4, 3, 100  # 12 segments of 100 Pendulum steps
TINY_DDPG = {"learning_starts": 50, "buffer_size": 2000, "policy_kwargs": {"net_arch": [16, 16]}}


def pbt_command(url: str, study: str, checkpoint_dir: pathlib.Path) -> list[str]:
    return [
        sys.executable, "-m", "sb3_rd2.cli", "pbt", "--algo", "ddpg", "--env", "Pendulum-v1",
        "--population", str(POPULATION), "--workers", "2", "--storage", url, "--study", study,
        "--checkpoint-dir", str(checkpoint_dir), "--ready-every", "2", "--iteration-steps", str(SEGMENT // 2),
        "--budget", str(GENERATIONS * SEGMENT), "--eval-episodes", "1", "--heartbeat-interval", "1",
        "--grace-period", "8", "--algo-kwargs", json.dumps(TINY_DDPG),
    ]  # fmt: skip
    # grace 8 s: a loaded machine (the suite's two workers beside a training run) once held a healthy worker's
    # heartbeat thread past 3 s, and its retried segment was failed as lost


def kill_a_worker_mid_segment(
    study: optuna.Study, coordinator: subprocess.Popen, recheck: optuna.Study, timeout: float = 120
) -> int:
    """Wait until two segments completed and another is training, then SIGKILL its worker; return the trial.

    The worker is stopped (SIGSTOP) first and the trial read again: a segment that finished between the first read
    and the signal would otherwise be counted as killed mid-segment. A stopped worker cannot finish it. That read
    goes through ``recheck``, which gives up on a lock within half a second: a worker stopped inside an SQLite write
    holds the lock until it runs again (the storage's own 60 s wait then failed the test, and outlasted the grace
    period of the stopped worker's heartbeat).
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and coordinator.poll() is None:
        trials = study.get_trials()
        done = sum(trial.state == TrialState.COMPLETE for trial in trials)
        running = [trial for trial in trials if trial.state == TrialState.RUNNING and "worker" in trial.user_attrs]
        if done >= 2 and running:
            victim = running[0]
            pid = int(victim.user_attrs["worker"].rsplit(":", 1)[1])
            os.kill(pid, signal.SIGSTOP)
            try:
                still_running = recheck.get_trials()[victim.number].state == TrialState.RUNNING
            except optuna.exceptions.StorageInternalError:  # stopped inside a write: let it go on, try again
                still_running = False
            if still_running:
                os.kill(pid, signal.SIGKILL)
                return victim.number
            os.kill(pid, signal.SIGCONT)  # it finished in between (or held the lock): let it go on and pick another
        time.sleep(0.05)
    raise AssertionError("no segment was running to kill")


def check_lineage(trials: list[FrozenTrial]) -> None:
    by_number = {trial.number: trial for trial in trials}
    complete = [trial for trial in trials if trial.state == TrialState.COMPLETE]
    budget = GENERATIONS * SEGMENT
    for member in range(POPULATION):
        mine = sorted((t for t in complete if t.user_attrs["member"] == member), key=lambda t: t.user_attrs["generation"])
        assert [t.user_attrs["generation"] for t in mine] == list(range(len(mine)))  # every generation, once
        # trained until its model has the budget (a copy of a lagging member takes over its steps)
        assert mine[-1].user_attrs["member_steps_end"] == budget
        assert all(t.user_attrs["member_steps_end"] < budget for t in mine[:-1])
        # the checkpoints of the last two segments are kept, the others deleted
        for index, trial in enumerate(mine):
            assert pathlib.Path(trial.user_attrs["checkpoint"]).is_file() == (index >= len(mine) - 2)
    for trial in complete:
        attrs = trial.user_attrs
        # the member's steps are its model's steps
        assert attrs["member_steps_start"] == attrs["num_timesteps_start"]
        assert attrs["member_steps_end"] == attrs["num_timesteps"] == attrs["num_timesteps_start"] + SEGMENT
        if attrs["generation"] == 0:
            assert attrs["parent_trial"] is None and attrs["num_timesteps_start"] == 0
            continue
        parent = by_number[attrs["parent_trial"]]
        assert parent.state == TrialState.COMPLETE
        assert attrs["load_model"] == parent.user_attrs["checkpoint"]
        assert attrs["num_timesteps_start"] == parent.user_attrs["num_timesteps"]
        own_previous = next(
            t
            for t in complete
            if t.user_attrs["member"] == attrs["member"] and t.user_attrs["generation"] == attrs["generation"] - 1
        )
        assert attrs["load_replay_buffer"] == own_previous.user_attrs["replay_buffer"]  # own experience kept
        if attrs["exploited_from"] is None:
            assert parent.number == own_previous.number and trial.params == parent.params
        else:
            assert parent.user_attrs["member"] == attrs["exploited_from"] != attrs["member"]
            assert parent.datetime_complete <= trial.datetime_start


def check_no_member_trained_twice_at_once(trials: list[FrozenTrial]) -> None:
    for member in range(POPULATION):
        spans = sorted(
            (trial.datetime_start, trial.datetime_complete)
            for trial in trials
            if trial.user_attrs.get("member") == member
            and trial.datetime_start is not None
            and "duplicate_of" not in trial.user_attrs  # a second copy of a segment, leased and dropped untrained
        )
        for (_, end), (start, _) in itertools.pairwise(spans):
            assert end <= start


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "backend",
    [
        "sqlite",
        pytest.param(
            "postgres",
            marks=[
                pytest.mark.postgres,
                pytest.mark.skipif(POSTGRES_URL is None, reason="RD2_TEST_POSTGRES_URL is not set (no PostgreSQL server)"),
            ],
        ),
    ],
)
def test_pbt_survives_a_killed_worker(backend: str, tmp_path: pathlib.Path) -> None:
    url = f"sqlite:///{tmp_path / 'pbt.db'}" if backend == "sqlite" else str(POSTGRES_URL)
    name = f"e2e-{uuid.uuid4().hex[:8]}"
    checkpoint_dir = tmp_path / "ck"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    coordinator = subprocess.Popen(
        pbt_command(url, name, checkpoint_dir),
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        study = None
        while study is None and time.monotonic() < deadline and coordinator.poll() is None:
            try:
                study = optuna.load_study(study_name=name, storage=open_storage(url))
            except (KeyError, ValueError):
                time.sleep(0.2)
        assert study is not None, (
            f"the study was never created: {coordinator.communicate()[0] if coordinator.poll() is not None else ''}"
        )
        recheck = study
        if backend == "sqlite":
            short_wait = optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 0.5}})
            recheck = optuna.load_study(study_name=name, storage=short_wait)
        killed = kill_a_worker_mid_segment(study, coordinator, recheck)
        output, _ = coordinator.communicate(timeout=240)
    finally:
        if coordinator.poll() is None:
            coordinator.kill()
    assert coordinator.returncode == 0, output
    # The coordinator saw the kill and started a replacement worker.
    assert "worker exit codes [-9, 0, 0], 1 restarted" in output, output

    trials = study.get_trials()
    assert trials[killed].state == TrialState.FAIL
    retries = [trial for trial in trials if trial.system_attrs.get("failed_trial") == killed]
    assert len(retries) == 1 and retries[0].state == TrialState.COMPLETE
    assert retries[0].user_attrs["member"] == trials[killed].user_attrs["member"]
    assert retries[0].params == trials[killed].params or not trials[killed].params
    # Every member trains to the budget, each generation once (check_lineage); a member that copied one ahead of
    # it takes over that member's steps and needs fewer than GENERATIONS segments, so the count is bounded.
    assert POPULATION <= sum(trial.state == TrialState.COMPLETE for trial in trials) <= POPULATION * GENERATIONS
    check_lineage(trials)
    check_no_member_trained_twice_at_once(trials)
    # Progress: one line per completed segment, the last ones included (they finish after the last periodic report).
    progress = [line for line in output.splitlines() if line.startswith("rd2 pbt: member ")]
    complete = [trial for trial in trials if trial.state == TrialState.COMPLETE]
    assert len(progress) == len(complete), output
    assert sum(f"at {GENERATIONS * SEGMENT} / {GENERATIONS * SEGMENT} steps" in line for line in progress) == POPULATION

    lineage = json.loads((checkpoint_dir / "best_lineage.json").read_text())
    segments = lineage["segments"]
    # The weights' history: it starts from scratch and may skip members' generations (a copy of a lagging member).
    assert segments[0]["generation"] == 0 and segments[0]["num_timesteps_start"] == 0
    assert segments[-1]["member"] == lineage["best_member"] and segments[-1]["num_timesteps_end"] == GENERATIONS * SEGMENT
    for before, after in itertools.pairwise(segments):
        assert after["num_timesteps_start"] == before["num_timesteps_end"]
    model = load_checkpoint(DDPG, checkpoint_dir / "best_model.zip")
    action, _ = model.predict(np.zeros(3, dtype=np.float32), deterministic=True)
    assert action.shape == (1,) and np.all(np.abs(action) <= 2.0)
    for plot in ("scores.png", "hyperparameters.png"):
        assert (checkpoint_dir / plot).stat().st_size > 10_000

    # Running the same command on the finished study resumes it: nothing left to train, outputs rewritten.
    again = subprocess.run(pbt_command(url, name, checkpoint_dir), cwd=tmp_path, env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert "resuming study" in again.stdout
    assert len(study.get_trials()) == len(trials)
