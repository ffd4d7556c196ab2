"""Arm kinematics on a loaded PyBullet body: forward kinematics, Jacobians, damped-least-squares rates and IK.

Frames and twists follow :mod:`rd2_envs.spatial` (world frame, twist ``(v, w)`` with ``v`` the velocity of the
named point). Everything here reads joint states from the client; nothing steps the simulation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rd2_envs.robots.specs import JointOrigin, RobotSpec
from rd2_envs.spatial import FloatArray, cross3, homogeneous, matrix_to_rotvec, quat_to_matrix, rotvec_to_matrix


def _rpy_matrix(rpy: Sequence[float]) -> FloatArray:
    """URDF fixed-axis roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    roll, pitch, yaw = rpy
    return rotvec_to_matrix([0.0, 0.0, yaw]) @ rotvec_to_matrix([0.0, pitch, 0.0]) @ rotvec_to_matrix([roll, 0.0, 0.0])


def table_forward_kinematics(table: Sequence[JointOrigin], q: Sequence[float]) -> list[FloatArray]:
    """Homogeneous transforms (base frame) of every link frame after each row of a joint-origin table.

    :param table: joint-origin rows, revolute rows first (one per entry of ``q``), then fixed rows.
    :param q: joint angles (rad).
    :return: one 4x4 transform per row: the child link frame of that joint.
    """
    frames = []
    T = np.eye(4)
    q_iter = iter(q)
    for row in table:
        T = T @ homogeneous(_rpy_matrix(row.rpy), row.xyz)
        if row.axis is not None:
            T = T @ homogeneous(rotvec_to_matrix(np.asarray(row.axis) * next(q_iter)), np.zeros(3))
        frames.append(T.copy())
    return frames


def pose_error(p: FloatArray, R: FloatArray, p_goal: FloatArray, R_goal: FloatArray) -> FloatArray:
    """World-frame twist ``(dp, rotvec)`` that moves pose ``(p, R)`` onto ``(p_goal, R_goal)`` in unit time."""
    return np.concatenate([p_goal - p, matrix_to_rotvec(R_goal @ R.T)])


def damped_least_squares(J: FloatArray, V: FloatArray, damping: float) -> FloatArray:
    """``J^T (J J^T + damping^2 I)^-1 V``: joint rates that track ``V`` and stay bounded near singularities."""
    JJt = J @ J.T
    return J.T @ np.linalg.solve(JJt + damping**2 * np.eye(JJt.shape[0]), V)


def manipulability(J: FloatArray) -> float:
    """Yoshikawa's measure ``sqrt(det(J J^T))``: zero at a singularity."""
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


