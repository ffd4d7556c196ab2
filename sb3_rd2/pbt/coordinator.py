"""``rd2 pbt``: check the input, create (or resume) the population's study, run workers, write the outputs."""

from __future__ import annotations

import dataclasses
import datetime
import math
import os
import pathlib
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from sb3_rd2.algorithms import get_algorithm
from sb3_rd2.pbt.population import (
    CONFIG_ATTR,
    PBTConfig,
    all_members_done,
    completed,
    first_segment_attrs,
    is_member_done,
    latest_per_member,
)
from sb3_rd2.pbt.space import PBT_KEYS, SPACE_DEFAULTS, get_space, sample
from sb3_rd2.pbt.storage import fail_stale_trials, open_storage
from sb3_rd2.pbt.worker import member_spec, open_population, queue_next_segment, stall_seconds
from sb3_rd2.training import constructor_parameters


def check_checkpoint_dir(path: str | os.PathLike) -> pathlib.Path:
    """Create the directory if needed and prove it is writable.

    :raises ValueError: naming the directory when it cannot be created or written
    """
    directory = pathlib.Path(path).resolve()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".write-test-"):
            pass
    except OSError as error:
        raise ValueError(f"checkpoint directory {str(directory)!r} is not writable: {error}") from error
    return directory


def check_config(config: PBTConfig) -> None:
    """Fail before any training on an unknown algorithm, env id, a zoo entry ``rd2 train`` would reject, or a space
    the algorithm does not accept."""
    algo_class = get_algorithm(config.algo)
    accepted = constructor_parameters(algo_class)
    mutable = set(get_space(config.space_name)) - PBT_KEYS
    unknown = sorted((mutable | set(config.algo_kwargs)) - accepted)
    if unknown:
        raise ValueError(
            f"{algo_class.__name__} does not accept {', '.join(unknown)} (from the space {config.space_name!r} or "
            f"algo_kwargs); it accepts {', '.join(sorted(accepted))}"
        )
    unknown_defaults = sorted(set(SPACE_DEFAULTS.get(config.space_name, {})) - accepted)
    if unknown_defaults:
        raise ValueError(
            f"the space {config.space_name!r} sets {', '.join(unknown_defaults)}, which {algo_class.__name__} lacks"
        )
    fixed_and_mutable = sorted(mutable & set(config.algo_kwargs))
    if fixed_and_mutable:
        raise ValueError(f"algo_kwargs fix {', '.join(fixed_and_mutable)}, which the space {config.space_name!r} mutates")
    member_spec(config, sample(get_space(config.space_name), np.random.default_rng(0)))  # the entry, as rd2 train checks it


def create_population(study: optuna.Study, config: PBTConfig) -> None:
    """Store the configuration and queue generation 0 of every member, hyperparameters drawn from the space."""
    study.set_user_attr(CONFIG_ATTR, config.to_dict())
    space = get_space(config.space_name)
    for member in range(config.population):
        params = sample(space, np.random.default_rng([config.seed, member]))
        study.enqueue_trial(params, user_attrs=first_segment_attrs(member))


def repair(study: optuna.Study, config: PBTConfig, settle_seconds: float = 0.0) -> list[int]:
    """Queue a segment for every unfinished member that has none queued or running.

    That happens when a worker died between finishing a segment and queueing the next, or when a segment failed
    more often than ``max_retry`` allows.

    :param settle_seconds: leave alone a member whose last segment finished less than this long ago: a live
        worker queues the next segment within milliseconds of finishing one, so with workers running, only a
        member left that long has lost its worker (0: no worker is running)
    :return: the members that got a segment
    """
    fail_stale_trials(study)
    trials = study.get_trials(deepcopy=False)
    latest = latest_per_member(trials)
    repaired = []
    for member in range(config.population):
        mine = [trial for trial in trials if trial.user_attrs.get("member") == member]
        if any(trial.state in (TrialState.WAITING, TrialState.RUNNING) for trial in mine):
            continue
        done = latest.get(member)
        if is_member_done(config, done):
            continue
        if done is not None and settle_seconds > 0 and _seconds_since(done.datetime_complete) < settle_seconds:
            continue
        generation = -1 if done is None else done.user_attrs["generation"]
        lost = [t for t in mine if t.state == TrialState.FAIL and t.user_attrs["generation"] > generation]
        if lost:
            last = max(lost, key=lambda trial: trial.number)
            fixed = {**last.system_attrs.get("fixed_params", {}), **last.params}
            study.enqueue_trial(fixed, user_attrs={key: last.user_attrs[key] for key in first_segment_attrs(member)})
        elif done is None:
            study.enqueue_trial(sample(get_space(config.space_name), np.random.default_rng([config.seed, member])),
                                user_attrs=first_segment_attrs(member))  # fmt: skip
        else:
            queue_next_segment(study, config, done)
        repaired.append(member)
    return repaired


