"""AssemblyEnv API: registration, checkers, determinism, bad input, reward formula, truncation, frames, leaks."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rd2_envs
from rd2_envs.assembly_env import FORCE_SCALE, SUCCESS_REWARD, TORQUE_SCALE, AssemblyEnv
from rd2_envs.parts import FIXTURE_FRICTION
from rd2_envs.spatial import rotvec_to_matrix
from rd2_envs.tasks import make_task

IDS = [f"rd2_envs/{name}-v0" for name in rd2_envs.TASKS] + [
    f"rd2_envs/{name}-L{level}-v0" for name in rd2_envs.TASKS for level in rd2_envs.LEVELS
]
DOWN = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
NO_OFFSET = {"linear_offset": [0.0, 0.0, 0.0], "angular_offset": [0.0, 0.0, 0.0]}


@pytest.fixture(params=["lap_joint", "peg_in_hole"])
def env(request):
    env = AssemblyEnv(task=request.param, level=1)
    yield env
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_registered_ids_pass_both_checkers(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped)
        level = env.spec.kwargs.get("level", 1)
        assert env.unwrapped.level == level
    finally:
        env.close()


def _rollout(env, seed, steps=25):
    rng = np.random.default_rng(123)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        action = np.clip(DOWN + rng.normal(0.0, 0.5, 6), -1, 1)
        obs, _, terminated, truncated, _ = env.step(action)
        out.append(obs)
        if terminated or truncated:
            break
    return np.array(out), env.piece_pose_task()[0]


@pytest.mark.parametrize("task", ["lap_joint", "peg_in_hole"])
def test_same_seed_and_actions_give_the_same_observations(task):
    a, b, c = (AssemblyEnv(task=task, level=3) for _ in range(3))
    try:
        obs_a, pose_a = _rollout(a, seed=7)
        obs_b, pose_b = _rollout(b, seed=7)
        _, pose_c = _rollout(c, seed=8)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(pose_a, pose_b)
        assert np.abs(obs_a).sum() > 0, "the rollout must touch something to test contact determinism"
        assert not np.allclose(pose_a, pose_c), "another seed must draw another offset"
    finally:
        for e in (a, b, c):
            e.close()


def test_offsets_are_drawn_within_the_level_ranges_on_every_side():
    env = AssemblyEnv(task="peg_in_hole", level=2, sensor_noise=(0.0, 0.0), sensor_bias=(0.0, 0.0))
    try:
        level = env.task.levels[2]
        offsets, yaws = [], []
        for seed in range(40):
            env.reset(seed=seed)
            p, q = env.piece_pose_task()
            offsets.append(p[:2] - np.asarray(env.task.goal_position[:2]))
            yaws.append(2 * np.arctan2(q[2], q[3]))
        offsets, yaws = np.array(offsets), np.array(yaws)
        lo, hi = level.lateral
        assert level.radial, "the square peg's fit is the same in every direction: the offset's length is drawn"
        radii = np.linalg.norm(offsets, axis=1)
        # the approach may slide the piece a little on first contact
        assert (radii >= lo - 5e-4).all() and (radii <= hi + 5e-4).all()
        # no constant direction reaches more than a narrow cone of the starts
        directions = np.arctan2(offsets[:, 1], offsets[:, 0])
        assert np.histogram(directions, bins=4, range=(-np.pi, np.pi))[0].min() >= 4
        lap = make_task("lap_joint").levels[3]
        magnitudes = np.abs([lap.sample(np.random.default_rng(s))[0][:2] for s in range(40)])
        assert not lap.radial and (magnitudes >= lap.lateral[0]).all() and (magnitudes <= lap.lateral[1]).all()
        assert (np.abs(yaws) <= level.yaw[1] + np.radians(0.5)).all() and (yaws > 0).any() and (yaws < 0).any()
    finally:
        env.close()


@pytest.mark.parametrize("task", ["lap_joint", "peg_in_hole"])
def test_episodes_start_in_contact_from_level_2_and_at_the_entry_at_level_1(task):
    """The guarded approach ends in light contact (or, within the fit's clearance, at the entry height)."""
    from rd2_envs.assembly_env import APPROACH_FORCE

    for level in (1, 2, 5):
        env = AssemblyEnv(task=task, level=level)
        try:
            for seed in range(4):
                _, info = env.reset(seed=seed)
                height = info["seating_depth_mm"] * 1e-3
                touching = bool(env.client.getClosestPoints(env.tool.body, env.fixture, 5e-4))
                assert 0 < info["approach_steps"] < 20, "the piece starts within a few millimetres of contact"
                if level == 1:  # within the clearance: the approach ends in the fit, or on the peg's chamfer
                    assert env.task.entry_height - 5e-4 <= height <= env.task.entry_height + 2e-3, (level, seed)
                else:
                    assert touching and np.linalg.norm(info["wrench"][:3]) > APPROACH_FORCE, (level, seed)
                    assert height > env.task.entry_height, "the start is on the fixture, not in the fit"
                assert not info["is_success"]
        finally:
            env.close()


@pytest.mark.parametrize(
    "action, error",
    [
        (np.zeros(5), "shape"),
        (np.zeros((2, 6)), "shape"),
        (np.array([0, 0, np.nan, 0, 0, 0]), "finite"),
        (np.full(6, np.inf), "finite"),
    ],
)
def test_bad_actions_raise(env, action, error):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=error):
        env.step(action)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"task": "dovetail"}, "task must be one of"),
        ({"level": 6}, "level must be one of"),
        ({"level": 1.5}, "level must be an int"),
        ({"robot": "abb"}, "robot must be None or one of"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"ft_noise": -0.1}, "ft_noise"),
        ({"sensor_noise": (0.5,)}, "sensor_noise"),
        ({"sensor_bias": (-1.0, 0.1)}, "sensor_bias"),
        ({"sensor_tare": "yes"}, "sensor_tare must be True or False"),
        ({"friction_scale": 0.0}, "friction_scale must be a finite number > 0"),
        ({"friction_scale": float("nan")}, "friction_scale must be a finite number > 0"),
        ({"critic_state": 1}, "critic_state must be True or False"),
        ({"target_orientation": (0, 0, 0, 0)}, "target_orientation"),
        ({"workspace": (0.04, 0.0)}, r"workspace must be None or \(lateral, height\) > 0"),
        ({"workspace": (0.04,)}, "workspace"),
        ({"mount_kwargs": {"stiffness": (1.0, 2.0)}}, "three values"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AssemblyEnv(**kwargs)


def test_unknown_reset_option_and_step_before_reset_raise(env):
    with pytest.raises(RuntimeError, match="reset"):
        env.step(DOWN)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"offset": [0, 0, 0]})
    with pytest.raises(ValueError, match="linear_offset"):
        env.reset(seed=0, options={"linear_offset": [0, 0]})


