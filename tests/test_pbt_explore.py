"""PBT's exploit and explore steps: seeded, deterministic, inside the bounds, neighbours for choices."""

from __future__ import annotations

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from sb3_rd2.pbt.population import (
    PBTConfig,
    all_members_done,
    best_trial,
    decide,
    latest_per_member,
    lineage,
    needed_checkpoints,
    next_segment_attrs,
    quantile_size,
    superseded_by,
)
from sb3_rd2.pbt.space import SPACES, Choice, FloatRange, IntRange, explore, get_space, sample

SPACE = {
    "lr": FloatRange(1e-4, 1e-2, log=True),
    "n_step": IntRange(3, 8),
    "sequence_length": Choice((16, 32, 64, 128)),
}


def test_explore_is_deterministic_for_a_seed() -> None:
    params = {"lr": 1e-3, "n_step": 5, "sequence_length": 32}
    first = explore(params, SPACE, np.random.default_rng(7))
    assert first == explore(params, SPACE, np.random.default_rng(7))
    others = [explore(params, SPACE, np.random.default_rng(seed)) for seed in range(20)]
    assert len({tuple(sorted(o.items())) for o in others}) > 1


def test_perturbation_factors_and_rounding() -> None:
    rng = np.random.default_rng(0)
    params = {"lr": 1e-3, "n_step": 5, "sequence_length": 32}
    seen_lr, seen_n = set(), set()
    for _ in range(200):
        new = explore(params, SPACE, rng, resample_probability=0.0)
        seen_lr.add(round(new["lr"] / params["lr"], 9))
        seen_n.add(new["n_step"])
        assert isinstance(new["n_step"], int)
    assert seen_lr == {0.8, 1.2}
    assert seen_n == {4, 6}  # round(5 * 0.8) = 4, round(5 * 1.2) = 6


def test_small_integers_move_by_one_where_the_factors_round_back() -> None:
    rng = np.random.default_rng(0)
    space = {"gradient_steps": IntRange(1, 8)}
    moved = {explore({"gradient_steps": v}, space, rng, resample_probability=0.0)["gradient_steps"] for v in (1, 2)
             for _ in range(50)}  # fmt: skip
    assert moved == {1, 2, 3}  # 1 -> 2 (x0.8 clips at the bound), 2 -> 1 or 3: round() alone kept both


def test_bounds_are_kept() -> None:
    rng = np.random.default_rng(1)
    at_top = {"lr": 1e-2, "n_step": 8, "sequence_length": 128}
    at_bottom = {"lr": 1e-4, "n_step": 3, "sequence_length": 16}
    for _ in range(200):
        for params in (at_top, at_bottom):
            new = explore(params, SPACE, rng, resample_probability=0.3)
            assert 1e-4 <= new["lr"] <= 1e-2
            assert 3 <= new["n_step"] <= 8
            assert new["sequence_length"] in (16, 32, 64, 128)
    assert explore(at_top, {"n_step": SPACE["n_step"]}, np.random.default_rng(0), 0.0)["n_step"] in (6, 8)


def test_categorical_moves_to_a_neighbour() -> None:
    choice = SPACE["sequence_length"]
    rng = np.random.default_rng(2)
    assert {choice.perturb(32, rng) for _ in range(100)} == {16, 64}
    assert {choice.perturb(16, rng) for _ in range(50)} == {32}  # the only neighbour at the end
    assert {choice.perturb(128, rng) for _ in range(50)} == {64}


def test_resample_probability() -> None:
    rng = np.random.default_rng(3)
    params = {"sequence_length": 32}
    space = {"sequence_length": SPACE["sequence_length"]}
    values = [explore(params, space, rng, resample_probability=1.0)["sequence_length"] for _ in range(400)]
    assert set(values) == {16, 32, 64, 128}  # resampling reaches non-neighbours and the old value
    assert np.mean([v == 128 for v in values]) == pytest.approx(0.25, abs=0.08)
    resampled = np.mean(
        [explore({"n_step": 5}, {"n_step": IntRange(3, 8)}, rng, 0.25)["n_step"] not in (4, 6) for _ in range(2000)]
    )
    # Resampling draws one of 6 values, 4 of which are not perturbation results: 0.25 * 4/6.
    assert resampled == pytest.approx(0.25 * 4 / 6, abs=0.04)