def _seconds_since(moment: datetime.datetime | None) -> float:
    if moment is None:
        return math.inf
    return (datetime.datetime.now() - moment).total_seconds()  # Optuna stores local naive times


def _differences(stored: Mapping[str, Any], given: Mapping[str, Any]) -> list[str]:
    return [f"{key}: stored {stored.get(key)!r}, given {value!r}" for key, value in given.items() if stored.get(key) != value]


def _same_bytes(first: str | None, second: str) -> bool:
    """Whether both files exist and hold the same bytes."""
    try:
        return first is not None and pathlib.Path(first).read_bytes() == pathlib.Path(second).read_bytes()
    except OSError:
        return False


def prepare_study(storage_url: str, study_name: str, options: Mapping[str, Any]) -> tuple[PBTConfig, bool]:
    """Create the study from ``options``, or check ``options`` against an existing one (resume).

    :param storage_url: the storage
    :param study_name: the study
    :param options: :class:`PBTConfig` fields given by the user; for a new study ``algo``, ``env_id``,
        ``population``, ``budget`` and ``checkpoint_dir`` are required
    :return: the configuration and whether the study was created now
    :raises ValueError: for bad options, an unreachable storage, an unwritable directory, or options that
        contradict the existing study (a ``config`` at another path with the same contents is the same: the
        study then reads it from the given path)
    """
    options = {key: value for key, value in options.items() if value is not None}
    storage = open_storage(storage_url)
    existing = {summary.study_name for summary in optuna.get_all_study_summaries(storage)}
    if study_name in existing:
        study = optuna.load_study(study_name=study_name, storage=storage)
        if CONFIG_ATTR not in study.user_attrs:
            raise ValueError(f"study {study_name!r} exists but is not a PBT study (no {CONFIG_ATTR!r} user attribute)")
        stored = study.user_attrs[CONFIG_ATTR]
        for key in ("checkpoint_dir", "config"):
            if key in options:
                options[key] = str(pathlib.Path(options[key]).resolve())
        given = options.get("config")
        if given is not None and given != stored.get("config") and _same_bytes(stored.get("config"), given):
            # the same file in another checkout (a moved or second clone): resume, and the workers read this one
            stored = {**stored, "config": given}
            study.set_user_attr(CONFIG_ATTR, stored)
        conflicts = _differences(stored, options)
        if conflicts:
            raise ValueError(f"study {study_name!r} exists with another configuration ({'; '.join(conflicts)})")
        config = PBTConfig.from_dict(stored)
        check_checkpoint_dir(config.checkpoint_dir)
        return config, False
    missing = [key for key in ("algo", "env_id", "population", "budget", "checkpoint_dir") if key not in options]
    if missing:
        raise ValueError(f"a new study needs {', '.join(missing)} (study {study_name!r} is not in {storage_url})")
    options["checkpoint_dir"] = str(pathlib.Path(options["checkpoint_dir"]).resolve())
    if "config" in options:  # workers may start in another folder
        options["config"] = str(pathlib.Path(options["config"]).resolve())
    known = {field.name for field in dataclasses.fields(PBTConfig)}
    config = PBTConfig(**{key: value for key, value in options.items() if key in known})
    check_config(config)
    check_checkpoint_dir(config.checkpoint_dir)
    study = optuna.create_study(study_name=study_name, storage=storage, direction="maximize")
    create_population(study, config)
    return config, True


def segment_line(trial: FrozenTrial, budget: int) -> str:
    """One progress line for a completed segment: the member, its steps of the budget, its evaluation, the copy it
    started from."""
    attrs = trial.user_attrs
    line = (
        f"rd2 pbt: member {attrs['member']} at {attrs['member_steps_end']} / {budget} steps, return {attrs['mean_return']:.1f}"
    )
    if attrs.get("success_rate") is not None:
        line += f", success {attrs['success_rate']:.2f}"
    if attrs.get("exploited_from") is not None:
        line += f" (this segment started from member {attrs['exploited_from']}'s model)"
    return line


