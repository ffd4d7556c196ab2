"""Arm mounts in the assembly env: the arm carries and drives the tool, and the F/T reading comes from the flange.

Tolerances (stated here; the same scenarios are measured by benchmarks/bench_tracking.py):

- at rest out of contact every mount reads below 0.05 N / 0.005 Nm and the piece stays within 0.1 mm;
- a known force and torque on the held piece is read within 1 % + 0.05 N / 0.01 Nm on every mount;
- pressing flat on the fixture and holding still for 1 s, every arm reads the robotless press force within 12 %,
  and its reading is the contact's normal force within 5 % + 0.5 N;
- a commanded 12 mm / 4 deg move is tracked within 0.2 mm and 0.05 degrees on every arm.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import rd2_envs  # noqa: F401
from rd2_envs.robots import ROBOTS
from rd2_envs.robots.controllers import CONTROLLERS
from rd2_envs.spatial import quat_to_matrix, rotation_angle, rotvec_to_matrix

pytest.importorskip("pybullet")
ARMS = sorted(ROBOTS)
pytestmark = pytest.mark.xdist_group("arm_mount")
HOLD = np.zeros(6, dtype=np.float32)


def make(robot: str, task: str = "LapJoint", **kwargs):
    """An env whose episodes start at rest at the start pose: these tests probe the mount from a known state (the
    guarded approach that lowers the piece onto the fixture is tested in tests/test_envs.py). No tare either: its
    hold at the start moves the arms' pieces by up to 4 um and fills the interface's latency pipeline."""
    kwargs.setdefault("guarded_approach", False)
    kwargs.setdefault("sensor_tare", False)
    kwargs.setdefault("workspace", None)  # some start tens of millimetres up in free space
    # an ideal sensor: the cell's force loop reads the sensor's error as the policy does, and an untared offset
    # would move the held piece
    kwargs.setdefault("sensor_noise", (0.0, 0.0))
    kwargs.setdefault("sensor_bias", (0.0, 0.0))
    return gym.make(f"rd2_envs/{task}-v0", robot=robot, **kwargs).unwrapped


@pytest.fixture(scope="module", params=["robotless", *ARMS])
def env(request):
    e = make(request.param)
    yield e
    e.close()


@pytest.fixture(scope="module", params=ARMS)
def arm_env(request):
    e = make(request.param)
    yield e
    e.close()


def hold(env, action, steps):
    info = {}
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
        assert not (terminated or truncated), info
    return info


def with_physics_hook(env, hook):
    """Run ``hook()`` before every physics step of ``env`` (external loads are cleared after each step)."""
    step = env._step_physics

    def hooked():
        hook()
        step()

    env._step_physics = hooked
    return step


def test_unknown_robot_is_a_clear_error():
    with pytest.raises(ValueError, match=r"kr60.*panda.*robotless.*ur10"):
        make("ur5")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"robot": "ur10", "arm_torque_scale": -1.0}, "arm_torque_scale must be >= 0"),
        ({"robot": "kr60", "arm_gain_scale": 0.0}, "arm_gain_scale must be > 0"),
        ({"robot": "panda", "arm_extra_latency": 0.5}, "arm_extra_latency must be an int >= 0"),
        ({"robot": "ur10", "payload_mass_error": -1.0}, "payload_mass_error must be > -1"),
        ({"robot": "kr60", "mount_kwargs": {"rated_press": 0.0}}, r"rated_press must be None or > 0 \(N\)"),
        ({"arm_torque_scale": 0.0}, r"\['arm_torque_scale'\] apply to arm mounts only"),
    ],
)
def test_arm_options_are_checked(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("rd2_envs/PegInHole-L1-v0", **kwargs)


def test_every_robot_reaches_its_start_poses_without_collisions(env):
    """Level-5 starts and a moved assembly: the piece starts exactly where the task asked, the arm touches nothing."""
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
                assert np.allclose(p, p_start, atol=1e-6) and np.allclose(quat_to_matrix(q), R_start, atol=1e-6)
                arm_body = getattr(e.mount, "arm_body", -1)
                if arm_body >= 0:
                    assert e.mount.last_ik_residual < 1e-5
                    assert e.mount.mounting_error()[0] < 1e-9, "the tool starts bolted on the flange"
                    singular = np.linalg.svd(e.mount.arm.jacobian(), compute_uv=False)
                    assert singular[-1] > 0.1, "start pose near a singularity"
                    assert not e.client.getClosestPoints(arm_body, e.fixture, 0.01), "arm within 1 cm of the fixture"
    finally:
        env_moved.close()


def test_held_piece_at_rest_reads_zero(env):
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.01], "angular_offset": [0.0, 0.0, 0.0]})
    p0, _ = env.piece_pose_task()
    info = hold(env, HOLD, 10)
    assert np.abs(info["wrench"][:3]).max() < 0.05 and np.abs(info["wrench"][3:]).max() < 0.005
    assert np.linalg.norm(env.piece_pose_task()[0] - p0) < 1e-4


@pytest.mark.parametrize("robot", ARMS)
def test_arm_collides_with_the_fixture_and_is_bolted_to_the_tool(robot):
    e = make(robot)
    try:
        arm, tool, fixture = e.mount.arm_body, e.tool.body, e.fixture
        assert e.client.getConstraintInfo(e.mount.mounting)[:4] == (arm, e.mount.arm.flange, tool, -1)
        assert e.client.getConstraintInfo(e.mount.mounting)[4] == e.client.JOINT_FIXED
        e.client.resetBasePositionAndOrientation(fixture, *e.client.getLinkState(arm, e.mount.arm.joints[2])[:2])
        e.client.performCollisionDetection()
        assert e.client.getContactPoints(arm, fixture), "the elbow inside the fixture touches it"
    finally:
        e.close()


@pytest.mark.parametrize("robot", ARMS)
def test_a_limp_arm_can_neither_hold_nor_drive_the_piece(robot):
    """With zero joint torques the tool falls, and a commanded lift does not lift it (a powered arm does both)."""
    for scale in (1.0, 0.0):
        e = make(robot, task="PegInHole", arm_torque_scale=scale)
        try:
            e.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.03], "angular_offset": [0.0, 0.0, 0.0]})
            p0 = e.piece_pose_task()[0]
            e.step(HOLD)
            drop = p0[2] - e.piece_pose_task()[0][2]
            for _ in range(12):  # 0.5 s up at full speed: 10 mm
                _, _, terminated, truncated, _ = e.step(np.array([0, 0, 1, 0, 0, 0], dtype=np.float32))
                if terminated or truncated:
                    break
            miss = np.linalg.norm(e.piece_pose_task()[0] - (p0 + np.array([0.0, 0.0, 0.01])))
        finally:
            e.close()
        if scale:
            assert abs(drop) < 1e-4 and miss < 1e-3, (drop, miss)
        else:
            assert drop > 3e-3, f"{robot}: a limp arm drops the tool (free fall: 8 mm in a control step)"
            assert miss > 0.01, miss


@pytest.mark.parametrize("robot", ARMS)
def test_a_limp_arm_fails_every_episode(robot):
    """The scripted controller never assembles with a limp arm.

    The limp KR60's 485 kg of links collapse onto the peg and ram it into the hole below within two control steps
    at about 1 800 N; the seating test alone would count that as seated, the sensor's force rating ends it as a
    protective stop (``CONTACT_FORCE_LIMIT``).
    """
    # no tare hold: a limp arm would drop the tool during it, before the start height is read
    e = gym.make("rd2_envs/PegInHole-L1-v0", robot=robot, arm_torque_scale=0.0, guarded_approach=False, sensor_tare=False)
    controller = e.unwrapped.scripted_controller()
    try:
        for seed in range(3):
            obs, _ = e.reset(seed=seed)
            controller.reset()
            start_height = e.unwrapped.piece_pose_task()[0][2]
            for _ in range(100):  # 4 s: the scripted controller seats a held peg in about 1 s
                obs, _, terminated, truncated, info = e.step(controller(obs))
                assert not info["is_success"]
                if terminated or truncated:
                    break
            # the tool fell: out of the task (a simulation error, or out of the search region), into a protective stop,
            # or onto the fixture
            fell = start_height - e.unwrapped.piece_pose_task()[0][2] > 5e-3
            assert "sim_error" in info or "workspace_exit" in info or "protective_stop" in info or fell
            if robot == "kr60":
                assert "protective_stop" in info and terminated and not truncated, info
    finally:
        e.close()


def test_pushing_an_arm_link_moves_the_piece(arm_env):
    """A push on the elbow reaches the piece through the joints (the servo is stiff but not rigid)."""
    env, mount, client = arm_env, arm_env.mount, arm_env.client
    elbow = mount.arm.joints[3 if mount.spec.name == "panda" else 2]
    push = {"panda": 100.0, "ur10": 300.0, "kr60": 3000.0}[mount.spec.name]
    moved = []
    for force in (0.0, push):
        env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
        p0, _ = env.piece_pose_task()

        def apply(force=force):
            position = client.getLinkState(mount.arm_body, elbow)[0]
            client.applyExternalForce(mount.arm_body, elbow, [0.0, force, 0.0], position, client.WORLD_FRAME)

        step = with_physics_hook(env, apply)
        try:
            largest = 0.0
            for _ in range(10):
                env.step(HOLD)
                largest = max(largest, float(np.linalg.norm(env.piece_pose_task()[0] - p0)))
        finally:
            env._step_physics = step
        moved.append(largest)
    assert moved[1] > 5e-6 and moved[1] > 20 * moved[0], moved


def test_a_known_load_on_the_piece_is_read_through_the_flange(env):
    """A force off the piece centre (so also a torque) is read in the robotless sensor frame on every mount."""
    _check_a_known_load(env)


def _check_a_known_load(env) -> None:
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.03], "angular_offset": [0.0, 0.0, 0.0]})
    client, tool = env.client, env.tool
    force, arm = np.array([5.0, -3.0, 20.0]), np.array([0.01, 0.02, 0.0])

    def point():
        pos, quat = client.getLinkState(tool.body, tool.piece_link)[4:6]
        return np.asarray(pos) + quat_to_matrix(quat) @ arm

    step = with_physics_hook(
        env, lambda: client.applyExternalForce(tool.body, tool.piece_link, list(force), list(point()), client.WORLD_FRAME)
    )
    try:
        info = hold(env, HOLD, 40)
    finally:
        env._step_physics = step
    p_s, R_s = tool.sensor_pose()
    f_s = R_s.T @ force
    expected = np.concatenate([f_s, np.cross(R_s.T @ (point() - p_s), f_s)])
    assert np.allclose(info["wrench"][:3], expected[:3], rtol=0.01, atol=0.05), (info["wrench"], expected)
    assert np.allclose(info["wrench"][3:], expected[3:], rtol=0.01, atol=0.01), (info["wrench"], expected)


def test_the_reading_is_the_mounting_joints_reaction(arm_env, monkeypatch):
    """The observation is computed from ``getConstraintState`` of the flange-tool joint, nothing else."""
    env, mount = arm_env, arm_env.mount
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
    hold(env, HOLD, 3)
    original = env.client.getConstraintState

    def offset(constraint):
        load = list(original(constraint))
        return [*load[:2], load[2] + 10.0, *load[3:]] if constraint == mount.mounting else load

    mount.clear_samples()
    mount.sense()
    clean = mount.wrench()
    monkeypatch.setattr(env.client, "getConstraintState", offset)
    mount.sense()
    reading = mount.wrench()
    # 10 N more load up on the flange is 10 N more external force up on the tool, in the sensor frame
    _, R_s = env.tool.sensor_pose()
    assert np.allclose(reading - clean, np.concatenate([R_s.T @ [0.0, 0.0, 10.0], np.zeros(3)]), atol=1e-3)


def press(env, hold_steps=25):
    """Land the lap member flat on the fixed member's top (x offset beyond the clearance), push at half speed,
    then hold still: the admittance bound (the training drive's) sets the press force. (At full speed the stiff
    KR60 overshoots past the 500 N protective stop for a few steps before its loop catches up, about 560 N; at
    half speed it peaks near 300 N.)"""
    env.reset(seed=0, options={"linear_offset": [0.006, 0.0, 0.003], "angular_offset": [0.0, 0.0, 0.0]})
    hold(env, [0.0, 0.0, -0.5, 0.0, 0.0, 0.0], 60)
    readings = [hold(env, HOLD, 1)["wrench"] for _ in range(hold_steps - 5)]
    normals: list[float] = []
    # the vertical part of the contact normals (the legs may also rub the fixed member's sides), at every physics
    # step of the control steps the reading averages: the bolted KR60's contact swings within a control step
    step = env._step_physics

    def step_and_record():
        step()
        normals.append(sum(c[9] * abs(c[7][2]) for c in env.client.getContactPoints(env.tool.body, env.fixture)))

    env._step_physics = step_and_record
    readings += [hold(env, HOLD, 1)["wrench"] for _ in range(5)]
    env._step_physics = step
    return np.mean(readings[-5:], axis=0), float(np.mean(normals))


@pytest.fixture(scope="module")
def robotless_press():
    e = make("robotless")
    try:
        return press(e)
    finally:
        e.close()


def test_pressing_reads_the_contact_force_and_the_robotless_press(arm_env, robotless_press):
    wrench, normal = press(arm_env)
    reference, _ = robotless_press
    assert reference[2] == pytest.approx(50.0, rel=0.02)  # the drive's bound: 20 N/mm times 2.5 mm
    assert wrench[2] == pytest.approx(reference[2], rel=0.12), (wrench, reference)
    assert wrench[2] == pytest.approx(normal, rel=0.05, abs=0.5), (wrench, normal)
    assert np.linalg.norm(wrench[:2]) <= arm_env.friction * wrench[2] + 0.5


def move(robot):
    """Command 12 mm (down and sideways) and 4 degrees about y over 1.2 s, then hold 0.6 s (the Panda's tool rings
    in z after the stop, about 1 N decaying over 0.5 s, a little slower with the coupled admittance)."""
    e = make(robot)
    try:
        e.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
        p0, q0 = e.piece_pose_task()
        v = np.array([0.6, 0.0, -0.8]) * 0.012 / 1.2
        w = np.array([0.0, 1.0, 0.0]) * np.deg2rad(4.0) / 1.2
        hold(e, np.concatenate([v / 0.02, w / np.deg2rad(5.0)]), 30)
        info = hold(e, HOLD, 15)
        p1, q1 = e.piece_pose_task()
        angle = rotation_angle(quat_to_matrix(q1) @ quat_to_matrix(q0).T @ rotvec_to_matrix(w * 1.2).T)
        return float(np.linalg.norm(p1 - p0 - v * 1.2)), float(np.degrees(angle)), info["wrench"]
    finally:
        e.close()


@pytest.mark.parametrize("robot", ARMS)
def test_a_commanded_12mm_4deg_move_is_tracked(robot):
    error_m, error_deg, wrench = move(robot)
    assert error_m < 2e-4 and error_deg < 0.05, (error_m, error_deg)
    assert np.abs(wrench[:3]).max() < 0.5  # free motion reads no contact


@pytest.mark.parametrize("robot", ARMS)
def test_the_interface_updates_at_the_robots_rate_with_its_latency(robot):
    """The joint setpoint rates change only at the interface's ticks, and a command shows after the latency."""
    e = make(robot)
    try:
        mount, spec = e.mount, CONTROLLERS[robot]
        e.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
        mount.command(np.array([0.01, 0.0, 0.0]), np.zeros(3))
        changes, last, largest = [], mount.setpoints.qdot_d.copy(), 0.0
        for step in range(round(spec.physics_hz * 0.04)):  # one control step
            mount.substep(mount.physics_dt)
            e._step_physics()
            mount.sense()
            if not np.array_equal(mount.setpoints.qdot_d, last):
                changes.append(step)
                largest = max(largest, float(np.abs(mount.setpoints.qdot_d - last).max()))
                last = mount.setpoints.qdot_d.copy()
        per_tick = round(spec.physics_hz / spec.rate_hz)
        assert changes and all(step % per_tick == 0 for step in changes)
        assert changes[0] == spec.latency_cycles * per_tick, "the first command arrives after the latency"
        assert mount.setpoints.acceleration == spec.acceleration
        if spec.acceleration is not None:  # the UR10's speedj ramps the leading joint at its acceleration
            assert largest == pytest.approx(spec.acceleration / spec.rate_hz)
    finally:
        e.close()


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
        info = hold(e, HOLD, 10)
        assert np.abs(info["wrench"][:3]).max() < 0.05 and np.abs(info["wrench"][3:]).max() < 0.005
        assert np.linalg.norm(e.piece_pose_task()[0] - p0) < 1e-4
    finally:
        e.close()


