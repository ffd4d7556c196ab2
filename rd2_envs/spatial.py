"""Rigid-body frames, twists and wrenches: the one place for the package's spatial algebra.

Conventions (used everywhere in :mod:`rd2_envs`):

- A pose is ``(p, q)``: position ``p`` (3,) in metres and unit quaternion ``q`` (4,) in PyBullet's
  ``(x, y, z, w)`` order. ``R_ab`` / ``t_ab`` is frame *b* expressed in frame *a* (so ``x_a = R_ab x_b + t_ab``).
- A **twist** is ``V = (v, w)``: linear velocity of the point at the frame origin, then angular velocity.
- A **wrench** is ``h = (f, tau)``: force, then torque about the frame origin (the paper's order).
- Power ``h . V`` is frame invariant; :func:`wrench_transform` and :func:`twist_transform` are dual.

Only numpy here, so the algebra is testable without a physics client.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def skew(v: ArrayLike) -> FloatArray:
    """The matrix ``[v]x`` with ``[v]x u = v x u``."""
    x, y, z = np.asarray(v, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a x b`` for two 3-vectors: ``np.cross`` without its generality, about twenty times faster on single vectors
    (it runs in every physics substep)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], dtype=np.float64)


def quat_to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrix of a quaternion in ``(x, y, z, w)`` order (normalised first)."""
    # the elements as plain floats: the same arithmetic as on numpy scalars, at a fraction of the cost
    x, y, z, w = (np.asarray(q, dtype=np.float64) / np.linalg.norm(q)).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: ArrayLike) -> FloatArray:
    """Quaternion ``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix (Shepperd's method)."""
    m = np.asarray(R, dtype=np.float64).tolist()  # plain floats: the same arithmetic as on numpy scalars, faster
    trace = m[0][0] + m[1][1] + m[2][2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = np.array([(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s])
    else:
        i = 0 if m[0][0] >= m[1][1] else 1  # the largest diagonal element, the first of equals (as np.argmax)
        i = i if m[i][i] >= m[2][2] else 2
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i][i] - m[j][j] - m[k][k])
        q = np.empty(4)
        q[i] = 0.25 * s
        q[j] = (m[j][i] + m[i][j]) / s
        q[k] = (m[k][i] + m[i][k]) / s
        q[3] = (m[k][j] - m[j][k]) / s
    q /= np.linalg.norm(q)
    return q if q[3] >= 0.0 else -q


def rotvec_to_matrix(rotvec: ArrayLike) -> FloatArray:
    """Rotation matrix of an axis-angle vector (Rodrigues)."""
    r = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3) + skew(r)
    K = skew(r / angle)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def matrix_to_rotvec(R: ArrayLike) -> FloatArray:
    """Axis-angle vector of a rotation matrix (angle in [0, pi])."""
    q = matrix_to_quat(R)
    sin_half = float(np.linalg.norm(q[:3]))
    if sin_half < 1e-12:
        return np.zeros(3)
    angle = 2.0 * np.arctan2(sin_half, q[3])
    return q[:3] / sin_half * angle


