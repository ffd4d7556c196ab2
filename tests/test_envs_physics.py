"""Physics of the robotless envs: the F/T reading against known loads, the taper, and a clean 0 mm insertion."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from rd2_envs.assembly_env import AssemblyEnv
from rd2_envs.scripted import ScriptedController, run_episode
from rd2_envs.spatial import matrix_to_quat, rotvec_to_matrix

DOWN = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
HOLD = np.zeros(6)


@pytest.mark.parametrize("task", ["lap_joint", "peg_in_hole"])
@pytest.mark.parametrize("rotvec", [(0, 0, 0), (0.6, 0, 0), (0, -1.2, 0.4), (np.pi, 0, 0), (0.3, 2.0, -1.0)])
def test_gravity_only_reading_is_zero_at_rest_in_any_orientation(task, rotvec):
    """The payload's weight is compensated whichever way the tool points (here: the whole assembly rotated)."""
    q = matrix_to_quat(rotvec_to_matrix(rotvec))
    env = AssemblyEnv(task=task, target_orientation=tuple(q), workspace=None)  # well above the search region
    try:
        env.reset(seed=0, options={"linear_offset": [0, 0, 0.05], "angular_offset": [0, 0, 0]})  # well clear
        height = env.piece_pose_task()[0][2]  # the guarded approach's travel is bounded: it ends in free space
        env.step(HOLD)  # let the drive settle
        for _ in range(5):
            _, _, _, _, info = env.step(HOLD)
        np.testing.assert_allclose(info["wrench"][:3], 0.0, atol=0.05)
        np.testing.assert_allclose(info["wrench"][3:], 0.0, atol=0.005)
        assert height - env.task.goal_position[2] > env.task.approach_height + 0.03
        np.testing.assert_allclose(env.piece_pose_task()[0][2], height, atol=1e-4)
    finally:
        env.close()


def test_pressing_down_on_a_surface_reads_the_contact_force():
    """The lap member lands on the fixed member's top (x offset beyond the clearance) and is pushed down."""
    env = AssemblyEnv(task="lap_joint")
    try:
        env.reset(seed=0, options={"linear_offset": [0.006, 0, 0], "angular_offset": [0, 0, 0]})
        readings = []
        for _ in range(40):
            _, _, _, _, info = env.step(DOWN)
            readings.append(info["wrench"])
        contacts = env.client.getContactPoints(env.tool.body, env.fixture)
        normal = sum(c[9] for c in contacts)
        wrench = info["wrench"]
        assert contacts and wrench[2] > 0, "the surface pushes the piece up: +z in the sensor frame"
        assert wrench[2] == pytest.approx(normal, rel=0.02)
        # blocked at full speed: stiffness * max_lead + damping * speed, about 60 N for this tool
        m = env.mount
        bound = m.effective_stiffness[2] * m.max_lead[2] + 2 * m.inertia[2, 2] * m.frequencies[2] * 0.02
        assert wrench[2] == pytest.approx(bound, rel=0.05)
        # sideways only friction (the off-centre load tilts the tool a little against the edge)
        assert np.linalg.norm(wrench[:2]) <= env.friction * wrench[2]
        # the contact is on the +x side of the sensor axis: a force up at +x turns about -y
        assert wrench[4] < -0.05 * wrench[2] * 0.006
        # steady: no jitter once blocked
        assert np.ptp(np.array(readings[-10:])[:, 2]) < 0.01 * wrench[2]
    finally:
        env.close()