@pytest.mark.parametrize("robot", ARMS)
def test_a_payload_mass_error_biases_the_reading_by_the_weight_error(robot):
    """Told the tool is 20 % heavier, the controller compensates too much weight: the reading is off by 0.2 m g."""
    e = make(robot, payload_mass_error=0.2)
    try:
        e.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
        info = hold(e, HOLD, 20)
        # the excess compensation reads as a force lifting the tool: +z in the sensor frame
        assert info["wrench"][2] == pytest.approx(0.2 * e.tool.total_mass * 9.81, rel=0.05)
    finally:
        e.close()


@pytest.mark.parametrize("robot", ARMS)
def test_the_guarded_approach_ends_on_the_fixture_on_every_arm(robot):
    """The arm's reading of the step from rest to approach speed is inertia, not contact: the approach goes on to
    the fixture, where the robotless mount's ends (it used to stop the UR10's lap joint 3 mm up in free space)."""
    from rd2_envs.assembly_env import APPROACH_FORCE

    arm = make(robot, task="LapJoint-L2", guarded_approach=True, workspace=(0.04, 0.07))
    robotless = make("robotless", task="LapJoint-L2", guarded_approach=True, workspace=(0.04, 0.07))
    try:
        for seed in range(2):
            _, on_arm = arm.reset(seed=seed)
            _, alone = robotless.reset(seed=seed)
            assert abs(on_arm["approach_steps"] - alone["approach_steps"]) <= 1, (seed, on_arm["approach_steps"])
            assert np.linalg.norm(on_arm["wrench"][:3]) > APPROACH_FORCE
            assert bool(arm.client.getClosestPoints(arm.tool.body, arm.fixture, 5e-4)), "in contact"
            np.testing.assert_allclose(arm.piece_pose_task()[0], robotless.piece_pose_task()[0], atol=5e-4)
    finally:
        arm.close()
        robotless.close()