class ArmKinematics:
    """Kinematics of one arm loaded in a PyBullet client.

    Joint limits, speeds and torques come from the URDF (``getJointInfo``).

    :param client: the env's ``BulletClient``.
    :param body: the arm's body id.
    :param spec: its :class:`~rd2_envs.robots.specs.RobotSpec`.
    :param damping: DLS damping (m or rad): bounds joint rates near singularities at the cost of a small tracking
        error (about ``damping^2 / sigma^2`` relative, ``sigma`` the smallest singular value).
    :param limit_margin: joints stop moving toward a limit closer than this (rad).
    """

    def __init__(self, client: Any, body: int, spec: RobotSpec, damping: float = 0.02, limit_margin: float = 0.02):
        self.client = client
        self.body = body
        self.spec = spec
        self.damping = damping
        self.limit_margin = limit_margin
        self.joints: list[int] = []
        lower, upper, speed, torque = [], [], [], []
        self.flange = -1
        for j in range(client.getNumJoints(body)):
            info = client.getJointInfo(body, j)
            if info[2] == client.JOINT_REVOLUTE:
                self.joints.append(j)
                lower.append(info[8])
                upper.append(info[9])
                torque.append(info[10])
                speed.append(info[11])
            if info[12].decode() == spec.flange_link:
                self.flange = j
        if self.flange < 0 or len(self.joints) != spec.dof:
            raise ValueError(f"{spec.name}: URDF does not match the spec (flange {spec.flange_link!r}, {spec.dof} joints)")
        self.lower = np.asarray(lower)
        self.upper = np.asarray(upper)
        self.max_speed = np.asarray(speed)
        self.max_torque = np.asarray(torque)

    # --- state ------------------------------------------------------------------------------------------
    def q(self) -> FloatArray:
        """Joint angles (rad)."""
        return np.array([s[0] for s in self.client.getJointStates(self.body, self.joints)])

    def qdot(self) -> FloatArray:
        """Joint rates (rad/s)."""
        return np.array([s[1] for s in self.client.getJointStates(self.body, self.joints)])

    def set_q(self, q: ArrayLike) -> None:
        """Teleport the joints to ``q`` with zero rates (reset only: this bypasses the dynamics)."""
        for j, angle in zip(self.joints, np.asarray(q, dtype=np.float64), strict=True):
            self.client.resetJointState(self.body, j, float(angle), 0.0)

    def flange_pose(self) -> tuple[FloatArray, FloatArray]:
        """World position and rotation matrix of the flange frame (forward kinematics of the current state)."""
        state = self.client.getLinkState(self.body, self.flange, computeForwardKinematics=True)
        return np.asarray(state[4]), quat_to_matrix(state[5])

    def flange_state(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """World position, rotation matrix and twist ``(v, w)`` of the flange frame (one PyBullet query)."""
        state = self.client.getLinkState(self.body, self.flange, computeLinkVelocity=True, computeForwardKinematics=True)
        # PyBullet reports the velocity of the link's centre of mass; carry it to the link frame origin.
        p, w = np.asarray(state[4]), np.asarray(state[7])
        v = np.asarray(state[6]) + cross3(w, p - np.asarray(state[0]))
        return p, quat_to_matrix(state[5]), np.concatenate([v, w])

    def flange_twist(self) -> FloatArray:
        """World twist ``(v, w)`` of the flange origin."""
        return self.flange_state()[2]

    def jacobian(self, q: ArrayLike | None = None) -> FloatArray:
        """6 x dof geometric Jacobian ``(v; w)`` of the flange origin at ``q`` (default: current state)."""
        if q is not None:
            self.set_q(q)
        q_list = [float(x) for x in self.q()]
        state = self.client.getLinkState(self.body, self.flange, computeForwardKinematics=True)
        # calculateJacobian wants the point in the link's centre-of-mass frame.
        R_com = quat_to_matrix(state[1])
        local = R_com.T @ (np.asarray(state[4]) - np.asarray(state[0]))
        zeros = [0.0] * len(q_list)
        lin, ang = self.client.calculateJacobian(self.body, self.flange, local.tolist(), q_list, zeros, zeros)
        return np.vstack([np.asarray(lin), np.asarray(ang)])

    # --- rates --------------------------------------------------------------------------------------------
    def rate_solver(self, q_bias: FloatArray | None = None) -> RateSolver:
        """A :class:`RateSolver` for the current configuration (the Jacobian is evaluated once, here)."""
        return RateSolver(self, self.jacobian(), q_bias)

    def joint_rates(self, V_flange: FloatArray, q_bias: FloatArray | None = None) -> FloatArray:
        """Joint rates that move the flange with world twist ``V_flange`` from the current state (see :class:`RateSolver`)."""
        return self.rate_solver(q_bias).rates(V_flange, self.q())

    # --- inverse kinematics ---------------------------------------------------------------------------------
    def solve_ik(
        self,
        p_goal: FloatArray,
        R_goal: FloatArray,
        q_start: ArrayLike,
        iterations: int = 200,
        tolerance: float = 1e-6,
    ) -> tuple[FloatArray, float]:
        """Flange pose ``(p_goal, R_goal)`` -> joint angles, by DLS iterations from ``q_start`` within the limits.

        Starting from the rest configuration keeps the solution on the rest configuration's branch (elbow up, same
        wrist). The joints are left at the solution.

        :return: ``(q, residual)`` with ``residual`` the final ``|pose error|`` (m + rad).
        """
        q = np.clip(np.asarray(q_start, dtype=np.float64), self.lower, self.upper)
        residual = np.inf
        for _ in range(iterations):
            self.set_q(q)
            p, R = self.flange_pose()
            error = pose_error(p, R, p_goal, R_goal)
            residual = float(np.linalg.norm(error))
            if residual < tolerance:
                break
            step = damped_least_squares(self.jacobian(), error, self.damping)
            q = np.clip(q + step, self.lower, self.upper)
        return q, residual


class RateSolver:
    """Damped-least-squares resolved-rate control around one configuration.

    The Jacobian is evaluated when the solver is made (once per control step: the arm moves a fraction of a
    millimetre in that time, so it changes negligibly) and reused for every substep's twist.

    :param arm: the arm.
    :param J: its flange Jacobian at the configuration.
    :param q_bias: for a redundant arm, the configuration the null-space motion pulls toward (the rest
        configuration), so the elbow does not drift; ignored for six joints.
    :param bias_gain: gain (1/s) of that pull.
    """

    def __init__(self, arm: ArmKinematics, J: FloatArray, q_bias: FloatArray | None = None, bias_gain: float = 0.5):
        self.arm = arm
        self.J = J
        JJt = J @ J.T
        #: ``J^T (J J^T + damping^2 I)^-1``: twist -> joint rates
        self.map = J.T @ np.linalg.inv(JJt + arm.damping**2 * np.eye(JJt.shape[0]))
        self.null: FloatArray | None = None
        self.q_bias = q_bias
        self.bias_gain = bias_gain
        if q_bias is not None and J.shape[1] > 6:
            self.null = np.eye(J.shape[1]) - np.linalg.pinv(J) @ J

    def rates(self, V_flange: FloatArray, q: FloatArray) -> FloatArray:
        """Joint rates for flange twist ``V_flange`` at joint angles ``q``, within joint limits and speeds.

        Joints inside ``limit_margin`` of a limit do not move toward it; then all rates are scaled together
        (direction kept) so none exceeds its speed limit.
        """
        arm = self.arm
        rates = self.map @ V_flange
        if self.null is not None and self.q_bias is not None:
            rates = rates + self.null @ (self.bias_gain * (self.q_bias - q))
        blocked = ((q <= arm.lower + arm.limit_margin) & (rates < 0)) | ((q >= arm.upper - arm.limit_margin) & (rates > 0))
        rates[blocked] = 0.0
        ratio = float(np.max(np.abs(rates) / arm.max_speed))
        return rates / ratio if ratio > 1.0 else rates
