"""AssemblyEnv: a Task (geometry, goal, reward) composed with a Mount (what holds the tool), in its own PyBullet client.

Observation: ``Box(-10, 10, (6,), float32)``, the gravity-compensated wrench ``(fx, fy, fz, tx, ty, tz)`` on the
held tool, in the robotless sensor frame (see :mod:`rd2_envs.mounts.base`), as a real wrist sensor reads it
(additive noise and a per-episode offset, :data:`SENSOR_NOISE`, :data:`SENSOR_BIAS`, the offset tared at reset
as a cell tares before each insertion: ``sensor_tare``), divided by ``FORCE_SCALE`` / ``TORQUE_SCALE``;
``info["wrench"]`` has the true wrench in N / Nm. With ``critic_state=True`` the observation is ``(12,)``: the
reading, then the piece's true pose error (:data:`CRITIC_STATE_SCALE`): privileged simulator state for a
learner's critic during training (asymmetric actor-critic); a policy must not read it, and RD2's actor does not
(``LSTMPolicy(actor_observation_dims=6)``).

Action: ``Box(-1, 1, (6,))``, the twist ``(vx, vy, vz, wx, wy, wz)`` of the piece centre in the task (target)
frame, times ``MAX_LINEAR_SPEED`` / ``MAX_ANGULAR_SPEED``; the same policy therefore works wherever the assembly
is placed (``target_position`` / ``target_orientation``).

Start: the level's offset is drawn (:class:`rd2_envs.tasks.base.Level`), the sensor is tared with the piece held
still in free space, then a guarded approach (outside the learning problem) lowers the piece until it touches the
fixture; the first observation is in contact.

Reward (the paper's): ``r = -d``, plus ``SUCCESS_REWARD`` and termination when the piece is seated
(:meth:`rd2_envs.tasks.base.Task.is_seated`; the paper's ``d <= task.eps`` implies it), with
``d = |dp| / 1 cm + angle / 10 deg`` (:mod:`rd2_envs.tasks.base`). The episode is truncated after
``max_episode_steps`` control steps, or at once with ``info["sim_error"]`` if the simulation blows up.

A failed attempt ends at once, as a cell stops: with ``info["protective_stop"]`` when the contact force at the
sensor exceeds :data:`CONTACT_FORCE_LIMIT` (a piece rammed home that way is not assembled), and with
``info["workspace_exit"]`` when the piece leaves the search region (``workspace``, default
:data:`WORKSPACE`). Both are terminal states (``terminated``, not a time limit:
nothing follows them), and their step's reward is ``-d`` for that step and for every step left to the time
limit, the return of a piece held where it stopped until the episode would have ended. Ending the attempt
early therefore never saves cost: with ``-d`` alone, a policy far from the goal would gain by provoking a stop,
and with a truncation the learner would bootstrap as if the attempt went on.

Timing: the policy acts at ``CONTROL_HZ``; each action is held for ``SUBSTEPS`` physics steps (500 Hz) whose F/T
samples are averaged.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import sys
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rd2_envs.console import quiet_stdout
from rd2_envs.mounts import Mount, make_mount
from rd2_envs.spatial import (
    FloatArray,
    matrix_to_quat,
    matrix_to_rotvec,
    quat_multiply,
    quat_to_matrix,
    rotvec_to_matrix,
)
from rd2_envs.tasks import Task, make_task
from rd2_envs.tasks.base import magnitude_range
from rd2_envs.tool import Tool, build_tool
from rd2_envs.units import (
    CONTACT_BREAKING_THRESHOLD,
    CONTACT_FORCE_LIMIT,
    CONTROL_HZ,
    FORCE_SCALE,
    MAX_ANGULAR_SPEED,
    MAX_LINEAR_SPEED,
    OBS_LIMIT,
    PHYSICS_DT,
    SOLVER_ITERATIONS,
    SUBSTEPS,
    TORQUE_SCALE,
)

#: the paper's bonus R for reaching the goal
SUCCESS_REWARD = 100.0
#: episode length in control steps: 16 s at 25 Hz, the authors' episode length, long enough for the scripted
#: force-guided search (benchmarks/RESULTS.md, "The benchmark can fail")
DEFAULT_MAX_EPISODE_STEPS = 400
#: guarded approach at reset: descend at this speed (m/s) ...
APPROACH_SPEED = 0.01
#: ... until the contact force exceeds this (N), as a robot integrator's guarded move does
APPROACH_FORCE = 2.0
#: additive F/T noise, standard deviation per reading (N, Nm): the authors' earlier environment code (an ATI
#: Mini45-class wrist sensor read at tens of Hz)
SENSOR_NOISE = (0.5, 0.05)
#: per-episode F/T offset of the raw sensor, standard deviation (N, Nm), the authors' earlier code: thermal drift
#: and gravity-compensation error since the last tare
SENSOR_BIAS = (2.0, 0.2)
#: control steps the env holds the piece still in free space at reset to tare the sensor (``sensor_tare``): the
#: mean of their readings is subtracted from every later one, so what is left of the offset is the mean of this
#: many readings' noise (0.22 N, 0.022 Nm with :data:`SENSOR_NOISE`), below the centre-of-pressure torque of a
#: 15 N press (0.05-0.08 Nm) that the raw offset swamps (RESULTS.md, "Why exploration never slides")
TARE_READINGS = 5
#: a wrench above this (N or Nm) means the solver exploded
WRENCH_LIMIT = 1e4
#: the search region about the goal: leaving it ends the attempt (``workspace``): lateral distance from the
#: goal's axis (m), 40 mm (the peg's plate ends 50 mm from the hole, the peg is 10 mm wide: beyond it the peg slides
#: off the plate), and height above the goal (m), 70 mm. Every level's start lies within 17 mm laterally (lap-joint
#: level 5: 12 mm in x and in y) and 35 mm of the goal; the scripted controller's excursions stay within it
#: (RESULTS.md, "The curriculum without the easiest starts")
WORKSPACE = (0.04, 0.07)
#: reward given on a simulation error (the distance is meaningless then); a bad outcome, not an extreme one
SIM_ERROR_REWARD = -10.0

#: the F/T reading's components, the first of every observation
SENSOR_DIMS = 6
#: what ``critic_state=True`` appends: the pose error, per component (position m, rotation rad), divided by this
CRITIC_STATE_SCALE = np.array([0.01] * 3 + [0.1] * 3)
CRITIC_STATE_DIMS = len(CRITIC_STATE_SCALE)

RESET_OPTIONS = ("linear_offset", "angular_offset", "target_position", "target_orientation")


def has_display() -> bool:
    """Whether a GUI can open: always on Windows / macOS, with ``DISPLAY`` or ``WAYLAND_DISPLAY`` elsewhere.

    PyBullet's GUI connection blocks forever without an X server, so the env checks first.
    """
    if sys.platform in ("win32", "darwin"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _vector(value: Any, size: int, name: str) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (size,) or not np.isfinite(array).all():
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}")
    return array


def _force_torque(value: Any, name: str) -> tuple[float, float]:
    force, torque = _vector(value, 2, name).tolist()
    return _non_negative(force, name), _non_negative(torque, name)


def _non_negative(value: float, name: str) -> float:
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


class AssemblyEnv(gym.Env):
    """Force-guided assembly of ``task`` at difficulty ``level``, the tool held by ``robot`` (robotless by default).

    :param task: ``"lap_joint"`` or ``"peg_in_hole"``.
    :param level: 1..5, the range of the initial offset of the piece (README table; ``Task.levels``).
    :param robot: mount name, ``None`` / ``"robotless"`` or an arm registered in :data:`rd2_envs.mounts.MOUNTS`.
    :param render_mode: ``None``, ``"rgb_array"`` (TinyRenderer, headless) or ``"human"`` (PyBullet GUI).
    :param max_episode_steps: truncation limit in control steps.
    :param sensor_noise: additive Gaussian F/T noise per reading, standard deviation ``(force N, torque Nm)``
        (default :data:`SENSOR_NOISE`); ``(0, 0)`` is an ideal sensor.
    :param sensor_bias: per-episode F/T offset of the raw sensor, standard deviation ``(force N, torque Nm)`` of
        each component (default :data:`SENSOR_BIAS`).
    :param sensor_tare: tare the sensor at reset, as a robot cell does before each insertion: hold the piece still
        in free space for :data:`TARE_READINGS` control steps and subtract the mean reading from every later one.
        ``False`` leaves the raw offset in every reading (the ``ft-bias`` evaluation condition).
    :param ft_noise: the paper's multiplicative F/T noise on top: standard deviation as a fraction of each
        reading's magnitude (its "0 mean and 20 % variance" condition read as a standard deviation of 0.2).
    :param friction_scale: the contacts' Coulomb coefficient is the task's ``task.friction`` times this (the
        ``friction-x2`` / ``friction-x3`` evaluation conditions: the lap joint's 0.32 and 0.48 span dry timber,
        the peg's 0.18 and 0.27 reach towards dry steel's 0.3-0.5).
    :param friction_noise: per-episode friction coefficient ``mu * (1 + N(0, friction_noise))`` (the paper: 0.2).
    :param target_position: world position of the task frame (m).
    :param target_orientation: world orientation of the task frame, quaternion ``(x, y, z, w)``.
    :param target_position_range: per-episode uniform offset of the task frame's position, half range per axis (m).
    :param target_rotation_range: per-episode uniform rotation of the task frame, half range of each rotation
        vector component (rad).
    :param workspace: the search region whose exit ends the attempt, ``(lateral, height)``: the largest distance
        from the goal's axis and height above the goal (m; default :data:`WORKSPACE`); ``None``: no region (tests of
        the mount in free space)
    :param guarded_approach: lower the piece onto the fixture at reset (see :meth:`reset`); ``False`` starts the
        episode at rest at the start pose, a few millimetres above the first contact.
    :param mount_kwargs: keyword arguments for the mount's constructor.
    :param image_size: ``(width, height)`` of rendered frames.
    :param arm_torque_scale: arm mounts: factor on every joint torque limit (``0.0``: a limp arm).
    :param arm_gain_scale: arm mounts: factor on the joint servo gains.
    :param arm_extra_latency: arm mounts: interface cycles of latency added to the robot's own.
    :param payload_mass_error: arm mounts: relative error of the tool mass the arm's controller and F/T gravity
        compensation use (see :class:`rd2_envs.mounts.arm.ArmMount`).
    :param critic_state: append the piece's true pose error in the task frame to every observation: position
        minus goal (cm) and the rotation vector of its orientation error (0.1 rad), clipped like the reading. Only
        the simulator knows it; it is for a learner's critic during training (Pinto et al. 2018, "Asymmetric
        actor critic"), and the policy that is deployed reads the first 6 components alone.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        task: str = "lap_joint",
        level: int = 1,
        robot: str | None = None,
        render_mode: str | None = None,
        max_episode_steps: int = DEFAULT_MAX_EPISODE_STEPS,
        sensor_noise: tuple[float, float] = SENSOR_NOISE,
        sensor_bias: tuple[float, float] = SENSOR_BIAS,
        sensor_tare: bool = True,
        ft_noise: float = 0.0,
        friction_scale: float = 1.0,
        friction_noise: float = 0.0,
        target_position: tuple[float, float, float] = (0.0, 0.0, 0.0),
        target_orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
        target_position_range: float = 0.0,
        target_rotation_range: float = 0.0,
        workspace: tuple[float, float] | None = WORKSPACE,
        guarded_approach: bool = True,
        mount_kwargs: dict[str, Any] | None = None,
        image_size: tuple[int, int] = (320, 240),
        arm_torque_scale: float = 1.0,
        arm_gain_scale: float = 1.0,
        arm_extra_latency: int = 0,
        payload_mass_error: float = 0.0,
        critic_state: bool = False,
    ) -> None:
        super().__init__()
        self.task: Task = make_task(task)
        if isinstance(level, bool) or not isinstance(level, (int, np.integer)):
            raise ValueError(f"level must be an int in {sorted(self.task.levels)}, got {level!r}")
        self.level = int(level)
        self._level = self.task.level(self.level)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        if (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be a positive int, got {max_episode_steps!r}")
        self.max_episode_steps = int(max_episode_steps)
        self.ft_noise = _non_negative(ft_noise, "ft_noise")
        self.sensor_noise = _force_torque(sensor_noise, "sensor_noise")
        self.sensor_bias = _force_torque(sensor_bias, "sensor_bias")
        if not isinstance(sensor_tare, (bool, np.bool_)):
            raise ValueError(f"sensor_tare must be True or False, got {sensor_tare!r}")
        self.sensor_tare = bool(sensor_tare)
        if not np.isfinite(friction_scale) or friction_scale <= 0:
            raise ValueError(f"friction_scale must be a finite number > 0, got {friction_scale!r}")
        self.friction_scale = float(friction_scale)
        self.friction_noise = _non_negative(friction_noise, "friction_noise")
        self.workspace: tuple[float, float] | None = None
        if workspace is not None:
            lateral, height = _vector(workspace, 2, "workspace").tolist()
            if not (lateral > 0 and height > 0):
                raise ValueError(f"workspace must be None or (lateral, height) > 0 (m), got {tuple(workspace)!r}")
            self.workspace = (lateral, height)
        self.target_position = _vector(target_position, 3, "target_position")
        q = _vector(target_orientation, 4, "target_orientation")
        if np.linalg.norm(q) < 1e-9:
            raise ValueError("target_orientation must be a non-zero quaternion (x, y, z, w)")
        self.target_orientation = q / np.linalg.norm(q)
        self.target_position_range = _non_negative(target_position_range, "target_position_range")
        self.target_rotation_range = _non_negative(target_rotation_range, "target_rotation_range")
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.guarded_approach = bool(guarded_approach)
        arm_options = {
            name: value
            for name, value, default in (
                ("arm_torque_scale", arm_torque_scale, 1.0),
                ("arm_gain_scale", arm_gain_scale, 1.0),
                ("arm_extra_latency", arm_extra_latency, 0),
                ("payload_mass_error", payload_mass_error, 0.0),
            )
            if value != default
        }
        if arm_options and robot in (None, "robotless"):
            raise ValueError(f"{sorted(arm_options)} apply to arm mounts only; robot is {robot!r}")
        self.mount: Mount = make_mount(robot, **arm_options, **(mount_kwargs or {}))

        if not isinstance(critic_state, (bool, np.bool_)):
            raise ValueError(f"critic_state must be True or False, got {critic_state!r}")
        self.critic_state = bool(critic_state)
        obs_dim = SENSOR_DIMS + (CRITIC_STATE_DIMS if self.critic_state else 0)
        self.observation_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (obs_dim,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self._obs_scale = np.array([FORCE_SCALE] * 3 + [TORQUE_SCALE] * 3)
        self._speed_scale = np.array([MAX_LINEAR_SPEED] * 3 + [MAX_ANGULAR_SPEED] * 3)

        self.client: Any = self._connect()
        self._set_task_frame(self.target_position.copy(), quat_to_matrix(self.target_orientation))
        self.fixture = self.task.build(self.client, self._task_p, self.target_orientation)
        self.tool: Tool = build_tool(
            self.client, self.task.gripper, self.task.piece, self._world_pose(*self.task.start_pose(np.zeros(3), np.zeros(3)))
        )
        self.mount.build(self.client, self.tool, self._world_pose(*self.task.start_pose(np.zeros(3), np.zeros(3))))
        # the piece's links: the fixture's coefficient is 1 (parts.FIXTURE_FRICTION), so a contact's is the piece's,
        # and noise on the piece alone scales it once
        self._friction_bodies = [(self.tool.body, link) for link in range(1, self.client.getNumJoints(self.tool.body))]
        self._bias = np.zeros(6)
        #: the reading subtracted from every later one (N, Nm): this episode's tare
        self.tare = np.zeros(6)
        #: the friction coefficient of this episode (randomised at reset when ``friction_noise > 0``)
        self.friction = self.task.friction * self.friction_scale
        self._steps = 0
        self._needs_reset = True

    # --- setup -----------------------------------------------------------------------------------------------
    def _connect(self) -> Any:
        import pybullet
        from pybullet_utils.bullet_client import BulletClient

        mode = pybullet.GUI if self.render_mode == "human" and has_display() else pybullet.DIRECT
        if self.render_mode == "human" and mode == pybullet.DIRECT:
            warnings.warn("render_mode='human' needs a display (DISPLAY is not set): running headless", stacklevel=3)
        with quiet_stdout():  # PyBullet prints "argv[0]=" on every connection
            client = BulletClient(connection_mode=mode)
        client.setGravity(0.0, 0.0, -9.81)
        # deterministicOverlappingPairs: the same seed and actions give the same contacts (seeded determinism)
        client.setPhysicsEngineParameter(
            fixedTimeStep=PHYSICS_DT,
            numSubSteps=0,
            numSolverIterations=SOLVER_ITERATIONS,
            deterministicOverlappingPairs=1,
            contactBreakingThreshold=CONTACT_BREAKING_THRESHOLD,
        )
        # the client id bound positionally, once: this runs every physics substep
        self._step_physics = functools.partial(pybullet.stepSimulation, client._client)
        return client

    def _world_pose(self, p_task: FloatArray, R_task: FloatArray) -> tuple[FloatArray, FloatArray]:
        """World ``(p, q)`` of a pose given in the task frame as ``(p, R)``."""
        return self._task_p + self._task_R @ p_task, matrix_to_quat(self._task_R @ R_task)

    def _set_task_frame(self, p: FloatArray, R: FloatArray) -> None:
        """Place the task frame at world ``(p, R)``; keep plain-float copies for :meth:`piece_pose_task`."""
        self._task_p, self._task_R = p, R
        self._task_p_floats = tuple(p.tolist())
        self._task_columns = tuple(R.T.tolist())  # rows of R^T
        x, y, z, w = matrix_to_quat(R).tolist()
        self._task_q_inverse = (-x, -y, -z, w)

    def piece_pose_task(self) -> tuple[FloatArray, FloatArray]:
        """The piece-centre pose ``(p, q)`` in the task frame (for evaluation and tests; the policy never sees it).

        Plain floats (it runs every control step for the reward): ``R^T (p - t)`` and ``q_task^-1 * q`` with ``w >= 0``.
        """
        p, q = self.mount.piece_pose()
        tx, ty, tz = self._task_p_floats
        px, py, pz = p.tolist()
        dx, dy, dz = px - tx, py - ty, pz - tz
        c0, c1, c2 = self._task_columns
        p_task = np.array(
            (
                c0[0] * dx + c0[1] * dy + c0[2] * dz,
                c1[0] * dx + c1[1] * dy + c1[2] * dz,
                c2[0] * dx + c2[1] * dy + c2[2] * dz,
            )
        )
        q_task = quat_multiply(self._task_q_inverse, q)
        return p_task, (q_task if q_task[3] >= 0.0 else -q_task)

    # --- gymnasium API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: place the assembly, draw the piece's initial offset for the level (or take it from
        ``options``), put the piece there at rest.

        Options: ``linear_offset`` (3, m) and ``angular_offset`` (3, rotation vector in rad), both in the task
        frame and relative to the start pose (the goal lifted by ``task.approach_height``); ``target_position``
        (3) and ``target_orientation`` (4) override the assembly's placement for this episode.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(RESET_OPTIONS)}")
        rng = self.np_random
        self._place_assembly(options, rng)
        self._randomise_friction(rng)
        self._bias = rng.normal(0.0, 1.0, 6) * np.repeat(self.sensor_bias, 3)
        lin, ang = self._level.sample(rng)
        if "linear_offset" in options:
            lin = _vector(options["linear_offset"], 3, "linear_offset")
        if "angular_offset" in options:
            ang = _vector(options["angular_offset"], 3, "angular_offset")
        self.mount.reset(self._world_pose(*self.task.start_pose(lin, ang)))
        self.mount.sensor_error = np.zeros(6)  # the cell holds the piece still while it tares
        self.tare = np.zeros(6)
        if self.sensor_tare:
            self.tare = self._tare_reading(rng)
        wrench, approach_steps = self._guarded_approach() if self.guarded_approach else (np.zeros(6), 0)
        self._steps = 0
        self._needs_reset = False
        obs = self._observe(wrench, rng)
        return obs, {**self._info(wrench), "approach_steps": approach_steps}

    def _tare_reading(self, rng: np.random.Generator) -> FloatArray:
        """The mean of :data:`TARE_READINGS` readings (N, Nm) with the piece held still at the start pose.

        The start pose lies ``task.approach_height`` above the goal, clear of the fixture, so the readings hold the
        sensor's offset and noise (and on an arm the gravity-compensation error at this pose), not contact.
        """
        zero = np.zeros(3)
        readings = []
        for _ in range(TARE_READINGS):
            self.mount.command(zero, zero)
            self.mount.advance(SUBSTEPS, PHYSICS_DT, self._step_physics)
            readings.append(self._read(self.mount.wrench(), rng))
        return np.mean(readings, axis=0)

    def _guarded_approach(self) -> tuple[FloatArray, int]:
        """Lower the piece along task -z until it touches the fixture or reaches the entry; return the wrench.

        This is the scripted guarded move of a robot cell, outside the learning problem: it reads the true contact
        force (an ideal tared sensor, so the ``ft-bias`` condition's untared offset does not stop it in free space)
        and stops at :data:`APPROACH_FORCE`, or at ``task.entry_height`` when nothing is in the way (a start within
        the fit's clearance). The piece then starts the episode in the contact-rich phase.
        """
        down = self._task_R @ np.array([0.0, 0.0, -APPROACH_SPEED])
        zero = np.zeros(3)
        step = APPROACH_SPEED / CONTROL_HZ
        limit = math.ceil((self.task.approach_height - self.task.entry_height) / step) + 10
        wrench = np.zeros(6)
        for steps in range(limit + 1):
            p, _ = self.piece_pose_task()
            if float(p[2]) - self.task.goal_position[2] <= self.task.entry_height:
                break
            # the first reading holds the step from rest to approach speed (1.7-2.2 N of inertia on the arms, where
            # it ended the UR10 lap joint's approach 3 mm above the fixture); the start is clear of contact then
            if (steps > 1 and math.sqrt(float(wrench[:3] @ wrench[:3])) > APPROACH_FORCE) or steps == limit:
                break
            self.mount.command(down, zero)
            self.mount.advance(SUBSTEPS, PHYSICS_DT, self._step_physics)
            wrench = self.mount.wrench()
        self.mount.command(zero, zero)
        return wrench, steps

    def _place_assembly(self, options: dict[str, Any], rng: np.random.Generator) -> None:
        p = _vector(options.get("target_position", self.target_position), 3, "target_position")
        q = _vector(options.get("target_orientation", self.target_orientation), 4, "target_orientation")
        R = quat_to_matrix(q)
        if self.target_position_range > 0:
            p = p + rng.uniform(-1.0, 1.0, 3) * self.target_position_range
        if self.target_rotation_range > 0:
            R = rotvec_to_matrix(rng.uniform(-1.0, 1.0, 3) * self.target_rotation_range) @ R
        self._set_task_frame(p, R)
        self.client.resetBasePositionAndOrientation(self.fixture, list(p), list(matrix_to_quat(R)))

    def _randomise_friction(self, rng: np.random.Generator) -> None:
        scale = max(0.05, 1.0 + rng.normal(0.0, self.friction_noise)) if self.friction_noise > 0 else 1.0
        self.friction = self.task.friction * self.friction_scale * scale
        for body, link in self._friction_bodies:
            self.client.changeDynamics(body, link, lateralFriction=self.friction)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold the commanded twist for one control step; see the module docstring for reward and termination."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ended)")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (6,):
            raise ValueError(f"action must have shape (6,), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a}")
        twist = np.clip(a, -1.0, 1.0) * self._speed_scale
        self.mount.command(self._task_R @ twist[:3], self._task_R @ twist[3:])
        self.mount.advance(SUBSTEPS, PHYSICS_DT, self._step_physics)
        wrench = self.mount.wrench()
        self._steps += 1
        info = self._info(wrench)
        error = info.get("sim_error")
        if error is not None:
            self._needs_reset = True
            return np.zeros(self.observation_space.shape or (), np.float32), SIM_ERROR_REWARD, False, True, info
        failed = "protective_stop" in info or "workspace_exit" in info
        terminated = bool(info["is_success"]) or failed
        if failed:  # this step and every one left to the time limit, held where it stopped (module docstring)
            reward = -info["distance"] * (1 + max(self.max_episode_steps - self._steps, 0))
        else:
            reward = -info["distance"] + (SUCCESS_REWARD if terminated else 0.0)
        truncated = not terminated and self._steps >= self.max_episode_steps
        self._needs_reset = terminated or truncated
        return self._observe(wrench, self.np_random), float(reward), terminated, truncated, info

    def _read(self, wrench: FloatArray, rng: np.random.Generator) -> FloatArray:
        """The raw sensor's reading of ``wrench`` (N, Nm): multiplicative (paper) and additive noise, the offset."""
        measured = wrench + self._bias
        if self.ft_noise > 0:
            measured = measured + rng.normal(0.0, 1.0, 6) * self.ft_noise * np.abs(wrench)
        if self.sensor_noise != (0.0, 0.0):
            measured = measured + rng.normal(0.0, 1.0, 6) * np.repeat(self.sensor_noise, 3)
        return measured

    def _tared_reading(self, wrench: FloatArray, rng: np.random.Generator) -> FloatArray:
        """The tared sensor's reading of ``wrench`` (N, Nm); its error is handed to the mount, whose force loop
        reads the same sensor until the next reading (``Mount.sensor_error``)."""
        reading = self._read(wrench, rng) - self.tare
        self.mount.sensor_error = reading - wrench
        return reading

    def _observe(self, wrench: FloatArray, rng: np.random.Generator) -> np.ndarray:
        """The observation of ``wrench``: the tared reading, scaled and clipped."""
        measured = self._tared_reading(wrench, rng) / self._obs_scale
        if self.critic_state:
            measured = np.concatenate([measured, self.pose_error() / CRITIC_STATE_SCALE])
        return np.clip(measured, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)

    def pose_error(self) -> FloatArray:
        """The piece's pose error in the task frame: position minus goal (m) and orientation error (rotation
        vector, rad); what ``critic_state`` appends to the observation, scaled."""
        p, q = self.piece_pose_task()
        return np.concatenate([p - np.asarray(self.task.goal_position), matrix_to_rotvec(quat_to_matrix(q))])

    def _info(self, wrench: FloatArray) -> dict[str, Any]:
        p, q = self.piece_pose_task()
        info: dict[str, Any] = {"wrench": wrench, "level": self.level, "task": self.task.name}
        exit_reason = self._workspace_exit(p)
        error = self._sim_error(p, q, wrench, inside_workspace=exit_reason is None)
        if error is not None:
            info.update(sim_error=error, is_success=False, distance=float("inf"), position_error_mm=float("nan"))
            info["orientation_error_deg"] = float("nan")
            info["wrench"] = np.zeros(6)
            return info
        d, pos_mm, ang_deg = self.task.errors(p, q)
        force = math.sqrt(float(wrench[:3] @ wrench[:3]))
        if force > CONTACT_FORCE_LIMIT:
            info["protective_stop"] = f"contact force {force:.0f} N beyond {CONTACT_FORCE_LIMIT:g} N"
        if exit_reason is not None:
            info["workspace_exit"] = exit_reason
        info.update(
            is_success=force <= CONTACT_FORCE_LIMIT and self.task.is_seated(p, q),
            distance=d,
            position_error_mm=pos_mm,
            orientation_error_deg=ang_deg,
            seating_depth_mm=(float(p[2]) - self.task.goal_position[2]) * 1e3,
            lateral_error_mm=(
                (float(p[0]) - self.task.goal_position[0]) * 1e3,
                (float(p[1]) - self.task.goal_position[1]) * 1e3,
            ),
        )
        return info

    def _workspace_exit(self, p: FloatArray) -> str | None:
        """Why the piece is out of the search region, or ``None`` (also for a non-finite pose: a simulation error)."""
        if self.workspace is None:
            return None
        gx, gy, gz = self.task.goal_position
        lateral = math.hypot(float(p[0]) - gx, float(p[1]) - gy)
        height = float(p[2]) - gz
        if lateral > self.workspace[0]:
            where = f"{lateral * 1e3:.0f} mm from the goal's axis"
        elif height > self.workspace[1]:
            where = f"{height * 1e3:.0f} mm above the goal"
        else:
            return None
        return f"piece {where}, beyond the {self.workspace[0] * 1e3:g} x {self.workspace[1] * 1e3:g} mm search region"

    def _sim_error(self, p: FloatArray, q: FloatArray, wrench: FloatArray, inside_workspace: bool = True) -> str | None:
        # plain floats (every control step): the same tests as np.isfinite / np.abs(...).max() at a fifth of the cost
        if not all(math.isfinite(c) for c in (*p.tolist(), *q.tolist())):
            return "non-finite piece pose"
        if not all(abs(c) <= WRENCH_LIMIT for c in wrench.tolist()):  # also false for nan
            return f"wrench beyond {WRENCH_LIMIT:g} N/Nm"
        # beyond the search region a piece below the goal has moved off the fixture's edge, a motion (the region's
        # exit), not a solver failure; a jump far away is one wherever it lands
        if self.task.is_lost(p) and (inside_workspace or self.task.is_far(p)):
            return "piece lost or through the fixture"
        return None

    def render(self) -> np.ndarray | None:
        """``rgb_array``: an ``(H, W, 3)`` uint8 frame from TinyRenderer; ``human``: the GUI shows the scene."""
        if self.render_mode != "rgb_array":
            return None
        width, height = self.image_size
        target = self._task_p + self._task_R @ np.array([0.0, 0.0, 0.03])
        view = self.client.computeViewMatrixFromYawPitchRoll(list(target), 0.45, 35.0, -25.0, 0.0, 2)
        projection = self.client.computeProjectionMatrixFOV(45.0, width / height, 0.01, 5.0)
        _, _, rgba, _, _ = self.client.getCameraImage(
            width, height, view, projection, renderer=self.client.ER_TINY_RENDERER, flags=self.client.ER_NO_SEGMENTATION_MASK
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def set_start_range(self, lateral: tuple[float, float] | None = None, yaw: tuple[float, float] | None = None) -> None:
        """Draw the next episodes' start offsets from the ranges given instead of the level's.

        A range not given is the level's; the level's tilt and kind of draw (radial or per axis) stay. This is for
        a training curriculum (:class:`sb3_rd2.common.curriculum.StartRangeCallback`): an env that evaluates
        keeps its level's starts. ``set_start_range()`` restores the level.

        :param lateral: ``(min, max)`` lateral offset magnitude (m), ``0 <= min <= max``
        :param yaw: ``(min, max)`` magnitude of the rotation about z (rad, either sign), ``0 <= min <= max``
        :raises ValueError: for a range outside those bounds
        """
        level = self.task.level(self.level)
        self._level = dataclasses.replace(
            level,
            lateral=level.lateral if lateral is None else magnitude_range("lateral", lateral, "m"),
            yaw=level.yaw if yaw is None else magnitude_range("yaw", yaw, "rad"),
        )

    @property
    def start_range(self) -> tuple[float, float]:
        """The ``(min, max)`` lateral offset magnitude (m) that resets draw from."""
        return self._level.lateral

    @property
    def start_yaw_range(self) -> tuple[float, float]:
        """The ``(min, max)`` yaw magnitude (rad) that resets draw from."""
        return self._level.yaw

    def scripted_controller(self, **kwargs: Any) -> Any:
        """The classical force-guided baseline configured for this env (:class:`rd2_envs.scripted.ScriptedController`).

        Picklable, so a ``SubprocVecEnv`` hands one per actor: ``venv.env_method("scripted_controller")``.
        """
        from rd2_envs.scripted import ScriptedController  # the controller imports this module's constants

        return ScriptedController.for_env(self, **kwargs)

    def close(self) -> None:
        """Release the mount and disconnect this env's physics client (idempotent)."""
        if self.client is not None:
            self.mount.close()
            self.client.disconnect()
            self.client = None


__all__ = [
    "CONTROL_HZ",
    "CRITIC_STATE_SCALE",
    "DEFAULT_MAX_EPISODE_STEPS",
    "FORCE_SCALE",
    "MAX_ANGULAR_SPEED",
    "MAX_LINEAR_SPEED",
    "PHYSICS_DT",
    "SENSOR_DIMS",
    "SUBSTEPS",
    "SUCCESS_REWARD",
    "TORQUE_SCALE",
    "AssemblyEnv",
]
