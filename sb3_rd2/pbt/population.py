"""The population as the trials of an Optuna study: configuration, ranking, exploit decisions and lineage.

Every trial is one *segment*: one member trained for ``ready_every`` iterations with fixed hyperparameters
(the trial's params). Its user attributes record where it stands in the population:

``member``, ``generation``
    which member and which of its segments (0, 1, ...)
``member_steps_start``, ``member_steps_end``
    the training steps of the member's model before and after the segment (the budget is counted in these); a
    member that copies another takes over the copied model's steps, so these are always the steps of the model
    the segment trains
``parent_trial``
    the trial number whose checkpoint the segment starts from (its own previous segment, or after an exploit the
    better member's latest), ``None`` for generation 0
``load_model``, ``load_replay_buffer``
    the files it starts from
``exploited_from``
    the member copied at the ready point before it, or ``None``
``checkpoint``, ``replay_buffer``, ``num_timesteps``, ``mean_return``, ``success_rate``
    written when it completes

Members at unequal steps: the population is asynchronous, so at a ready point the members' latest evaluations
can be of models at different steps (workers take the segment of the member with the fewest steps first, which
keeps them close). :func:`decide` ranks the latest evaluations as they are (Jaderberg et al.'s asynchronous
exploit), but a member copies only a member at least as far as itself: a copy never goes back to an older model,
and the member copies the best of the members that are (``benchmarks/studies/pbt_exploit_rate.py`` counts what
that costs in exploits).
A member that copies one further ahead continues from that model's steps, not its own, so a model's step count is
the one its lineage records and every member's last model has trained for the budget. A member that has spent its
budget is ranked but not copied (nothing would be left to train).

Checkpoints: :func:`needed_checkpoints` names the files the population can still load; the workers delete the
others (:func:`sb3_rd2.pbt.worker.prune_checkpoints`), so that disk use stays at about two checkpoints per member.

These functions only read lists of :class:`optuna.trial.FrozenTrial`, so they are tested without a storage.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from optuna.trial import FrozenTrial, TrialState

from sb3_rd2.common.validation import check_int
from sb3_rd2.pbt.space import PBT_KEYS, explore, get_space

#: The study user attribute that holds :class:`PBTConfig` as a dict.
CONFIG_ATTR = "pbt_config"


@dataclasses.dataclass(frozen=True)
class PBTConfig:
    """Everything a worker needs to train a population; stored in the study so that any worker can join.

    :param algo: a name of :data:`sb3_rd2.algorithms.ALGORITHMS`
    :param env_id: the gymnasium id
    :param population: number of members (>= 2)
    :param budget: environment steps per member
    :param ready_every: iterations per segment; each segment ends at a ready point
    :param iteration_steps: environment steps per iteration when the space does not mutate ``iteration_steps``
    :param quantile: fraction of the population in the bottom (and top) quantile, in (0, 0.5]
    :param resample_probability: probability to resample a hyperparameter instead of perturbing it
    :param copy_replay_buffer: an exploiting member also copies the better member's replay buffer (otherwise it
        keeps its own experience)
    :param space: a name of :data:`sb3_rd2.pbt.space.SPACES` (default: the algorithm's)
    :param config: the rl-zoo yml file whose entry for ``env_id`` every member is built from, as ``rd2 train``
        builds it (default: the shipped ``zoo_configs/<algo>.yml``)
    :param policy: the policy alias (default: the entry's)
    :param algo_kwargs: fixed keyword arguments of the algorithm, over the entry's
    :param n_envs: environments per member (default: the entry's)
    :param eval_episodes: evaluation episodes at each ready point
    :param checkpoint_dir: absolute directory shared by all workers
    :param seed: base seed
    :param device: torch device
    :param heartbeat_interval: seconds between heartbeats of a running segment
    :param grace_period: seconds without heartbeat after which a segment counts as lost and is re-queued
    :param max_retry: how often one segment is re-queued after its worker died
    """

    algo: str
    env_id: str
    population: int
    budget: int
    checkpoint_dir: str
    ready_every: int = 5
    iteration_steps: int = 500
    quantile: float = 0.25
    resample_probability: float = 0.25
    copy_replay_buffer: bool = False
    space: str | None = None
    config: str | None = None
    policy: str | None = None
    algo_kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    n_envs: int | None = None
    eval_episodes: int = 5
    seed: int = 0
    device: str = "auto"
    heartbeat_interval: int = 30
    grace_period: int | None = None
    max_retry: int = 3

    def __post_init__(self) -> None:
        check_int("population", self.population, 2)
        check_int("budget", self.budget, 1)
        check_int("ready_every", self.ready_every, 1)
        check_int("iteration_steps", self.iteration_steps, 1)
        if self.n_envs is not None:
            check_int("n_envs", self.n_envs, 1)
        check_int("eval_episodes", self.eval_episodes, 1)
        check_int("heartbeat_interval", self.heartbeat_interval, 1)
        check_int("max_retry", self.max_retry, 0)
        if not 0.0 < self.quantile <= 0.5:
            raise ValueError(f"quantile must be in (0, 0.5], got {self.quantile}")
        if not 0.0 <= self.resample_probability <= 1.0:
            raise ValueError(f"resample_probability must be in [0, 1], got {self.resample_probability}")
        if self.grace_period is not None and self.grace_period <= self.heartbeat_interval:
            raise ValueError(
                f"grace_period must exceed heartbeat_interval ({self.heartbeat_interval} s), got {self.grace_period}"
            )
        get_space(self.space_name)

    @property
    def space_name(self) -> str:
        return self.space or self.algo

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["algo_kwargs"] = dict(self.algo_kwargs)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PBTConfig:
        known = {field.name for field in dataclasses.fields(cls)}
        return cls(**{key: value for key, value in data.items() if key in known})

    def segment_steps(self, params: Mapping[str, Any], member_steps_start: int) -> int:
        """Environment steps of a segment with ``params`` that starts at ``member_steps_start``."""
        iteration_steps = int(params.get("iteration_steps", self.iteration_steps))
        return min(self.ready_every * iteration_steps, self.budget - member_steps_start)


def algorithm_kwargs(params: Mapping[str, Any]) -> dict[str, Any]:
    """The trial params that go to the algorithm (PBT's own keys removed)."""
    return {name: value for name, value in params.items() if name not in PBT_KEYS}


def score(trial: FrozenTrial) -> tuple[float, float]:
    """Rank key of a completed segment: evaluation success rate first, then mean return.

    Environments without ``is_success`` rank by return alone.
    """
    success = trial.user_attrs.get("success_rate")
    success = 0.0 if success is None or math.isnan(success) else float(success)
    return (success, float(trial.user_attrs["mean_return"]))


def completed(trials: Sequence[FrozenTrial]) -> list[FrozenTrial]:
    return [trial for trial in trials if trial.state == TrialState.COMPLETE]


def latest_per_member(trials: Sequence[FrozenTrial]) -> dict[int, FrozenTrial]:
    """Each member's most recent completed segment (highest generation)."""
    latest: dict[int, FrozenTrial] = {}
    for trial in completed(trials):
        member = trial.user_attrs["member"]
        if member not in latest or trial.user_attrs["generation"] > latest[member].user_attrs["generation"]:
            latest[member] = trial
    return latest


def quantile_size(population: int, quantile: float) -> int:
    """Members in the bottom (and in the top) quantile: at least one, at most half."""
    return min(population // 2, max(1, int(quantile * population)))


@dataclasses.dataclass(frozen=True)
class Decision:
    """What a member does at a ready point.

    :param parent: the completed trial whose checkpoint the next segment loads
    :param params: the next segment's hyperparameters
    :param exploited_from: the better member copied, or ``None`` to continue
    """

    parent: FrozenTrial
    params: dict[str, Any]
    exploited_from: int | None


def decide(config: PBTConfig, trials: Sequence[FrozenTrial], finished: FrozenTrial, rng: np.random.Generator) -> Decision:
    """Jaderberg et al.'s asynchronous *exploit*: a bottom-quantile member copies a top-quantile member.

    The ranking uses every member's latest completed segment (``finished`` included), once every member has
    one (before that, comparing a few freshly initialised members would be noise). A member in the bottom
    quantile copies the checkpoint of a member drawn uniformly from the best ranked of those that are at least as
    far as itself, better than itself and have budget left (as many as the top quantile holds), and explores its
    hyperparameters; any other member continues unchanged. See the module docstring for members at unequal steps.

    :param config: the population's configuration
    :param trials: all trials of the study
    :param finished: the segment that just reached its ready point
    :param rng: random generator for the choice of the better member and the exploration
    """
    latest = latest_per_member(trials)
    latest[finished.user_attrs["member"]] = finished
    if len(latest) < config.population:  # rank only once every member has been evaluated
        return Decision(parent=finished, params=dict(finished.params), exploited_from=None)
    ranked = sorted(latest.values(), key=lambda trial: (score(trial), -trial.user_attrs["member"]))
    size = quantile_size(len(ranked), config.quantile)
    bottom = {trial.user_attrs["member"] for trial in ranked[:size]}
    if finished.user_attrs["member"] not in bottom:
        return Decision(parent=finished, params=dict(finished.params), exploited_from=None)
    # the members it may copy: further than itself or as far, with budget left, better ranked; the best of them
    steps = finished.user_attrs["member_steps_end"]
    rank = ranked.index(finished)
    candidates = [
        trial
        for trial in ranked[rank + 1 :]
        if score(trial) > score(finished)  # a tie ranks by member number, which is no reason to copy
        and trial.user_attrs["member_steps_end"] >= steps
        and not is_member_done(config, trial)
    ]
    top = candidates[len(candidates) - size :]
    if not top:
        return Decision(parent=finished, params=dict(finished.params), exploited_from=None)
    parent = top[int(rng.integers(len(top)))]
    params = explore(parent.params, get_space(config.space_name), rng, config.resample_probability)
    return Decision(parent=parent, params=params, exploited_from=parent.user_attrs["member"])


def next_segment_attrs(config: PBTConfig, finished: FrozenTrial, decision: Decision) -> dict[str, Any]:
    """User attributes of the segment that follows ``finished`` under ``decision``."""
    own_buffer = finished.user_attrs.get("replay_buffer")
    buffer = decision.parent.user_attrs.get("replay_buffer") if config.copy_replay_buffer else own_buffer
    return {
        "member": finished.user_attrs["member"],
        "generation": finished.user_attrs["generation"] + 1,
        # the loaded model's steps: after an exploit, the copied member's
        "member_steps_start": decision.parent.user_attrs["member_steps_end"],
        "parent_trial": decision.parent.number,
        "load_model": decision.parent.user_attrs["checkpoint"],
        "load_replay_buffer": buffer,
        "exploited_from": decision.exploited_from,
    }


def first_segment_attrs(member: int) -> dict[str, Any]:
    """User attributes of a member's generation-0 segment (trained from scratch)."""
    return {
        "member": member,
        "generation": 0,
        "member_steps_start": 0,
        "parent_trial": None,
        "load_model": None,
        "load_replay_buffer": None,
        "exploited_from": None,
    }


def decision_rng(config: PBTConfig, member: int, generation: int) -> np.random.Generator:
    """A generator fixed by the seed, the member and the generation: the same decision on a rerun."""
    return np.random.default_rng([config.seed, member, generation])


def is_member_done(config: PBTConfig, trial: FrozenTrial | None) -> bool:
    return trial is not None and trial.user_attrs["member_steps_end"] >= config.budget


def all_members_done(config: PBTConfig, trials: Sequence[FrozenTrial]) -> bool:
    """True when every member has spent its budget."""
    latest = latest_per_member(trials)
    return all(is_member_done(config, latest.get(member)) for member in range(config.population))


#: Completed segments per member whose checkpoints are kept. The latest is what the member continues from and
#: what others copy; the one before covers a worker that ranked the population just before the latest completed
#: and queues a copy of the previous one.
KEEP_PER_MEMBER = 2


def superseded_by(trials: Sequence[FrozenTrial], leased: FrozenTrial) -> FrozenTrial | None:
    """The trial that makes ``leased`` a duplicate of its member's segment, or ``None`` when it is the one to train.

    The same segment (member and generation) can be queued twice: ``rd2 pbt``'s repair re-queues a member whose
    worker seems to have died between telling a segment and queueing the next, and a live but slow worker may
    queue it too. Of the segments of one member and generation that have not failed, the completed one, else the
    one with the lowest trial number is trained; every worker applies the same rule after its lease, so two
    workers holding the two copies agree on which one trains.

    :param trials: all trials of the study, read after ``leased`` was leased
    :param leased: the segment a worker has just leased
    """
    attrs = leased.user_attrs
    rivals = [
        trial
        for trial in trials
        if trial.number != leased.number
        and trial.state != TrialState.FAIL
        and trial.user_attrs.get("member") == attrs.get("member")
        and trial.user_attrs.get("generation") == attrs.get("generation")
    ]
    return next((t for t in rivals if t.state == TrialState.COMPLETE), None) or next(
        (t for t in sorted(rivals, key=lambda t: t.number) if t.number < leased.number), None
    )


def needed_checkpoints(trials: Sequence[FrozenTrial]) -> set[str]:
    """The checkpoint files (models and replay buffers) that a segment of the population can still load.

    These are the files of each member's :data:`KEEP_PER_MEMBER` latest completed segments, and those that a queued
    or running segment, or a lost one that ``rd2 pbt`` would re-queue, starts from.
    """
    files: list[Any] = []
    by_member: dict[int, list[FrozenTrial]] = {}
    for trial in completed(trials):
        by_member.setdefault(trial.user_attrs["member"], []).append(trial)
    latest_generation: dict[Any, int] = {}
    for member, group in by_member.items():
        group.sort(key=lambda trial: trial.user_attrs["generation"])
        latest_generation[member] = group[-1].user_attrs["generation"]
        files += [trial.user_attrs.get(key) for trial in group[-KEEP_PER_MEMBER:] for key in ("checkpoint", "replay_buffer")]
    for trial in trials:
        attrs = trial.user_attrs
        lost = trial.state == TrialState.FAIL and attrs.get("generation", 0) > latest_generation.get(attrs.get("member"), -1)
        if trial.state in (TrialState.WAITING, TrialState.RUNNING) or lost:
            files += [attrs.get("load_model"), attrs.get("load_replay_buffer")]
    return {str(path) for path in files if path is not None}


#: ready points of a model's lineage whose scores are averaged to choose the best member: one ready point's few
#: episodes rank members by noise (benchmarks/RESULTS.md, "PBT against independent seeds on PegInHole-L2": the
#: member with the best last return assembled 0 of 100 fresh episodes, the one with successes at the two ready
#: points before it 23)
BEST_WINDOW = 3


def best_trial(trials: Sequence[FrozenTrial], window: int = BEST_WINDOW) -> FrozenTrial:
    """The member whose latest model scores best, averaged over the last ``window`` segments of its lineage (the
    evaluations of the model and of the ancestors it was trained from): its latest completed segment.

    :param trials: the study's trials
    :param window: ready points averaged, at least 1 (1: the latest score alone)
    """
    check_int("window", window)
    latest = latest_per_member(trials)
    if not latest:
        raise ValueError("no segment has completed yet")
    done = completed(trials)

    def smoothed(trial: FrozenTrial) -> tuple[float, float, int]:
        recent = np.array([score(segment) for segment in lineage(done, trial)[-window:]])
        success, returns = recent.mean(axis=0)
        return (float(success), float(returns), trial.user_attrs["member_steps_end"])

    return max(latest.values(), key=smoothed)


def lineage(trials: Sequence[FrozenTrial], last: FrozenTrial) -> list[FrozenTrial]:
    """The chain of segments whose training produced ``last``'s weights, oldest first (via ``parent_trial``)."""
    by_number = {trial.number: trial for trial in trials}
    chain = [last]
    while chain[-1].user_attrs.get("parent_trial") is not None:
        chain.append(by_number[chain[-1].user_attrs["parent_trial"]])
    return chain[::-1]


def lineage_record(chain: Sequence[FrozenTrial]) -> list[dict[str, Any]]:
    """The hyperparameter schedule of a lineage as JSON-ready rows."""
    return [
        {
            "trial": trial.number,
            "member": trial.user_attrs["member"],
            "generation": trial.user_attrs["generation"],
            "exploited_from": trial.user_attrs.get("exploited_from"),
            "num_timesteps_start": trial.user_attrs.get("num_timesteps_start"),
            "num_timesteps_end": trial.user_attrs.get("num_timesteps"),
            "params": dict(trial.params),
            "mean_return": trial.user_attrs.get("mean_return"),
            "success_rate": trial.user_attrs.get("success_rate"),
            "checkpoint": trial.user_attrs.get("checkpoint"),
        }
        for trial in chain
    ]