def _held_yield(coupling: bool, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The admittance's pose error after a constant wrench on a piece that follows its twist exactly, and the
    drive's stiffness matrix for the same tool (mass 1.5 kg, centre of mass 5 cm above the piece centre; no mode
    at the drive's frequency cap)."""
    from rd2_envs.mounts.arm import Admittance
    from rd2_envs.mounts.robotless import drive_stiffness
    from rd2_envs.spatial import skew

    mass, com = 1.5, np.array([0.0, 0.0, 0.05])
    c = skew(mass * com)
    inertia = np.block([[mass * np.eye(3), -c], [c, np.diag([2e-2, 2e-2, 1e-2]) + mass * skew(com).T @ skew(com)]])
    period = 0.004
    arm_stiffness = np.array([1e6, 1e6, 1e6, 1e4, 1e4, 1e4])  # N/m, Nm/rad: a stiff arm sets the loop's damping
    loop = Admittance(0.05, arm_stiffness, inertia, period, 2 * period, coupling=coupling)
    R, p = np.eye(3), np.zeros(3)
    loop.reset(R, p)
    for _ in range(5000):  # 20 s: more than ten of the loop's slowest time constants (1.6 s)
        V = loop.twist(np.zeros(6), R, p, wrench)
        p = p + V[:3] * period
        R = rotvec_to_matrix(V[3:] * period) @ R
    R_t, p_t = loop.target
    R_e = R_t @ R.T
    rotvec = 0.5 * np.array([R_e[2, 1] - R_e[1, 2], R_e[0, 2] - R_e[2, 0], R_e[1, 0] - R_e[0, 1]])
    stiffness = drive_stiffness(inertia, np.array([1e4, 1e4, 2e4, 600.0, 600.0, 50.0]), 200.0)[1]
    return np.concatenate([p_t - p, rotvec]), stiffness


def test_the_coupled_admittance_yields_to_a_torque_as_the_drive_does():
    """A held piece under a constant torque: with coupling the loop's error settles at the drive's ``-K^-1 h``
    (the torque moves the piece sideways, as on the training drive); without, the torque only tilts it."""
    torque = np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0])  # about y, within the lead bounds
    coupled, stiffness = _held_yield(True, torque)
    expected = -np.linalg.solve(stiffness, torque)
    assert abs(expected[0]) > 1e-4  # the drive moves the piece sideways (0.1 mm and more)
    assert np.allclose(coupled, expected, atol=2e-6), (coupled, expected)
    diagonal, _ = _held_yield(False, torque)
    assert np.allclose(np.diag(stiffness), [1e4, 1e4, 2e4, 600.0, 600.0, 50.0])
    assert abs(diagonal[0]) < 1e-6 and diagonal[4] == pytest.approx(-0.3 / 600.0, rel=1e-3), diagonal