@pytest.mark.parametrize(
    ("task", "offset", "slide", "friction"),
    [
        ("lap_joint", [0.006, 0, 0], [0.5, 0, 0], {}),  # on the fixed member's end block, sliding outwards
        ("lap_joint", [0.006, 0, 0], [0.5, 0, 0], {"friction_noise": 0.2}),
        ("peg_in_hole", [0.015, 0, 0], [0, 1.0, 0], {}),  # on the plate beside the hole
        ("peg_in_hole", [0.015, 0, 0], [0, 1.0, 0], {"friction_scale": 3.0}),
    ],
)
def test_a_sliding_piece_meets_the_tasks_friction_coefficient(task, offset, slide, friction):
    """Coulomb: while the piece slides on the fixture, the contacts' friction force is ``env.friction`` times their
    normal force. Bullet multiplies the two bodies' coefficients, so the fixture's must be 1 (not the task's)."""
    env = AssemblyEnv(task=task, sensor_noise=(0.0, 0.0), sensor_bias=(0.0, 0.0), **friction)
    try:
        _, info = env.reset(seed=3, options={"linear_offset": offset, "angular_offset": [0, 0, 0]})
        while info["wrench"][2] < 8.0:  # a light press: the drive's 10 N lateral bound must overcome friction
            _, _, _, _, info = env.step(np.array([0, 0, -0.5, 0, 0, 0]))
        start = env.piece_pose_task()[0]
        ratios = []
        for _ in range(12):
            env.step(np.array([*slide, 0, 0, 0]))
            contacts = env.client.getContactPoints(env.tool.body, env.fixture)
            normal = sum(c[9] for c in contacts)
            tangential = sum(c[10] * np.array(c[11]) + c[12] * np.array(c[13]) for c in contacts)
            ratios.append(np.linalg.norm(tangential) / normal)
        assert np.linalg.norm(env.piece_pose_task()[0] - start) > 0.001, "the piece slid"
        assert np.mean(ratios[-8:]) == pytest.approx(env.friction, rel=0.03)
        scale = friction.get("friction_scale", 1.0)
        assert (env.friction == env.task.friction * scale) != ("friction_noise" in friction)
    finally:
        env.close()


@pytest.mark.parametrize("offset_mm", [(1.5, 0.0), (0.0, -2.0), (1.8, 1.8), (-2.5, 0.5)])
def test_the_taper_guides_an_offset_peg_in_under_pure_downward_motion(offset_mm):
    env = AssemblyEnv(task="peg_in_hole")
    try:
        env.reset(
            seed=0, options={"linear_offset": [offset_mm[0] * 1e-3, offset_mm[1] * 1e-3, 0], "angular_offset": [0, 0, 0]}
        )
        for _ in range(env.max_episode_steps):
            _, _, terminated, truncated, info = env.step(DOWN)
            if terminated or truncated:
                break
        assert terminated and info["is_success"]
        p, _ = env.piece_pose_task()
        assert np.abs(p[:2]).max() < 1e-4, "at 0 mm clearance an inserted peg is centred"
    finally:
        env.close()


def test_beyond_the_taper_pure_downward_motion_is_blocked():
    env = AssemblyEnv(task="peg_in_hole")
    try:
        env.reset(seed=0, options={"linear_offset": [0.005, 0, 0], "angular_offset": [0, 0, 0]})
        for _ in range(60):
            _, _, terminated, truncated, _ = env.step(DOWN)
        assert not terminated and not truncated
        assert env.piece_pose_task()[0][2] > env.task.goal_position[2] + 0.019, "the tip rests on the wall top"
    finally:
        env.close()


def _drive(env, velocity, control_steps):
    """Run the mount directly (past the env's success termination), yield after every control step."""
    from rd2_envs.assembly_env import PHYSICS_DT, SUBSTEPS

    for _ in range(control_steps):
        env.mount.command(env._task_R @ np.asarray(velocity, dtype=float), np.zeros(3))
        for _ in range(SUBSTEPS):
            env.mount.substep(PHYSICS_DT)
            env.client.stepSimulation()
            env.mount.sense()
        yield env.mount.wrench()


def test_zero_clearance_insertion_does_not_jitter_tunnel_or_explode():
    """Offset and yawed peg into the 0 mm hole, then pressing on the floor: monotone, shallow, bounded, steady."""
    env = AssemblyEnv(task="peg_in_hole")
    try:
        env.reset(seed=0, options={"linear_offset": [0.001, 0.0, 0.0], "angular_offset": [0, 0, 0.01]})
        heights, forces, depths = [], [], []
        for wrench in _drive(env, [0, 0, -0.02], 120):
            heights.append(env.piece_pose_task()[0][2])
            forces.append(wrench)
            depths.append(min((c[8] for c in env.client.getContactPoints(env.tool.body, env.fixture)), default=0.0))
        heights = np.array(heights)
        goal_z = env.task.goal_position[2]
        assert (np.diff(heights) < 5e-5).all(), "never moves up by more than 0.05 mm (no jitter)"
        assert heights[-1] == pytest.approx(goal_z, abs=2e-4), "rests on the floor, not through it"
        assert np.ptp(heights[-40:]) < 1e-4
        assert min(depths) > -3e-4, f"penetration {min(depths) * 1e3:.2f} mm"
        assert np.abs(np.array(forces)).max() < 100.0
        assert 40.0 < forces[-1][2] < 80.0, "presses on the floor with the drive's bounded force"
    finally:
        env.close()


