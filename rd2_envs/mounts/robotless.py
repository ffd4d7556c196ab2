"""The robotless mount: the tool floats free, held by a compliant drive at the piece centre.

This is the paper's training setup (section IV-A): only the objects that contribute to the F/T reading are
simulated. The drive is an impedance controller, the way force-guided assembly is run on real arms: a
spring-damper pulls the piece centre towards a target pose that moves with the commanded twist, and the tool's
weight is compensated (a robot carries its payload). The target may lead the piece by at most ``max_lead`` /
``max_lead_angle``, so a blocked motion presses with a bounded force (``stiffness * max_lead``) instead of
winding up, and the lateral compliance lets a chamfer guide the piece into a tight hole.

Why not a force-limited fixed constraint (the obvious PyBullet drive): PyBullet applies one force limit to all
six rows of a fixed constraint, so the drive is rigid sideways up to the same force that presses down; a peg on a
45 degree chamfer then never slides (the lateral component of the chamfer force is below the vertical one), and
pressing against a surface reads the full limit plus the weight. Per-axis stiffness fixes both.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rd2_envs.mounts.base import Mount, Pose
from rd2_envs.spatial import FloatArray, quat_to_matrix
from rd2_envs.tool import GRAVITY, Tool


def _quat_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product of ``(x, y, z, w)`` quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _rotvec_between(q_from: FloatArray, q_to: FloatArray) -> FloatArray:
    """World-frame rotation vector of ``q_to * q_from^-1`` (shortest way)."""
    q = _quat_mul(q_to, np.array([-q_from[0], -q_from[1], -q_from[2], q_from[3]]))
    if q[3] < 0.0:
        q = -q
    s = float(np.linalg.norm(q[:3]))
    if s < 1e-12:
        return 2.0 * q[:3]
    return q[:3] * (2.0 * np.arctan2(s, q[3]) / s)


def _rotvec_to_quat(rotvec: FloatArray) -> FloatArray:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([0.5 * rotvec[0], 0.5 * rotvec[1], 0.5 * rotvec[2], 1.0])
    return np.concatenate([rotvec * (np.sin(0.5 * angle) / angle), [np.cos(0.5 * angle)]])


class RobotlessMount(Mount):
    """Free-floating sensor + gripper + piece, moved by a spring-damper drive at the piece centre.

    The defaults were chosen on the two tasks (the benchmarks and ``tests/test_envs_physics.py`` check them):

    :param stiffness: translational stiffness (N/m) of the drive, per axis of the target frame ``(x, y, z)``.
        20 N/mm down the insertion axis, 10 N/mm sideways: stiff enough to track the commanded motion within
        about a millimetre, soft enough sideways for a 45 degree chamfer to centre a peg.
    :param angular_stiffness: rotational stiffness (Nm/rad) per axis of the target frame, about the piece centre:
        50 Nm/rad (0.9 Nm per degree) lets a tilted piece align with the walls it touches, as the remote centre
        compliance of an assembly wrist does on real arms.
    :param damping_ratio: damping as a fraction of critical damping for the tool's mass / inertia (1 = no
        overshoot). The explicit spring-damper is stable for ``sqrt(k/m) * dt`` well below 1 (about 0.2 at the
        defaults and 500 Hz).
    :param max_lead: how far (m) the target may run ahead of the piece: with the default stiffness a blocked
        piece presses with at most about 50 N (z) / 25 N (sideways).
    :param max_lead_angle: the same bound for the orientation (rad); 2 degrees -> at most about 1.7 Nm.
    """

    name = "robotless"

    def __init__(
        self,
        stiffness: tuple[float, float, float] = (1e4, 1e4, 2e4),
        angular_stiffness: tuple[float, float, float] = (50.0, 50.0, 50.0),
        damping_ratio: float = 1.0,
        max_lead: float = 2.5e-3,
        max_lead_angle: float = np.deg2rad(2.0),
    ) -> None:
        super().__init__()
        self.stiffness = np.asarray(stiffness, dtype=np.float64)
        self.angular_stiffness = np.asarray(angular_stiffness, dtype=np.float64)
        if self.stiffness.shape != (3,) or self.angular_stiffness.shape != (3,):
            raise ValueError("stiffness and angular_stiffness must be three values (x, y, z of the target frame)")
        if (self.stiffness <= 0).any() or (self.angular_stiffness <= 0).any() or damping_ratio < 0:
            raise ValueError("stiffness and angular_stiffness must be > 0 and damping_ratio >= 0")
        if max_lead <= 0 or max_lead_angle <= 0:
            raise ValueError(f"max_lead and max_lead_angle must be > 0, got {max_lead}, {max_lead_angle}")
        self.damping_ratio = float(damping_ratio)
        self.max_lead = float(max_lead)
        self.max_lead_angle = float(max_lead_angle)
        self._target_p = np.zeros(3)
        self._target_q = np.array([0.0, 0.0, 0.0, 1.0])
        self._frame_R = np.eye(3)  # target (task) frame: the axes of the stiffness
        self._v = np.zeros(3)
        self._w = np.zeros(3)
        self._base_p_piece = np.zeros(3)  # piece centre in the base's inertial frame (constant)
        self._base_p_com = np.zeros(3)  # tool centre of mass in the base's inertial frame (constant)
        self._K = np.zeros((3, 3))
        self._D = np.zeros((3, 3))
        self._Kr = np.zeros((3, 3))
        self._Dr = np.zeros((3, 3))
        self._weight = np.zeros(3)
        self._inertia = np.zeros(3)

    def build(self, client: Any, tool: Tool, piece_pose: Pose) -> None:
        """Remember the tool's constant frames and inertia (see :meth:`Mount.build`); the drive needs no bodies."""
        self.client, self.tool = client, tool
        base_p_sensor = tool.base_T_sensor[0]
        self._base_p_piece = base_p_sensor + tool.sensor_T_piece[0]
        # tool COM: sensor plate at the base origin, payload COM given in the sensor frame
        self._base_p_com = tool.payload_mass * (base_p_sensor + tool.payload_com) / tool.total_mass
        self._weight = tool.total_mass * GRAVITY
        self._inertia = self._tool_inertia_about_piece()
        self.reset(piece_pose)

    def _tool_inertia_about_piece(self) -> FloatArray:
        """Diagonal of the tool's rotational inertia about the piece centre (kg m^2), for the damping."""
        assert self.tool is not None
        inertia = np.zeros(3)
        for link in range(-1, self.client.getNumJoints(self.tool.body)):
            info = self.client.getDynamicsInfo(self.tool.body, link)
            mass, local = info[0], np.asarray(info[2])
            if link == -1:
                com = np.zeros(3)
            else:
                com = np.asarray(self.client.getLinkState(self.tool.body, link, computeForwardKinematics=True)[0])
                base_pos, base_q = self.client.getBasePositionAndOrientation(self.tool.body)
                com = quat_to_matrix(base_q).T @ (com - np.asarray(base_pos))
            r = com - self._base_p_piece
            inertia += local + mass * (r @ r - r * r)
        return inertia

    def reset(self, piece_pose: Pose) -> None:
        """Teleport the tool so the piece centre is at ``piece_pose``, zero velocity, target on the piece.

        The target frame's orientation at reset fixes the axes of the stiffness for the episode.
        """
        assert self.tool is not None, "build() first"
        p, q = np.asarray(piece_pose[0], dtype=np.float64), np.asarray(piece_pose[1], dtype=np.float64)
        q = q / np.linalg.norm(q)
        R = quat_to_matrix(q)
        self.client.resetBasePositionAndOrientation(self.tool.body, list(p - R @ self._base_p_piece), list(q))
        self.client.resetBaseVelocity(self.tool.body, [0, 0, 0], [0, 0, 0])
        self._target_p, self._target_q = p.copy(), q.copy()
        self._v, self._w = np.zeros(3), np.zeros(3)
        self._set_gains(R)
        self.clear_samples()

    def _set_gains(self, R: FloatArray) -> None:
        """Stiffness and damping matrices in world coordinates for target-frame axes ``R``."""
        m = self.tool.total_mass if self.tool is not None else 1.0
        self._frame_R = R
        self._K = R @ np.diag(self.stiffness) @ R.T
        self._D = R @ np.diag(2.0 * self.damping_ratio * np.sqrt(self.stiffness * m)) @ R.T
        self._Kr = R @ np.diag(self.angular_stiffness) @ R.T
        # the tool starts aligned with the target frame, so its inertia diagonal is already in the target axes
        self._Dr = R @ np.diag(2.0 * self.damping_ratio * np.sqrt(self.angular_stiffness * self._inertia)) @ R.T

    def command(self, v: FloatArray, w: FloatArray) -> None:
        """Hold twist ``(v, w)`` of the piece centre (world frame) for the next control step.

        The target restarts from where it was, pulled back to within ``max_lead`` / ``max_lead_angle`` of the
        simulated piece, so a blocked motion does not accumulate.
        """
        self._v = np.asarray(v, dtype=np.float64)
        self._w = np.asarray(w, dtype=np.float64)
        self._clamp_lead(*self.piece_pose())

    def _clamp_lead(self, p: FloatArray, q: FloatArray) -> None:
        lead = self._target_p - p
        dist = float(np.linalg.norm(lead))
        if dist > self.max_lead:
            self._target_p = p + lead * (self.max_lead / dist)
        rotvec = _rotvec_between(q, self._target_q)
        angle = float(np.linalg.norm(rotvec))
        if angle > self.max_lead_angle:
            self._target_q = _quat_mul(_rotvec_to_quat(rotvec * (self.max_lead_angle / angle)), q)

    def substep(self, dt: float) -> None:
        """Advance the target by the held twist, then apply the drive force and torque for this substep."""
        self._target_p = self._target_p + self._v * dt
        if self._w.any():
            self._target_q = _quat_mul(_rotvec_to_quat(self._w * dt), self._target_q)
        client, body = self.client, self.tool.body  # type: ignore[union-attr]
        pos, quat = client.getBasePositionAndOrientation(body)
        lin, ang = client.getBaseVelocity(body)
        R = quat_to_matrix(quat)
        base = np.asarray(pos)
        omega = np.asarray(ang)
        lever = R @ self._base_p_piece
        piece = base + lever
        v_piece = np.asarray(lin) + np.cross(omega, lever)
        lead = self._target_p - piece
        dist = float(np.linalg.norm(lead))
        if dist > self.max_lead:  # (orientation lead is bounded per control step in command())
            self._target_p = piece + lead * (self.max_lead / dist)
            lead = self._target_p - piece
        force = self._K @ lead - self._D @ (v_piece - self._v)
        torque = self._Kr @ _rotvec_between(np.asarray(quat), self._target_q) - self._Dr @ (omega - self._w)
        # one wrench at the base origin: the drive force acts at the piece centre, the weight compensation at the COM
        torque = torque + np.cross(lever, force) - np.cross(R @ self._base_p_com, self._weight)
        client.applyExternalForce(body, -1, list(force - self._weight), list(base), client.WORLD_FRAME)
        client.applyExternalTorque(body, -1, list(torque), client.WORLD_FRAME)

    def piece_pose(self) -> Pose:
        """Pose of the piece centre from the base pose (the piece is rigidly fixed to the base)."""
        assert self.tool is not None, "build() first"
        pos, quat = self.client.getBasePositionAndOrientation(self.tool.body)
        R = quat_to_matrix(quat)
        return np.asarray(pos) + R @ self._base_p_piece, np.asarray(quat, dtype=np.float64)


__all__ = ["RobotlessMount"]
