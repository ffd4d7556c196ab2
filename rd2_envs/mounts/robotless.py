"""The robotless mount: the tool floats free, held by a compliant drive at the piece centre.

This is the paper's training setup (section IV-A): only the objects that contribute to the F/T reading are
simulated. The drive is an impedance controller, the way force-guided assembly is run on real arms: a
spring-damper pulls the piece centre towards a target pose that moves with the commanded twist, and the tool's
weight is compensated (a robot carries its payload). The target may lead the piece by at most ``max_lead`` /
``max_lead_angle`` per axis, so a blocked motion presses with a bounded force instead of winding up, and a
sideways push (a chamfer) moves the piece for good, like an admittance-controlled arm.

Why not a force-limited fixed constraint (the obvious PyBullet drive): PyBullet applies one force limit to all
six rows of a fixed constraint, so the drive is rigid sideways up to the same force that presses down; a peg on a
45 degree chamfer then never slides (the lateral component of the chamfer force is below the vertical one), and
pressing against a surface reads the full limit plus the weight. Per-axis stiffness fixes both.

Stability: the spring-damper is explicit (an external wrench per 500 Hz substep). It is written in operational
space: the wrench is the tool's 6x6 spatial inertia at the piece centre times a per-axis acceleration
``omega^2 e - 2 zeta omega v``, so the six closed-loop modes are decoupled with ``omega * dt`` <= 0.4. A diagonal
stiffness at the piece centre is not: with a light gripper (Panda hand) the piece centre is far from the tool's
centre of mass and the coupled tilt-translation mode of a diagonal drive oscillates and explodes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from rd2_envs.console import quiet_import
from rd2_envs.mounts.base import Mount, Pose
from rd2_envs.spatial import FloatArray, quat_multiply, quat_to_matrix, skew
from rd2_envs.tool import GRAVITY, Tool

pybullet = quiet_import("pybullet")


def _norm(v: FloatArray) -> float:
    """``np.linalg.norm`` of a 3-vector without its dispatch (the same ``sqrt(v . v)``, bit for bit)."""
    return math.sqrt(v.dot(v))


def _rotvec_between(q_from: tuple[float, ...], q_to: tuple[float, ...]) -> FloatArray:
    """World-frame rotation vector of ``q_to * q_from^-1`` (shortest way), for plain-float quaternions."""
    x, y, z, w = quat_multiply(q_to, (-q_from[0], -q_from[1], -q_from[2], q_from[3])).tolist()
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    v = np.array((x, y, z))
    s = _norm(v)
    if s < 1e-12:
        return 2.0 * v
    return v * (2.0 * np.arctan2(s, w) / s)


def _rotvec_to_quat(rotvec: FloatArray) -> FloatArray:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([0.5 * rotvec[0], 0.5 * rotvec[1], 0.5 * rotvec[2], 1.0])
    return np.concatenate([rotvec * (np.sin(0.5 * angle) / angle), [np.cos(0.5 * angle)]])


def spatial_inertia(client: Any, body: int, point: FloatArray) -> FloatArray:
    """6x6 spatial inertia of a (rigid) multibody at ``point``, both in its base frame: ``(f, tau_point) = M (a, alpha)``.

    :param point: the reference point in the base's inertial frame (PyBullet's base frame).
    """
    base_pos, base_q = client.getBasePositionAndOrientation(body)
    R_wb = quat_to_matrix(base_q)
    mass, first_moment, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
    for link in range(-1, client.getNumJoints(body)):
        info = client.getDynamicsInfo(body, link)
        m, local_diag = info[0], np.asarray(info[2])
        if link == -1:
            com, R_bl = np.zeros(3), np.eye(3)
        else:
            state = client.getLinkState(body, link, computeForwardKinematics=True)
            com = R_wb.T @ (np.asarray(state[0]) - np.asarray(base_pos))
            R_bl = R_wb.T @ quat_to_matrix(state[1])
        r = com - np.asarray(point)
        mass += m
        first_moment += m * r
        # parallel axis theorem about the point: I + m (r.r 1 - r r^T)
        inertia += R_bl @ np.diag(local_diag) @ R_bl.T + m * (float(r @ r) * np.eye(3) - np.outer(r, r))
    c = skew(first_moment)  # m [c]x with c the COM relative to the point
    M = np.zeros((6, 6))
    M[:3, :3] = mass * np.eye(3)
    M[:3, 3:] = -c
    M[3:, :3] = c
    M[3:, 3:] = inertia
    return M


def drive_stiffness(inertia: FloatArray, stiffness: FloatArray, max_frequency: float) -> tuple[FloatArray, FloatArray]:
    """The drive's per-mode natural frequencies and its 6x6 stiffness matrix at the piece centre.

    The drive commands the acceleration ``omega^2 e`` per axis, so the wrench on a pose error ``e`` is
    ``M diag(omega^2) e``: diagonal where the tool's spatial inertia ``M`` is, coupled where it is not. With the
    tool's centre of mass above the piece centre a tilt error pushes the piece sideways and a contact torque moves
    it sideways; a cell that reproduces the drive's compliance needs the whole matrix, not its diagonal.

    :param inertia: the tool's 6x6 spatial inertia at the piece centre (:func:`spatial_inertia`).
    :param stiffness: the requested stiffness per axis ``(x, y, z, rx, ry, rz)`` (N/m, Nm/rad), met on the
        diagonal of the matrix.
    :param max_frequency: cap on each mode's natural frequency (rad/s).
    :return: ``(frequencies, matrix)``; ``matrix = inertia * frequencies**2`` (column ``j`` scaled).
    """
    frequencies = np.minimum(np.sqrt(np.asarray(stiffness) / np.diag(inertia)), max_frequency)
    return frequencies, inertia * frequencies**2


class RobotlessMount(Mount):
    """Free-floating sensor + gripper + piece, moved by a spring-damper drive at the piece centre.

    Stiffness is set per axis of the tool frame (parallel to the task frame at the goal). The defaults were
    chosen on the two tasks; ``tests/test_envs_physics.py`` checks them.

    :param stiffness: translational stiffness (N/m), ``(x, y, z)``: 10 N/mm sideways, 20 N/mm along the
        insertion axis, so a blocked piece presses with at most about 50 N (+ the damping of the commanded speed).
    :param angular_stiffness: rotational stiffness (Nm/rad) about the piece centre ``(x, y, z)``: 600 Nm/rad
        (about 10 Nm per degree) in tilt keeps a piece square to a 0 mm hole; 50 Nm/rad about the insertion axis
        lets the hole's walls turn a square peg into line.
    :param damping_ratio: fraction of critical damping of each decoupled mode (1 = no overshoot).
    :param max_lead: how far (m) the target may run ahead of the piece, per axis: 1 mm sideways bounds the
        sideways spring to about 10 N, so a chamfer still moves the piece rather than fighting the drive while
        the drive can slide a piece pressed onto a surface (a smaller bound stalls a search on the fixed member's
        edge: benchmarks/RESULTS.md, "Robotless environments"); 2.5 mm along z (about 50 N).
    :param max_lead_angle: the same bound for the orientation (rad, norm of the rotation-vector error).
    :param max_frequency: cap on each mode's natural frequency (rad/s); ``max_frequency * dt`` must stay below
        about 0.5 for the explicit drive (200 rad/s at 500 Hz is 0.4). Stiffer settings are lowered to this cap.
    """

    name = "robotless"

    def __init__(
        self,
        stiffness: tuple[float, float, float] = (1e4, 1e4, 2e4),
        angular_stiffness: tuple[float, float, float] = (600.0, 600.0, 50.0),
        damping_ratio: float = 1.0,
        max_lead: tuple[float, float, float] = (1e-3, 1e-3, 2.5e-3),
        max_lead_angle: float = float(np.deg2rad(1.0)),
        max_frequency: float = 200.0,
    ) -> None:
        super().__init__()
        self.stiffness = np.asarray(stiffness, dtype=np.float64)
        self.angular_stiffness = np.asarray(angular_stiffness, dtype=np.float64)
        self.max_lead = np.asarray(max_lead, dtype=np.float64)
        if self.stiffness.shape != (3,) or self.angular_stiffness.shape != (3,) or self.max_lead.shape != (3,):
            raise ValueError("stiffness, angular_stiffness and max_lead must be three values (x, y, z)")
        if (self.stiffness <= 0).any() or (self.angular_stiffness <= 0).any() or (self.max_lead <= 0).any():
            raise ValueError("stiffness, angular_stiffness and max_lead must be > 0")
        if damping_ratio < 0 or max_lead_angle <= 0 or max_frequency <= 0:
            raise ValueError("need damping_ratio >= 0, max_lead_angle > 0 and max_frequency > 0")
        self.damping_ratio = float(damping_ratio)
        self.max_lead_angle = float(max_lead_angle)
        self.max_frequency = float(max_frequency)
        self._tp = [0.0, 0.0, 0.0]  # target position of the piece centre (world), plain floats: the drive moves it
        self._tq = (0.0, 0.0, 0.0, 1.0)  # target orientation of the piece (world), plain floats
        self._v = np.zeros(3)
        self._w = np.zeros(3)
        self._base_p_piece = np.zeros(3)  # piece centre in the base's inertial frame (constant)
        self._base_p_com = np.zeros(3)  # tool centre of mass in the base's inertial frame (constant)
        self._turn: tuple[float, ...] | None = None
        self._turn_dt = 0.0
        self._reactions: list[tuple[float, ...]] = []  # raw sensor joint readings of this control step
        self.inertia = np.eye(6)  # spatial inertia at the piece centre, base frame
        self.frequencies = np.zeros(6)

    def build(self, client: Any, tool: Tool, piece_pose: Pose) -> None:
        """Remember the tool's constant frames and inertia (see :meth:`Mount.build`); the drive needs no bodies."""
        self.client, self.tool = client, tool
        base_p_sensor = tool.base_T_sensor[0]
        self._base_p_piece = base_p_sensor + tool.sensor_T_piece[0]
        # tool COM: sensor plate at the base origin, payload COM given in the sensor frame
        self._base_p_com = tool.payload_mass * (base_p_sensor + tool.payload_com) / tool.total_mass
        self._weight_t = tuple(float(x) for x in tool.total_mass * GRAVITY)
        self._bpp = tuple(float(x) for x in self._base_p_piece)
        self._bpc = tuple(float(x) for x in self._base_p_com)
        self.inertia = spatial_inertia(client, tool.body, self._base_p_piece)
        # per-axis natural frequencies giving the requested stiffness on the inertia's diagonal, capped for stability
        k = np.concatenate([self.stiffness, self.angular_stiffness])
        self.frequencies = drive_stiffness(self.inertia, k, self.max_frequency)[0]
        # wrench = M (kp * err - kd * vel) as one 6 x 12 matrix on (err, vel)
        kp, kd = self.frequencies**2, 2.0 * self.damping_ratio * self.frequencies
        self._gain = np.hstack([self.inertia * kp, -self.inertia * kd])
        self._lead = tuple(float(x) for x in self.max_lead)
        # the module functions with the client id passed positionally: BulletClient builds a new keyword partial
        # on every attribute access, and even a bound one costs 0.1-0.15 us a call, five calls per substep
        self._cid = client._client
        self._body = tool.body
        self._sensor_joint = tool.sensor_joint
        self._world_frame = pybullet.WORLD_FRAME
        self.reset(piece_pose)

    @property
    def effective_stiffness(self) -> FloatArray:
        """Diagonal stiffness actually applied (N/m, Nm/rad) after the frequency cap."""
        return np.diag(self.inertia) * self.frequencies**2

    def reset(self, piece_pose: Pose) -> None:
        """Teleport the tool so the piece centre is at ``piece_pose``, zero velocity, target on the piece."""
        assert self.tool is not None, "build() first"
        p, q = np.asarray(piece_pose[0], dtype=np.float64), np.asarray(piece_pose[1], dtype=np.float64)
        q = q / np.linalg.norm(q)
        R = quat_to_matrix(q)
        self.client.resetBasePositionAndOrientation(self.tool.body, list(p - R @ self._base_p_piece), list(q))
        self.client.resetBaseVelocity(self.tool.body, [0, 0, 0], [0, 0, 0])
        self._tp, self._tq = p.tolist(), tuple(q.tolist())
        self._v, self._w = np.zeros(3), np.zeros(3)
        self._cache_floats()
        self.clear_samples()

    def command(self, v: FloatArray, w: FloatArray) -> None:
        """Hold twist ``(v, w)`` of the piece centre (world frame) for the next control step.

        The orientation target restarts from where it was, pulled back to within ``max_lead_angle`` of the
        simulated piece (the position lead is bounded every substep), so a blocked motion does not accumulate.
        """
        self._v = np.asarray(v, dtype=np.float64)
        self._w = np.asarray(w, dtype=np.float64)
        q = pybullet.getBasePositionAndOrientation(self._body, self._cid)[1]  # the piece's orientation is the base's
        rotvec = _rotvec_between(q, self._tq)
        angle = _norm(rotvec)
        if angle > self.max_lead_angle:
            self._tq = tuple(quat_multiply(_rotvec_to_quat(rotvec * (self.max_lead_angle / angle)), q).tolist())
        self._cache_floats()

    def _cache_floats(self) -> None:
        """Plain-float copies of the command and target for :meth:`substep` (the target position is kept as floats)."""
        self._v_cmd = tuple(self._v.tolist())
        self._w_cmd = tuple(self._w.tolist())
        self._rotating = bool(self._w.any())
        self._turn = None  # target rotation per substep, set at first use
        self._turn_dt = 0.0

    def substep(self, dt: float) -> None:
        """Advance the target by the held twist, then apply the drive wrench for this substep."""
        self._run(1, dt, None)

    def advance(self, substeps: int, dt: float, step: Callable[[], Any]) -> None:
        """``substeps`` times :meth:`substep`, ``step()`` and :meth:`sense` in one loop (see :meth:`Mount.advance`)."""
        self._run(substeps, dt, step)

    def _run(self, substeps: int, dt: float, step: Callable[[], Any] | None) -> None:
        """The drive: each substep, advance the target, apply the drive wrench, then (unless ``step`` is None) step
        the simulation and keep the sensor's raw reading.

        Written with plain floats and locals: this runs before every physics substep, and numpy's per-call overhead
        on 3-vectors (``np.cross`` alone costs tens of microseconds) would exceed the cost of the physics step.
        """
        vx_cmd, vy_cmd, vz_cmd = self._v_cmd
        wx_cmd, wy_cmd, wz_cmd = self._w_cmd
        tpx, tpy, tpz = self._tp
        tx, ty, tz, tw = self._tq
        rotating = self._rotating
        if rotating:
            turn = self._turn
            if turn is None or self._turn_dt != dt:  # the same for every substep of this command
                turn = self._turn = tuple(_rotvec_to_quat(self._w * dt).tolist())
                self._turn_dt = dt
            ux, uy, uz, uw = turn
        bx, by, bz = self._bpp
        cx, cy, cz = self._bpc
        gx, gy, gz = self._weight_t
        lead_x, lead_y, lead_z = self._lead
        gain_dot = self._gain.dot
        body, world, sensor_joint, cid = self._body, self._world_frame, self._sensor_joint, self._cid
        get_pose, get_vel = pybullet.getBasePositionAndOrientation, pybullet.getBaseVelocity
        joint_state = pybullet.getJointState
        apply_force, apply_torque = pybullet.applyExternalForce, pybullet.applyExternalTorque
        keep = self._reactions.append
        for _ in range(substeps):
            tpx += vx_cmd * dt
            tpy += vy_cmd * dt
            tpz += vz_cmd * dt
            if rotating:  # target = turn * target (Hamilton product)
                tx, ty, tz, tw = (
                    uw * tx + ux * tw + uy * tz - uz * ty,
                    uw * ty - ux * tz + uy * tw + uz * tx,
                    uw * tz + ux * ty - uy * tx + uz * tw,
                    uw * tw - ux * tx - uy * ty - uz * tz,
                )
            (px, py, pz), (x, y, z, qw) = get_pose(body, cid)
            (lvx, lvy, lvz), (ox, oy, oz) = get_vel(body, cid)
            # rotation matrix of the base (world from base), row by row
            r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * qw), 2 * (x * z + y * qw)
            r10, r11, r12 = 2 * (x * y + z * qw), 1 - 2 * (x * x + z * z), 2 * (y * z - x * qw)
            r20, r21, r22 = 2 * (x * z - y * qw), 2 * (y * z + x * qw), 1 - 2 * (x * x + y * y)
            lx, ly, lz = r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz, r20 * bx + r21 * by + r22 * bz
            # position error and velocity error of the piece centre (world)
            ex, ey, ez = tpx - px - lx, tpy - py - ly, tpz - pz - lz
            vx = lvx + oy * lz - oz * ly - vx_cmd
            vy = lvy + oz * lx - ox * lz - vy_cmd
            vz = lvz + ox * ly - oy * lx - vz_cmd
            # orientation error: rotation vector of target * conj(current), world
            qex = -tw * x + tx * qw - ty * z + tz * y
            qey = -tw * y + tx * z + ty * qw - tz * x
            qez = -tw * z - tx * y + ty * x + tz * qw
            qew = tw * qw + tx * x + ty * y + tz * z
            if qew < 0.0:
                qex, qey, qez, qew = -qex, -qey, -qez, -qew
            sin_half = math.sqrt(qex * qex + qey * qey + qez * qez)
            scale = 2.0 * math.atan2(sin_half, qew) / sin_half if sin_half > 1e-12 else 2.0
            # everything into the base frame (R^T), where the gains, lead bounds and inertia are constant
            e0 = r00 * ex + r10 * ey + r20 * ez
            e1 = r01 * ex + r11 * ey + r21 * ez
            e2 = r02 * ex + r12 * ey + r22 * ez
            # bounded lead: move the target back towards the piece (unrolled per axis: plain floats, no calls,
            # in the loop that runs 20 times per control step)
            if e0 > lead_x or e0 < -lead_x:
                clipped = lead_x if e0 > 0 else -lead_x
                shift = clipped - e0
                tpx += r00 * shift
                tpy += r10 * shift
                tpz += r20 * shift
                e0 = clipped
            if e1 > lead_y or e1 < -lead_y:
                clipped = lead_y if e1 > 0 else -lead_y
                shift = clipped - e1
                tpx += r01 * shift
                tpy += r11 * shift
                tpz += r21 * shift
                e1 = clipped
            if e2 > lead_z or e2 < -lead_z:
                clipped = lead_z if e2 > 0 else -lead_z
                shift = clipped - e2
                tpx += r02 * shift
                tpy += r12 * shift
                tpz += r22 * shift
                e2 = clipped
            ax, ay, az = qex * scale, qey * scale, qez * scale
            wx, wy, wz = ox - wx_cmd, oy - wy_cmd, oz - wz_cmd
            # wrench = M (kp err - kd vel) in the base frame, on (err, vel)
            fbx, fby, fbz, tbx, tby, tbz = gain_dot(
                (
                    e0,
                    e1,
                    e2,
                    r00 * ax + r10 * ay + r20 * az,
                    r01 * ax + r11 * ay + r21 * az,
                    r02 * ax + r12 * ay + r22 * az,
                    r00 * vx + r10 * vy + r20 * vz,
                    r01 * vx + r11 * vy + r21 * vz,
                    r02 * vx + r12 * vy + r22 * vz,
                    r00 * wx + r10 * wy + r20 * wz,
                    r01 * wx + r11 * wy + r21 * wz,
                    r02 * wx + r12 * wy + r22 * wz,
                )
            ).tolist()
            # back to world: force at the piece centre, torque about it
            fx = r00 * fbx + r01 * fby + r02 * fbz
            fy = r10 * fbx + r11 * fby + r12 * fbz
            fz = r20 * fbx + r21 * fby + r22 * fbz
            tqx = r00 * tbx + r01 * tby + r02 * tbz
            tqy = r10 * tbx + r11 * tby + r12 * tbz
            tqz = r20 * tbx + r21 * tby + r22 * tbz
            # one wrench at the base origin: drive force at the piece centre, weight compensation (-W) at the COM
            mx, my, mz = r00 * cx + r01 * cy + r02 * cz, r10 * cx + r11 * cy + r12 * cz, r20 * cx + r21 * cy + r22 * cz
            tqx += ly * fz - lz * fy - (my * gz - mz * gy)
            tqy += lz * fx - lx * fz - (mz * gx - mx * gz)
            tqz += lx * fy - ly * fx - (mx * gy - my * gx)
            apply_force(body, -1, (fx - gx, fy - gy, fz - gz), (px, py, pz), world, cid)
            apply_torque(body, -1, (tqx, tqy, tqz), world, cid)
            if step is not None:
                step()
                keep(joint_state(body, sensor_joint, cid)[2])
        self._tp = [tpx, tpy, tpz]
        if rotating:
            self._tq = (tx, ty, tz, tw)

    def sense(self) -> None:
        """Keep the raw joint reading of this substep; :meth:`wrench` averages and compensates once per step.

        Equal to the base class's per-sample compensation up to the change of the tool's orientation within one
        control step (at most 0.2 degrees, i.e. under 0.2 N of the weight), at a fraction of the cost.
        """
        self._reactions.append(pybullet.getJointState(self._body, self._sensor_joint, self._cid)[2])

    def wrench(self) -> FloatArray:
        """Mean wrench over this control step's substeps (see :meth:`Mount.wrench`)."""
        if not self._reactions:
            return super().wrench()
        assert self.tool is not None
        # the mean in plain floats, summed in sample order (what np.mean does along this axis, at a third of the cost)
        s0 = s1 = s2 = s3 = s4 = s5 = 0.0
        for r0, r1, r2, r3, r4, r5 in self._reactions:
            s0 += r0
            s1 += r1
            s2 += r2
            s3 += r3
            s4 += r4
            s5 += r5
        n = len(self._reactions)
        self._reactions.clear()
        return self.tool.wrench_from_reaction((s0 / n, s1 / n, s2 / n, s3 / n, s4 / n, s5 / n))

    def clear_samples(self) -> None:
        """Drop the accumulated sensor samples (at reset)."""
        super().clear_samples()
        self._reactions.clear()

    def piece_pose(self) -> Pose:
        """Pose of the piece centre from the base pose (the piece is rigidly fixed to the base)."""
        assert self.tool is not None, "build() first"
        pos, quat = pybullet.getBasePositionAndOrientation(self._body, self._cid)
        R = quat_to_matrix(quat)
        return np.asarray(pos) + R @ self._base_p_piece, np.asarray(quat, dtype=np.float64)


__all__ = ["RobotlessMount", "drive_stiffness", "spatial_inertia"]