def test_explore_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="resample_probability"):
        explore({"n_step": 4}, {"n_step": IntRange(3, 8)}, np.random.default_rng(0), 1.5)
    with pytest.raises(ValueError, match="lack"):
        explore({}, {"n_step": IntRange(3, 8)}, np.random.default_rng(0))
    with pytest.raises(ValueError, match="unknown hyperparameter space"):
        get_space("nope")
    with pytest.raises(ValueError):
        IntRange(5, 3)
    with pytest.raises(ValueError):
        FloatRange(0.0, 1.0, log=True)


@pytest.mark.parametrize("name", sorted(SPACES))
def test_every_space_samples_inside_its_bounds(name: str) -> None:
    rng = np.random.default_rng(4)
    space = SPACES[name]
    for _ in range(50):
        params = sample(space, rng)
        for key, dimension in space.items():
            if isinstance(dimension, Choice):
                assert params[key] in dimension.values
            else:
                assert dimension.low <= params[key] <= dimension.high


def test_rd2_paper_space_is_the_appendix() -> None:
    paper = SPACES["rd2_paper"]
    assert paper["gradient_steps"] == IntRange(20, 120)
    assert paper["sequence_length"] == Choice((16, 32, 64, 128))
    assert paper["target_update_interval"] == Choice((25_000, 50_000, 75_000, 100_000))
    assert paper["n_step"] == IntRange(3, 8)
    # n-step stays below the shortest sequence length in both RD2 spaces.
    for space in (SPACES["rd2"], paper):
        assert space["n_step"].high < min(space["sequence_length"].values)


# --- exploit ---------------------------------------------------------------------------------------------------


def _trial(number: int, member: int, generation: int, mean_return: float, success=None, parent=None, steps=100):
    trial = optuna.trial.create_trial(
        state=TrialState.COMPLETE,
        value=mean_return,
        params={"n_step": 3 + member % 6},
        distributions={"n_step": optuna.distributions.IntDistribution(3, 8)},
        user_attrs={
            "member": member,
            "generation": generation,
            "member_steps_start": generation * steps,
            "member_steps_end": (generation + 1) * steps,
            "parent_trial": parent,
            "checkpoint": f"/ck/{number}.zip",
            "replay_buffer": f"/ck/{number}.pkl",
            "mean_return": mean_return,
            "success_rate": success,
            "num_timesteps_start": generation * steps,
            "num_timesteps": (generation + 1) * steps,
        },
    )
    trial.number = number
    return trial


def _config(**kwargs) -> PBTConfig:
    defaults = dict(algo="ddpg", env_id="Pendulum-v1", population=4, budget=300, checkpoint_dir="/ck", space="test")
    defaults.update(kwargs)
    return PBTConfig(**defaults)


@pytest.fixture(autouse=True)
def _test_space(monkeypatch):
    monkeypatch.setitem(SPACES, "test", {"n_step": IntRange(3, 8)})


def test_bottom_member_copies_the_top_member() -> None:
    trials = [_trial(0, 0, 0, -100.0), _trial(1, 1, 0, -50.0), _trial(2, 2, 0, -10.0), _trial(3, 3, 0, -500.0)]
    config = _config()
    decision = decide(config, trials, trials[3], np.random.default_rng(0))
    assert decision.exploited_from == 2 and decision.parent.number == 2
    assert decision.params["n_step"] in range(3, 9)
    perturbed = decide(_config(resample_probability=0.0), trials, trials[3], np.random.default_rng(0))
    assert perturbed.params["n_step"] in (4, 6)  # the parent's 5, x0.8 or x1.2, rounded
    attrs = next_segment_attrs(config, trials[3], decision)
    assert attrs["member"] == 3 and attrs["generation"] == 1 and attrs["parent_trial"] == 2
    assert attrs["load_model"] == "/ck/2.zip"
    assert attrs["load_replay_buffer"] == "/ck/3.pkl"  # keeps its own experience by default
    copy = next_segment_attrs(_config(copy_replay_buffer=True), trials[3], decision)
    assert copy["load_replay_buffer"] == "/ck/2.pkl"
    assert decide(config, trials, trials[3], np.random.default_rng(0)) == decision


