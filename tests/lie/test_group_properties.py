"""Hypothesis property tests of the SO(3)/SE(3) group laws (kept small and fast)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from poecal.lie import se3, so3

FAST = settings(max_examples=60, deadline=None)

finite = st.floats(-4.0, 4.0, allow_nan=False, allow_infinity=False)
twist = arrays(np.float64, (6,), elements=finite)
rotvec = arrays(np.float64, (3,), elements=finite)


def _principal(x: np.ndarray) -> bool:
    return float(np.linalg.norm(x[:3])) < np.pi - 1e-3


@FAST
@given(twist, twist, twist)
def test_composition_is_associative(a, b, c):
    A, B, C = se3.exp(a), se3.exp(b), se3.exp(c)
    np.testing.assert_allclose((A @ B) @ C, A @ (B @ C), rtol=0, atol=1e-12)


@FAST
@given(twist)
def test_inverse_composes_to_identity(a):
    A = se3.exp(a)
    np.testing.assert_allclose(A @ se3.inverse(A), np.eye(4), rtol=0, atol=1e-13)
    np.testing.assert_allclose(se3.inverse(A) @ A, np.eye(4), rtol=0, atol=1e-13)
    np.testing.assert_allclose(se3.inverse(A), se3.exp(-a), rtol=0, atol=1e-13)


@FAST
@given(twist, st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
def test_one_parameter_subgroup(a, s, t):
    np.testing.assert_allclose(se3.exp(s * a) @ se3.exp(t * a), se3.exp((s + t) * a),
                               rtol=0, atol=1e-12)


@FAST
@given(twist, twist)
def test_adjoint_homomorphism_and_conjugation(a, b):
    A, B = se3.exp(a), se3.exp(b)
    np.testing.assert_allclose(se3.adjoint(A) @ se3.adjoint(B), se3.adjoint(A @ B),
                               rtol=0, atol=1e-12)
    # exp(Ad_A b) = A exp(b) A^-1
    np.testing.assert_allclose(se3.exp(se3.adjoint(A) @ b), A @ B @ se3.inverse(A),
                               rtol=0, atol=1e-11)


@FAST
@given(twist, twist)
def test_small_adjoint_is_the_lie_bracket(a, b):
    bracket = se3.hat(a) @ se3.hat(b) - se3.hat(b) @ se3.hat(a)
    np.testing.assert_allclose(se3.hat(se3.ad(a) @ b), bracket, rtol=0, atol=1e-12)


@FAST
@given(twist)
def test_se3_log_exp_roundtrip(a):
    got = se3.log(se3.exp(a))
    if _principal(a):
        np.testing.assert_allclose(got, a, rtol=0, atol=1e-11)
    np.testing.assert_allclose(se3.exp(got), se3.exp(a), rtol=0, atol=1e-12)
    assert np.linalg.norm(got[:3]) <= np.pi + 1e-12


@FAST
@given(rotvec)
def test_so3_exp_is_a_rotation_and_log_roundtrips(w):
    R = so3.exp(w)
    np.testing.assert_allclose(R.T @ R, np.eye(3), rtol=0, atol=1e-14)
    assert abs(np.linalg.det(R) - 1.0) < 1e-14
    got = so3.log(R)
    if _principal(w):
        np.testing.assert_allclose(got, w, rtol=0, atol=1e-12)
    np.testing.assert_allclose(so3.exp(got), R, rtol=0, atol=1e-13)


@FAST
@given(rotvec)
def test_so3_left_jacobian_times_inverse(w):
    if np.linalg.norm(w) >= 2 * np.pi - 0.1:  # J_l is singular at 2 pi
        return
    np.testing.assert_allclose(so3.left_jacobian_inverse(w) @ so3.left_jacobian(w), np.eye(3),
                               rtol=0, atol=1e-10)


@FAST
@given(twist, twist)
def test_distance_is_the_translation_gap_and_the_relative_angle(a, b):
    A, B = se3.exp(a), se3.exp(b)
    pos, rot = se3.distance(np.stack([A, B]), np.stack([B, B]))
    np.testing.assert_allclose(pos, [np.linalg.norm(A[:3, 3] - B[:3, 3]), 0.0], atol=1e-12)
    # the angle from the trace, independent of so3.log (good away from 0 and pi)
    c = np.clip((np.trace(A[:3, :3] @ B[:3, :3].T) - 1.0) / 2.0, -1.0, 1.0)
    if abs(c) < 0.99:
        np.testing.assert_allclose(rot[0], np.arccos(c), atol=1e-9)
    assert rot[1] < 1e-12 and pos.shape == rot.shape == (2,)
