"""A PBT worker: lease a queued segment, train it, evaluate it, decide the member's next segment, repeat.

Run as many as the machine allows, on any machine that reaches the storage and the checkpoint directory
(``rd2 pbt worker --storage URL --study NAME``). A worker that dies mid-segment stops sending heartbeats; after
the grace period another worker fails that trial and Optuna's ``RetryFailedTrialCallback`` queues it again, so
at most that segment is lost.
"""

from __future__ import annotations

import math
import os
import pathlib
import socket
import sys
import time
from collections.abc import Mapping
from typing import Any

import optuna
from optuna.storages import RDBStorage
from optuna.trial import FrozenTrial, TrialState

from sb3_rd2.algorithms import get_algorithm
from sb3_rd2.pbt.population import (
    CONFIG_ATTR,
    PBTConfig,
    algorithm_kwargs,
    all_members_done,
    completed,
    decide,
    decision_rng,
    is_member_done,
    needed_checkpoints,
    next_segment_attrs,
    superseded_by,
)
from sb3_rd2.pbt.space import SPACE_DEFAULTS, get_space
from sb3_rd2.pbt.storage import claim, fail_stale_trials, heartbeat, load_study, open_storage
from sb3_rd2.training import RunSpec, build_callbacks, build_model, build_vec_env, evaluate, prepare_run
from sb3_rd2.training.run_dir import (
    checkpoint_files,
    load_model_checkpoint,
    remove_segment_checkpoint,
    save_checkpoint,
    segment_checkpoint_dir,
)


def open_population(storage_url: str, study_name: str) -> tuple[optuna.Study, RDBStorage, PBTConfig]:
    """Open a PBT study with the heartbeat settings stored in it.

    :raises ValueError: when the storage is unreachable or the study is missing or not a PBT study
    """
    study = load_study(open_storage(storage_url), study_name)
    if CONFIG_ATTR not in study.user_attrs:
        raise ValueError(f"study {study_name!r} exists but is not a PBT study (no {CONFIG_ATTR!r} user attribute)")
    config = PBTConfig.from_dict(study.user_attrs[CONFIG_ATTR])
    storage = open_storage(storage_url, config.heartbeat_interval, config.grace_period, config.max_retry)
    return load_study(storage, study_name), storage, config


def _log(message: str) -> None:
    print(f"[pbt worker {os.getpid()}] {message}", flush=True)


def stall_seconds(config: PBTConfig) -> float:
    """How long a worker waits with nothing queued or running before it gives up: twice the time after which a
    killed segment is failed and re-queued (grace period plus one heartbeat), so that ``rd2 pbt``'s supervisor can
    repair a member whose worker died between two segments first."""
    grace = config.grace_period or 2 * config.heartbeat_interval
    return 2.0 * (grace + config.heartbeat_interval)


def _unfinished_members(config: PBTConfig, trials: list[FrozenTrial]) -> str:
    """``member: its last trial's number and state`` for every member that has not spent its budget."""
    latest: dict[int, FrozenTrial] = {}
    for trial in trials:
        member = trial.user_attrs.get("member")
        if member is not None and (member not in latest or trial.number > latest[member].number):
            latest[member] = trial
    parts = [
        f"member {member}: trial {trial.number} {trial.state.name}"
        for member, trial in sorted(latest.items())
        if not (trial.state == TrialState.COMPLETE and is_member_done(config, trial))
    ]
    return "; ".join(parts) or "none"


class StallClock:
    """Tells when the population has had nothing queued or running for longer than ``grace`` seconds in a row.

    Only a continuous stall counts: a segment is briefly neither running nor queued between another worker's
    ``tell`` and its ``enqueue_trial``, and between a stale trial's failure and its retry.

    :param grace: seconds of continuous idleness that count as a stall
    """

    def __init__(self, grace: float) -> None:
        self.grace = grace
        self.idle_since: float | None = None

    def stalled(self, idle: bool, now: float) -> bool:
        """Record one look at the queue at time ``now``; True when it has been idle for more than ``grace``."""
        if not idle:
            self.idle_since = None
            return False
        if self.idle_since is None:
            self.idle_since = now
        return now - self.idle_since > self.grace