def _held_press(rated_press: float | None, command: np.ndarray) -> tuple[float, object]:
    """The steady force of a piece pressed down at ``command`` onto a stiff surface (1e6 N/m at z = 0) through an
    admittance behind a stiff arm (its damping ``D_z`` 32 000 N s/m), the piece following the cell's twist."""
    from rd2_envs.mounts.arm import Admittance

    period = 0.004
    inertia = np.diag([1.5, 1.5, 1.5, 2e-2, 2e-2, 1e-2])  # 1.5 kg, centre of mass at the piece centre
    loop = Admittance(0.05, np.array([2e6, 2e6, 2e6, 1e4, 1e4, 1e4]), inertia, period, 2 * period, rated_press=rated_press)
    R, p = np.eye(3), np.array([0.0, 0.0, 1e-3])
    loop.reset(R, p)
    force = 0.0
    for _ in range(5000):  # 20 s: the landing is over and the press settled
        force = max(0.0, -1e6 * p[2])
        V = loop.twist(command, R, p, np.array([0.0, 0.0, force, 0.0, 0.0, 0.0]))
        p = p + V[:3] * period
    return force, loop


def test_a_rated_cell_slows_the_twist_so_a_held_press_stays_within_its_rating():
    """Unrated, a held press is the drive's spring plus ``D`` times the commanded speed; rated at 400 N the cell
    slows the command so the press settles at the rating, and a free move keeps its direction."""
    from rd2_envs.units import MAX_LINEAR_SPEED

    down = np.array([0.0, 0.0, -MAX_LINEAR_SPEED, 0.0, 0.0, 0.0])
    unrated, loop = _held_press(None, down)
    spring = loop.stiffness[2] * loop.max_lead[2]
    assert loop.damping[2] == pytest.approx(32000.0)
    assert unrated == pytest.approx(spring + loop.damping[2] * MAX_LINEAR_SPEED, rel=0.02)  # about 690 N
    rated, rated_loop = _held_press(400.0, down)
    assert rated == pytest.approx(400.0, rel=0.02)
    assert rated_loop.max_speed[2] == pytest.approx((400.0 - spring) / 32000.0)
    diagonal = np.array([0.01, 0.0, -MAX_LINEAR_SPEED, 0.0, 0.0, math.radians(2.0)])
    rated_loop.reset(np.eye(3), np.zeros(3))
    rated_loop.twist(diagonal, np.eye(3), np.zeros(3), np.zeros(6))  # free space: the target moves by the command
    R_t, p_t = rated_loop.target
    scale = rated_loop.max_speed[2] / MAX_LINEAR_SPEED
    np.testing.assert_allclose(p_t / 0.004, diagonal[:3] * scale, rtol=1e-9)
    np.testing.assert_allclose(R_t, rotvec_to_matrix(diagonal[3:] * scale * 0.004), atol=1e-12)
    with pytest.raises(ValueError, match="rated_press"):
        _held_press(40.0, down)  # below the drive's own 50 N spring press


