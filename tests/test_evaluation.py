"""The transfer evaluation: conditions, Wilson tables, model loading, and ``rd2 evaluate`` end to end."""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest

from sb3_rd2 import evaluation
from sb3_rd2.cli import main
from sb3_rd2.evaluation import CONDITIONS, Cell, markdown_table


def cell(robot: str, condition: str, successes: int, episodes: int = 10, policy: str = "scripted") -> Cell:
    return Cell(policy, "lap-joint", 1, robot, condition, episodes, successes, 100.0, -50.0, 0, 1.0)


def test_table_puts_the_baselines_beside_the_policy_in_each_condition():
    cells = [cell("ur10", c, s, policy=p) for c in ("nominal", "ft-noise-20") for p, s in (("rd2", 9), ("open-loop", 1))]
    lines = markdown_table(cells).splitlines()
    assert lines[0] == "| Robots | nominal: rd2 | nominal: open-loop | 20 % F/T noise: rd2 | 20 % F/T noise: open-loop |"
    assert lines[2].startswith("| UR10 | 90 % [60-98] | 10 % [2-40] |")


def test_table_has_robots_as_rows_and_conditions_as_columns_with_wilson_intervals():
    cells = [cell(r, c, s) for r, s in (("panda", 10), ("kr60", 4)) for c in ("nominal", "offset-3mm")]
    table = markdown_table(cells)
    lines = table.splitlines()
    assert lines[0] == "| Robots | nominal | 3 mm offset along XYZ |"
    assert lines[2].startswith("| Franka Panda | 100 % [72-100] |")  # Wilson: 10/10 -> [0.72, 1.0]
    assert lines[3].startswith("| KUKA KR60 | 40 % [17-69] |")  # 4/10 -> [0.168, 0.687]
    low, high = cells[2].interval
    assert math.isclose(low, 0.1682, abs_tol=1e-3) and math.isclose(high, 0.6873, abs_tol=1e-3)


def test_csv_rows_carry_the_interval(tmp_path):
    md_path, csv_path = evaluation.write_results([cell("ur10", "rot-5deg", 9)], tmp_path)
    rows = list(csv.DictReader(csv_path.open()))
    assert rows[0]["robot"] == "ur10" and rows[0]["condition"] == "rot-5deg"
    assert float(rows[0]["success_rate"]) == pytest.approx(0.9)
    assert float(rows[0]["wilson_low"]) < 0.9 < float(rows[0]["wilson_high"])
    assert "UR10" in md_path.read_text()


def test_results_read_back_as_the_cells_that_were_written_with_the_learned_policy_renamed(tmp_path):
    cells = [cell("ur10", "rot-5deg", 9, policy="model"), cell("ur10", "rot-5deg", 0, policy="open-loop")]
    cells[0].mean_insertion_steps = 123.5
    _, csv_path = evaluation.write_results(cells, tmp_path)
    read = evaluation.read_results(csv_path)
    assert read[0] == cells[0] and math.isnan(read[1].mean_insertion_steps)  # NaN: no success to time
    assert dataclasses.replace(read[1], mean_insertion_steps=0.0) == dataclasses.replace(cells[1], mean_insertion_steps=0.0)
    renamed = evaluation.read_results(csv_path, policy="rd2_lap_joint")
    assert [c.policy for c in renamed] == ["rd2_lap_joint", "open-loop"]
    assert renamed[0].successes == 9 and renamed[0].mean_insertion_s == cells[0].mean_insertion_s


def test_results_written_before_the_later_columns_read_with_their_defaults(tmp_path):
    path = tmp_path / "old.csv"
    path.write_text(
        "policy,task,level,robot,condition,episodes,successes,success_rate,wilson_low,wilson_high,mean_length,"
        "mean_return,sim_errors,seconds\nscripted,lap-joint,2,robotless,nominal,100,95,0.95,0.89,0.98,120.0,-80.0,0,9.5\n"
    )
    (read,) = evaluation.read_results(path)
    assert read.successes == 95 and read.protective_stops == 0 and math.isnan(read.mean_insertion_steps)


def test_reading_a_csv_that_is_not_a_results_table_names_what_it_lacks(tmp_path):
    path = tmp_path / "curves.csv"
    path.write_text("timesteps,success\n100,0.5\n")
    with pytest.raises(ValueError, match=r"lacks .*successes"):
        evaluation.read_results(path)