def test_reward_and_success_follow_the_formula_and_success_means_seated(env):
    _, info = env.reset(seed=0, options=NO_OFFSET)
    eps = env.task.eps
    distances = [info["distance"]]
    for _ in range(env.max_episode_steps):
        _, reward, terminated, truncated, info = env.step(DOWN)
        d = info["distance"]
        distances.append(d)
        p, q = env.piece_pose_task()
        assert terminated == info["is_success"] == env.task.is_seated(p, q)
        if d <= eps:
            assert info["is_success"], "the paper's threshold implies seated"
        if info["is_success"]:
            assert info["seating_depth_mm"] <= 0.5 and max(abs(c) for c in info["lateral_error_mm"]) <= 1.2
        assert reward == pytest.approx(-d + (SUCCESS_REWARD if info["is_success"] else 0.0))
        expected = np.linalg.norm(p - env.task.goal_position) / 0.01 + np.degrees(np.arccos(min(1.0, abs(q[3])))) * 2 / 10
        assert d == pytest.approx(expected, abs=1e-6)
        assert info["position_error_mm"] == pytest.approx(np.linalg.norm(p - env.task.goal_position) * 1e3)
        if terminated or truncated:
            break
    assert terminated, "an aligned piece driven straight down must be assembled"
    assert distances[0] > 1.0, "episodes start centimetres away (per-step reward of order one)"


