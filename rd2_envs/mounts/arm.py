"""Arm mounts: the task's tool on the flange of a Franka Panda, a UR10 or a KUKA KR60; the arm moves the piece.

- **The tool is part of the arm.** The tool multibody (sensor plate + gripper + piece, :mod:`rd2_envs.tool`) is
  fixed to the flange by a fixed constraint solved with the contacts (no force limit that a load could reach), so
  the piece goes where the arm's joints put it, and its weight, inertia and contact forces load the arm's joints.
  The arm's links collide with the fixture; arm and tool do not collide with each other (they are bolted together).
  On the KR60 the tool may instead hang on a passive compliance device (``wrist_frequency``, the
  ``kr60-compliant-wrist`` evaluation condition): a spring-damper between flange and tool, as heavy arms carry
  insertion tools, and the sensor reads the device's load on the flange.
- **The arm is driven as its real controller drives it** (:mod:`rd2_envs.robots.controllers` documents the rates,
  latencies, gains and limits and their sources): at the robot interface's rate the cell adds its admittance loop
  (:class:`Admittance`) to the policy's twist at the piece, carries the twist to the flange
  (``w_f = w``, ``v_f = v + w x (p_f - p_piece)``), resolves it into joint rates by damped least squares within the
  joint limits and speeds, and sends them through the interface (latency, acceleration limit); at every physics step
  the joint servo turns the setpoints into joint torques within the torque limits. PyBullet's joint motors are off.
  With ``arm_torque_scale=0`` the arm is limp: it cannot hold the tool up, let alone drive it.
- **F/T measured where the real sensor is.** The reading is the reaction of the joint between flange and tool: the
  load the tool puts on the flange (``getConstraintState`` of the mounting constraint: world axes, torque about
  the flange origin), averaged over the control step. It is gravity compensated as a robot controller does, with
  the tool's known mass and centre of mass (times ``1 + payload_mass_error``) and the flange orientation from
  forward kinematics of the measured joint angles, expressed in the arm sensor frame *a* (the flange frame: origin
  on the flange face, z out of the flange), then carried once into the robotless sensor frame *b* with the paper's
  Eq. 2, ``h_b = X(R_ba, t_ba) h_a`` (:func:`rd2_envs.spatial.wrench_transform`), the nominal mounting transform.

**Placement.** The tool is mounted coaxially (the robotless sensor's z axis is the flange's -z, the sensor plate on
the flange face), clocked so its axes are parallel to the world (nominal task) axes at the rest configuration.
The base stands upright where the rest configuration holds the piece at the pose given to :meth:`ArmMount.build`
(the env passes the nominal start); each episode's start pose is reached by IK from the rest configuration.

**Physics rate.** Each arm steps the physics at its controller's ``physics_hz`` (:data:`CONTROLLERS`): 500 Hz
(the robotless env's rate) for UR10 and KR60, whose servo bandwidth is set for it (``w dt = 0.3``), and 1 kHz for
the Panda, the rate of its torque loop, where Franka's joint impedance on the light last joint reaches ``w dt = 0.6``
(stable up to about 0.8). ``tests/test_arm_mount.py`` checks that every arm holds still, tracks and presses
steadily at these rates. A control step lasts as long as in the robotless env.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from rd2_envs.mounts.base import Mount, Pose
from rd2_envs.mounts.robotless import RobotlessMount, drive_stiffness, spatial_inertia
from rd2_envs.robots.controllers import (
    CONTROLLERS,
    WRIST_ROBOTS,
    ControllerSpec,
    JointServo,
    JointSetpoints,
    servo_gains,
)
from rd2_envs.robots.kinematics import ArmKinematics, RateSolver, pose_error
from rd2_envs.robots.specs import ROBOTS, RobotSpec, get_robot, rest_array
from rd2_envs.spatial import (
    FloatArray,
    cross3,
    invert,
    matrix_to_quat,
    quat_to_matrix,
    rotvec_to_matrix,
    skew,
    transport_twist,
    wrench_transform,
)
from rd2_envs.tool import GRAVITY, SENSOR_PLATE, Tool
from rd2_envs.units import PHYSICS_DT

Transform = tuple[FloatArray, FloatArray]

#: the training drive, whose compliance the cells' admittance loops reproduce
_TRAINING_DRIVE = RobotlessMount()


def _small_rotvec(R: FloatArray) -> FloatArray:
    """Rotation vector of ``R`` for angles below 90 degrees, from its skew part (cheaper than the general case)."""
    s = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # sin(angle) * axis
    sin = math.sqrt(s.dot(s))
    return s if sin < 1e-12 else s * (math.asin(min(sin, 1.0)) / sin)


def _compose(a: Transform, b: Transform) -> Transform:
    """``T_a T_b`` for ``(R, t)`` pairs."""
    return a[0] @ b[0], a[0] @ b[1] + a[1]


class Admittance:
    """The cell's admittance loop on the F/T reading, run at the robot interface's rate.

    A target pose of the piece moves with the policy's twist; the cell commands ``V = V_policy + u`` with the
    admittance velocity ``u`` (per axis of the tool frame) following ``M du/dt + D u = K e + h``, ``e`` the pose
    error from the piece (by forward kinematics) to the target and ``h`` the measured external wrench at the piece
    centre. In free space the piece follows the target; blocked, it presses with ``h = -K e`` (plus ``D`` times the
    commanded speed), at most ``K`` times the lead bound, because the target never runs further than ``max_lead`` /
    ``max_lead_angle`` ahead; pushed harder sideways it yields. ``K`` and the lead bounds are the training drive's
    (:class:`~rd2_envs.mounts.robotless.RobotlessMount` defaults), per axis. The drive's stiffness is a 6x6
    matrix ``K`` (:func:`~rd2_envs.mounts.robotless.drive_stiffness`) that couples torque and sideways motion, so
    an off-centre press slides the piece on the drive and not on the per-axis loop (benchmarks/RESULTS.md, "Where
    the arms part from the training drive"). With ``coupling`` the loop feeds the wrench through ``diag(k) K^-1``:
    a held piece then yields to a contact wrench as on the drive, ``e = -K^-1 h``, with the loop's per-axis
    dynamics (the whole matrix in the loop leaves a slow tilt-slide mode). Each robot's controller says whether
    its cell couples (``ControllerSpec.admittance_coupling``).

    The damping and the virtual mass are the least that keep the loop from ringing at the interface's delay
    (each at least ``margin`` times its stability bound):

    - ``D >= K tau`` and ``D >= margin * k_arm * delay``: pressed against a stiff arm (``k_arm`` from the joint
      servo), the force moves by at most ``1 / margin`` of its error per delay. A delayed first-order loop of gain
      ``1 / (margin (1 + L))`` for ``L`` cycles of latency is stable below about ``2 sin(pi / (4 L + 2))``;
      ``margin = 2`` keeps the nominal arms well inside that and leaves room for the gains x2 and latency +1
      conditions (at ``margin = 1`` the KR60 rang in a held press and the doubled gains rang on UR10 and KR60);
    - ``M >= 2 m_tool`` and ``M >= D * period``: the tool's own inertia, which the sensor reads while the arm
      accelerates it, cannot drive the loop, and the explicit update does not overshoot.

    The price of a stiff arm behind a slow interface is damping: the piece lands on a surface with about ``D`` times
    its speed more force than on the training drive (``benchmarks/bench_tracking.py`` measures it), and a piece held
    against a surface presses with ``K lead + D v`` at the commanded speed ``v`` (``benchmarks/studies/press_force.py``).
    With ``rated_press`` the cell slows the policy's twist, keeping its direction, so that no tool axis moves faster
    than ``(rated_press - K lead) / D``: a held press then stays within ``rated_press`` whatever the command. It reads
    no force, so it adds no feedback path behind the delay; on the KR60 it caps the pressing axis at about 13.5 mm/s
    for 400 N, on the Panda and the UR10 it is above the policy's top speed (20 mm/s) and changes nothing.

    :param time_constant: ``tau`` (s): how fast the loop yields to a wrench and pulls the error in.
    :param arm_stiffness: the arm's stiffness at the piece per tool axis (N/m, Nm/rad), from its joint servo.
    :param tool_inertia: the tool's 6x6 spatial inertia at the piece, tool axes (kg, kg m, kg m^2).
    :param period: interface period (s).
    :param delay: the loop's delay (s): interface period times (1 + latency cycles).
    :param margin: the safety factor on the stiffness bound.
    :param coupling: map the wrench through ``diag(k) K^-1`` (the drive's whole matrix); ``False``: its per-axis
        stiffness alone (no torque-to-sideways yield).
    :param rated_press: the largest held press (N) the cell may command: it bounds the speed per tool axis to
        ``(rated_press - K lead) / D``; ``None``: no bound (the twist is the policy's).
    :param structure_frequency: the lowest mode between the arm and the sensor (rad/s; a compliant wrist's), or
        ``None`` for a bolted tool: the loop's bandwidth ``D / M`` stays below it by ``2 margin``, because the
        sensor reads that mode's inertial force while the loop accelerates the arm.
    """

    def __init__(
        self,
        time_constant: float,
        arm_stiffness: FloatArray,
        tool_inertia: FloatArray,
        period: float,
        delay: float,
        margin: float = 2.0,
        coupling: bool = False,
        rated_press: float | None = None,
        structure_frequency: float | None = None,
    ) -> None:
        if min(time_constant, period, delay, margin) <= 0:
            values = (time_constant, period, delay, margin)
            raise ValueError(f"admittance time_constant, period, delay and margin must be > 0, got {values}")
        drive = _TRAINING_DRIVE
        tool_inertia = np.asarray(tool_inertia, dtype=np.float64)
        if tool_inertia.shape != (6, 6):
            raise ValueError(f"admittance tool_inertia must be the 6x6 spatial inertia, got shape {tool_inertia.shape}")
        #: the drive's stiffness per tool axis
        self.stiffness = np.concatenate([drive.stiffness, drive.angular_stiffness])
        #: with ``coupling`` the measured wrench is mapped by ``diag(k) K^-1`` before it drives the loop, so that the
        #: loop's statics are the drive's whole matrix, ``e = -K^-1 h``, while its dynamics stay the per-axis ones
        self.wrench_map: FloatArray | None = None
        if coupling:
            matrix = drive_stiffness(tool_inertia, self.stiffness, drive.max_frequency)[1]
            self.wrench_map = self.stiffness[:, None] * np.linalg.inv(matrix)
        self.damping = np.maximum(self.stiffness * float(time_constant), margin * np.asarray(arm_stiffness) * delay)
        self.mass = np.maximum(2.0 * np.diag(tool_inertia), self.damping * period)
        if structure_frequency is not None:
            self.mass = np.maximum(self.mass, 2.0 * margin * self.damping / float(structure_frequency))
        self.period = float(period)
        self._gain = self.period / self.mass
        self._turn: FloatArray | None = None  # rotation of the target per tick under the current command
        self._turn_w = np.zeros(3)
        self.max_lead = drive.max_lead.copy()
        self.max_lead_angle = drive.max_lead_angle
        #: the fastest each tool axis may move (m/s) so that a held press stays within ``rated_press``
        self.max_speed: FloatArray | None = None
        if rated_press is not None:
            spring = self.stiffness[:3] * self.max_lead
            if not rated_press > spring.max():
                raise ValueError(
                    f"admittance rated_press must be > the drive's spring press ({spring.max():g} N), got {rated_press}"
                )
            self.max_speed = (float(rated_press) - spring) / self.damping[:3]
        self.target: Transform = (np.eye(3), np.zeros(3))
        self.velocity = np.zeros(6)  # u, tool axes

    def reset(self, R: FloatArray, p: FloatArray) -> None:
        """Target on the piece at ``(R, p)``, at rest."""
        self.target = (R.copy(), p.copy())
        self.velocity = np.zeros(6)

    def twist(self, V_policy: FloatArray, R: FloatArray, p: FloatArray, h_tool: FloatArray) -> FloatArray:
        """World twist ``(v, w)`` of the piece centre to command for one interface period.

        :param V_policy: the policy's twist (world, piece centre).
        :param R: rotation, :param p: position of the piece by forward kinematics.
        :param h_tool: measured external wrench on the tool, tool axes, torque about the piece centre.
        """
        if self.max_speed is not None:
            excess = float(np.max(np.abs(R.T @ V_policy[:3]) / self.max_speed))
            if excess > 1.0:
                V_policy = V_policy / excess
        w = V_policy[3:]
        if self._turn is None or not np.array_equal(w, self._turn_w):  # the same for every tick of a command
            self._turn, self._turn_w = rotvec_to_matrix(w * self.period), w.copy()
        R_t = self._turn @ self.target[0]
        p_t = self.target[1] + V_policy[:3] * self.period
        e = R.T @ (p_t - p)
        clipped = np.clip(e, -self.max_lead, self.max_lead)
        p_t = p_t + R @ (clipped - e)
        rotvec = _small_rotvec(R_t @ R.T)
        angle = math.sqrt(rotvec.dot(rotvec))
        if angle > self.max_lead_angle:
            rotvec = rotvec * (self.max_lead_angle / angle)
            R_t = rotvec_to_matrix(rotvec) @ R
        self.target = (R_t, p_t)
        error = np.concatenate([clipped, R.T @ rotvec])
        drive = self.stiffness * error + (h_tool if self.wrench_map is None else self.wrench_map @ h_tool)
        self.velocity = self.velocity + (drive - self.damping * self.velocity) * self._gain
        u = self.velocity
        return V_policy + np.concatenate([R @ u[:3], R @ u[3:]])


class ArmMount(Mount):
    """The task's tool on a robot arm's flange, driven by the arm's controller (see the module docstring).

    :param robot: robot name, a key of :data:`rd2_envs.robots.ROBOTS` (the subclasses fix it).
    :param arm_torque_scale: factor on every joint torque limit (``0``: a limp arm).
    :param arm_gain_scale: factor on the joint servo's stiffness and damping (the controller-gains conditions).
    :param arm_extra_latency: interface cycles of latency added to the robot's own (the latency condition).
    :param payload_mass_error: relative error of the tool mass the controller and the F/T compensation are told
        (``0.2``: the tool is believed 20 % heavier than it is).
    :param damping: damping of the least-squares rate solution (m, rad), see
        :class:`~rd2_envs.robots.kinematics.ArmKinematics`.
    :param ik_tolerance: largest accepted IK residual (m + rad) at an episode's start pose.
    :param admittance_coupling: the cell's admittance yields with the training drive's whole stiffness matrix
        (see :class:`Admittance`); ``None``: the robot's controller default (``ControllerSpec.admittance_coupling``;
        the ``arm-coupled-admittance`` evaluation condition turns it on for every arm).
    :param rated_press: the largest held press (N) the cell commands: it slows the twist so that ``K lead + D v``
        stays within it (see :class:`Admittance`); ``None``: no bound, the cells' default (the ``arm-rated-speed``
        evaluation condition sets it to 80 % of the env's contact force limit).
    :param wrist_frequency: mount the tool through a passive compliance device (a remote-centre-compliance wrist)
        instead of bolting it: a spring-damper between the flange and the tool whose six modes with the tool sit at
        this natural frequency (rad/s; stiffness ``M w^2``, critically damped), the sensor on the flange side
        reading the device's load. The arm's stiffness at the piece is then the series of the servo's and the
        device's, and the cell's admittance damping falls with it (see :class:`Admittance`). ``None``: bolted.
    """

    name = "arm"
    robot = ""

    def __init__(
        self,
        robot: str | None = None,
        arm_torque_scale: float = 1.0,
        arm_gain_scale: float = 1.0,
        arm_extra_latency: int = 0,
        payload_mass_error: float = 0.0,
        damping: float = 0.02,
        ik_tolerance: float = 1e-4,
        admittance_coupling: bool | None = None,
        rated_press: float | None = None,
        wrist_frequency: float | None = None,
    ) -> None:
        super().__init__()
        self.spec: RobotSpec = get_robot(robot if robot is not None else self.robot)
        self.controller: ControllerSpec = CONTROLLERS[self.spec.name]
        _check(arm_torque_scale >= 0, "arm_torque_scale", arm_torque_scale, ">= 0")
        _check(arm_gain_scale > 0, "arm_gain_scale", arm_gain_scale, "> 0")
        _check(
            isinstance(arm_extra_latency, (int, np.integer)) and arm_extra_latency >= 0,
            "arm_extra_latency",
            arm_extra_latency,
            "an int >= 0",
        )
        _check(payload_mass_error > -1, "payload_mass_error", payload_mass_error, "> -1")
        _check(damping > 0 and ik_tolerance > 0, "damping and ik_tolerance", (damping, ik_tolerance), "> 0")
        self.arm_torque_scale = float(arm_torque_scale)
        self.gain_scale = float(arm_gain_scale)
        self.latency_cycles = self.controller.latency_cycles + int(arm_extra_latency)
        self.payload_mass_error = float(payload_mass_error)
        self.damping = float(damping)
        self.ik_tolerance = float(ik_tolerance)
        coupling = self.controller.admittance_coupling if admittance_coupling is None else admittance_coupling
        self.admittance_coupling = bool(coupling)
        _check(rated_press is None or rated_press > 0, "rated_press", rated_press, "None or > 0 (N)")
        self.rated_press = None if rated_press is None else float(rated_press)
        _check(wrist_frequency is None or wrist_frequency > 0, "wrist_frequency", wrist_frequency, "None or > 0 (rad/s)")
        if wrist_frequency is not None and self.spec.name not in WRIST_ROBOTS:
            raise ValueError(
                f"wrist_frequency is supported on {', '.join(WRIST_ROBOTS)} only, got robot {self.spec.name!r}: the"
                " Panda's and the UR10's joint servos ring on their last links without the tool's inertia"
            )
        self.wrist_frequency = None if wrist_frequency is None else float(wrist_frequency)
        #: the compliant wrist's stiffness and damping, 6x6 at the flange origin in flange axes (``None``: bolted)
        self.wrist_stiffness: FloatArray | None = None
        self._wrist_damping = np.zeros((6, 6))
        self._wrist_load = np.zeros(6)  # the device's load on the flange at the last physics step
        self.arm: ArmKinematics | None = None
        self.arm_body = -1
        self.mounting = -1  # the fixed constraint between flange and tool: the F/T sensor's joint
        #: pose of the robotless sensor frame b in the arm sensor (flange) frame a: the nominal mounting
        self.flange_T_sensor: Transform = (np.eye(3), np.zeros(3))
        #: pose of the piece centre frame in the flange frame
        self.flange_T_piece: Transform = (np.eye(3), np.zeros(3))
        self._piece_T_flange: Transform = (np.eye(3), np.zeros(3))
        self._sensor_T_flange: Transform = (np.eye(3), np.zeros(3))
        self._base_T_flange: Transform = (np.eye(3), np.zeros(3))
        self._base_p_piece = np.zeros(3)
        self._X_ba = np.eye(6)
        self._X_piece_b = np.eye(6)
        self._tool_com_a = np.zeros(3)
        self._model_mass = 0.0
        self._rest = rest_array(self.spec)
        self._q_start = self._rest.copy()  # the episode's start configuration: the Panda's elbow is held there
        self._solver: RateSolver | None = None
        self.setpoints = JointSetpoints(
            self.spec.dof, self.latency_cycles, 1.0 / self.controller.rate_hz, self.controller.acceleration
        )
        self.servo: JointServo | None = None
        self.admittance: Admittance | None = None
        self.piece_stiffness = np.zeros(6)
        self.physics_dt = 1.0 / self.controller.physics_hz
        self._steps_per_tick = 1
        self._phase = 0
        self._V_policy = np.zeros(6)
        self._load_sum = np.zeros(6)  # raw mounting load summed over this control step (see _flange_reading)
        self._tick_sum = np.zeros(6)  # the same over this interface cycle, for the admittance loop
        self._tick_samples = 0
        self.last_ik_residual = 0.0
        #: the last twist (piece centre, world) the cell commanded, for diagnostics
        self.commanded_twist = np.zeros(6)

    # --- construction -----------------------------------------------------------------------------------
    def build(self, client: Any, tool: Tool, piece_pose: Pose) -> None:
        """Load the arm, bolt the tool to the flange, place the base from the rest configuration, then reset."""
        self.client, self.tool = client, tool
        flags = client.URDF_USE_INERTIA_FROM_FILE if self.spec.inertia_from_file else 0
        self.arm_body = client.loadURDF(self.spec.urdf(), useFixedBase=True, flags=flags)
        self.arm = ArmKinematics(client, self.arm_body, self.spec, damping=self.damping)
        self.arm.set_q(self._rest)
        # torque control: PyBullet's default velocity motors would otherwise hold every joint
        client.setJointMotorControlArray(self.arm_body, self.arm.joints, client.VELOCITY_CONTROL, forces=[0.0] * self.spec.dof)
        self._mount_tool(tool)
        self._place_base(np.asarray(piece_pose[0], dtype=np.float64))
        for arm_link in range(-1, client.getNumJoints(self.arm_body)):
            for tool_link in range(-1, client.getNumJoints(tool.body)):
                client.setCollisionFilterPair(self.arm_body, tool.body, arm_link, tool_link, 0)
        self._set_physics_rate(client)
        self._place_tool()
        inertia, J_piece, tool_inertia = self._inertia_at_rest()
        self.mounting = -1 if self.wrist_frequency is not None else self._attach(client, tool)
        stiffness, damping = servo_gains(self.controller, inertia, self.gain_scale)
        self.servo = JointServo(stiffness, damping, self.arm.max_torque * self.arm_torque_scale)
        # the admittance is tuned to the arm with its nominal gains: the gains conditions change the arm, not the cell
        nominal = servo_gains(self.controller, inertia)[0]
        compliance = J_piece @ np.diag(1.0 / nominal) @ J_piece.T
        if self.wrist_stiffness is not None:  # the device in series with the arm
            compliance = compliance + self._wrist_compliance_at_piece()
        period = 1.0 / self.controller.rate_hz
        delay = (1 + self.controller.latency_cycles) * period
        #: the arm's stiffness at the piece per tool axis (N/m, Nm/rad) from its servo's nominal gains
        self.piece_stiffness = 1.0 / np.diag(compliance)
        self.admittance = Admittance(
            self.controller.admittance_time_constant,
            self.piece_stiffness,
            tool_inertia,
            period,
            delay,
            coupling=self.admittance_coupling,
            rated_press=self.rated_press,
            structure_frequency=self.wrist_frequency,
        )
        self.reset(piece_pose)

    def _set_physics_rate(self, client: Any) -> None:
        # the env's rate (PHYSICS_DT): every interface period is whole steps of it
        steps = self.controller.physics_hz / self.controller.rate_hz
        ratio = PHYSICS_DT * self.controller.physics_hz
        if abs(steps - round(steps)) > 1e-9 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"{self.spec.name}: physics rate must be a multiple of the interface and env rates")
        self._steps_per_tick = round(steps)
        client.setPhysicsEngineParameter(fixedTimeStep=self.physics_dt)

    def _mount_tool(self, tool: Tool) -> None:
        """Fix the mounting: coaxial, sensor plate on the flange face, tool axes = world axes at rest."""
        assert self.arm is not None
        _, R_wf = self.arm.flange_pose()
        z_b = -R_wf[:, 2]
        x_b = np.array([1.0, 0.0, 0.0]) - z_b * z_b[0]  # world x projected onto the flange plane
        x_b /= np.linalg.norm(x_b)
        R_wb = np.column_stack([x_b, cross3(z_b, x_b), z_b])
        plate = 2.0 * SENSOR_PLATE.boxes[0].half_extents[2]
        # the sensing face (sensor frame origin) is one plate thickness below the flange face
        self.flange_T_sensor = (R_wf.T @ R_wb, np.array([0.0, 0.0, plate]))
        self._sensor_T_flange = invert(*self.flange_T_sensor)
        sensor_T_piece = (quat_to_matrix(tool.sensor_T_piece[1]), np.asarray(tool.sensor_T_piece[0], dtype=np.float64))
        self.flange_T_piece = _compose(self.flange_T_sensor, sensor_T_piece)
        self._piece_T_flange = invert(*self.flange_T_piece)
        base_T_sensor = (quat_to_matrix(tool.base_T_sensor[1]), np.asarray(tool.base_T_sensor[0], dtype=np.float64))
        self._base_T_flange = _compose(base_T_sensor, self._sensor_T_flange)
        self._base_p_piece = base_T_sensor[1] + base_T_sensor[0] @ sensor_T_piece[1]
        R_ab, t_ab = self.flange_T_sensor
        # centre of mass of the whole tool (plate at the base origin) in the flange frame
        sensor_p_com = (tool.payload_mass * tool.payload_com - SENSOR_PLATE.mass * base_T_sensor[1]) / tool.total_mass
        self._tool_com_a = R_ab @ sensor_p_com + t_ab
        self._model_mass = tool.total_mass * (1.0 + self.payload_mass_error)
        # the paper's Eq. 2, constant for the mounting: flange frame a -> robotless sensor frame b
        self._X_ba = wrench_transform(*self._sensor_T_flange)
        # robotless sensor frame b -> piece centre frame (tool axes, torque about the piece centre), for the
        # admittance loop
        self._X_piece_b = wrench_transform(*invert(*sensor_T_piece))

    def _place_base(self, piece_position: FloatArray) -> None:
        """Put the base upright so that the rest configuration holds the piece centre at ``piece_position``."""
        assert self.arm is not None
        p_f, R_f = self.arm.flange_pose()  # in the base frame: the base is still at the origin
        _, p_piece = _compose((R_f, p_f), self.flange_T_piece)
        R_base = rotvec_to_matrix([0.0, 0.0, self.spec.base_yaw])
        p_base = piece_position - R_base @ p_piece
        self.client.resetBasePositionAndOrientation(self.arm_body, list(p_base), list(matrix_to_quat(R_base)))

    def _place_tool(self) -> None:
        """Teleport the tool onto the flange (where the mounting holds it), at rest."""
        assert self.arm is not None and self.tool is not None
        p_f, R_f = self.arm.flange_pose()
        R_base, p_base = _compose((R_f, p_f), invert(*self._base_T_flange))
        self.client.resetBasePositionAndOrientation(self.tool.body, list(p_base), list(matrix_to_quat(R_base)))
        self.client.resetBaseVelocity(self.tool.body, [0, 0, 0], [0, 0, 0])

    def _attach(self, client: Any, tool: Tool) -> int:
        """The fixed constraint flange -> tool, frames at the flange origin (PyBullet wants them in the COM frames)."""
        assert self.arm is not None
        state = client.getLinkState(self.arm_body, self.arm.flange, computeForwardKinematics=True)
        R_com, p_com = quat_to_matrix(state[1]), np.asarray(state[0])
        R_f, p_f = quat_to_matrix(state[5]), np.asarray(state[4])
        parent_pos, parent_R = R_com.T @ (p_f - p_com), R_com.T @ R_f
        R_bf, p_bf = self._base_T_flange
        constraint = client.createConstraint(
            self.arm_body,
            self.arm.flange,
            tool.body,
            -1,
            client.JOINT_FIXED,
            [0.0, 0.0, 0.0],
            list(parent_pos),
            list(p_bf),
            parentFrameOrientation=list(matrix_to_quat(parent_R)),
            childFrameOrientation=list(matrix_to_quat(R_bf)),
        )
        # a bolted mounting: no force a contact or a torque limit can produce makes it give
        client.changeConstraint(constraint, maxForce=1e7)
        return int(constraint)

    def _inertia_at_rest(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """At rest: each joint's inertia with the tool (URDF masses), the Jacobian of the piece centre's twist in
        tool axes (for the arm's stiffness at the piece) and the tool's 6x6 spatial inertia at the piece."""
        assert self.arm is not None and self.tool is not None
        q = [float(x) for x in self._rest]
        M = np.asarray(self.client.calculateMassMatrix(self.arm_body, q))
        p_f, R_f = self.arm.flange_pose()
        pos, quat = self.client.getBasePositionAndOrientation(self.tool.body)
        R_wt = quat_to_matrix(quat)
        M_tool = spatial_inertia(self.client, self.tool.body, R_wt.T @ (p_f - np.asarray(pos)))
        B = np.kron(np.eye(2), R_wt)
        J = self.arm.jacobian()
        # each joint's inertia with the other joints free, 1 / (M^-1)_ii: the mode the servo's damping acts on
        # behind a compliant wrist the tool hangs on the device's spring: the servo drives the links alone
        carried = np.zeros_like(M) if self.wrist_frequency is not None else J.T @ (B @ M_tool @ B.T) @ J
        inertia = 1.0 / np.diag(np.linalg.inv(M + carried))
        R_piece, p_piece = _compose((R_f, p_f), self.flange_T_piece)
        J_piece = np.vstack([J[:3] - skew(p_piece - p_f) @ J[3:], J[3:]])
        tool_inertia = spatial_inertia(self.client, self.tool.body, self._base_p_piece)
        if self.wrist_frequency is not None:
            B_f = np.kron(np.eye(2), self._base_T_flange[0])  # flange axes -> tool base axes
            M_flange = B_f.T @ M_tool @ B_f  # the tool's inertia at the flange origin, flange axes
            self.wrist_stiffness = M_flange * self.wrist_frequency**2
            self._wrist_damping = 2.0 * M_flange * self.wrist_frequency
        return inertia, np.kron(np.eye(2), R_piece.T) @ J_piece, tool_inertia

    def _wrist_compliance_at_piece(self) -> FloatArray:
        """The wrist's compliance carried from the flange origin to the piece centre, in tool axes."""
        assert self.wrist_stiffness is not None
        R_fp, r_f = self.flange_T_piece
        # a small deflection (d, theta) at the flange moves the piece centre by d + theta x r
        carry = np.block([[np.eye(3), -skew(r_f)], [np.zeros((3, 3)), np.eye(3)]])
        T = np.kron(np.eye(2), R_fp.T) @ carry
        return T @ np.linalg.inv(self.wrist_stiffness) @ T.T

    # --- episode ----------------------------------------------------------------------------------------
    def reset(self, piece_pose: Pose) -> None:
        """IK from the rest configuration to the flange pose holding the piece at ``piece_pose``; the arm at rest.

        :raises RuntimeError: when the start pose is out of reach (IK residual above ``ik_tolerance``).
        """
        assert self.arm is not None, "build() first"
        p = np.asarray(piece_pose[0], dtype=np.float64)
        R = quat_to_matrix(np.asarray(piece_pose[1], dtype=np.float64))
        R_goal, p_goal = _compose((R, p), self._piece_T_flange)
        q_arm, residual = self.arm.solve_ik(p_goal, R_goal, self._rest)
        self.last_ik_residual = residual
        if residual > self.ik_tolerance:
            raise RuntimeError(f"{self.spec.name}: start pose out of reach (IK residual {residual:.2e} m + rad)")
        self.arm.set_q(q_arm)
        self._q_start = q_arm.copy()
        self._place_tool()
        self.setpoints.reset(q_arm)
        R_piece, p_piece = _compose(self.arm.flange_pose()[::-1], self.flange_T_piece)
        assert self.admittance is not None
        self.admittance.reset(R_piece, p_piece)
        self._V_policy = np.zeros(6)
        self.commanded_twist = np.zeros(6)
        self._phase = 0
        self._refresh_model()
        self.clear_samples()

    def _refresh_model(self) -> None:
        """Once per control step: the Jacobian for the rate solution, the servo's gravity feedforward."""
        assert self.arm is not None and self.servo is not None
        self._solver = self.arm.rate_solver(self._q_start)
        q = [float(x) for x in self.arm.q()]
        zeros = [0.0] * len(q)
        gravity = np.asarray(self.client.calculateInverseDynamics(self.arm_body, q, zeros, zeros))
        _, R_f = self.arm.flange_pose()
        weight = self._model_mass * GRAVITY
        payload = -self._solver.J.T @ np.concatenate([weight, cross3(R_f @ self._tool_com_a, weight)])
        self.servo.bias = gravity + payload

    def command(self, v: FloatArray, w: FloatArray) -> None:
        """Hold the policy's twist of the piece centre (world) for the next control step."""
        self._V_policy = np.concatenate([np.asarray(v, dtype=np.float64), np.asarray(w, dtype=np.float64)])
        self._refresh_model()

    def advance(self, substeps: int, dt: float, step: Callable[[], Any]) -> None:
        """One control step (``substeps * dt`` seconds) at the arm's physics rate: interface ticks, servo, sensor."""
        for _ in range(round(substeps * dt / self.physics_dt)):
            self.substep(self.physics_dt)
            step()
            self.sense()

    def substep(self, dt: float) -> None:
        """An interface tick when one is due, then the servo's joint torques for this physics step."""
        assert self.arm is not None and self.servo is not None
        states = self.client.getJointStates(self.arm_body, self.arm.joints)
        q = np.array([s[0] for s in states])
        qdot = np.array([s[1] for s in states])
        if self._phase == 0:
            self._tick(q)
        self._phase = (self._phase + 1) % self._steps_per_tick
        if self.wrist_stiffness is not None:
            self._apply_wrist()
        tau = self.servo.torques(self.setpoints, q, qdot)
        self.client.setJointMotorControlArray(self.arm_body, self.arm.joints, self.client.TORQUE_CONTROL, forces=tau.tolist())
        self.setpoints.advance(dt)

    def _tick(self, q: FloatArray) -> None:
        """The cell's cycle at joint angles ``q``: admittance on the latest reading, twist to joint rates, rates to
        the robot."""
        assert self.arm is not None and self._solver is not None
        p_f, R_f = self.arm.flange_pose()
        R_piece, p_piece = _compose((R_f, p_f), self.flange_T_piece)
        if self._tick_samples:
            # the sensor's reading, its error included: the loop acts on what the policy reads
            h_b = self._X_ba @ self._flange_reading(self._tick_sum / self._tick_samples, R_f) + self.sensor_error
            h_tool = self._X_piece_b @ h_b
        else:
            h_tool = np.zeros(6)
        self._tick_sum = np.zeros(6)
        self._tick_samples = 0
        assert self.admittance is not None
        V = self.admittance.twist(self._V_policy, R_piece, p_piece, h_tool)
        self.commanded_twist = V
        V_flange = np.concatenate([transport_twist(V[:3], V[3:], p_piece, p_f), V[3:]])
        self.setpoints.tick(self._solver.rates(V_flange, q))

    def _apply_wrist(self) -> None:
        """The compliant wrist for one physics step: its spring-damper wrench on the tool and the reaction on the
        flange, both at the flange origin; keep the load on the flange for the sensor."""
        assert self.arm is not None and self.tool is not None and self.wrist_stiffness is not None
        p_f, R_f, V_f = self.arm.flange_state()
        pos, quat = self.client.getBasePositionAndOrientation(self.tool.body)
        lin, ang = (np.asarray(x) for x in self.client.getBaseVelocity(self.tool.body))
        R_t, p_t = _compose((quat_to_matrix(quat), np.asarray(pos)), self._base_T_flange)  # the tool's mount
        v_t = lin + cross3(ang, p_t - np.asarray(pos))
        error = np.concatenate([R_f.T @ (p_f - p_t), R_f.T @ _small_rotvec(R_f @ R_t.T)])
        rate = np.concatenate([R_f.T @ (V_f[:3] - v_t), R_f.T @ (V_f[3:] - ang)])
        wrench = self.wrist_stiffness @ error + self._wrist_damping @ rate  # on the tool, at p_t, flange axes
        force, torque = R_f @ wrench[:3], R_f @ wrench[3:]
        world = self.client.WORLD_FRAME
        self.client.applyExternalForce(self.tool.body, -1, force.tolist(), p_t.tolist(), world)
        self.client.applyExternalTorque(self.tool.body, -1, torque.tolist(), world)
        self.client.applyExternalForce(self.arm_body, self.arm.flange, (-force).tolist(), p_t.tolist(), world)
        self.client.applyExternalTorque(self.arm_body, self.arm.flange, (-torque).tolist(), world)
        # as the bolted mounting's constraint reports it: force in world axes, torque about the flange origin in
        # flange axes
        self._wrist_load = np.concatenate([-force, R_f.T @ (cross3(p_t - p_f, -force) - torque)])

    def _mounting_load(self) -> FloatArray:
        """The load of the tool on the flange at the last physics step (world force, flange-axes torque)."""
        if self.wrist_stiffness is not None:
            return self._wrist_load.copy()
        return np.asarray(self.client.getConstraintState(self.mounting))

    # --- sensing ----------------------------------------------------------------------------------------
    def sense(self) -> None:
        """One sample of the mounting joint's reaction (the load of the tool on the flange)."""
        load = self._mounting_load()
        self._load_sum += load
        self._tick_sum += load
        self._samples += 1
        self._tick_samples += 1

    def _flange_reading(self, load_w: FloatArray, R_wf: FloatArray) -> FloatArray:
        """Raw mounting load -> external wrench on the tool in the flange frame *a*, torque about its origin.

        ``getConstraintState`` of the fixed constraint gives the load the tool puts on the flange: the force in
        world axes, the torque about the constraint's pivot (the flange origin) in the constraint's frame (the
        flange frame). ``tests/test_arm_mount.py`` checks both against a known load.

        Gravity compensation with the modelled tool mass and the flange orientation ``R_wf`` from forward
        kinematics, in the flange frame *a*. The observation carries it into *b* with Eq. 2 (``self._X_ba``).
        """
        weight_a = self._model_mass * (R_wf.T @ GRAVITY)
        h_a = np.concatenate([R_wf.T @ load_w[:3], load_w[3:]])
        h_a -= np.concatenate([weight_a, cross3(self._tool_com_a, weight_a)])
        return h_a

    def flange_wrench(self) -> FloatArray:
        """The gravity-compensated reading of the last physics step in the flange frame *a* (torque about its origin)."""
        assert self.arm is not None
        _, R_wf = self.arm.flange_pose()
        return self._flange_reading(self._mounting_load(), R_wf)

    def wrench(self) -> FloatArray:
        """Mean compensated reading over this control step, robotless sensor frame (see :meth:`Mount.wrench`)."""
        assert self.arm is not None
        if self._samples == 0:
            return np.zeros(6)
        _, R_wf = self.arm.flange_pose()
        mean = self._X_ba @ self._flange_reading(self._load_sum / self._samples, R_wf)
        self._load_sum = np.zeros(6)
        self._samples = 0
        return mean

    def clear_samples(self) -> None:
        """Drop the accumulated sensor samples (at reset)."""
        super().clear_samples()
        self._load_sum = np.zeros(6)
        self._tick_sum = np.zeros(6)
        self._tick_samples = 0

    def piece_pose(self) -> Pose:
        """Pose of the piece centre (world), as simulated (the tool body's pose, not the arm's kinematics)."""
        assert self.tool is not None
        pos, quat = self.client.getBasePositionAndOrientation(self.tool.body)
        R = quat_to_matrix(quat)
        return np.asarray(pos) + R @ self._base_p_piece, np.asarray(quat, dtype=np.float64)

    # --- diagnostics --------------------------------------------------------------------------------------
    def mounting_error(self) -> tuple[float, float]:
        """Distance (m) and angle (rad) between the flange and where it belongs on the tool (the mounting's give)."""
        assert self.arm is not None and self.tool is not None
        p_f, R_f = self.arm.flange_pose()
        pos, quat = self.client.getBasePositionAndOrientation(self.tool.body)
        R_t, p_t = _compose((quat_to_matrix(quat), np.asarray(pos)), self._base_T_flange)
        error = pose_error(p_f, R_f, p_t, R_t)
        return float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))

    def servo_error(self) -> float:
        """Largest joint error from the setpoint (rad)."""
        assert self.arm is not None
        return float(np.max(np.abs(self.setpoints.q_d - self.arm.q())))

    def close(self) -> None:
        """Forget the arm and the client (the env disconnects the client)."""
        self.arm = None
        self.arm_body = -1
        self.mounting = -1
        super().close()


def _check(ok: bool, name: str, value: Any, allowed: str) -> None:
    if not ok or (isinstance(value, float) and not math.isfinite(value)):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


class PandaMount(ArmMount):
    """The tool on a Franka Panda (``pybullet_data``'s URDF without its hand)."""

    name = robot = "panda"


class UR10Mount(ArmMount):
    """The tool on a Universal Robots UR10."""

    name = robot = "ur10"


class KR60Mount(ArmMount):
    """The tool on a KUKA KR 60-3."""

    name = robot = "kr60"


#: robot name -> arm mount class (:data:`rd2_envs.mounts.MOUNTS` has them all)
ARM_MOUNTS: dict[str, type[ArmMount]] = {cls.name: cls for cls in (PandaMount, UR10Mount, KR60Mount)}
assert set(ARM_MOUNTS) == set(ROBOTS), "every robot spec has its mount"
assert set(CONTROLLERS) == set(ROBOTS), "every robot has its controller"