def test_fixed_offset_conditions_have_the_stated_size_and_random_signs():
    rng = np.random.default_rng(0)
    offsets = [CONDITIONS["offset-3mm"].reset_options(rng)["linear_offset"] for _ in range(40)]
    assert np.allclose(np.abs(offsets), 0.003)
    assert all(o[2] > 0 for o in offsets)  # never into the fixture
    assert len({tuple(np.sign(o[:2])) for o in offsets}) == 4
    rotation = CONDITIONS["rot-10deg"].reset_options(rng)
    assert np.allclose(rotation["linear_offset"], 0.0)
    assert np.isclose(abs(rotation["angular_offset"][2]), math.radians(10.0)) and np.allclose(
        rotation["angular_offset"][:2], 0
    )
    assert CONDITIONS["nominal"].reset_options(rng) is None


@pytest.mark.parametrize("name", sorted(CONDITIONS))
def test_every_condition_is_accepted_by_the_environment(name):
    pytest.importorskip("pybullet")
    condition = CONDITIONS[name]
    robot = condition.robots[0] if condition.robots else "ur10" if condition.arm_only else "robotless"
    assert condition.applies_to(robot)
    env = evaluation.make_env("lap-joint", robot, 1, condition)
    try:
        obs, _ = env.reset(seed=1, options=condition.reset_options(np.random.default_rng(1)))
        assert obs.shape == (6,) and np.isfinite(obs).all()
    finally:
        env.close()


def test_conditions_joined_by_plus_apply_together():
    combined = evaluation.get_condition("kr60-compliant-wrist+rot-5deg")
    assert combined.rotation_deg == 5.0 and combined.arm_only and combined.robots == ("kr60",)
    assert combined.env_kwargs == {"mount_kwargs": {"wrist_frequency": evaluation.WRIST_FREQUENCY}}
    assert combined.applies_to("kr60") and not combined.applies_to("ur10") and not combined.applies_to("robotless")
    assert combined.title == "compliant wrist + 5 deg around Z"
    noisy = evaluation.get_condition("ft-noise-20+friction-noise-20+offset-3mm")
    assert noisy.env_kwargs == {"ft_noise": 0.2, "friction_noise": 0.2} and noisy.offset_mm == 3.0
    assert noisy.applies_to("robotless")
    both = evaluation.get_condition("arm-coupled-admittance+arm-rated-speed")
    assert both.env_kwargs["mount_kwargs"] == {"admittance_coupling": True, "rated_press": evaluation.RATED_PRESS}
    with pytest.raises(ValueError, match="more than one part sets 'ft_noise'"):
        evaluation.get_condition("ft-noise-20+ft-noise-40")
    with pytest.raises(ValueError, match="more than one part sets 'offset_mm'"):
        evaluation.get_condition("offset-3mm+offset-5mm")
    with pytest.raises(ValueError, match=r"several joined by '\+', got 'nominal\+wet'"):
        evaluation.get_condition("nominal+wet")


def test_bad_names_are_clear_errors():
    with pytest.raises(ValueError, match="robot must be one of"):
        evaluation.evaluate_transfer("scripted", "lap-joint", robots=["ur5"])
    with pytest.raises(ValueError, match="condition must be one of"):
        evaluation.evaluate_transfer("scripted", "lap-joint", conditions=["wet"])
    with pytest.raises(ValueError, match="task must be one of"):
        evaluation.evaluate_transfer("scripted", task="dovetail")
    with pytest.raises(ValueError, match="MODEL must be"):
        evaluation.load_policy("no_such_model.zip", env=None)