def test_a_contact_force_beyond_the_sensor_rating_ends_the_attempt_unassembled(env, monkeypatch):
    import rd2_envs.assembly_env as assembly_env

    peaks = []
    for limit in (assembly_env.CONTACT_FORCE_LIMIT, 5.0):
        monkeypatch.setattr(assembly_env, "CONTACT_FORCE_LIMIT", limit)
        beside = {**NO_OFFSET, "linear_offset": [0.008, 0.0, 0.0]}  # on the surface: the push meets the fixture
        env.reset(seed=0, options=NO_OFFSET if limit > 100 else beside)
        peak = 0.0
        for _ in range(env.max_episode_steps):
            _, reward, terminated, truncated, info = env.step(DOWN)
            peak = max(peak, float(np.linalg.norm(info["wrench"][:3])))
            if terminated or truncated:
                break
        peaks.append(peak)
        if limit > 100:  # straight down seats the aligned piece well below the rating
            assert terminated and info["is_success"] and "protective_stop" not in info and peak < 100
        else:  # the first push above 5 N stops it: a terminal failure that costs the rest of the episode
            assert terminated and not truncated and not info["is_success"]
            assert info["protective_stop"].startswith("contact force") and peak > 5.0
            remaining = env.max_episode_steps - env._steps
            assert remaining > 0 and reward == pytest.approx(-info["distance"] * (1 + remaining))


@pytest.mark.parametrize(
    "action, which",
    [([1.0, 0.0, -0.2, 0.0, 0.0, 0.0], "axis"), ([0.0, 0.0, 1.0, 0.0, 0.0, 0.0], "above")],
    ids=["sideways-along-the-surface", "up"],
)
def test_leaving_the_search_region_ends_the_attempt_at_the_cost_of_the_rest_of_the_episode(env, action, which):
    from rd2_envs.assembly_env import WORKSPACE

    env.reset(seed=0, options={**NO_OFFSET, "linear_offset": [0.008, 0.0, 0.0]})  # on the surface, beside the goal
    total, steps = 0.0, 0
    while steps < env.max_episode_steps:
        _, reward, terminated, truncated, info = env.step(np.array(action, dtype=np.float32))
        total, steps = total + reward, steps + 1
        if terminated or truncated:
            break
        assert np.hypot(*info["lateral_error_mm"]) <= WORKSPACE[0] * 1e3 and info["seating_depth_mm"] <= WORKSPACE[1] * 1e3
    # sliding off the fixture's edge, or rising out of reach, is the region's exit: not a simulation error
    assert terminated and not truncated and not info["is_success"] and "sim_error" not in info, info
    assert which in info["workspace_exit"] and steps < env.max_episode_steps
    # the last step charges -d for itself and every step left: stopping early saves nothing
    assert reward == pytest.approx(-info["distance"] * (1 + env.max_episode_steps - steps))
    assert total < -info["distance"] * env.max_episode_steps / 2


@pytest.mark.parametrize("task", ["lap_joint", "peg_in_hole"])
def test_no_pose_above_the_seat_counts_as_success(task):
    """Walk the piece down to its seat: success starts within 0.5 mm of it, and ``d <= eps`` implies success."""
    from rd2_envs.tasks import make_task

    t = make_task(task)
    goal = np.asarray(t.goal_position)
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    for height_mm in np.arange(0.0, 40.0, 0.05) + 0.01:
        p = goal + np.array([0.0, 0.0, height_mm * 1e-3])
        assert t.is_seated(p, identity) == (height_mm < 0.5), height_mm
    rng = np.random.default_rng(0)
    for _ in range(2000):
        p = goal + rng.uniform([-3e-3, -3e-3, 0.0], [3e-3, 3e-3, 3e-3])
        v = rng.normal(size=3)
        angle = rng.uniform(0, np.radians(3))
        q = np.append(np.sin(angle / 2) * v / np.linalg.norm(v), np.cos(angle / 2))
        if t.errors(p, q)[0] <= t.eps:
            assert t.is_seated(p, q)
        if t.is_seated(p, q):
            assert p[2] - goal[2] <= 5e-4


