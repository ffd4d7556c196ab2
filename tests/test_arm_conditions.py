"""The evaluation conditions that probe the arm: gains x0.5 / x2, one more cycle of latency, a 20 % payload error,
the cell's speed bound from the force rating."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_rd2 import evaluation
from sb3_rd2.evaluation import CONDITIONS

pytest.importorskip("pybullet")


def _rated_at(mount, press: float, slows: bool) -> bool:
    """The cell's speed bound holds its press at ``press``; it is below the policy's top speed only where ``slows``."""
    from rd2_envs.units import MAX_LINEAR_SPEED

    loop = mount.admittance
    held = loop.stiffness[:3] * loop.max_lead + loop.damping[:3] * loop.max_speed
    return bool(np.allclose(held, press) and (loop.max_speed < MAX_LINEAR_SPEED).any() == slows)


@pytest.mark.parametrize("robot", ["panda", "ur10", "kr60"])
def test_arm_conditions_reach_the_arms_controller(robot):
    nominal = evaluation.make_env("peg-in-hole", robot, 1, CONDITIONS["nominal"]).unwrapped.mount
    try:
        for name, check in (
            ("arm-gains-x0.5", lambda m: np.allclose(m.servo.stiffness, 0.5 * nominal.servo.stiffness)),
            ("arm-gains-x2", lambda m: np.allclose(m.servo.damping, 2.0 * nominal.servo.damping)),
            ("arm-latency+1", lambda m: m.setpoints.latency_cycles == nominal.setpoints.latency_cycles + 1),
            ("payload-error-20", lambda m: m._model_mass == pytest.approx(1.2 * nominal._model_mass)),
            ("arm-rated-speed", lambda m: _rated_at(m, evaluation.RATED_PRESS, slows=robot == "kr60")),
        ):
            env = evaluation.make_env("peg-in-hole", robot, 1, CONDITIONS[name])
            try:
                assert CONDITIONS[name].arm_only and check(env.unwrapped.mount), name
            finally:
                env.close()
    finally:
        nominal.close()


def test_arm_conditions_have_no_robotless_cell():
    cells = evaluation.evaluate_transfer(
        "scripted",
        task="peg-in-hole",
        robots=["robotless", "ur10"],
        conditions=["nominal", "arm-latency+1"],
        episodes=1,
        baselines=False,
    )
    assert [(c.robot, c.condition) for c in cells] == [
        ("robotless", "nominal"),
        ("ur10", "nominal"),
        ("ur10", "arm-latency+1"),
    ]
    table = evaluation.markdown_table(cells)
    assert "latency +1 cycle" in table and "| Robotless |" in table and "n/a" in table