def report_progress(config: PBTConfig, trials: Sequence[FrozenTrial], reported: set[int]) -> None:
    """Print a line for every segment completed since the last call (``reported`` holds the trial numbers shown)."""
    for trial in sorted(completed(trials), key=lambda trial: trial.number):
        if trial.number not in reported:
            reported.add(trial.number)
            print(segment_line(trial, config.budget), flush=True)


def supervise_workers(
    storage_url: str,
    study_name: str,
    config: PBTConfig,
    study: optuna.Study,
    workers: int,
    poll_interval: float = 0.5,
    progress_interval: float | None = None,
) -> tuple[list[int], int]:
    """Run ``workers`` worker processes until all exit; restart one killed by a signal while work remains.

    A worker that exits with an error is not restarted (the error would repeat); one killed from outside (the
    OOM killer, a lost node) is, at most ``workers * max_retry`` times.

    A worker killed between finishing a segment and queueing the next leaves its member with nothing queued;
    after the grace period (when a killed segment has been failed and re-queued) the supervisor repairs the
    study, so that the population finishes without a rerun.

    :param progress_interval: seconds between progress reports (a line per completed segment); ``None``: none
    :return: the exit codes of all worker processes, and how many were restarted
    """
    command = [sys.executable, "-m", "sb3_rd2.cli", "pbt", "worker", "--storage", storage_url, "--study", study_name]
    if all_members_done(config, study.get_trials()):
        return [], 0
    running = [subprocess.Popen(command) for _ in range(workers)]
    codes: list[int] = []
    restarts = 0
    settle = stall_seconds(config) / 2
    repair_at: float | None = None
    reported = {trial.number for trial in completed(study.get_trials())}  # a resumed study's earlier segments
    report_at = time.monotonic()
    while running:
        time.sleep(poll_interval)
        if progress_interval is not None and time.monotonic() >= report_at:
            report_at = time.monotonic() + progress_interval
            report_progress(config, study.get_trials(), reported)
        for process in [process for process in running if process.poll() is not None]:
            running.remove(process)
            codes.append(process.returncode)
            killed = process.returncode < 0
            if killed and restarts < workers * config.max_retry and not all_members_done(config, study.get_trials()):
                running.append(subprocess.Popen(command))
                restarts += 1
                repair_at = time.monotonic() + settle
        if repair_at is not None and time.monotonic() >= repair_at:
            repair_at = None
            repaired = repair(study, config, settle_seconds=settle)
            if repaired:
                print(f"rd2 pbt: re-queued members {repaired} (their worker was killed between two segments)")
    if progress_interval is not None:  # the segments that completed after the last periodic report
        report_progress(config, study.get_trials(), reported)
    return codes, restarts


def run_pbt(storage_url: str, study_name: str, options: Mapping[str, Any], workers: int = 2, verbose: int = 1) -> int:
    """Create or resume a population, train it with ``workers`` worker processes, write the outputs.

    :param storage_url: the storage
    :param study_name: the study
    :param options: :class:`PBTConfig` fields (see :func:`prepare_study`)
    :param workers: worker processes to start here (0: only prepare, repair and report; workers run elsewhere)
    :param verbose: 1 prints progress
    :return: 0 when every member spent its budget, 1 otherwise
    """
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    config, created = prepare_study(storage_url, study_name, options)
    study, _storage, config = open_population(storage_url, study_name)
    if not created:
        repaired = repair(study, config)
        if verbose:
            print(f"rd2 pbt: resuming study {study_name!r}" + (f"; re-queued members {repaired}" if repaired else ""))
    codes, restarts = supervise_workers(
        storage_url, study_name, config, study, workers, progress_interval=10.0 if verbose else None
    )
    if any(code != 0 for code in codes) and verbose:
        print(f"rd2 pbt: worker exit codes {codes}, {restarts} restarted (a killed worker loses at most its segment)")
    trials = study.get_trials()
    if not all_members_done(config, trials):
        print(f"rd2 pbt: study {study_name!r} is unfinished; run the same command again to resume it", file=sys.stderr)
        return 1
    from sb3_rd2.pbt.report import write_outputs

    paths = write_outputs(config, trials)
    if verbose:
        print(f"rd2 pbt: study {study_name!r} finished ({len(trials)} trials); outputs:")
        for name, path in paths.items():
            print(f"  {name}: {path}")
        print(f"  dashboard: optuna-dashboard {storage_url}")
    return 0