@pytest.mark.parametrize("member", [0, 1, 2])
def test_other_members_continue(member: int) -> None:
    trials = [_trial(0, 0, 0, -100.0), _trial(1, 1, 0, -50.0), _trial(2, 2, 0, -10.0), _trial(3, 3, 0, -500.0)]
    decision = decide(_config(), trials, trials[member], np.random.default_rng(0))
    assert decision.exploited_from is None and decision.parent.number == member
    assert decision.params == trials[member].params


def test_a_tie_is_not_a_reason_to_copy() -> None:
    trials = [_trial(number, number, 0, -100.0) for number in range(4)]  # all equal
    for finished in trials:
        assert decide(_config(), trials, finished, np.random.default_rng(0)).exploited_from is None


def test_no_exploit_before_every_member_is_scored() -> None:
    trials = [_trial(0, 0, 0, -100.0), _trial(1, 1, 0, -500.0)]
    decision = decide(_config(), trials, trials[1], np.random.default_rng(0))
    assert decision.exploited_from is None


def test_success_rate_ranks_before_return() -> None:
    trials = [_trial(0, 0, 0, -10.0, 0.0), _trial(1, 1, 0, -900.0, 0.9), _trial(2, 2, 0, -20.0, 0.0), _trial(3, 3, 0, -5, 0.0)]
    decision = decide(_config(), trials, trials[2], np.random.default_rng(0))
    assert decision.exploited_from == 1  # the only member with successes is the top, not member 3's best return
    assert best_trial(trials).user_attrs["member"] == 1


def test_the_best_member_is_chosen_on_its_lineages_last_ready_points() -> None:
    """One ready point's few episodes are noise: member 1 assembled at its two ready points before the last, member 0
    never, but its last return is the better one."""
    trials = [
        _trial(0, 0, 0, -900.0, 0.0),
        _trial(1, 1, 0, -570.0, 0.6),
        _trial(2, 0, 1, -890.0, 0.0, parent=0),
        _trial(3, 1, 1, -790.0, 0.2, parent=1),
        _trial(4, 0, 2, -899.0, 0.0, parent=2),
        _trial(5, 1, 2, -959.0, 0.0, parent=3),
    ]
    assert best_trial(trials).number == 5
    assert best_trial(trials, window=1).number == 4  # the latest score alone
    for bad in (0, 1.5):
        with pytest.raises(ValueError, match="window must be an integer >= 1"):
            best_trial(trials, window=bad)


def test_top_member_drawn_from_the_top_quantile() -> None:
    trials = [_trial(i, i, 0, float(i)) for i in range(8)]
    config = _config(population=8, quantile=0.25)
    parents = {decide(config, trials, trials[0], np.random.default_rng(seed)).exploited_from for seed in range(40)}
    assert parents == {6, 7}
    assert decide(config, trials, trials[1], np.random.default_rng(0)).exploited_from in (6, 7)
    assert decide(config, trials, trials[2], np.random.default_rng(0)).exploited_from is None


def test_quantile_size() -> None:
    assert quantile_size(8, 0.25) == 2
    assert quantile_size(4, 0.25) == 1
    assert quantile_size(2, 0.5) == 1
    assert quantile_size(3, 0.25) == 1
    assert quantile_size(10, 0.5) == 5


