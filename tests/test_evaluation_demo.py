"""``rd2 demo``: shipped policies when present, otherwise the scripted controller, and it says which."""

from __future__ import annotations

import pytest

from sb3_rd2 import evaluation
from sb3_rd2.cli import main
from sb3_rd2.commands import demo


@pytest.fixture
def recorded(monkeypatch):
    """Replace the rollouts by a record of what the demo asked for (the rollouts are tested elsewhere)."""
    calls = []

    def fake_evaluate(model, task, robots, conditions, episodes, level, jobs, on_cell, store):
        calls.append(
            {"model": model, "task": task, "robots": tuple(robots), "conditions": conditions, "episodes": episodes,
             "level": level, "store": store.directory}
        )  # fmt: skip
        return [
            evaluation.Cell(m, task, level, r, c, episodes, episodes, 30.0, 60.0, 0, 0.1)
            for r in robots
            for c in conditions
            for m in (evaluation.policy_name(model), *evaluation.BASELINES)
        ]

    monkeypatch.setattr(evaluation, "evaluate_transfer", fake_evaluate)
    return calls


def test_demo_without_shipped_policies_runs_the_scripted_controller_and_says_so(recorded, monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(demo, "shipped_policy", lambda task: None)
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("no shipped policy") == 2 and "scripted force-guided controller" in out
    assert [c["model"] for c in recorded] == ["scripted", "scripted"]
    assert all(c["episodes"] <= 5 and c["robots"] == evaluation.ROBOTS for c in recorded)
    assert [c["conditions"] for c in recorded] == [
        evaluation.PAPER_TABLES["lap-joint"],
        evaluation.PAPER_TABLES["peg-in-hole"],
    ]
    assert all(c["level"] == 2 for c in recorded), "the tables use starts that the open-loop baseline fails"
    assert "Table II (lap-joint, level 2 starts)" in out and "Table III (peg-in-hole, level 2 starts)" in out
    assert (tmp_path / "table_II_lap-joint.md").exists() and (tmp_path / "table_III_peg-in-hole.csv").exists()


def test_demo_uses_a_shipped_policy_when_there_is_one(recorded, monkeypatch, tmp_path, capsys):
    shipped = tmp_path / "rd2_lap_joint_L5.zip"
    shipped.write_bytes(b"")
    monkeypatch.setattr(demo, "shipped_policy", lambda task: str(shipped) if task == "lap-joint" else None)
    assert main(["demo", "--episodes", "10", "--out", str(tmp_path)]) == 0
    assert recorded[0]["model"] == str(shipped) and recorded[0]["episodes"] == 10
    assert recorded[1]["model"] == "scripted"
    out = capsys.readouterr().out
    assert "running the shipped policy" in out
    stale = demo.SHIPPED_STALE["lap-joint"]
    assert ("STALE until retrained" in out) == stale and ("(stale policy)" in out) == stale
    assert ("from its own experience" in out) == (not stale)


def test_demo_marks_a_stale_shipped_policy(recorded, monkeypatch, tmp_path, capsys):
    shipped = tmp_path / "rd2_peg_in_hole_L1.zip"
    shipped.write_bytes(b"")
    monkeypatch.setattr(demo, "shipped_policy", lambda task: str(shipped) if task == "peg-in-hole" else None)
    monkeypatch.setitem(demo.SHIPPED_STALE, "peg-in-hole", True)
    assert main(["demo", "--episodes", "10", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "STALE until retrained" in out and "rd2_peg_in_hole_L1.zip (stale policy)" in out
    assert "Table II (lap-joint, level 2 starts): scripted on four mounts" in out