def test_drive_is_stable_for_a_tilted_light_tool():
    """Regression: a combined tilt on the light Panda-hand tool once excited a growing tilt-translation mode."""
    env = AssemblyEnv(task="peg_in_hole")
    try:
        env.reset(seed=0, options={"linear_offset": [0, 0, 0.03], "angular_offset": [0.03, -0.03, 0.05]})
        for action in [DOWN] * 20 + [np.array([0.5, -0.5, 0.0, 1.0, -1.0, 1.0])] * 20:
            _, _, _, _, info = env.step(action)
            assert np.abs(info["wrench"][:3]).max() < 3.0 and "sim_error" not in info
    finally:
        env.close()


@pytest.mark.parametrize("task", ["lap_joint", "peg_in_hole"])
def test_the_robotless_one_loop_step_is_the_generic_substep_loop_bit_for_bit(task):
    """``RobotlessMount.advance`` (one loop, state in locals) against :meth:`Mount.advance` (``substep``, step,
    ``sense`` one call at a time): the same poses, wrenches and rewards, bit for bit, through pressing, sliding and
    turning on contact (the lead bounds and the target rotation both act)."""
    from rd2_envs.mounts.base import Mount

    fast, generic = AssemblyEnv(task=task, level=3), AssemblyEnv(task=task, level=3)
    generic.mount.advance = functools.partial(Mount.advance, generic.mount)  # type: ignore[method-assign]
    rng = np.random.default_rng(4)
    actions = [DOWN] * 12 + [np.array([0.8, -0.6, -1.0, 0.5, -0.4, 0.9])] * 8 + list(rng.uniform(-1, 1, (10, 6)))
    try:
        runs = []
        for env in (fast, generic):
            env.reset(seed=5)
            steps = [env.step(a) for a in actions]
            runs.append(
                ([s[0] for s in steps], [s[1] for s in steps], [s[4]["wrench"] for s in steps], env.mount.piece_pose())
            )
        (obs_a, rew_a, wrench_a, pose_a), (obs_b, rew_b, wrench_b, pose_b) = runs
        assert np.abs(np.array(wrench_a)[:, 2]).max() > 20.0, "the trajectory must press on the fixture"
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(wrench_a, wrench_b)
        np.testing.assert_array_equal(pose_a[0], pose_b[0])
        np.testing.assert_array_equal(pose_a[1], pose_b[1])
    finally:
        fast.close()
        generic.close()


def reference_drive_wrench(mount, p, q, lin, ang, target_p, target_q, v_cmd, w_cmd, dt):
    """The robotless drive's control law for one substep, stated plainly in numpy (RobotlessMount._run unrolls
    it in floats for speed): advance the target by the held twist; the error of the piece centre against it, in the
    base frame, with the position lead bounded per axis; wrench = M (kp e - kd v) there; back in the world, one
    force at the base origin plus the weight compensation. Returns the force, the torque, and the new target."""
    from rd2_envs.mounts.robotless import _rotvec_between, _rotvec_to_quat
    from rd2_envs.spatial import quat_multiply, quat_to_matrix

    target_p = target_p + v_cmd * dt
    if np.any(w_cmd):
        target_q = quat_multiply(_rotvec_to_quat(w_cmd * dt), target_q)
    R = quat_to_matrix(q)
    lever = R @ np.asarray(mount._bpp)  # base origin -> piece centre, world
    error = R.T @ (target_p - p - lever)
    lead = np.asarray(mount._lead)
    clipped = np.clip(error, -lead, lead)
    target_p = target_p + R @ (clipped - error)  # the target is pulled back to within the lead
    velocity_error = R.T @ (lin + np.cross(ang, lever) - v_cmd)
    angle_error = R.T @ _rotvec_between(q, target_q)  # rotation from the piece to the target
    rate_error = R.T @ (ang - w_cmd)
    wrench_base = mount._gain @ np.concatenate([clipped, angle_error, velocity_error, rate_error])
    force = R @ wrench_base[:3]
    weight = np.asarray(mount._weight_t)
    torque = R @ wrench_base[3:] + np.cross(lever, force) - np.cross(R @ np.asarray(mount._bpc), weight)
    return force - weight, torque, target_p, target_q


