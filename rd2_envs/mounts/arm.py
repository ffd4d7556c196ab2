"""Arm mounts: the task's tool on the flange of a Franka Panda, a UR10 or a KUKA KR60.

The arm is the robotless drive (:class:`~rd2_envs.mounts.robotless.RobotlessMount`) made physical:

- **Target.** The drive target of the piece centre moves with the commanded twist and is re-anchored within
  ``max_lead`` / ``max_lead_angle`` of the piece exactly as in the robotless mount.
- **Arm.** The flange follows the target carried to the flange (``w_f = w``, ``v_f = v + w x (p_f - p_piece)``)
  by resolved-rate control: damped least squares on the flange Jacobian plus feedback on the flange pose error,
  within joint limits and speeds, by joint velocity motors at the URDF's torque limits. Quasi-static: the arm
  moves at a few mm/s, its own dynamics are handled by the motors.
- **Compliant wrist.** The tool hangs on the flange through the robotless drive's spring-damper law (the same
  parameters and defaults: per-axis stiffness and lead bound in the target frame, critical damping, weight
  compensation), anchored at the *actual* flange pose carried to the piece centre instead of the ideal target;
  the reaction acts on the flange, so the arm carries the tool and the contact loads. The
  contact law at the piece is therefore the robotless one, and what differs between mounts is the arm: how
  closely it tracks the target (kinematics, limits, speeds, link dynamics) and the frame its sensor reads in.
- **Sensing (the paper's Eq. 2).** The tool's F/T sensor reports, through the robot's driver, in the arm sensor
  frame *a*: the flange frame (origin on the flange face, z out of the flange), gravity compensated with the flange
  orientation from the arm's joint angles (forward kinematics), as a robot controller does. The mount expresses it
  in the robotless sensor frame *b* with ``h_b = X(R_ba, t_ba) h_a`` (:func:`rd2_envs.spatial.transform_wrench`)
  using the nominal mounting transform, so the observation has the same meaning on every mount.

**Placement.** The tool is mounted coaxially (the robotless sensor's z axis is the flange's -z, the sensor plate on
the flange face), clocked so its axes are parallel to the world (nominal task) axes at the rest configuration.
The base stands upright where the rest configuration holds the piece at the pose given to :meth:`ArmMount.build`;
each episode's start pose is reached by IK from the rest configuration.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rd2_envs.mounts.base import Mount, Pose
from rd2_envs.mounts.robotless import RobotlessMount
from rd2_envs.robots.kinematics import ArmKinematics, RateSolver, pose_error
from rd2_envs.robots.specs import ROBOTS, RobotSpec, get_robot, rest_array
from rd2_envs.spatial import (
    FloatArray,
    invert,
    matrix_to_quat,
    matrix_to_rotvec,
    quat_to_matrix,
    rotvec_to_matrix,
    transform_wrench,
    transport_twist,
)
from rd2_envs.tool import GRAVITY, SENSOR_PLATE, Tool

Transform = tuple[FloatArray, FloatArray]


def _compose(a: Transform, b: Transform) -> Transform:
    """``T_a T_b`` for ``(R, t)`` pairs."""
    return a[0] @ b[0], a[0] @ b[1] + a[1]


class ArmMount(Mount):
    """The task's tool on a robot arm's flange (see the module docstring).

    :param robot: robot name, a key of :data:`rd2_envs.robots.ROBOTS` (the subclasses fix it).
    :param tracking_gain: feedback gain (1/s) on the flange pose error to the target; with the feedforward twist
        it keeps the flange on the target without drift. 50/s corrects an error within a few substeps at 500 Hz.
    :param damping: damping of the least-squares rate solution (m, rad), see
        :class:`~rd2_envs.robots.kinematics.ArmKinematics`.
    :param ik_tolerance: largest accepted IK residual (m + rad) at an episode's start pose.
    :param drive_kwargs: the wrist's compliance, as the keyword arguments of
        :class:`~rd2_envs.mounts.robotless.RobotlessMount` (``stiffness``, ``angular_stiffness``,
        ``damping_ratio``, ``max_lead``, ``max_lead_angle``), with its defaults and validation.
    """

    name = "arm"
    robot = ""

    def __init__(
        self,
        robot: str | None = None,
        tracking_gain: float = 50.0,
        damping: float = 0.02,
        ik_tolerance: float = 1e-4,
        **drive_kwargs: Any,
    ) -> None:
        super().__init__()
        self.spec: RobotSpec = get_robot(robot if robot is not None else self.robot)
        if tracking_gain <= 0 or damping <= 0 or ik_tolerance <= 0:
            raise ValueError(
                f"tracking_gain, damping and ik_tolerance must be > 0, got {tracking_gain}, {damping}, {ik_tolerance}"
            )
        #: the robotless drive whose compliance the wrist reproduces (parameters only; it drives nothing)
        self.compliance = RobotlessMount(**drive_kwargs)
        self.tracking_gain = float(tracking_gain)
        self.damping = float(damping)
        self.ik_tolerance = float(ik_tolerance)
        self.arm: ArmKinematics | None = None
        self.arm_body = -1
        #: pose of the robotless sensor frame b in the arm sensor (flange) frame a: the nominal mounting
        self.flange_T_sensor: Transform = (np.eye(3), np.zeros(3))
        #: pose of the piece centre frame in the flange frame
        self.flange_T_piece: Transform = (np.eye(3), np.zeros(3))
        self._piece_T_flange: Transform = (np.eye(3), np.zeros(3))
        self._payload_com_a = np.zeros(3)
        self._rest = rest_array(self.spec)
        self._solver: RateSolver | None = None
        self.last_ik_residual = 0.0
        # drive state: target of the piece centre, held twist, gains in world axes (set at reset)
        self._target_p, self._target_R = np.zeros(3), np.eye(3)
        self._v, self._w = np.zeros(3), np.zeros(3)
        self._frame_R = np.eye(3)
        self._max_lead = np.broadcast_to(np.asarray(self.compliance.max_lead, dtype=np.float64), (3,)).copy()
        self._K = self._D = self._Kr = self._Dr = np.zeros((3, 3))
        self._base_p_piece = np.zeros(3)
        self._base_p_com = np.zeros(3)
        self._weight = np.zeros(3)

    # --- construction -----------------------------------------------------------------------------------
    def build(self, client: Any, tool: Tool, piece_pose: Pose) -> None:
        """Load the arm, mount the tool, place the base from the rest configuration, then reset."""
        self.client, self.tool = client, tool
        # no URDF_USE_INERTIA_FROM_FILE: PyBullet estimates inertias from the collision shapes, which replaces the
        # Panda's placeholder inertias (0.1 kg m^2 on every link) by plausible ones
        self.arm_body = client.loadURDF(self.spec.urdf(), useFixedBase=True)
        self.arm = ArmKinematics(client, self.arm_body, self.spec, damping=self.damping)
        self.arm.set_q(self._rest)
        self._mount_tool(tool)
        self._place_base(np.asarray(piece_pose[0], dtype=np.float64))
        for arm_link in range(-1, client.getNumJoints(self.arm_body)):
            for tool_link in range(-1, client.getNumJoints(tool.body)):
                client.setCollisionFilterPair(self.arm_body, tool.body, arm_link, tool_link, 0)
        self._base_p_piece = np.asarray(tool.base_T_sensor[0]) + np.asarray(tool.sensor_T_piece[0])
        self._base_p_com = tool.payload_mass * (np.asarray(tool.base_T_sensor[0]) + tool.payload_com) / tool.total_mass
        self._weight = tool.total_mass * GRAVITY
        self.reset(piece_pose)

    def _mount_tool(self, tool: Tool) -> None:
        """Fix the mounting: coaxial, sensor plate on the flange face, tool axes = world axes at rest."""
        assert self.arm is not None
        _, R_wf = self.arm.flange_pose()
        z_b = -R_wf[:, 2]
        x_b = np.array([1.0, 0.0, 0.0]) - z_b * z_b[0]  # world x projected onto the flange plane
        x_b /= np.linalg.norm(x_b)
        R_wb = np.column_stack([x_b, np.cross(z_b, x_b), z_b])
        plate = 2.0 * SENSOR_PLATE.boxes[0].half_extents[2]
        # the sensing face (sensor frame origin) is one plate thickness below the flange face
        self.flange_T_sensor = (R_wf.T @ R_wb, np.array([0.0, 0.0, plate]))
        sensor_T_piece = (quat_to_matrix(tool.sensor_T_piece[1]), np.asarray(tool.sensor_T_piece[0], dtype=np.float64))
        self.flange_T_piece = _compose(self.flange_T_sensor, sensor_T_piece)
        self._piece_T_flange = invert(*self.flange_T_piece)
        R_ab, t_ab = self.flange_T_sensor
        self._payload_com_a = R_ab @ tool.payload_com + t_ab

    def _place_base(self, piece_position: FloatArray) -> None:
        """Put the base upright so that the rest configuration holds the piece centre at ``piece_position``."""
        assert self.arm is not None
        p_f, R_f = self.arm.flange_pose()  # in the base frame: the base is still at the origin
        _, p_piece = _compose((R_f, p_f), self.flange_T_piece)
        R_base = rotvec_to_matrix([0.0, 0.0, self.spec.base_yaw])
        p_base = piece_position - R_base @ p_piece
        self.client.resetBasePositionAndOrientation(self.arm_body, list(p_base), list(matrix_to_quat(R_base)))

    def _tool_inertia_about_piece(self) -> FloatArray:
        """Diagonal of the tool's rotational inertia about the piece centre (kg m^2) in the tool axes."""
        assert self.tool is not None
        body = self.tool.body
        base_pos, base_q = self.client.getBasePositionAndOrientation(body)
        R = quat_to_matrix(base_q)
        inertia = np.zeros(3)
        for link in range(-1, self.client.getNumJoints(body)):
            mass, _, local = self.client.getDynamicsInfo(body, link)[:3]
            if link == -1:
                com = np.zeros(3)
            else:
                com = R.T @ (np.asarray(self.client.getLinkState(body, link)[0]) - np.asarray(base_pos))
            r = com - self._base_p_piece
            inertia += np.asarray(local) + mass * (r @ r - r * r)
        return inertia

    # --- episode ----------------------------------------------------------------------------------------
    def reset(self, piece_pose: Pose) -> None:
        """IK from the rest configuration to the flange pose holding the piece at ``piece_pose``; place the tool.

        :raises RuntimeError: when the start pose is out of reach (IK residual above ``ik_tolerance``).
        """
        assert self.arm is not None and self.tool is not None, "build() first"
        p = np.asarray(piece_pose[0], dtype=np.float64)
        q = np.asarray(piece_pose[1], dtype=np.float64)
        R = quat_to_matrix(q)
        R_goal, p_goal = _compose((R, p), self._piece_T_flange)
        q_arm, residual = self.arm.solve_ik(p_goal, R_goal, self._rest)
        self.last_ik_residual = residual
        if residual > self.ik_tolerance:
            raise RuntimeError(f"{self.spec.name}: start pose out of reach (IK residual {residual:.2e} m + rad)")
        self.arm.set_q(q_arm)
        self._set_rates(np.zeros(len(q_arm)))
        self.client.resetBasePositionAndOrientation(
            self.tool.body, list(p - R @ self._base_p_piece), list(q / np.linalg.norm(q))
        )
        self.client.resetBaseVelocity(self.tool.body, [0, 0, 0], [0, 0, 0])
        self._target_p, self._target_R = p.copy(), R
        self._v, self._w = np.zeros(3), np.zeros(3)
        self._set_gains(R)
        self._solver = self.arm.rate_solver(self._rest)
        self.clear_samples()

    def _set_gains(self, R: FloatArray) -> None:
        """The robotless drive's gains in world axes, for target-frame axes ``R`` (fixed for the episode)."""
        c = self.compliance
        assert self.tool is not None
        m = self.tool.total_mass
        self._frame_R = R
        self._K = R @ np.diag(c.stiffness) @ R.T
        self._D = R @ np.diag(2.0 * c.damping_ratio * np.sqrt(c.stiffness * m)) @ R.T
        self._Kr = R @ np.diag(c.angular_stiffness) @ R.T
        inertia = self._tool_inertia_about_piece()
        self._Dr = R @ np.diag(2.0 * c.damping_ratio * np.sqrt(c.angular_stiffness * inertia)) @ R.T

    def command(self, v: FloatArray, w: FloatArray) -> None:
        """Hold twist ``(v, w)`` of the piece centre (world) for the next control step; re-anchor the target.

        As in the robotless drive the target restarts within ``max_lead`` / ``max_lead_angle`` of the piece.
        The arm's rate solver (its Jacobian) is refreshed here, once per control step.
        """
        assert self.arm is not None
        self._v = np.asarray(v, dtype=np.float64)
        self._w = np.asarray(w, dtype=np.float64)
        p, q = self.piece_pose()
        R = quat_to_matrix(q)
        self._target_p = p + self._bounded_lead(self._target_p - p)
        rotvec = matrix_to_rotvec(self._target_R @ R.T)
        angle = float(np.linalg.norm(rotvec))
        if angle > self.compliance.max_lead_angle:
            self._target_R = rotvec_to_matrix(rotvec * (self.compliance.max_lead_angle / angle)) @ R
        self._solver = self.arm.rate_solver(self._rest)

    def _bounded_lead(self, lead: FloatArray) -> FloatArray:
        """``lead`` (world) clipped per axis of the target frame to ``max_lead``."""
        local = self._frame_R.T @ lead
        return self._frame_R @ np.clip(local, -self._max_lead, self._max_lead)

    def substep(self, dt: float) -> None:
        """Advance the target, move the arm toward it, and apply the wrist's spring-damper to tool and flange."""
        self._target_p = self._target_p + self._v * dt
        if self._w.any():
            self._target_R = rotvec_to_matrix(self._w * dt) @ self._target_R
        piece, R_piece, v_piece, w_piece = self._piece_state()
        self._target_p = piece + self._bounded_lead(self._target_p - piece)
        self._track_target()
        self._apply_wrist(piece, R_piece, v_piece, w_piece)

    def _track_target(self) -> None:
        """Resolved-rate control of the flange onto the target: feedforward twist + pose feedback."""
        assert self.arm is not None and self._solver is not None
        R_ref, p_ref = _compose((self._target_R, self._target_p), self._piece_T_flange)
        p_f, R_f = self.arm.flange_pose()
        v_f = transport_twist(self._v, self._w, self._target_p, p_ref)
        V_f = np.concatenate([v_f, self._w]) + self.tracking_gain * pose_error(p_f, R_f, p_ref, R_ref)
        self._set_rates(self._solver.rates(V_f, self.arm.q()))

    def anchor(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Where the flange holds the piece centre now: position, rotation matrix, linear, angular velocity (world)."""
        assert self.arm is not None
        p_f, R_f = self.arm.flange_pose()
        V_f = self.arm.flange_twist()
        R_a, p_a = _compose((R_f, p_f), self.flange_T_piece)
        return p_a, R_a, transport_twist(V_f[:3], V_f[3:], p_f, p_a), V_f[3:]

    def _piece_state(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Piece centre position, tool rotation, piece centre velocity and angular velocity (world)."""
        assert self.tool is not None
        pos, quat = self.client.getBasePositionAndOrientation(self.tool.body)
        lin, ang = self.client.getBaseVelocity(self.tool.body)
        R = quat_to_matrix(quat)
        lever = R @ self._base_p_piece
        omega = np.asarray(ang)
        return np.asarray(pos) + lever, R, np.asarray(lin) + np.cross(omega, lever), omega

    def _apply_wrist(self, piece: FloatArray, R: FloatArray, v_piece: FloatArray, omega: FloatArray) -> None:
        """The robotless drive law with the anchor on the flange; the reaction goes to the flange link."""
        assert self.arm is not None and self.tool is not None
        p_a, R_a, v_a, w_a = self.anchor()
        force = self._K @ (p_a - piece) - self._D @ (v_piece - v_a)
        torque = self._Kr @ matrix_to_rotvec(R_a @ R.T) - self._Dr @ (omega - w_a)
        # as one wrench at the tool's base origin: the spring acts at the piece centre, the weight support at the COM
        base = piece - R @ self._base_p_piece
        lever = piece - base
        torque_base = torque + np.cross(lever, force) - np.cross(R @ self._base_p_com, self._weight)
        client, frame = self.client, self.client.WORLD_FRAME
        client.applyExternalForce(self.tool.body, -1, list(force - self._weight), list(base), frame)
        client.applyExternalTorque(self.tool.body, -1, list(torque_base), frame)
        # the reaction on the flange, at the same point
        client.applyExternalForce(self.arm_body, self.arm.flange, list(self._weight - force), list(base), frame)
        client.applyExternalTorque(self.arm_body, self.arm.flange, list(-torque_base), frame)

    def _set_rates(self, rates: FloatArray) -> None:
        assert self.arm is not None
        self.client.setJointMotorControlArray(
            self.arm_body,
            self.arm.joints,
            self.client.VELOCITY_CONTROL,
            targetVelocities=[float(r) for r in rates],
            forces=[float(f) for f in self.arm.max_torque],
        )

    def piece_pose(self) -> Pose:
        """Pose of the piece centre (the piece is rigidly fixed to the tool's base)."""
        assert self.tool is not None, "build() first"
        pos, quat = self.client.getBasePositionAndOrientation(self.tool.body)
        R = quat_to_matrix(quat)
        return np.asarray(pos) + R @ self._base_p_piece, np.asarray(quat, dtype=np.float64)

    # --- sensing ----------------------------------------------------------------------------------------
    def flange_wrench(self) -> FloatArray:
        """The sensor's gravity-compensated reading in the arm sensor frame *a* (flange), torque about its origin.

        The raw (uncompensated) load the sensor measures is expressed in *a*; the payload weight is removed with
        the flange orientation from the arm's forward kinematics, as a robot controller does.
        """
        assert self.arm is not None and self.tool is not None
        _, quat = self.client.getBasePositionAndOrientation(self.tool.body)
        raw_b = self.tool.read_wrench() + self.tool.gravity_wrench(quat_to_matrix(quat))
        R_ab, t_ab = self.flange_T_sensor
        raw_a = transform_wrench(raw_b, R_ab, t_ab)
        _, R_wf = self.arm.flange_pose()
        weight_a = self.tool.payload_mass * (R_wf.T @ GRAVITY)
        return raw_a - np.concatenate([weight_a, np.cross(self._payload_com_a, weight_a)])

    def sense(self) -> None:
        """One sample of the flange reading, expressed in the robotless sensor frame (the paper's Eq. 2)."""
        R_ba, t_ba = invert(*self.flange_T_sensor)
        self._wrench_sum += transform_wrench(self.flange_wrench(), R_ba, t_ba)
        self._samples += 1

    def close(self) -> None:
        """Forget the arm and the client (the env disconnects the client)."""
        self.arm = None
        self.arm_body = -1
        super().close()


class PandaMount(ArmMount):
    """The tool on a Franka Panda (``pybullet_data``'s URDF without its hand)."""

    name = robot = "panda"


class UR10Mount(ArmMount):
    """The tool on a Universal Robots UR10."""

    name = robot = "ur10"


class KR60Mount(ArmMount):
    """The tool on a KUKA KR 60-3."""

    name = robot = "kr60"


#: robot name -> arm mount class, registered in :data:`rd2_envs.mounts.MOUNTS` on import
ARM_MOUNTS: dict[str, type[ArmMount]] = {cls.name: cls for cls in (PandaMount, UR10Mount, KR60Mount)}
assert set(ARM_MOUNTS) == set(ROBOTS), "every robot spec has its mount"


def _register() -> None:
    from rd2_envs.mounts import register_mount

    for name, cls in ARM_MOUNTS.items():
        register_mount(name, cls)


_register()