def test_level_table_lists_every_level_in_mm_and_degrees():
    from rd2_envs.tasks import level_table

    rows = level_table().splitlines()[2:]
    assert len(rows) == 10
    assert rows[4] == "| lap_joint | 5 | 6..12 in x and in y, either sign | +-1.5 | 3..8 |"
    assert rows[6] == "| peg_in_hole | 2 | 6..8 in any direction | +-0.5 | 0..2 |"


def test_task_distance_at_the_threshold():
    from rd2_envs.tasks import make_task

    task = make_task("lap_joint")
    goal = np.asarray(task.goal_position)
    d, mm, deg = task.errors(goal + np.array([0.0, 0.0, task.eps * 0.01]), np.array([0.0, 0.0, 0.0, 1.0]))
    assert d == pytest.approx(task.eps) and mm == pytest.approx(task.eps * 10) and deg == 0.0
    angle = np.deg2rad(5.0)
    q = np.array([0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)])
    assert task.errors(goal, q)[0] == pytest.approx(0.5)


def test_time_limit_truncates_and_sb3_sees_it():
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: AssemblyEnv(task="lap_joint", max_episode_steps=4)])
    try:
        venv.seed(0)
        venv.reset()
        for step in range(4):
            _, _, dones, infos = venv.step(np.zeros((1, 6)))
            assert dones[0] == (step == 3)
        assert infos[0]["TimeLimit.truncated"] is True
        assert "terminal_observation" in infos[0]
    finally:
        venv.close()


def test_action_is_in_the_task_frame_and_observations_follow_the_assembly():
    """The same actions on a rotated and moved assembly give the same task-frame motion and the same F/T."""
    rotation = rotvec_to_matrix([0.4, -0.3, 1.2])
    from rd2_envs.spatial import matrix_to_quat

    placed = {"target_position": (0.3, -0.2, 0.5), "target_orientation": tuple(matrix_to_quat(rotation))}
    plain, moved = AssemblyEnv(task="peg_in_hole"), AssemblyEnv(task="peg_in_hole", **placed)
    try:
        options = {"linear_offset": [0.001, -0.0005, 0.0], "angular_offset": [0.0, 0.0, 0.01]}
        plain.reset(seed=0, options=options)
        moved.reset(seed=0, options=options)
        for action in [np.array([1.0, 0, 0, 0, 0, 0])] * 3 + [DOWN] * 40:
            obs_a, _, done_a, _, _ = plain.step(action)
            obs_b, _, done_b, _, _ = moved.step(action)
            np.testing.assert_allclose(plain.piece_pose_task()[0], moved.piece_pose_task()[0], atol=2e-4)
            np.testing.assert_allclose(obs_a, obs_b, atol=0.08)
            if done_a or done_b:
                break
        assert done_a and done_b
        p_world, _ = moved.mount.piece_pose()
        p_task, _ = moved.piece_pose_task()
        np.testing.assert_allclose(p_world, np.array(placed["target_position"]) + rotation @ p_task, atol=1e-9)
    finally:
        plain.close()
        moved.close()


def test_info_has_the_raw_wrench_behind_the_observation():
    env = AssemblyEnv(task="peg_in_hole", sensor_noise=(0.0, 0.0), sensor_bias=(0.0, 0.0))
    env.reset(seed=0)
    for _ in range(60):
        obs, _, terminated, truncated, info = env.step(DOWN)
        if terminated or truncated:
            break
    scale = np.array([FORCE_SCALE] * 3 + [TORQUE_SCALE] * 3)
    np.testing.assert_allclose(obs, np.clip(info["wrench"] / scale, -10, 10), rtol=1e-5, atol=1e-6)
    keys = {"is_success", "distance", "position_error_mm", "orientation_error_deg", "wrench", "seating_depth_mm"}
    assert keys | {"lateral_error_mm"} <= set(info)
    env.close()


