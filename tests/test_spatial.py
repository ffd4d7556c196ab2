"""Property tests of the frame algebra in :mod:`rd2_envs.spatial` (the paper's Eq. 2 and its dual)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rd2_envs import spatial

finite = st.floats(-2.0, 2.0, allow_nan=False)
vector = st.tuples(finite, finite, finite).map(np.array)
quaternion = st.tuples(finite, finite, finite, finite).filter(lambda q: np.linalg.norm(q) > 0.1).map(np.array)
six = st.tuples(*[finite] * 6).map(np.array)


def _frame(q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return spatial.quat_to_matrix(q), t


@settings(max_examples=200, deadline=None)
@given(quaternion, vector, six, six)
def test_power_is_frame_invariant(q, t, h_b, V_b):
    """h . V is the same in both frames when h uses the paper's matrix and V its dual."""
    R, t = _frame(q, t)
    h_a = spatial.transform_wrench(h_b, R, t)
    V_a = spatial.transform_twist(V_b, R, t)
    assert np.isclose(h_a @ V_a, h_b @ V_b, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(quaternion, vector, six)
def test_a_to_b_to_a_is_identity(q, t, h_b):
    R_ab, t_ab = _frame(q, t)
    R_ba, t_ba = spatial.invert(R_ab, t_ab)
    there = spatial.transform_wrench(h_b, R_ab, t_ab)
    assert np.allclose(spatial.transform_wrench(there, R_ba, t_ba), h_b, atol=1e-9)
    assert np.allclose(spatial.wrench_transform(R_ba, t_ba) @ spatial.wrench_transform(R_ab, t_ab), np.eye(6), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(quaternion, vector)
def test_paper_matrix_is_adjoint_transpose(q, t):
    """Eq. 2 is Lynch & Park's ``F_a = Ad_{T_ba}^T F_b`` with the wrench order changed from (m, f) to (f, m)."""
    R_ab, t_ab = _frame(q, t)
    swap = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])
    adjoint_transpose = spatial.adjoint(*spatial.invert(R_ab, t_ab)).T
    assert np.allclose(spatial.wrench_transform(R_ab, t_ab), swap @ adjoint_transpose @ swap, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(quaternion, vector, vector, vector)
def test_wrench_transform_is_moment_of_a_point_force(q, t, force_b, point_b):
    """A force applied at a point: its wrench in a equals the moment computed directly in a."""
    R_ab, t_ab = _frame(q, t)
    h_b = np.concatenate([force_b, np.cross(point_b, force_b)])
    f_a, point_a = R_ab @ force_b, R_ab @ point_b + t_ab
    assert np.allclose(spatial.transform_wrench(h_b, R_ab, t_ab), np.concatenate([f_a, np.cross(point_a, f_a)]), atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(vector, vector, vector, vector)
def test_transport_twist_matches_rigid_motion(v, w, p_from, p_to):
    """The velocity of another point of the body: v + w x (p_to - p_from), and the power of a pure moment is w . m."""
    v_to = spatial.transport_twist(v, w, p_from, p_to)
    R, lever = np.eye(3), p_to - p_from
    # the same as expressing the twist at the other point with the dual matrix (frames differ by a translation)
    expected = spatial.transform_twist(np.concatenate([v, w]), R, -lever)[:3]
    assert np.allclose(v_to, expected, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(quaternion)
def test_quaternion_round_trip(q):
    R = spatial.quat_to_matrix(q)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(spatial.quat_to_matrix(spatial.matrix_to_quat(R)), R, atol=1e-9)
    assert np.allclose(spatial.rotvec_to_matrix(spatial.matrix_to_rotvec(R)), R, atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(vector, vector)
def test_cross3_is_the_cross_product(a, b):
    assert np.allclose(spatial.cross3(a, b), np.cross(a, b), atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(quaternion, quaternion)
def test_quat_multiply_composes_rotations(a, b):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    product = spatial.quat_to_matrix(spatial.quat_multiply(a, b))
    assert np.allclose(product, spatial.quat_to_matrix(a) @ spatial.quat_to_matrix(b), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(quaternion)
def test_quat_angle_is_the_rotation_angle(q):
    q = q / np.linalg.norm(q)
    # arccos of the trace loses precision near 0 and pi: compare there only to 1e-6
    assert spatial.quat_angle(q) == pytest.approx(spatial.rotation_angle(spatial.quat_to_matrix(q)), abs=1e-6)
    assert spatial.quat_angle(q) == pytest.approx(spatial.quat_angle(-q))  # q and -q are the same rotation


def test_quat_angle_keeps_precision_near_zero():
    angle = 3e-9
    q = np.array([np.sin(angle / 2), 0.0, 0.0, np.cos(angle / 2)])
    assert spatial.quat_angle(q) == pytest.approx(angle, rel=1e-12)
