"""Arm mounts: the task's tool on the flange of a Franka Panda, a UR10 or a KUKA KR60.

An arm mount is the robotless mount (:class:`~rd2_envs.mounts.robotless.RobotlessMount`) with a robot in the loop:

- **Motion.** Each control step the twist commanded at the piece centre is carried to the flange
  (``w_f = w``, ``v_f = v + w x (p_f - p_piece)``) and resolved into joint rates by damped least squares on the
  flange Jacobian, within joint limits and joint speeds (the Panda's redundancy pulls toward its rest
  configuration). The twist the arm can actually deliver (``J qdot``, carried back to the piece) is what the
  compliant drive of the robotless mount then executes at the piece: the same spring-damper, lead bounds and weight
  support, the same contact law, unchanged code. Near a singularity, a joint limit or a speed limit the piece
  therefore moves less, or otherwise, than commanded, as on the real arm.
- **Arm.** Joint velocity motors at the URDF's torque limits follow those rates, with feedback on the flange's
  pose error to the tool it carries (so the flange never drifts from the tool); the measured load of the tool is
  applied to the flange, so the motors carry the tool and the contact forces. Quasi-static: at a few mm/s the
  arm's own dynamics are handled by its motors.
- **Sensing (the paper's Eq. 2).** The tool's F/T sensor reports, through the robot's driver, in the arm sensor
  frame *a*: the flange frame (origin on the flange face, z out of the flange), gravity compensated with the flange
  orientation from the arm's joint angles (forward kinematics), as a robot controller does. The mount expresses it
  in the robotless sensor frame *b* with ``h_b = X(R_ba, t_ba) h_a`` (:func:`rd2_envs.spatial.wrench_transform`),
  the nominal mounting transform, so the observation has the same meaning on every mount.

**Placement.** The tool is mounted coaxially (the robotless sensor's z axis is the flange's -z, the sensor plate on
the flange face), clocked so its axes are parallel to the world (nominal task) axes at the rest configuration.
The base stands upright where the rest configuration holds the piece at the pose given to :meth:`ArmMount.build`
(the env passes the nominal start); each episode's start pose is reached by IK from the rest configuration.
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
    cross3,
    invert,
    matrix_to_quat,
    quat_to_matrix,
    rotvec_to_matrix,
    transport_twist,
    wrench_transform,
)
from rd2_envs.tool import GRAVITY, SENSOR_PLATE, Tool

Transform = tuple[FloatArray, FloatArray]


def _compose(a: Transform, b: Transform) -> Transform:
    """``T_a T_b`` for ``(R, t)`` pairs."""
    return a[0] @ b[0], a[0] @ b[1] + a[1]


class ArmMount(Mount):
    """The task's tool on a robot arm's flange (see the module docstring).

    :param robot: robot name, a key of :data:`rd2_envs.robots.ROBOTS` (the subclasses fix it).
    :param tracking_gain: feedback gain (1/s) on the flange's pose error to the tool it carries; with the
        feedforward rates it keeps the flange on the tool. 50/s corrects an error within a few substeps at 500 Hz.
    :param damping: damping of the least-squares rate solution (m, rad), see
        :class:`~rd2_envs.robots.kinematics.ArmKinematics`.
    :param ik_tolerance: largest accepted IK residual (m + rad) at an episode's start pose.
    :param drive_kwargs: keyword arguments of the :class:`~rd2_envs.mounts.robotless.RobotlessMount` that moves the
        piece (its compliance); the defaults are the robotless ones, so the contact law is the same.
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
        #: the compliant drive of the piece, exactly the robotless one
        self.drive = RobotlessMount(**drive_kwargs)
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
        self._sensor_T_flange: Transform = (np.eye(3), np.zeros(3))
        self._payload_com_a = np.zeros(3)
        self._X_ab = np.eye(6)
        self._X_ba = np.eye(6)
        self._X_a_reading = np.eye(6)
        self._rest = rest_array(self.spec)
        self._solver: RateSolver | None = None
        self._rates = np.zeros(self.spec.dof)
        self._load_w = np.zeros(6)  # last raw load of the tool on the flange (world force, torque about the flange)
        self._plate_weight = np.zeros(3)
        self.last_ik_residual = 0.0
        #: the twist (piece centre, world) the arm delivered at the last command, for diagnostics
        self.delivered_twist = np.zeros(6)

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
        self._plate_weight = (tool.total_mass - tool.payload_mass) * GRAVITY
        self.drive.build(client, tool, piece_pose)
        self.reset(piece_pose)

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
        R_ab, t_ab = self.flange_T_sensor
        self._payload_com_a = R_ab @ tool.payload_com + t_ab
        # the paper's Eq. 2 both ways, constant for the mounting: b -> a (the sensor driver), a -> b (the transfer)
        self._X_ab = wrench_transform(R_ab, t_ab)
        self._X_ba = wrench_transform(*self._sensor_T_flange)
        # PyBullet's joint reading (the load on the gripper at its centre of mass, see rd2_envs.tool) -> raw load in a
        p_gc, q_gc = tool.sensor_T_gripper_com
        self._X_a_reading = self._X_ab @ -wrench_transform(quat_to_matrix(q_gc), np.asarray(p_gc, dtype=np.float64))

    def _place_base(self, piece_position: FloatArray) -> None:
        """Put the base upright so that the rest configuration holds the piece centre at ``piece_position``."""
        assert self.arm is not None
        p_f, R_f = self.arm.flange_pose()  # in the base frame: the base is still at the origin
        _, p_piece = _compose((R_f, p_f), self.flange_T_piece)
        R_base = rotvec_to_matrix([0.0, 0.0, self.spec.base_yaw])
        p_base = piece_position - R_base @ p_piece
        self.client.resetBasePositionAndOrientation(self.arm_body, list(p_base), list(matrix_to_quat(R_base)))

    # --- episode ----------------------------------------------------------------------------------------
    def reset(self, piece_pose: Pose) -> None:
        """IK from the rest configuration to the flange pose holding the piece at ``piece_pose``; reset the drive.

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
        self._rates = np.zeros(len(q_arm))
        self._set_rates(self._rates)
        self._load_w = np.zeros(6)
        self.delivered_twist = np.zeros(6)
        self.drive.reset(piece_pose)
        self._solver = self.arm.rate_solver(self._rest)
        self.clear_samples()

    def command(self, v: FloatArray, w: FloatArray) -> None:
        """Resolve the piece twist into joint rates; hand the twist the arm delivers to the compliant drive."""
        assert self.arm is not None
        p_piece, _ = self.drive.piece_pose()
        p_f, _ = self.arm.flange_pose()
        v, w = np.asarray(v, dtype=np.float64), np.asarray(w, dtype=np.float64)
        self._solver = self.arm.rate_solver(self._rest)
        self._rates = self._solver.rates(np.concatenate([transport_twist(v, w, p_piece, p_f), w]), self.arm.q())
        delivered = self._solver.J @ self._rates
        w_d = delivered[3:]
        v_d = transport_twist(delivered[:3], w_d, p_f, p_piece)
        self.delivered_twist = np.concatenate([v_d, w_d])
        self.drive.command(v_d, w_d)

    def substep(self, dt: float) -> None:
        """The drive moves the piece; the arm follows the tool and carries its load."""
        assert self.arm is not None and self.tool is not None
        self.drive.substep(dt)
        p_f, R_f = self.arm.flange_pose()
        R_t, p_t = self._tool_flange_pose()
        correction = self._solver.map @ (self.tracking_gain * pose_error(p_f, R_f, p_t, R_t))  # type: ignore[union-attr]
        self._set_rates(self._rates + correction)
        frame = self.client.WORLD_FRAME
        self.client.applyExternalForce(self.arm_body, self.arm.flange, list(self._load_w[:3]), list(p_f), frame)
        self.client.applyExternalTorque(self.arm_body, self.arm.flange, list(self._load_w[3:]), frame)

    def _tool_flange_pose(self) -> Transform:
        """Where the flange belongs on the tool as simulated: ``(R, p)`` of the tool's sensor pose times ``b -> a``."""
        assert self.tool is not None
        p_s, R_s = self.tool.sensor_pose()
        return _compose((R_s, p_s), self._sensor_T_flange)

    def tracking_error(self) -> tuple[float, float]:
        """Distance (m) and angle (rad) between the flange and where it belongs on the tool."""
        assert self.arm is not None
        p_f, R_f = self.arm.flange_pose()
        R_t, p_t = self._tool_flange_pose()
        error = pose_error(p_f, R_f, p_t, R_t)
        return float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))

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
        """Pose of the piece centre (world), as simulated."""
        return self.drive.piece_pose()

    # --- sensing ----------------------------------------------------------------------------------------
    def flange_wrench(self) -> FloatArray:
        """The sensor's gravity-compensated reading in the arm sensor frame *a* (flange), torque about its origin.

        The raw (uncompensated) load the tool's sensing joint measures (:class:`rd2_envs.tool.Tool` documents
        PyBullet's reading) is expressed in *a*; the payload weight is removed with the flange orientation from the
        arm's forward kinematics, as a robot controller does (not with the simulated pose of the tool). Also records
        the load for :meth:`substep` to apply to the flange.
        """
        assert self.arm is not None and self.tool is not None
        reaction = self.client.getJointState(self.tool.body, self.tool.sensor_joint)[2]
        raw_a = self._X_a_reading @ np.asarray(reaction)
        _, R_wf = self.arm.flange_pose()
        # the load the tool puts on the flange (world axes, about the flange origin): payload load + plate weight
        self._load_w = np.concatenate([R_wf @ raw_a[:3] + self._plate_weight, R_wf @ raw_a[3:]])
        weight_a = self.tool.payload_mass * (R_wf.T @ GRAVITY)
        return raw_a - np.concatenate([weight_a, cross3(self._payload_com_a, weight_a)])

    def sense(self) -> None:
        """One sample of the flange reading, expressed in the robotless sensor frame (the paper's Eq. 2)."""
        self._wrench_sum += self._X_ba @ self.flange_wrench()
        self._samples += 1

    def close(self) -> None:
        """Forget the arm and the client (the env disconnects the client)."""
        self.arm = None
        self.arm_body = -1
        self.drive.close()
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