def quat_multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` of ``(x, y, z, w)`` quaternions."""
    ax, ay, az, aw = np.asarray(a, dtype=np.float64).tolist()  # plain floats: the same arithmetic, faster
    bx, by, bz, bw = np.asarray(b, dtype=np.float64).tolist()
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def quat_angle(q: Sequence[float] | FloatArray) -> float:
    """Rotation angle in radians (in [0, pi]) of a unit quaternion ``(x, y, z, w)``.

    ``2 atan2(|v|, |w|)`` keeps full precision near zero, where ``arccos`` of a matrix trace loses half the digits.
    """
    x, y, z, w = (float(c) for c in q)
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def rotation_angle(R_ab: ArrayLike) -> float:
    """Angle in radians of the relative rotation ``R_ab`` (0 when the frames are aligned)."""
    m = np.asarray(R_ab, dtype=np.float64)
    cos = (float(m[0, 0]) + float(m[1, 1]) + float(m[2, 2]) - 1.0) / 2.0
    return float(np.arccos(min(max(cos, -1.0), 1.0)))


def homogeneous(R: ArrayLike, t: ArrayLike) -> FloatArray:
    """4x4 homogeneous transform from a rotation and a translation."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def invert(R_ab: ArrayLike, t_ab: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """``(R_ba, t_ba)``, the inverse of ``(R_ab, t_ab)``."""
    R = np.asarray(R_ab, dtype=np.float64)
    return R.T, -R.T @ np.asarray(t_ab, dtype=np.float64)


def wrench_transform(R_ab: ArrayLike, t_ab: ArrayLike) -> FloatArray:
    """The paper's force-torque twist matrix (Eq. 2): ``h_a = X h_b`` for ``h = (f, tau)``.

    ``X = [[R_ab, 0], [[t_ab]x R_ab, R_ab]]``: the force rotates, and the torque about *a*'s origin picks up
    the moment of the force applied at *b*'s origin.
    """
    R = np.asarray(R_ab, dtype=np.float64)
    X = np.zeros((6, 6))
    X[:3, :3] = R
    X[3:, :3] = skew(t_ab) @ R
    X[3:, 3:] = R
    return X


def twist_transform(R_ab: ArrayLike, t_ab: ArrayLike) -> FloatArray:
    """``V_a = Y V_b`` for ``V = (v, w)``: ``Y = [[R_ab, [t_ab]x R_ab], [0, R_ab]]``; ``Y^T X = I`` (power)."""
    R = np.asarray(R_ab, dtype=np.float64)
    Y = np.zeros((6, 6))
    Y[:3, :3] = R
    Y[:3, 3:] = skew(t_ab) @ R
    Y[3:, 3:] = R
    return Y


def adjoint(R_ab: ArrayLike, t_ab: ArrayLike) -> FloatArray:
    """Adjoint ``Ad_T`` of ``T_ab`` in Lynch & Park's ``(w, v)`` twist order: ``V_a = Ad_T V_b``.

    It is the same block matrix as the paper's wrench matrix in ``(f, tau)`` order, so it is built by it.
    """
    return wrench_transform(R_ab, t_ab)


def transform_wrench(h_b: ArrayLike, R_ab: ArrayLike, t_ab: ArrayLike) -> FloatArray:
    """Express a wrench given in frame *b* in frame *a* (torque about *a*'s origin)."""
    return wrench_transform(R_ab, t_ab) @ np.asarray(h_b, dtype=np.float64)


def transform_twist(V_b: ArrayLike, R_ab: ArrayLike, t_ab: ArrayLike) -> FloatArray:
    """Express a twist given in frame *b* in frame *a* (linear part at *a*'s origin)."""
    return twist_transform(R_ab, t_ab) @ np.asarray(V_b, dtype=np.float64)


def transport_twist(v: ArrayLike, w: ArrayLike, from_point: ArrayLike, to_point: ArrayLike) -> FloatArray:
    """Linear velocity at ``to_point`` of a rigid body moving with ``(v at from_point, w)``, same frame."""
    lever = np.asarray(to_point, dtype=np.float64) - np.asarray(from_point, dtype=np.float64)
    return np.asarray(v, dtype=np.float64) + cross3(np.asarray(w, dtype=np.float64), lever)


def integrate_pose(R: ArrayLike, p: ArrayLike, v: ArrayLike, w: ArrayLike, dt: float) -> tuple[FloatArray, FloatArray]:
    """Pose after moving for ``dt`` with world-frame twist ``(v, w)`` of the point ``p`` (exact rotation)."""
    R_next = rotvec_to_matrix(np.asarray(w, dtype=np.float64) * dt) @ np.asarray(R, dtype=np.float64)
    p_next = np.asarray(p, dtype=np.float64) + np.asarray(v, dtype=np.float64) * dt
    return R_next, p_next
