"""Stored evaluation cells: a stopped ``rd2 evaluate`` / ``rd2 demo`` resumes, and reuses only what matches."""

from __future__ import annotations

import json
import math

import pytest

from sb3_rd2 import evaluation
from sb3_rd2.cli import main
from sb3_rd2.evaluation import Cell, CellJob, CellStore, cell_key


def fake_cell(job: CellJob) -> Cell:
    """A cell whose figures say which job made it (the rollouts themselves are tested elsewhere)."""
    successes = job.seed % job.episodes
    return Cell(evaluation.policy_name(job.model), job.task, job.level, job.robot, job.condition, job.episodes,
                successes, 30.0, -1.0, 0, 0.5, mean_insertion_steps=12.5 if successes else math.nan)  # fmt: skip


@pytest.fixture
def rollouts(monkeypatch):
    """Count the rollouts; each returns :func:`fake_cell`."""
    done: list[CellJob] = []

    def evaluate_cell(job: CellJob) -> Cell:
        done.append(job)
        return fake_cell(job)

    monkeypatch.setattr(evaluation, "evaluate_cell", evaluate_cell)
    return done


def evaluate(store: CellStore, model: str = "scripted", **kwargs) -> list[Cell]:
    settings = {"task": "peg-in-hole", "robots": ("robotless", "ur10"), "episodes": 4, "level": 2, "seed": 1}
    return evaluation.evaluate_transfer(model, store=store, **{**settings, **kwargs})


def test_a_second_run_reads_every_cell_and_rolls_nothing_out(rollouts, tmp_path):
    first = evaluate(CellStore(tmp_path))
    assert len(rollouts) == 4 and len(list(tmp_path.glob("*.json"))) == 4
    store = CellStore(tmp_path)
    second = evaluate(store)
    assert len(rollouts) == 4, "stored cells are not rolled out again"
    assert evaluation.csv_text(second) == evaluation.csv_text(first) and store.reused == 4, "NaN included"
    assert [c.policy for c in second] == ["scripted", "open-loop", "scripted", "open-loop"], "the order is the jobs'"


def test_a_run_stopped_part_way_keeps_the_cells_it_finished(monkeypatch, tmp_path):
    done: list[CellJob] = []

    def evaluate_cell(job: CellJob) -> Cell:
        if len(done) == 2:
            raise KeyboardInterrupt
        done.append(job)
        return fake_cell(job)

    monkeypatch.setattr(evaluation, "evaluate_cell", evaluate_cell)
    with pytest.raises(KeyboardInterrupt):
        evaluate(CellStore(tmp_path))
    assert len(list(tmp_path.glob("*.json"))) == 2
    done.clear()
    monkeypatch.setattr(evaluation, "evaluate_cell", lambda job: done.append(job) or fake_cell(job))
    store = CellStore(tmp_path)
    cells = evaluate(store)
    assert store.reused == 2 and [job.robot for job in done] == ["ur10", "ur10"], "only the unfinished cells run"
    assert len(cells) == 4


@pytest.mark.parametrize(
    "change",
    [{"episodes": 5}, {"seed": 2}, {"level": 3}, {"robots": ("robotless", "kr60")}, {"conditions": ("ft-noise-20",)}],
)
def test_cells_of_other_settings_are_not_reused(rollouts, tmp_path, change):
    evaluate(CellStore(tmp_path))
    rollouts.clear()
    store = CellStore(tmp_path)
    evaluate(store, **change)
    changed_robot = "robots" in change
    assert store.reused == (2 if changed_robot else 0), "only the cells whose settings all match are read"
    assert len(rollouts) == (2 if changed_robot else 4)


def test_a_policy_file_with_other_bytes_is_rolled_out_again(rollouts, monkeypatch, tmp_path):
    monkeypatch.setattr(evaluation, "detect_algorithm", lambda path: "rd2")
    model = tmp_path / "policy.zip"
    model.write_bytes(b"first")
    store_dir = tmp_path / "cells"
    evaluate(CellStore(store_dir), model=str(model), baselines=False)
    model.write_bytes(b"retrained")
    store = CellStore(store_dir)
    evaluate(store, model=str(model), baselines=False)
    assert store.reused == 0 and len(rollouts) == 4


def test_the_policys_normalisation_statistics_are_part_of_its_key(tmp_path):
    model = tmp_path / "policy.zip"
    model.write_bytes(b"weights")
    job = CellJob(str(model), "rd2", "peg-in-hole", 2, "ur10", "nominal", 10, 0)
    without = cell_key(job, "physics")
    statistics = tmp_path / "policy_vecnormalize.pkl"
    statistics.write_bytes(b"mean and variance")
    with_statistics = cell_key(job, "physics")
    statistics.write_bytes(b"other statistics")
    assert len({without, with_statistics, cell_key(job, "physics")}) == 3
    assert cell_key(job, "other physics") != cell_key(job, "physics")