def test_the_default_sensor_is_noisy_and_tared_in_free_space():
    """A real wrist sensor reads additive noise and a per-episode offset even when nothing touches the piece; the
    env tares it at reset as a cell does, and ``sensor_tare=False`` leaves the offset in."""
    from rd2_envs.assembly_env import SENSOR_BIAS, SENSOR_NOISE, TARE_READINGS

    tared = AssemblyEnv(task="peg_in_hole", level=1)
    raw = AssemblyEnv(task="peg_in_hole", level=1, sensor_tare=False)
    ideal = AssemblyEnv(task="peg_in_hole", level=1, sensor_noise=(0.0, 0.0), sensor_bias=(0.0, 0.0))
    scale = np.array([FORCE_SCALE] * 3 + [TORQUE_SCALE] * 3)
    up = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])  # away from the fixture: free space
    try:
        means = {"tared": [], "raw": []}
        for seed in range(12):
            for name, env in (("tared", tared), ("raw", raw)):
                env.reset(seed=seed)
                readings = [env.step(up)[0] for _ in range(35)][5:]  # clear of the chamfer after a few steps
                forces = np.array(readings) * scale
                np.testing.assert_allclose(forces[:, :3].std(axis=0), SENSOR_NOISE[0], rtol=0.5)
                np.testing.assert_allclose(forces[:, 3:].std(axis=0), SENSOR_NOISE[1], rtol=0.5)
                means[name].append(forces.mean(axis=0))
            obs, info = ideal.reset(seed=seed)
            np.testing.assert_allclose(obs, info["wrench"] / scale, rtol=1e-5, atol=1e-6)
        # untared, the offset differs between episodes by about the bias's standard deviation ...
        spread = np.std(means["raw"], axis=0)
        np.testing.assert_allclose(spread[:3], SENSOR_BIAS[0], rtol=0.6)
        np.testing.assert_allclose(spread[3:], SENSOR_BIAS[1], rtol=0.6)
        # ... tared, by the noise of the tare's readings and of the 30 averaged here
        expected = np.sqrt(1 / TARE_READINGS + 1 / 30) * np.repeat(SENSOR_NOISE, 3)
        assert (np.std(means["tared"], axis=0) < 2 * expected).all()
    finally:
        tared.close()
        raw.close()
        ideal.close()


def test_the_tare_holds_the_piece_still_and_changes_no_start():
    """The tare's hold is in free space and leaves the piece where it was: the same seed gives the same start and
    the same true wrench with and without it; only the reading's offset differs."""
    from rd2_envs.assembly_env import SENSOR_NOISE, TARE_READINGS

    tared = AssemblyEnv(task="lap_joint", level=3)
    raw = AssemblyEnv(task="lap_joint", level=3, sensor_tare=False)
    scale = np.array([FORCE_SCALE] * 3 + [TORQUE_SCALE] * 3)
    try:
        for seed in range(3):
            obs_t, info_t = tared.reset(seed=seed)
            obs_r, info_r = raw.reset(seed=seed)
            np.testing.assert_allclose(tared.piece_pose_task()[0], raw.piece_pose_task()[0], atol=1e-6)
            np.testing.assert_allclose(info_t["wrench"], info_r["wrench"], atol=1e-3)
            assert info_t["approach_steps"] == info_r["approach_steps"]
            assert np.abs(tared.tare).max() > 0 and not np.abs(raw.tare).any()
            # the tare measured the episode's offset, and the untared reading carries it: the two observations
            # differ by the tare, up to two readings' noise
            noise = np.repeat(SENSOR_NOISE, 3)
            assert (np.abs(tared.tare - tared._bias) < 4 * noise / np.sqrt(TARE_READINGS)).all()
            assert (np.abs((obs_r - obs_t) * scale - tared.tare) < 6 * noise).all()
    finally:
        tared.close()
        raw.close()