def test_lineage_follows_parents_and_finish() -> None:
    trials = [
        _trial(0, 0, 0, -100.0),
        _trial(1, 1, 0, -50.0),
        _trial(2, 0, 1, -40.0, parent=1),  # member 0 copied member 1
        _trial(3, 1, 1, -60.0, parent=1),
        _trial(4, 0, 2, -30.0, parent=2),
        _trial(5, 1, 2, -70.0, parent=3),
    ]
    config = _config(population=2, budget=300)
    assert [t.number for t in lineage(trials, trials[4])] == [1, 2, 4]
    assert best_trial(trials).number == 4
    assert all_members_done(config, trials)
    assert not all_members_done(config, trials[:5])
    assert {m: t.number for m, t in latest_per_member(trials[:5]).items()} == {0: 4, 1: 3}


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(population=1), "population"),
        (dict(quantile=0.0), "quantile"),
        (dict(quantile=0.6), "quantile"),
        (dict(budget=0), "budget"),
        (dict(resample_probability=-0.1), "resample_probability"),
        (dict(space="nope"), "unknown hyperparameter space"),
        (dict(heartbeat_interval=5, grace_period=5), "grace_period"),
    ],
)
def test_config_rejects_bad_values(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        _config(**kwargs)


def test_config_roundtrip_and_segment_steps() -> None:
    config = _config(ready_every=3, iteration_steps=50, budget=400)
    assert PBTConfig.from_dict(config.to_dict()) == config
    assert config.segment_steps({}, 0) == 150
    assert config.segment_steps({}, 300) == 100  # the last segment is cut at the budget
    assert config.segment_steps({"iteration_steps": 20}, 0) == 60


def test_a_copy_takes_over_the_parents_steps_and_never_goes_back() -> None:
    # member 3 is at 100 steps, the best member (2) at 300: the copy continues from the 300-step model
    trials = [_trial(0, 0, 0, -100.0), _trial(1, 1, 0, -50.0), _trial(2, 2, 2, -10.0), _trial(3, 3, 0, -500.0)]
    config = _config(budget=1000)
    decision = decide(config, trials, trials[3], np.random.default_rng(0))
    assert decision.exploited_from == 2
    attrs = next_segment_attrs(config, trials[3], decision)
    assert attrs["member_steps_start"] == 300 == trials[2].user_attrs["num_timesteps"]
    assert attrs["generation"] == 1  # the member's own count of segments goes on
    # member 3 at 300 steps does not copy the best member's 100-step model: it continues
    behind = [_trial(0, 0, 0, -100.0), _trial(1, 1, 0, -50.0), _trial(2, 2, 0, -10.0), _trial(3, 3, 2, -500.0)]
    kept = decide(config, behind, behind[3], np.random.default_rng(0))
    assert kept.exploited_from is None and kept.parent.number == 3


def test_a_member_that_spent_its_budget_is_not_copied() -> None:
    # member 2 is the best but at the budget (300): a copy would have nothing left to train; member 1 is next
    trials = [_trial(0, 0, 0, -100.0), _trial(1, 1, 0, -50.0), _trial(2, 2, 2, -10.0), _trial(3, 3, 0, -500.0)]
    assert decide(_config(budget=300), trials, trials[3], np.random.default_rng(0)).exploited_from == 1
    assert decide(_config(budget=400), trials, trials[3], np.random.default_rng(0)).exploited_from == 2
    alone = [_trial(0, 0, 2, -100.0), _trial(1, 1, 2, -50.0), _trial(2, 2, 2, -10.0), _trial(3, 3, 0, -500.0)]
    decision = decide(_config(budget=300), alone, alone[3], np.random.default_rng(0))
    assert decision.exploited_from is None and decision.parent.number == 3  # every better member is done


def test_a_member_copies_the_best_of_those_at_least_as_far() -> None:
    # member 3 (worst, 200 steps): the best member (2) is at 100 steps, member 1 at 200 is the best one as far
    trials = [_trial(0, 0, 1, -100.0), _trial(1, 1, 1, -50.0), _trial(2, 2, 0, -10.0), _trial(3, 3, 1, -500.0)]
    decision = decide(_config(), trials, trials[3], np.random.default_rng(0))
    assert decision.exploited_from == 1 and decision.parent.user_attrs["member_steps_end"] == 200


def test_needed_checkpoints_are_the_last_two_per_member_and_what_is_queued() -> None:
    trials = [_trial(number, number % 2, number // 2, -1.0) for number in range(6)]  # 3 generations of 2 members
    attrs = {"member": 0, "generation": 3, "load_model": "/ck/0.zip", "load_replay_buffer": None}
    queued = optuna.trial.create_trial(state=TrialState.WAITING, user_attrs=attrs)
    needed = needed_checkpoints([*trials, queued])
    assert needed == {f"/ck/{n}.{ext}" for n in (2, 3, 4, 5) for ext in ("zip", "pkl")} | {"/ck/0.zip"}
    assert "/ck/1.zip" not in needed and "/ck/0.pkl" not in needed


def _segment(number: int, state: TrialState, member: int = 0, generation: int = 1):
    value = 0.0 if state == TrialState.COMPLETE else None
    trial = optuna.trial.create_trial(state=state, value=value, user_attrs={"member": member, "generation": generation})
    trial.number = number
    return trial


def test_of_two_copies_of_a_segment_the_completed_else_the_first_trains() -> None:
    first, second = _segment(7, TrialState.RUNNING), _segment(9, TrialState.RUNNING)
    others = [_segment(5, TrialState.COMPLETE, generation=0), _segment(8, TrialState.RUNNING, member=1)]
    trials = [*others, first, second]
    assert superseded_by(trials, second) is first  # both leased at once: both workers agree that 7 trains
    assert superseded_by(trials, first) is None
    waiting = _segment(7, TrialState.WAITING)
    assert superseded_by([*others, waiting, second], second) is waiting  # 7 is still queued: it will train
    done = _segment(11, TrialState.COMPLETE)
    assert superseded_by([*others, first, done], first) is done  # a finished copy wins whatever its number
    failed = _segment(7, TrialState.FAIL)
    assert superseded_by([*others, failed, second], second) is None  # a retry of a failed segment is no copy


def test_progress_prints_each_completed_segment_once_with_its_member_steps_and_copy(capsys) -> None:
    from sb3_rd2.pbt.coordinator import report_progress

    config = _config()
    copied = _trial(2, 1, 1, -40.0, success=0.6)
    copied.set_user_attr("exploited_from", 0)
    trials = [_trial(0, 0, 0, -50.0, success=0.2), _trial(1, 1, 0, -90.0), copied]
    running = optuna.trial.create_trial(state=TrialState.RUNNING, user_attrs={"member": 0, "generation": 1})
    reported = {0}  # shown before
    report_progress(config, [*trials, running], reported)
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        "rd2 pbt: member 1 at 100 / 300 steps, return -90.0",
        "rd2 pbt: member 1 at 200 / 300 steps, return -40.0, success 0.60 (this segment started from member 0's model)",
    ]
    report_progress(config, trials, reported)
    assert capsys.readouterr().out == ""


def test_the_supervisor_reports_the_segments_that_complete_after_its_last_periodic_report(monkeypatch, capsys) -> None:
    from sb3_rd2.pbt import coordinator

    config = _config(population=2, budget=200)
    trials = [_trial(0, 0, 0, -50.0), _trial(1, 1, 0, -60.0), _trial(2, 1, 1, -30.0, parent=1)]  # member 1 is done

    class Study:
        def get_trials(self) -> list:
            return list(trials)

    class LastSegmentWorker:
        """Completes the member's last segment, then exits: after the one periodic report, which comes first."""

        returncode = 0

        def __init__(self, command: list[str]) -> None:
            self.polls = 0

        def poll(self) -> int | None:
            self.polls += 1
            if self.polls == 1:
                trials.append(_trial(3, 0, 1, -20.0, success=1.0, parent=0))
                return 0
            return None

    monkeypatch.setattr(coordinator.subprocess, "Popen", LastSegmentWorker)
    codes, restarts = coordinator.supervise_workers(
        "sqlite://", "study", config, Study(), workers=1, poll_interval=0.0, progress_interval=3600.0
    )
    assert (codes, restarts) == ([0], 0)
    # segment 0 was there before the supervisor started; segment 1 completed after its periodic report
    assert capsys.readouterr().out.splitlines() == ["rd2 pbt: member 0 at 200 / 200 steps, return -20.0, success 1.00"]