@pytest.mark.parametrize("task", ["lap_joint", "peg_in_hole"])
def test_the_drive_kernel_is_the_plain_control_law_over_random_states(task, monkeypatch):
    """``RobotlessMount._run`` against :func:`reference_drive_wrench` over 300 random poses, velocities, targets
    (inside and beyond the lead bound) and commands, to rounding."""
    import rd2_envs.mounts.robotless as robotless

    env = AssemblyEnv(task=task)
    try:
        env.reset(seed=0)
        mount, client = env.mount, env.client
        applied = {}
        monkeypatch.setattr(robotless.pybullet, "applyExternalForce", lambda *a: applied.__setitem__("force", a[2]))
        monkeypatch.setattr(robotless.pybullet, "applyExternalTorque", lambda *a: applied.__setitem__("torque", a[2]))
        rng = np.random.default_rng(11)
        for trial in range(300):
            q = matrix_to_quat(rotvec_to_matrix(rng.normal(0.0, 0.3, 3)))
            base_p = np.array([0.0, 0.0, 0.5]) + rng.normal(0.0, 0.05, 3)
            lin, ang = rng.normal(0.0, 0.05, 3), rng.normal(0.0, 0.3, 3)
            client.resetBasePositionAndOrientation(mount._body, list(base_p), list(q))
            client.resetBaseVelocity(mount._body, list(lin), list(ang))
            p, q = (np.asarray(x, dtype=np.float64) for x in client.getBasePositionAndOrientation(mount._body))
            lin, ang = (np.asarray(x, dtype=np.float64) for x in client.getBaseVelocity(mount._body))
            piece = p + robotless.quat_to_matrix(q) @ np.asarray(mount._bpp)
            v_cmd = rng.uniform(-0.02, 0.02, 3)
            w_cmd = rng.uniform(-0.1, 0.1, 3) if trial % 2 else np.zeros(3)
            mount.command(v_cmd, w_cmd)
            # a target near the piece, some beyond the lead bound (large errors), some orientation error
            mount._tp = list(piece + rng.normal(0.0, 0.004 if trial % 3 else 0.0005, 3))
            mount._tq = tuple(robotless.quat_multiply(matrix_to_quat(rotvec_to_matrix(rng.normal(0.0, 0.02, 3))), q))
            target_p, target_q = np.asarray(mount._tp), np.asarray(mount._tq)
            dt = 0.002
            mount._run(1, dt, None)
            force, torque, new_p, new_q = reference_drive_wrench(mount, p, q, lin, ang, target_p, target_q, v_cmd, w_cmd, dt)
            np.testing.assert_allclose(applied["force"], force, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(applied["torque"], torque, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(mount._tp, new_p, rtol=0, atol=1e-12)
            np.testing.assert_allclose(np.abs(np.dot(mount._tq, new_q)), 1.0, atol=1e-12)
    finally:
        env.close()


def test_spatial_inertia_of_the_tool():
    env = AssemblyEnv(task="lap_joint")
    try:
        M = env.mount.inertia
        assert M[0, 0] == pytest.approx(env.tool.total_mass)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0
        # the centre of mass is above the piece centre: m * c_z appears in the coupling blocks
        c = env.mount._base_p_com - env.mount._base_p_piece
        assert M[4, 0] == pytest.approx(env.tool.total_mass * c[2])
    finally:
        env.close()


@pytest.mark.parametrize("task", ["lap_joint", "peg_in_hole"])
def test_scripted_controller_solves_level_1(task):
    env = AssemblyEnv(task=task, level=1)
    try:
        controller = ScriptedController.for_env(env)
        results = [run_episode(env, controller, seed=seed) for seed in range(6)]
        assert sum(r["is_success"] for r in results) >= 5
        assert not any("sim_error" in r for r in results)
    finally:
        env.close()


def test_the_lap_joint_assembles_alike_whichever_way_the_assembly_faces_in_the_world():
    """Turning the whole assembly about the vertical changes nothing physical (gravity is along it; the twist and
    the reading turn with it), so the scripted controller seats the same starts at every world yaw. With Bullet's
    default contact breaking distance (2 cm) a piece slid off the fixture's edge stayed held up by the edge's old
    contact points whenever the boxes lay off the world axes: 28 of 30 level-2 starts at 0 deg, 11-17 at 2-45 deg."""
    counts = {}
    for yaw_deg in (0.0, 30.0):
        q = matrix_to_quat(rotvec_to_matrix(np.radians([0.0, 0.0, yaw_deg])))
        env = AssemblyEnv(task="lap_joint", level=2, target_orientation=tuple(q))
        try:
            controller = ScriptedController.for_env(env)
            counts[yaw_deg] = sum(bool(run_episode(env, controller, seed).get("is_success")) for seed in range(12))
        finally:
            env.close()
    assert counts[0.0] >= 10, counts
    assert abs(counts[30.0] - counts[0.0]) <= 1, counts