def test_critic_state_appends_the_true_pose_error_and_changes_nothing_else():
    """``critic_state=True``: the first 6 components are the reading the plain env gives on the same seed and
    actions (the pose error draws no random numbers), the last 6 the piece's pose error in cm and 0.1 rad."""
    from rd2_envs.assembly_env import CRITIC_STATE_SCALE

    plain = AssemblyEnv(task="peg_in_hole", level=2)
    privileged = AssemblyEnv(task="peg_in_hole", level=2, critic_state=True)
    assert privileged.observation_space.shape == (12,) and plain.observation_space.shape == (6,)
    rng = np.random.default_rng(0)
    try:
        obs_p, _ = plain.reset(seed=4)
        obs_c, info_c = privileged.reset(seed=4)
        for step in range(30):
            np.testing.assert_array_equal(obs_c[:6], obs_p)
            assert privileged.observation_space.contains(obs_c)
            lateral = np.array(info_c["lateral_error_mm"]) / 1e3 / CRITIC_STATE_SCALE[:2]
            np.testing.assert_allclose(obs_c[6:8], lateral, atol=1e-5)
            np.testing.assert_allclose(obs_c[8], info_c["seating_depth_mm"] / 1e3 / CRITIC_STATE_SCALE[2], atol=1e-5)
            rotation = np.linalg.norm(obs_c[9:] * CRITIC_STATE_SCALE[3:])
            np.testing.assert_allclose(np.degrees(rotation), info_c["orientation_error_deg"], atol=1e-3)
            if step == 0:  # a level-2 start: 6-8 mm off the axis, in contact 20 mm above the seat
                assert 6.0 <= np.hypot(*info_c["lateral_error_mm"]) <= 8.5 and obs_c[8] > 1.5
            action = rng.uniform(-0.3, 0.3, 6)
            obs_p, r_p, *_ = plain.step(action)
            obs_c, r_c, _, _, info_c = privileged.step(action)
            assert r_c == r_p
    finally:
        plain.close()
        privileged.close()


def test_randomisation_options_change_what_they_should():
    ideal = {"sensor_noise": (0.0, 0.0), "sensor_bias": (0.0, 0.0)}
    clean = AssemblyEnv(task="lap_joint", level=2, **ideal)
    noisy = AssemblyEnv(task="lap_joint", level=2, ft_noise=0.2, friction_noise=0.2, **ideal)
    try:
        obs_clean, info = clean.reset(seed=1)
        obs_noisy, _ = noisy.reset(seed=1)
        scale = np.array([FORCE_SCALE] * 3 + [TORQUE_SCALE] * 3)
        np.testing.assert_allclose(obs_clean, info["wrench"] / scale, rtol=1e-5, atol=1e-7)
        assert np.abs(obs_noisy - obs_clean).max() > 0.0  # the start is in contact: proportional noise shows
        frictions = set()
        for seed in range(4):
            noisy.reset(seed=seed)
            frictions.add(round(noisy.friction, 6))
            link_friction = noisy.client.getDynamicsInfo(noisy.tool.body, 1)[1]
            assert link_friction == pytest.approx(noisy.friction)
            assert noisy.client.getDynamicsInfo(noisy.fixture, -1)[1] == FIXTURE_FRICTION  # noise on the piece only
        assert len(frictions) == 4 and clean.friction == clean.task.friction
    finally:
        clean.close()
        noisy.close()


def test_rgb_array_rendering_works_headless():
    env = AssemblyEnv(task="peg_in_hole", render_mode="rgb_array", image_size=(96, 64))
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8
        assert frame.std() > 5.0, "the frame must show the scene, not a blank image"
    finally:
        env.close()


def test_simulation_blow_up_truncates_with_sim_error(env):
    env.reset(seed=0)
    # teleport the tool far away: what a solver explosion looks like to the env
    env.client.resetBasePositionAndOrientation(env.tool.body, [0.0, 0.0, 3.0], [0.0, 0.0, 0.0, 1.0])
    obs, reward, terminated, truncated, info = env.step(DOWN)
    assert truncated and not terminated and "sim_error" in info
    assert np.isfinite(obs).all() and np.isfinite(reward)
    with pytest.raises(RuntimeError):
        env.step(DOWN)


def test_a_thousand_resets_and_many_envs_leak_nothing():
    import resource

    import pybullet

    env = AssemblyEnv(task="peg_in_hole", level=5)
    try:
        bodies = env.client.getNumBodies()
        env.reset(seed=0)
        rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        for seed in range(1000):
            env.reset(seed=seed)
        rss_growth_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss_before) / 1024
        assert env.client.getNumBodies() == bodies
        assert rss_growth_mb < 20
    finally:
        env.close()
    ids = []
    for _ in range(10):
        e = AssemblyEnv(task="lap_joint")
        ids.append(e.client._client)
        e.close()
        e.close()  # idempotent
    assert not any(pybullet.isConnected(physicsClientId=i) for i in ids)