def test_the_task_comes_from_the_models_run_or_is_required(saved_model, tmp_path, capsys):
    from sb3_rd2.training import RunDir

    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(saved_model.read_bytes())
    RunDir(run).mark_done(algo="ddpg", env_id="rd2_envs/PegInHole-L2-v0", seed=0, timesteps=1)
    assert evaluation.task_of_model(str(run / "model.zip")) == "peg-in-hole"
    assert evaluation.task_of_model(str(saved_model)) is None  # no run record beside it
    assert evaluation.task_of_model("scripted") is None
    # a baseline, or a zip outside a run, names no task: --task is required, in one line
    for model in ("scripted", str(saved_model)):
        assert main(["evaluate", model, "--episodes", "1"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--task is required" in err and "lap-joint" in err
    # a model evaluated on another task than its run's is refused
    assert main(["evaluate", str(run / "model.zip"), "--task", "lap-joint", "--episodes", "1"]) == 2
    assert "was trained on peg-in-hole, not --task lap-joint" in capsys.readouterr().err


def test_a_model_of_another_env_is_a_clear_error(tmp_path, capsys):
    pytest.importorskip("torch")
    from stable_baselines3 import DDPG

    path = tmp_path / "pendulum.zip"
    DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, device="cpu").save(path)
    args = ["evaluate", str(path), "--task", "lap-joint", "--robots", "robotless", "--episodes", "1", "--no-baselines"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "trained on observations of shape (3,)" in err and "shape (6,)" in err


def test_task_and_robot_tables_derive_from_rd2_envs():
    import rd2_envs
    from rd2_envs.robots import ROBOTS as SPECS
    from rd2_envs.tasks import TASKS

    assert ("robotless", *SPECS) == evaluation.ROBOTS
    assert [evaluation.ROBOT_TITLES[name] for name in SPECS] == [spec.title for spec in SPECS.values()]
    assert set(evaluation.TASK_IDS) == {cls.label for cls in TASKS.values()}
    assert {cls.id_name: name for name, cls in TASKS.items()} == rd2_envs.TASKS
    assert all(env_id in __import__("gymnasium").registry for env_id in evaluation.TASK_IDS.values())


def test_cli_rejects_unknown_condition_in_one_line(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "scripted", "--conditions", "wet"])
    assert exit_info.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def saved_model(tmp_path_factory):
    """An untrained DDPG for the lap joint, saved like any trained model (the evaluation does not care)."""
    pytest.importorskip("torch")
    import gymnasium as gym
    from stable_baselines3 import DDPG

    import rd2_envs  # noqa: F401

    env = gym.make("rd2_envs/LapJoint-v0")
    model = DDPG("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    path = tmp_path_factory.mktemp("model") / "ddpg_lap.zip"
    model.save(path)
    env.close()
    return path


def test_detect_algorithm_reads_the_zip(saved_model, tmp_path):
    assert evaluation.detect_algorithm(saved_model) == "ddpg"
    bad = tmp_path / "bad.zip"
    bad.write_text("not a zip")
    with pytest.raises(ValueError, match="not a saved stable-baselines3 model"):
        evaluation.detect_algorithm(bad)


@pytest.mark.slow
def test_rd2_evaluate_end_to_end(saved_model, tmp_path, capsys):
    """Two robots x two conditions x two episodes: prints the table, writes markdown and CSV."""
    code = main(
        ["evaluate", str(saved_model), "--task", "lap-joint", "--robots", "robotless", "ur10",
         "--conditions", "nominal", "ft-noise-20", "--episodes", "2", "--level", "2", "--out", str(tmp_path)]
    )  # fmt: skip
    assert code == 0
    out = capsys.readouterr().out
    assert "| Robotless |" in out and "| UR10 |" in out and "20 % F/T noise: ddpg_lap" in out
    assert "nominal: open-loop" in out and "nominal: scripted" in out
    rows = list(csv.DictReader((tmp_path / "transfer_ddpg_lap_lap-joint_L2.csv").open()))
    assert [(r["policy"], r["robot"], r["condition"]) for r in rows[:3]] == [
        ("ddpg_lap", "robotless", "nominal"), ("open-loop", "robotless", "nominal"), ("scripted", "robotless", "nominal"),
    ]  # fmt: skip
    assert len(rows) == 12
    assert all(int(r["episodes"]) == 2 and 0 <= int(r["successes"]) <= 2 for r in rows)
    assert (tmp_path / "transfer_ddpg_lap_lap-joint_L2.md").read_text().count("|") > 10


def test_scripted_policy_is_the_scripted_controller_behind_predict():
    """Same actions as the controller itself, reset at episode starts, one controller per env of a batch."""
    pytest.importorskip("pybullet")
    import gymnasium as gym

    from rd2_envs.scripted import ScriptedController

    env = gym.make("rd2_envs/LapJoint-v0", level=2)
    try:
        reference = ScriptedController.for_env(env)
        policy = evaluation.load_policy("scripted", env)
        for seed in (0, 1):  # the second episode checks the reset at episode_start
            obs, _ = env.reset(seed=seed)
            reference.reset()
            start = np.ones(1, dtype=bool)
            for _ in range(15):
                action, _ = policy.predict(obs[None], episode_start=start)
                assert np.array_equal(action[0], reference(obs))
                obs, *_ = env.step(action[0])
                start = np.zeros(1, dtype=bool)
        batch, _ = policy.predict(np.zeros((3, 6), dtype=np.float32), episode_start=np.ones(3, dtype=bool))
        assert batch.shape == (3, 6) and len(policy.controllers) == 3
    finally:
        env.close()


def test_time_to_insertion_averages_the_successful_episodes_only():
    ends = [
        {"is_success": True, "steps": 100, "return": -10.0},
        {"is_success": False, "steps": 400, "return": -900.0},
        {"is_success": True, "steps": 150, "return": -20.0},
    ]
    counts = evaluation.summarize_episodes(ends)
    assert counts["successes"] == 2 and counts["mean_length"] == pytest.approx(650 / 3)
    assert counts["mean_insertion_steps"] == pytest.approx(125.0)
    assert math.isnan(evaluation.summarize_episodes([ends[1]])["mean_insertion_steps"])


def test_the_insertion_time_table_shows_seconds_and_a_dash_where_nothing_assembled():
    from rd2_envs.units import CONTROL_HZ

    timed = Cell("rd2", "peg-in-hole", 3, "panda", "nominal", 10, 7, 200.0, -300.0, 0, 1.0, mean_insertion_steps=150.0)
    failed = cell("panda", "ft-noise-20", 0, policy="rd2")
    lines = markdown_table([timed, failed], metric="insertion-time").splitlines()
    assert lines[2] == f"| Franka Panda | {150.0 / CONTROL_HZ:.1f} s | - |"
    assert lines[-1].endswith("mean time to insertion over the successful episodes.")
    assert float(timed.row()["mean_insertion_s"]) == pytest.approx(150.0 / CONTROL_HZ)
    with pytest.raises(ValueError, match="metric must be one of"):
        markdown_table([timed], metric="speed")


def test_pooled_seeds_add_their_counts_and_weight_their_means():
    seed_0 = Cell("model", "lap-joint", 4, "robotless", "nominal", 100, 30, 300.0, -900.0, 0, 10.0,
                  protective_stops=1, workspace_exits=2, mean_insertion_steps=200.0)  # fmt: skip
    seed_1 = Cell("model", "lap-joint", 4, "robotless", "nominal", 50, 10, 150.0, -300.0, 1, 5.0,
                  workspace_exits=1, mean_insertion_steps=100.0)  # fmt: skip
    none_seated = Cell("model", "lap-joint", 4, "robotless", "nominal", 50, 0, 400.0, -1000.0, 0, 6.0)
    pooled = evaluation.pool_cells([seed_0, seed_1, none_seated], policy="RD2, 3 seeds")
    assert (pooled.policy, pooled.episodes, pooled.successes) == ("RD2, 3 seeds", 200, 40)
    assert pooled.interval == evaluation.wilson_interval(40, 200)
    assert pooled.mean_insertion_steps == pytest.approx((30 * 200 + 10 * 100) / 40), "a seat counts once, NaN none"
    assert pooled.mean_length == pytest.approx((100 * 300 + 50 * 150 + 50 * 400) / 200)
    assert (pooled.sim_errors, pooled.protective_stops, pooled.workspace_exits, pooled.seconds) == (1, 1, 3, 21.0)
    assert evaluation.pool_cells([seed_0, seed_1]).policy == "model", "one name needs no new one"
    assert math.isnan(evaluation.pool_cells([none_seated]).mean_insertion_steps)


def test_pooling_cells_of_different_levels_or_names_is_a_clear_error():
    seed_0 = Cell("a", "lap-joint", 4, "robotless", "nominal", 10, 3, 30.0, -9.0, 0, 1.0)
    with pytest.raises(ValueError, match="share task, level, robot and condition"):
        evaluation.pool_cells([seed_0, dataclasses.replace(seed_0, level=5)])
    with pytest.raises(ValueError, match="policy must name"):
        evaluation.pool_cells([seed_0, dataclasses.replace(seed_0, policy="b")])
    with pytest.raises(ValueError, match="at least one cell"):
        evaluation.pool_cells([])