@pytest.fixture(scope="module")
def wrist_env():
    e = make("kr60", mount_kwargs={"wrist_frequency": 120.0})
    yield e
    e.close()


def test_a_compliant_wrist_carries_the_tool_on_its_spring(wrist_env):
    """On the KR60 behind a compliant wrist the tool sags by ``g / w^2`` and reads zero at rest, a known load is
    read through the device, and the cell's admittance needs a twelfth of the bolted cell's damping."""
    env, mount = wrist_env, wrist_env.mount
    assert mount.mounting == -1 and mount.wrist_stiffness is not None
    env.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.01], "angular_offset": [0.0, 0.0, 0.0]})
    info = hold(env, HOLD, 10)
    assert np.abs(info["wrench"][:3]).max() < 0.05 and np.abs(info["wrench"][3:]).max() < 0.005
    assert mount.mounting_error()[0] == pytest.approx(9.81 / 120.0**2, rel=0.05)  # the sag, 0.7 mm
    bolted = make("kr60").mount
    try:
        assert mount.admittance.damping[2] < bolted.admittance.damping[2] / 10
    finally:
        bolted.close()
    _check_a_known_load(env)


def test_a_compliant_wrist_holds_the_kr60s_press_near_the_drives():
    """Pressing down at 90 % of the top speed from the guarded approach onto the fixture (6 mm off the joint in x and
    y): bolted, the KR60's cell presses with its damping times the speed and stops on the 500 N limit; behind the
    wrist it presses with less than 150 N."""
    peaks = {}
    for name, kwargs in (("bolted", {}), ("wrist", {"mount_kwargs": {"wrist_frequency": 120.0}})):
        env = make("kr60", guarded_approach=True, workspace=(0.04, 0.07), **kwargs)
        try:
            env.reset(seed=0, options={"linear_offset": [0.006, 0.006, 0.0], "angular_offset": [0.0, 0.0, 0.0]})
            peak = 0.0
            for _ in range(25):
                _, _, terminated, truncated, info = env.step(np.array([0, 0, -0.9, 0, 0, 0], dtype=np.float32))
                peak = max(peak, float(np.linalg.norm(info["wrench"][:3])))
                if terminated or truncated:
                    break
            peaks[name] = (peak, "protective_stop" in info)
        finally:
            env.close()
    assert peaks["bolted"][1] and peaks["bolted"][0] > 500.0, peaks
    assert not peaks["wrist"][1] and peaks["wrist"][0] < 150.0, peaks