def test_the_physics_digest_follows_the_environment_packages_files(monkeypatch, tmp_path):
    import rd2_envs

    package = tmp_path / "rd2_envs"
    (package / "robots").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    urdf = package / "robots" / "arm.urdf"
    urdf.write_text("<robot/>")
    monkeypatch.setattr(rd2_envs, "__file__", str(package / "__init__.py"))
    before = evaluation.physics_digest()
    (package / "__pycache__").mkdir()
    (package / "__pycache__" / "x.pyc").write_bytes(b"compiled")
    assert evaluation.physics_digest() == before, "compiled files do not count"
    urdf.write_text("<robot name='stiffer'/>")
    assert evaluation.physics_digest() != before


def test_an_unreadable_or_mismatched_file_is_rolled_out_again(rollouts, tmp_path):
    evaluate(CellStore(tmp_path))
    files = sorted(tmp_path.glob("*.json"))
    files[0].write_text("{not json")
    record = json.loads(files[1].read_text())
    record["key"] = "0" * 64
    files[1].write_text(json.dumps(record))
    rollouts.clear()
    store = CellStore(tmp_path)
    evaluate(store)
    assert store.reused == 2 and len(rollouts) == 2
    assert json.loads(files[0].read_text())["cell"]["robot"] in ("robotless", "ur10"), "the broken file is rewritten"


def test_without_reuse_every_cell_runs_and_is_stored_again(rollouts, tmp_path):
    evaluate(CellStore(tmp_path))
    store = CellStore(tmp_path, reuse=False)
    evaluate(store)
    assert store.reused == 0 and len(rollouts) == 8 and len(list(tmp_path.glob("*.json"))) == 4


def test_rd2_evaluate_resumes_from_its_out_folder_and_says_so(rollouts, tmp_path, capsys):
    args = ["evaluate", "scripted", "--task", "lap-joint", "--robots", "robotless", "--episodes", "3", "--out", str(tmp_path)]
    assert main(args) == 0
    assert len(rollouts) == 2 and len(list((tmp_path / "cells").glob("*.json"))) == 2
    capsys.readouterr()
    assert main(args) == 0
    assert len(rollouts) == 2
    assert f"2 cell(s) read from {tmp_path / 'cells'}" in capsys.readouterr().out
    assert main([*args, "--rerun"]) == 0
    assert len(rollouts) == 4, "--rerun rolls every cell out again"


def test_a_new_open_loop_search_voids_only_that_levels_open_loop_cells(rollouts, monkeypatch, tmp_path):
    from rd2_envs import open_loop

    plans = tmp_path / "open_loop_baselines.json"
    plans.write_text(open_loop.BASELINES_PATH.read_text())
    monkeypatch.setattr(open_loop, "BASELINES_PATH", plans)
    monkeypatch.setattr(open_loop.best_open_loop, "__defaults__", (plans,))
    store_dir = tmp_path / "cells"
    evaluate(CellStore(store_dir))
    entries = json.loads(plans.read_text())
    old = entries["rd2_envs/PegInHole-L2-v0"]["best"]
    entries["rd2_envs/PegInHole-L2-v0"]["best"] = {"actions": [[0.123, 0.0, -1.0, 0.0, 0.0, 0.0]], "segment_steps": 7}
    assert entries["rd2_envs/PegInHole-L2-v0"]["best"] != old
    plans.write_text(json.dumps(entries))
    rollouts.clear()
    store = CellStore(store_dir)
    evaluate(store)
    assert store.reused == 2 and [job.model for job in rollouts] == ["open-loop", "open-loop"]


def test_rd2_evaluate_names_its_tables_after_the_task_too(rollouts, tmp_path):
    for task in ("lap-joint", "peg-in-hole"):
        assert main(["evaluate", "scripted", "--task", task, "--robots", "robotless", "--episodes", "2",
                     "--no-baselines", "--out", str(tmp_path)]) == 0  # fmt: skip
    tasks = {path.name: {row.split(",")[1] for row in path.read_text().splitlines()[1:]} for path in tmp_path.glob("*.csv")}
    expected = {"transfer_scripted_lap-joint_L2.csv": {"lap-joint"}, "transfer_scripted_peg-in-hole_L2.csv": {"peg-in-hole"}}
    assert tasks == expected