def run_worker(storage_url: str, study_name: str, poll_interval: float = 0.5, verbose: int = 1) -> int:
    """Train queued segments until every member has spent its budget.

    :param storage_url: the study's storage
    :param study_name: the study
    :param poll_interval: seconds between looks at the queue while other workers hold every member
    :param verbose: 1 prints one line per segment
    :return: the number of segments this worker trained
    :raises RuntimeError: when the population is unfinished but nothing is queued or running for longer than
        :func:`stall_seconds` (a member whose segment failed more than ``max_retry`` times, or whose worker died
        between two segments with no ``rd2 pbt`` supervising; rerunning ``rd2 pbt`` repairs it)
    """
    study, storage, config = open_population(storage_url, study_name)
    trained = 0
    stall = StallClock(stall_seconds(config))
    while True:
        fail_stale_trials(study)
        trials = study.get_trials(deepcopy=False)
        if all_members_done(config, trials):
            return trained
        waiting = sorted(
            (trial for trial in trials if trial.state == TrialState.WAITING),
            key=lambda trial: (trial.user_attrs.get("member_steps_start", 0), trial.number),
        )
        leased = next((trial for trial in waiting if claim(storage, trial._trial_id)), None)
        if leased is not None:
            original = superseded_by(study.get_trials(deepcopy=False), leased)
            if original is not None:
                storage.set_trial_user_attr(leased._trial_id, "duplicate_of", original.number)
                study.tell(leased.number, state=TrialState.FAIL)
                if verbose:
                    _log(f"trial {leased.number} is a second copy of trial {original.number}'s segment: not trained")
                continue
            run_segment(study, storage, config, leased._trial_id, verbose=verbose)
            trained += 1
            continue
        idle = not waiting and not any(trial.state == TrialState.RUNNING for trial in trials)
        if stall.stalled(idle, time.monotonic()):
            raise RuntimeError(
                f"study {study_name!r}: the population is unfinished ({_unfinished_members(config, list(trials))}) but "
                f"no segment is queued or running; run `rd2 pbt --storage {storage_url} --study {study_name}` to "
                "repair and resume it"
            )
        time.sleep(poll_interval)


def run_segment(study: optuna.Study, storage: RDBStorage, config: PBTConfig, trial_id: int, verbose: int = 1) -> FrozenTrial:
    """Train one leased segment, record its result, queue the member's next segment; return the finished trial."""
    trial = optuna.trial.Trial(study, trial_id)
    params = {name: dimension.suggest(trial, name) for name, dimension in get_space(config.space_name).items()}
    attrs = trial.user_attrs
    trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
    with heartbeat(storage, trial_id):
        try:
            result = train_segment(config, trial.number, attrs, params)
        except BaseException as error:
            trial.set_user_attr("error", f"{type(error).__name__}: {error}")
            study.tell(trial, state=TrialState.FAIL)
            raise
        for key, value in result.items():
            trial.set_user_attr(key, value)
        study.tell(trial, result["mean_return"])
    finished = storage.get_trial(trial_id)
    if verbose:
        _log(
            f"member {attrs['member']} generation {attrs['generation']} (trial {trial.number}): "
            f"{result['member_steps_end']} steps, return {result['mean_return']:.1f}, success {result['success_rate']}"
        )
    queue_next_segment(study, config, finished, verbose=verbose)
    prune_checkpoints(study.get_trials(deepcopy=False))
    return finished


def prune_checkpoints(trials: list[FrozenTrial]) -> int:
    """Delete the checkpoints of completed segments that no segment can load any more; return how many.

    :param trials: all trials of the study (see :func:`sb3_rd2.pbt.population.needed_checkpoints`)
    """
    needed = needed_checkpoints(trials)
    removed = 0
    for trial in completed(trials):
        model_file = trial.user_attrs.get("checkpoint")
        if model_file is None or model_file in needed or not pathlib.Path(model_file).exists():
            continue
        remove_segment_checkpoint(model_file, trial.user_attrs.get("replay_buffer"))
        removed += 1
    return removed


def queue_next_segment(study: optuna.Study, config: PBTConfig, finished: FrozenTrial, verbose: int = 0) -> None:
    """The ready point: exploit/explore or continue, then queue the member's next segment (unless it is done)."""
    if is_member_done(config, finished):
        return
    rng = decision_rng(config, finished.user_attrs["member"], finished.user_attrs["generation"])
    decision = decide(config, study.get_trials(deepcopy=False), finished, rng)
    study.enqueue_trial(decision.params, user_attrs=next_segment_attrs(config, finished, decision))
    if verbose and decision.exploited_from is not None:
        _log(f"member {finished.user_attrs['member']} copies member {decision.exploited_from}: {decision.params}")


def _segment_seed(config: PBTConfig, member: int, generation: int) -> int:
    return config.seed + 10_000 * member + generation