def test_the_compliant_wrist_is_for_the_kr60_alone():
    with pytest.raises(ValueError, match="wrist_frequency is supported on kr60 only, got robot 'ur10'"):
        make("ur10", mount_kwargs={"wrist_frequency": 120.0})
    with pytest.raises(ValueError, match=r"wrist_frequency must be None or > 0 \(rad/s\)"):
        make("kr60", mount_kwargs={"wrist_frequency": -1.0})


@pytest.mark.parametrize("robot", ["robotless", *ARMS])
def test_the_cells_force_loop_reads_the_sensor_its_offset_included(robot):
    """An offset of 5 N along x that the sensor reads moves a held cell's piece as 5 N of contact would: by the
    training drive's compliance, 0.5 mm at its 10 N/mm (the Panda's coupled loop also tilts the piece for the
    offset's moment about it, and moves it less). The robotless drive has no force loop and holds it still."""
    e = make(robot)
    try:
        e.reset(seed=0, options={"linear_offset": [0.0, 0.0, 0.02], "angular_offset": [0.0, 0.0, 0.0]})
        e._bias = np.array([5.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # an untared offset (``make`` does not tare)
        p0, _ = e.piece_pose_task()
        hold(e, HOLD, 50)
        moved = e.piece_pose_task()[0] - p0
        assert np.abs(moved[1:]).max() < 0.05e-3, moved
        if robot == "robotless":
            assert abs(moved[0]) < 1e-6
        elif e.mount.admittance_coupling:
            assert 0.1e-3 < moved[0] < 0.5e-3, moved
        else:
            assert moved[0] == pytest.approx(5.0 / e.mount.admittance.stiffness[0], abs=0.02e-3), moved
    finally:
        e.close()
