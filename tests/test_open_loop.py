"""Open-loop baselines: plans, the policy wrapper, the searches, and the levels they must fail."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rd2_envs.open_loop import (
    BASELINES_PATH,
    OpenLoopPlan,
    OpenLoopPolicy,
    best_open_loop,
    search_constant,
    search_sequence,
    structured_constants,
)

DOWN = np.array([[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]], dtype=np.float32)


def test_plan_holds_each_segment_then_the_last_to_the_end():
    actions = np.eye(6, dtype=np.float32)[:3]
    plan = OpenLoopPlan(actions, segment_steps=4)
    assert [int(np.argmax(plan.action(t))) for t in (0, 3, 4, 7, 8, 11, 12, 500)] == [0, 0, 1, 1, 2, 2, 2, 2]
    again = OpenLoopPlan.from_json(json.loads(json.dumps(plan.to_json())))
    np.testing.assert_array_equal(again.actions, plan.actions)
    assert again.segment_steps == 4


def test_policy_ignores_observations_and_restarts_with_the_episode():
    policy = OpenLoopPolicy(OpenLoopPlan(np.eye(6, dtype=np.float32)[:2], segment_steps=2))
    rng = np.random.default_rng(0)
    firsts = [policy.predict(rng.normal(size=(2, 6)), episode_start=np.array([True, True]))[0]]
    seconds = [policy.predict(rng.normal(size=(2, 6)), episode_start=np.array([False, False]))[0] for _ in range(2)]
    np.testing.assert_array_equal(firsts[0], np.stack([np.eye(6)[0]] * 2))
    np.testing.assert_array_equal(seconds[0], np.stack([np.eye(6)[0]] * 2))  # step 1: still segment 0
    np.testing.assert_array_equal(seconds[1], np.stack([np.eye(6)[1]] * 2))  # step 2: segment 1
    # one env restarts, the other goes on
    action, _ = policy.predict(np.zeros((2, 6)), episode_start=np.array([True, False]))
    np.testing.assert_array_equal(action, np.stack([np.eye(6)[0], np.eye(6)[1]]))
    single, _ = OpenLoopPolicy(OpenLoopPlan(DOWN, 10)).predict(np.zeros(6), episode_start=np.array([True]))
    assert single.shape == (6,)


def test_unknown_env_id_names_the_searched_ones(tmp_path):
    path = tmp_path / "baselines.json"
    path.write_text(json.dumps({"rd2_envs/PegInHole-L2-v0": {"best": OpenLoopPlan(DOWN, 400).to_json()}}))
    assert best_open_loop("rd2_envs:rd2_envs/PegInHole-L2-v0", path).actions.shape == (1, 6)
    with pytest.raises(ValueError, match="PegInHole-L2-v0"):
        best_open_loop("rd2_envs/LapJoint-L9-v0", path)


def _synthetic_evaluator(target: np.ndarray):
    """Success is 1 for a plan whose mean action is within 0.3 of ``target``; return is minus the distance."""

    def evaluate(plans, seeds):
        out = []
        for plan in plans:
            distance = float(np.abs(plan.actions - target).mean())
            out.append((float(distance < 0.3), -distance))
        return np.array(out)

    return evaluate


def test_constant_search_returns_the_best_candidate_it_scored():
    target = np.array([0.5, -0.5, -1.0, 0.0, 0.0, 0.0])
    plan, score = search_constant(_synthetic_evaluator(target), horizon=100, candidates=8, seed=0)
    candidates = structured_constants()
    best_structured = max(candidates, key=lambda a: -np.abs(a - target).mean())
    # a structured candidate is close, random ones are not: the winner is at least as good as the best structured
    assert np.abs(plan.actions[0] - target).mean() <= np.abs(best_structured - target).mean() + 1e-9
    assert score[0] == 1.0 and plan.segment_steps == 100


def test_sequence_search_improves_on_its_start():
    target = np.tile(np.array([0.3, 0.3, -0.6, 0.2, -0.2, 0.1]), (4, 1))
    start = OpenLoopPlan(DOWN, 100)
    evaluate = _synthetic_evaluator(target)
    plan, score = search_sequence(evaluate, horizon=100, start=start, segments=4, population=16, iterations=4, seed=0)
    start_score = evaluate([OpenLoopPlan(np.repeat(DOWN, 4, axis=0), 25)], [0])[0]
    assert plan.actions.shape == (4, 6) and plan.segment_steps == 25
    assert score[1] > start_score[1], "CEM must move towards the better sequences"


@pytest.mark.parametrize("task", ["lap_joint", "peg_in_hole"])
def test_straight_down_solves_level_1_and_fails_level_2(task):
    """Level 1 is the open-loop level; from level 2 on, the piece lands on the fixture and must search."""
    from rd2_envs.assembly_env import AssemblyEnv
    from rd2_envs.open_loop import rollout

    plan = OpenLoopPlan(DOWN, 10_000)
    results = {}
    for level in (1, 2):
        env = AssemblyEnv(task=task, level=level)
        try:
            results[level] = [rollout(env, plan, seed)[0] for seed in range(6)]
        finally:
            env.close()
    assert all(results[1]) and not any(results[2]), results


def test_the_shipped_baselines_cover_every_level_and_fail_the_force_guided_ones():
    import rd2_envs

    entries = json.loads(BASELINES_PATH.read_text())
    for name in rd2_envs.TASKS:
        for level in rd2_envs.LEVELS:
            env_id = f"rd2_envs/{name}-L{level}-v0"
            assert env_id in entries, env_id
            entry = entries[env_id]
            assert entry["episodes"] >= 100 and 0.0 <= entry["best_success"] <= 1.0
            plan = best_open_loop(env_id)
            searched = [OpenLoopPlan.from_json(entry[kind]) for kind in ("constant", "sequence")]
            assert any(np.array_equal(plan.actions, s.actions) for s in searched), "the best is one of the two searched"
            if level == 1:
                assert entry["best_success"] >= 0.9, "level 1 is the open-loop level"
            else:
                assert entry["best_success"] <= 0.2, (env_id, entry["best_success"])


def test_run_episode_reports_every_step_to_on_step():
    pytest.importorskip("pybullet")
    import gymnasium as gym

    from rd2_envs.open_loop import PlanController
    from rd2_envs.scripted import run_episode

    env = gym.make("rd2_envs/PegInHole-L1-v0", max_episode_steps=30)
    plan = OpenLoopPlan(np.eye(6, dtype=np.float32)[[2, 0]] * -0.5, segment_steps=5)
    seen: list[tuple[int, np.ndarray, np.ndarray, float]] = []
    try:
        info = run_episode(env, PlanController(plan), seed=3, on_step=lambda t, a, o, i: seen.append((t, a, o, i["distance"])))
    finally:
        env.close()
    assert [t for t, *_ in seen] == list(range(info["steps"]))
    assert all(np.array_equal(a, plan.action(t)) for t, a, *_ in seen)
    assert seen[-1][3] == info["distance"] and all(o.shape == (6,) for _, _, o, _ in seen)