def member_spec(config: PBTConfig, params: Mapping[str, Any]) -> RunSpec:
    """The run a member's segment builds: the zoo entry of ``config.algo`` for ``config.env_id``, as ``rd2 train``
    reads it, with the space's fixed values, ``algo_kwargs``, the segment's hyperparameters and ``policy`` over it.

    :param config: the population's configuration
    :param params: the segment's hyperparameters
    :raises ValueError: for an entry that ``rd2 train`` would reject
    """
    overrides = {**SPACE_DEFAULTS.get(config.space_name, {}), **dict(config.algo_kwargs), **algorithm_kwargs(params)}
    if config.policy is not None:
        overrides["policy"] = config.policy
    return prepare_run(
        config.algo, config.env_id, config.checkpoint_dir, config=config.config, hyperparams=overrides,
        seed=config.seed, total_timesteps=config.budget, n_envs=config.n_envs, n_eval_episodes=config.eval_episodes,
        tensorboard=False, device=config.device,
    )  # fmt: skip


def member_progress_callback(budget: int) -> Any:
    """A callback that makes a segment's schedules (learning rates, ``is_beta_final``) run over the member's whole
    ``budget``: ``learn(steps, reset_num_timesteps=False)`` would take the segment's end as the end of training."""
    from stable_baselines3.common.callbacks import BaseCallback

    class MemberProgress(BaseCallback):
        def _on_training_start(self) -> None:
            self.model._total_timesteps = budget

        def _on_step(self) -> bool:
            return True

    return MemberProgress()


def train_segment(config: PBTConfig, trial_number: int, attrs: Mapping[str, Any], params: Mapping[str, Any]) -> dict[str, Any]:
    """Build or load the member's model, train it for the segment, checkpoint it atomically and evaluate it.

    The envs, a new model and the entry's callbacks are built by :mod:`sb3_rd2.training.build` from
    :func:`member_spec`, exactly as ``rd2 train`` builds them.

    :param config: the population's configuration
    :param trial_number: names the checkpoint folder
    :param attrs: the segment's user attributes (see :mod:`sb3_rd2.pbt.population`)
    :param params: the segment's hyperparameters
    :return: the user attributes to record (checkpoint paths, step counts, evaluation)
    """
    import torch
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from sb3_rd2.common.checkpoint import load_matching_replay_buffer

    torch.set_num_threads(1)
    spec = member_spec(config, params)
    algo_class = get_algorithm(config.algo)
    member, generation = attrs["member"], attrs["generation"]
    seed = _segment_seed(config, member, generation)
    steps = config.segment_steps(params, attrs["member_steps_start"])
    env = build_vec_env(spec, spec.n_envs, seed, monitor_dir=None)
    eval_env = build_vec_env(spec, 1, seed + 5_000, monitor_dir=None, eval_env=True)
    kwargs = algorithm_kwargs(params)
    try:
        buffer_kept = None
        if attrs.get("load_model"):
            model = load_model_checkpoint(attrs["load_model"], algo_class, env, device=config.device, **kwargs)
            model.set_random_seed(seed)
            if attrs.get("load_replay_buffer") and isinstance(model, OffPolicyAlgorithm):
                buffer_kept = not load_matching_replay_buffer(model, attrs["load_replay_buffer"], kwargs)
        else:
            model = build_model(spec, env, seed=seed)
        start = model.num_timesteps
        learn_started = time.perf_counter()
        callbacks = [member_progress_callback(config.budget), *build_callbacks(spec)]
        model.learn(steps, callback=callbacks, reset_num_timesteps=False)
        learn_seconds = time.perf_counter() - learn_started
        model_path = save_checkpoint(model, segment_checkpoint_dir(config.checkpoint_dir, member, trial_number))
        _, buffer_path = checkpoint_files(model_path.parent)
        evaluation = evaluate(model, eval_env, config.eval_episodes)
    finally:
        env.close()
        eval_env.close()
    success = evaluation["success_rate"]
    return {
        "checkpoint": str(model_path),
        "replay_buffer": None if buffer_path is None else str(buffer_path),
        "segment_steps": steps,
        "member_steps_end": int(model.num_timesteps),
        "num_timesteps_start": int(start),
        "num_timesteps": int(model.num_timesteps),
        "mean_return": float(evaluation["mean_return"]),
        "success_rate": None if math.isnan(success) else float(success),
        "replay_buffer_kept": buffer_kept,
        "learn_seconds": learn_seconds,
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m sb3_rd2.pbt.worker URL STUDY``: the same as ``rd2 pbt worker``."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m sb3_rd2.pbt.worker STORAGE_URL STUDY_NAME", file=sys.stderr)
        return 2
    run_worker(argv[0], argv[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
