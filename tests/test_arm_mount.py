"""Arm mounts in the assembly env: start poses, the wrench at rest and in contact, twist tracking, Eq. 2 semantics.

Tolerances (stated here, measured by the same scenarios in benchmarks/bench_tracking.py):

- at rest out of contact every mount reads below 0.05 N / 0.005 Nm;
- pressing on the fixture and holding still, every arm reads the robotless wrench within 3 % + 0.5 N (forces) and
  5 % + 0.05 Nm (torques);
- a commanded twist in free space moves the piece like the robotless drive within 0.1 mm and 0.05 degrees over 1 s.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rd2_envs  # noqa: F401
from rd2_envs.robots import ROBOTS
from rd2_envs.spatial import invert, quat_to_matrix, transform_wrench

pytest.importorskip("pybullet")
ARMS = sorted(ROBOTS)
pytestmark = pytest.mark.xdist_group("arm_mount")


def make(robot: str, task: str = "LapJoint", **kwargs):
    return gym.make(f"rd2_envs/{task}-v0", robot=robot, **kwargs).unwrapped


@pytest.fixture(scope="module", params=["robotless", *ARMS])
def env(request):
    e = make(request.param)
    yield e
    e.close()


def hold(env, action, steps):
    info = {}
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        assert not (terminated or truncated), info
    return info


def test_unknown_robot_is_a_clear_error():
    with pytest.raises(ValueError, match=r"kr60.*panda.*robotless.*ur10"):
        make("ur5")


def test_every_robot_reaches_its_start_poses_without_collisions(env):
    """Level-5 starts and a moved assembly: the piece starts where the task asked (lowered by the guarded approach
    onto the fixture), the arm touches nothing."""
    env_moved = make(env.mount.name, target_position_range=0.1, target_rotation_range=np.deg2rad(15.0))
    try:
        for e, seeds in ((env, range(3)), (env_moved, range(3))):
            e.level, e._level = 5, e.task.level(5)
            for seed in seeds:
                e.reset(seed=seed)
                lin, ang = e.task.level(5).sample(np.random.default_rng(0))  # any pose in range works the same
                e.reset(seed=seed, options={"linear_offset": lin, "angular_offset": ang})
                p, q = e.piece_pose_task()
                p_start, R_start = e.task.start_pose(lin, ang)
                # the approach moves the piece straight down; the first contact may nudge it a little
                assert np.allclose(p[:2], p_start[:2], atol=5e-4) and p[2] <= p_start[2] + 1e-6
                assert np.allclose(quat_to_matrix(q), R_start, atol=5e-3)
                arm_body = getattr(e.mount, "arm_body", -1)
                if arm_body >= 0:
                    assert e.mount.last_ik_residual < 1e-5
                    singular = np.linalg.svd(e.mount.arm.jacobian(), compute_uv=False)
                    assert singular[-1] > 0.1, "start pose near a singularity"
                    assert not e.client.getClosestPoints(arm_body, e.fixture, 0.01), "arm within 1 cm of the fixture"
    finally:
        env_moved.close()


def test_held_piece_at_rest_reads_zero(env):
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.01], "angular_offset": [0.0, 0.0, 0.0]})
    p0, _ = env.piece_pose_task()
    info = hold(env, np.zeros(6), 10)
    assert np.abs(info["wrench"][:3]).max() < 0.05 and np.abs(info["wrench"][3:]).max() < 0.005
    assert np.linalg.norm(env.piece_pose_task()[0] - p0) < 1e-4


def press(env):
    """Land the member 40 mm off the notch on the fixed member, tilted 1 degree (an edge contact), hold still."""
    env.reset(seed=0, options={"linear_offset": [0.04, 0.0, 0.0], "angular_offset": np.deg2rad([1.0, 0.0, 0.0])})
    hold(env, [0.0, 0.0, -0.5, 0.0, 0.0, 0.0], 60)  # about 24 mm down: onto the edge, then blocked
    return hold(env, np.zeros(6), 5)["wrench"]


@pytest.fixture(scope="module")
def robotless_press():
    e = make("robotless")
    try:
        return press(e)
    finally:
        e.close()


@pytest.mark.parametrize("robot", ARMS)
def test_pressing_reads_the_same_wrench_as_robotless(robot, robotless_press):
    e = make(robot)
    try:
        wrench = press(e)
    finally:
        e.close()
    assert robotless_press[2] > 20.0 and np.abs(robotless_press[3:]).max() > 0.1  # a real, off-centre contact
    assert np.allclose(wrench[:3], robotless_press[:3], rtol=0.03, atol=0.5), (wrench, robotless_press)
    assert np.allclose(wrench[3:], robotless_press[3:], rtol=0.05, atol=0.05), (wrench, robotless_press)


@pytest.fixture(scope="module", params=ARMS)
def arm_env(request):
    e = make(request.param)
    yield e
    e.close()


def test_arm_reading_is_the_tool_reading_carried_through_the_flange_frame(arm_env):
    """Eq. 2 carries the flange-frame reading back to the tool's own sensor frame.

    The raw load is the same physics in another frame (equal to rounding); the gravity-compensated readings differ
    by the payload weight times the wrist's deflection, because an arm compensates with the flange orientation
    from its joint angles, not with the tool's true orientation (about 1 degree under this contact).
    """
    env = arm_env
    env.reset(seed=0, options={"linear_offset": [0.04, 0.0, 0.0], "angular_offset": np.deg2rad([1.0, 0.0, 0.0])})
    hold(env, [0.0, 0.0, -0.5, 0.0, 0.0, 0.0], 55)
    mount, tool = env.mount, env.tool
    R_ab, t_ab = mount.flange_T_sensor
    assert np.allclose(R_ab[:, 2], [0.0, 0.0, -1.0], atol=1e-9)  # coaxial, facing the flange
    R_ba, t_ba = invert(R_ab, t_ab)
    h_a = mount.flange_wrench()
    _, R_flange = mount.arm.flange_pose()
    weight_a = tool.payload_mass * (R_flange.T @ np.array([0.0, 0.0, -9.81]))
    raw_a = h_a + np.concatenate([weight_a, np.cross(R_ab @ tool.payload_com + t_ab, weight_a)])
    _, q_tool = env.client.getBasePositionAndOrientation(tool.body)
    raw_b = tool.read_wrench() + tool.gravity_wrench(quat_to_matrix(q_tool))
    assert np.allclose(transform_wrench(raw_a, R_ba, t_ba), raw_b, atol=1e-9)
    assert not np.allclose(raw_a, raw_b, atol=1.0)  # the flange frame really is another frame
    h_b, h_tool = transform_wrench(h_a, R_ba, t_ba), tool.read_wrench()
    assert np.abs(h_tool[2]) > 10.0
    assert np.allclose(h_b, h_tool, atol=1.0)
    assert np.allclose(h_b[3:], h_tool[3:], atol=0.1)


def free_motion(robot: str):
    e = make(robot)
    try:
        e.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
        p0, q0 = e.piece_pose_task()
        info = hold(e, [0.5, -0.3, 0.2, 0.4, -0.4, 0.6], 25)  # 1 s at 25 Hz
        p1, q1 = e.piece_pose_task()
        return p1 - p0, quat_to_matrix(q1) @ quat_to_matrix(q0).T, info["wrench"]
    finally:
        e.close()


@pytest.fixture(scope="module")
def robotless_motion():
    return free_motion("robotless")


@pytest.mark.parametrize("robot", ARMS)
def test_commanded_twist_is_tracked(robot, robotless_motion):
    dp_ref, dR_ref, _ = robotless_motion
    dp, dR, wrench = free_motion(robot)
    assert np.linalg.norm(dp_ref) > 0.005  # it moved (about 1.2 cm)
    assert np.linalg.norm(dp - dp_ref) < 1e-4
    angle = np.degrees(np.arccos(np.clip((np.trace(dR @ dR_ref.T) - 1) / 2, -1, 1)))
    assert angle < 0.05
    assert np.abs(wrench[:3]).max() < 0.5  # free motion reads no contact


def test_a_start_out_of_reach_is_a_clear_error():
    """An assembly moved 1.5 m away from where the Panda was installed: reset says so instead of starting wrong."""
    e = make("panda")
    try:
        with pytest.raises(RuntimeError, match="panda: start pose out of reach"):
            e.reset(seed=0, options={"target_position": [1.5, 0.0, 0.0]})
    finally:
        e.close()


@pytest.mark.parametrize("robot", ARMS)
def test_peg_in_hole_tool_at_rest_reads_zero_on_every_arm(robot):
    """The lighter Panda-hand tool of the peg task: the same zero reading, the same start pose."""
    e = make(robot, task="PegInHole")
    try:
        e.reset(seed=3, options={"linear_offset": [0.0, 0.0, 0.02]})  # the approach ends in free space
        p0, _ = e.piece_pose_task()
        info = hold(e, np.zeros(6), 10)
        assert np.abs(info["wrench"][:3]).max() < 0.05 and np.abs(info["wrench"][3:]).max() < 0.005
        assert np.linalg.norm(e.piece_pose_task()[0] - p0) < 1e-4
    finally:
        e.close()
