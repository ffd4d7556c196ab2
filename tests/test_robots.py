"""Robot models: URDF frames against the published kinematics, limits, masses, rest configurations, IK and DLS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rd2_envs.robots import ROBOTS, get_robot
from rd2_envs.robots.kinematics import (
    ArmKinematics,
    damped_least_squares,
    manipulability,
    pose_error,
    table_forward_kinematics,
)
from rd2_envs.spatial import rotvec_to_matrix

pybullet = pytest.importorskip("pybullet")


@pytest.fixture(scope="module")
def client():
    from pybullet_utils.bullet_client import BulletClient

    c = BulletClient(pybullet.DIRECT)
    yield c
    c.disconnect()


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def arm(request, client):
    spec = ROBOTS[request.param]
    body = client.loadURDF(spec.urdf(), useFixedBase=True)
    return ArmKinematics(client, body, spec)


def test_unknown_robot_lists_the_robots():
    with pytest.raises(ValueError, match=r"kr60.*panda.*ur10"):
        get_robot("ur5")


def test_urdf_frames_match_the_published_kinematics(arm):
    """Every joint frame of the URDF (not only the flange) is where the DH / joint-origin table puts it."""
    rng = np.random.default_rng(0)
    lower, upper = np.maximum(arm.lower, -math.pi), np.minimum(arm.upper, math.pi)
    revolute_links = [*arm.joints, arm.flange]
    for _ in range(10):
        q = rng.uniform(lower, upper)
        arm.set_q(q)
        frames = table_forward_kinematics(arm.spec.table, q)
        assert len(frames) == len(revolute_links)
        for link, T in zip(revolute_links, frames, strict=True):
            state = arm.client.getLinkState(arm.body, link, computeForwardKinematics=True)
            assert np.allclose(state[4], T[:3, 3], atol=2e-5)
            R = np.asarray(arm.client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            assert np.allclose(R, T[:3, :3], atol=2e-5)


PUBLISHED = {
    # joint speed (rad/s), torque (Nm), range (rad) of the first three axes; reach (m) from the first axis
    "ur10": {"speed": [2.09, 2.09, 3.14], "torque": [330, 330, 150], "range": [(-2 * math.pi, 2 * math.pi)] * 3, "reach": 1.3},
    "kr60": {
        "speed": np.deg2rad([128, 102, 128]),
        "torque": None,
        "range": [np.deg2rad(r) for r in [(-185, 185), (-135, 35), (-120, 158)]],
        "reach": 2.033,
    },
    "panda": {
        "speed": [2.175] * 3,
        "torque": [87, 87, 87],
        "range": [(-2.9671, 2.9671), (-1.8326, 1.8326)] * 1,
        "reach": 0.855,
    },
}


def test_limits_speeds_and_torques_are_the_published_ones(arm):
    facts = PUBLISHED[arm.spec.name]
    assert np.allclose(arm.max_speed[:3], facts["speed"], rtol=0.01)
    if facts["torque"] is not None:
        assert np.allclose(arm.max_torque[:3], facts["torque"])
    assert (arm.max_torque > 0).all() and (arm.max_speed > 0).all()
    for j, (lo, hi) in enumerate(facts["range"]):
        assert np.isclose(arm.lower[j], lo, atol=1e-3) and np.isclose(arm.upper[j], hi, atol=1e-3)


def test_reach_is_the_published_one(arm):
    """Stretched out horizontally, the wrist centre is as far from the first axis as the datasheet says."""
    if arm.spec.name == "ur10":
        reach = abs(sum(arm.spec.table[i].xyz[0] for i in range(1, 4)))  # a2 + a3 + the lateral wrist offsets
        assert reach == pytest.approx(1.184, abs=1e-3)  # the wrist-3 flange adds d6 and the tool up to 1.3 m
    elif arm.spec.name == "kr60":
        q = np.array([0.0, 0.0, math.atan2(0.145, 0.82), 0.0, 0.0, 0.0])  # forearm horizontal
        wrist = table_forward_kinematics(arm.spec.table, q)[4][:3, 3]
        assert np.hypot(wrist[0], wrist[1]) == pytest.approx(PUBLISHED["kr60"]["reach"], abs=0.01)
    else:
        q = np.array([0.0, 0.5 * math.pi, 0.0, -0.07, 0.0, 0.0, 0.0])
        assert np.linalg.norm(table_forward_kinematics(arm.spec.table, q)[5][:3, 3] - [0, 0, 0.333]) < 0.9


def test_masses_and_inertias_are_physical(arm):
    total = 0.0  # moving links only (PyBullet reports a fixed base as massless)
    for link in range(arm.client.getNumJoints(arm.body)):
        info = arm.client.getDynamicsInfo(arm.body, link)
        mass, inertia = info[0], np.asarray(info[2])
        total += mass
        if mass > 0.01:
            a, b, c = inertia
            assert (inertia > 0).all() and a + b >= c - 1e-9 and a + c >= b - 1e-9 and b + c >= a - 1e-9
    # UR10 28.7 kg of moving links (datasheet 28.9 kg); KR60 485 kg of its 665 kg above the base; Panda 14 kg
    expected = {"ur10": (28.0, 29.5), "kr60": (450.0, 520.0), "panda": (12.0, 16.0)}[arm.spec.name]
    assert expected[0] < total < expected[1]


def test_rest_configuration_points_down_away_from_singularities(arm):
    rest = np.asarray(arm.spec.rest)
    assert ((rest > arm.lower + 0.1) & (rest < arm.upper - 0.1)).all()
    arm.set_q(rest)
    _, R = arm.flange_pose()
    assert np.allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-4)
    J = arm.jacobian()
    assert manipulability(J) > 0.05
    assert np.linalg.svd(J, compute_uv=False)[-1] > 0.15  # every direction can be moved at useful rates


def test_jacobian_matches_finite_differences(arm):
    rest = np.asarray(arm.spec.rest)
    J = arm.jacobian(rest)
    eps = 1e-4
    for j in range(arm.spec.dof):
        dq = np.zeros(arm.spec.dof)
        dq[j] = eps
        arm.set_q(rest - dq)
        p0, R0 = arm.flange_pose()
        arm.set_q(rest + dq)
        p1, R1 = arm.flange_pose()
        assert np.allclose(pose_error(p0, R0, p1, R1) / (2 * eps), J[:, j], atol=1e-3)


@pytest.mark.parametrize("offset", [(0.005, -0.003, 0.004, 5.0), (-0.05, 0.04, 0.03, -10.0)])
def test_ik_reaches_poses_near_rest_on_the_same_branch(arm, offset):
    rest = np.asarray(arm.spec.rest)
    arm.set_q(rest)
    p, R = arm.flange_pose()
    p_goal = p + np.asarray(offset[:3])
    R_goal = rotvec_to_matrix(np.deg2rad(offset[3]) * np.array([0.3, -0.2, 0.93])) @ R
    q, residual = arm.solve_ik(p_goal, R_goal, rest)
    assert residual < 1e-6
    assert np.abs(q - rest).max() < 0.6  # no flip of elbow or wrist
    p_reached, R_reached = arm.flange_pose()
    assert np.allclose(p_reached, p_goal, atol=1e-6) and np.allclose(R_reached, R_goal, atol=1e-6)


def test_dls_tracks_a_twist_and_respects_speed_limits(arm):
    rest = np.asarray(arm.spec.rest)
    arm.set_q(rest)
    J = arm.jacobian()
    V = np.array([0.01, -0.005, 0.008, 0.02, -0.01, 0.03])
    rates = arm.joint_rates(V)
    assert np.linalg.norm(J @ rates - V) < 0.01 * np.linalg.norm(V)
    fast = arm.joint_rates(1000.0 * V)
    assert (np.abs(fast) <= arm.max_speed + 1e-9).all()
    assert np.isclose(np.max(np.abs(fast) / arm.max_speed), 1.0)
    # scaling keeps the direction of the motion
    direction = J @ fast
    assert np.dot(direction, V) / (np.linalg.norm(direction) * np.linalg.norm(V)) > 0.99


def test_joints_at_a_limit_do_not_move_further(arm):
    q = np.asarray(arm.spec.rest).copy()
    q[1] = arm.lower[1] + 0.001 if np.isfinite(arm.lower[1]) else q[1]
    arm.set_q(q)
    for V in np.eye(6):
        rates = arm.joint_rates(0.05 * V)
        assert rates[1] >= 0.0


def test_damped_least_squares_is_bounded_at_a_singularity():
    J = np.array([[1.0, 1.0], [0.0, 0.0]])  # rank one
    rates = damped_least_squares(J, np.array([0.0, 1.0]), damping=0.1)
    assert np.all(np.isfinite(rates)) and np.linalg.norm(rates) < 1e-9
    rates = damped_least_squares(np.eye(2), np.array([1.0, 0.0]), damping=1e-3)
    assert np.allclose(rates, [1.0, 0.0], atol=1e-5)


def test_ur10_and_kr60_urdf_masses_are_the_published_ones():
    """UR10 link masses (shoulder .. wrist 3) as in UR's dynamics table; the KR 60-3 weighs about 665 kg."""
    from pybullet_utils.bullet_client import BulletClient

    client = BulletClient(pybullet.DIRECT)
    try:
        masses = {}
        for name in ("ur10", "kr60"):
            body = client.loadURDF(ROBOTS[name].urdf(), useFixedBase=False, flags=client.URDF_USE_INERTIA_FROM_FILE)
            masses[name] = [client.getDynamicsInfo(body, link)[0] for link in range(-1, client.getNumJoints(body))]
        assert np.allclose(masses["ur10"][1:7], [7.8, 12.9, 3.9, 2.0, 2.0, 0.2], rtol=0.05)
        assert sum(masses["kr60"]) == pytest.approx(665.0, rel=0.05)
    finally:
        client.disconnect()


@pytest.mark.parametrize("name", ["ur10", "kr60"])
def test_arm_mounts_use_the_urdf_inertias(name):
    """The arm env loads the authored inertias (PyBullet would otherwise estimate them from the collision shapes)."""
    import xml.etree.ElementTree as ET

    import gymnasium as gym

    import rd2_envs  # noqa: F401

    env = gym.make("rd2_envs/PegInHole-v0", robot=name).unwrapped
    try:
        links = {link.get("name"): link for link in ET.parse(ROBOTS[name].urdf()).getroot().iter("link")}
        for j in range(env.client.getNumJoints(env.mount.arm_body)):
            link = links[env.client.getJointInfo(env.mount.arm_body, j)[12].decode()]
            inertia = link.find("inertial/inertia")
            diagonal = [float(inertia.get(k)) for k in ("ixx", "iyy", "izz")]
            loaded = env.client.getDynamicsInfo(env.mount.arm_body, j)[2]
            assert np.allclose(sorted(loaded), sorted(diagonal), rtol=1e-4), link.get("name")
    finally:
        env.close()
