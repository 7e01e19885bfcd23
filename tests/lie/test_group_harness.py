"""One identity suite for SO(3) and SE(3), jaxlie/Sophus style.

Every identity runs over group x batch shape x sampler.  Oracles that we did not
write (``scipy.linalg.expm``, ``scipy.integrate.quad_vec``, ``numpy.linalg.inv``,
finite differences of ``expm``) stand in for the math; ``modern_robotics`` shows
the two failures that STYLE.md asks us to pin.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad_vec
from scipy.spatial.transform import Rotation

from poecal.lie import se3, so3

BATCH_SHAPES = [(), (1,), (3, 1, 2, 1)]

# name -> rotation angle, or None for a uniformly distributed rotation.
SAMPLERS: dict[str, float | None] = {
    "uniform": None,
    "identity": 0.0,
    "near_identity_1e-5": 1e-5,
    "near_identity_1e-7": 1e-7,
    "near_identity_1e-9": 1e-9,
    "near_identity_1e-12": 1e-12,
    "near_pi_1e-5": np.pi - 1e-5,
    "near_pi_1e-7": np.pi - 1e-7,
    "near_pi_1e-9": np.pi - 1e-9,
    "pi": np.pi,
}
# Exactly pi: log's sign is ambiguous (w and -w give the same rotation).
UNAMBIGUOUS = [s for s in SAMPLERS if s != "pi"]


def _so3_adjoint(R: np.ndarray) -> np.ndarray:
    return R  # Ad_R w = R w for SO(3)


def _so3_inverse(R: np.ndarray) -> np.ndarray:
    return np.swapaxes(R, -1, -2)


@dataclass(frozen=True)
class Group:
    name: str
    dof: int
    mat: int
    exp: Callable
    log: Callable
    hat: Callable
    vee: Callable
    adjoint: Callable
    inverse: Callable
    left_jacobian: Callable
    left_jacobian_inverse: Callable

    def ref_adjoint(self, X: np.ndarray) -> np.ndarray:
        """Adjoint of a single element built from blocks, independent of poecal."""
        if self.dof == 3:
            return X
        R, p = X[:3, :3], X[:3, 3]
        P = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
        return np.block([[R, np.zeros((3, 3))], [P @ R, R]])


SO3 = Group("SO3", 3, 3, so3.exp, so3.log, so3.hat, so3.vee, _so3_adjoint, _so3_inverse,
            so3.left_jacobian, so3.left_jacobian_inverse)
SE3 = Group("SE3", 6, 4, se3.exp, se3.log, se3.hat, se3.vee, se3.adjoint, se3.inverse,
            se3.left_jacobian, se3.left_jacobian_inverse)
GROUPS = [SO3, SE3]


def tangent(group: Group, shape: tuple[int, ...], sampler: str, seed: int = 0) -> np.ndarray:
    """Tangent vectors ``(..., dof)`` whose rotation part has the sampler's angle."""
    rng = np.random.default_rng(seed)
    n = int(np.prod(shape, dtype=int))
    angle = SAMPLERS[sampler]
    if angle is None:
        w = Rotation.random(n, random_state=rng).as_rotvec()
    else:
        axis = rng.normal(size=(n, 3))
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        w = angle * axis
    if group.dof == 6:
        w = np.concatenate([w, rng.uniform(-1.0, 1.0, (n, 3))], axis=-1)
    return w.reshape(shape + (group.dof,))


def element(group: Group, shape, sampler, seed=0) -> np.ndarray:
    return group.exp(tangent(group, shape, sampler, seed))


def flat(a: np.ndarray, core: int) -> np.ndarray:
    return a.reshape((-1,) + a.shape[a.ndim - core:])


def fro(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.sum(a * a, axis=(-2, -1)))


params = pytest.mark.parametrize
group_param = params("group", GROUPS, ids=lambda g: g.name)
shape_param = params("shape", BATCH_SHAPES, ids=str)


# -- exp / log ---------------------------------------------------------------------------
@group_param
@shape_param
@params("sampler", list(SAMPLERS))
def test_exp_log_roundtrip_on_group(group, shape, sampler):
    X = element(group, shape, sampler)
    assert X.shape == shape + (group.mat, group.mat)
    back = group.exp(group.log(X))
    assert back.shape == X.shape
    assert np.all(fro(back - X) < 1e-12)


@group_param
@shape_param
@params("sampler", UNAMBIGUOUS)
def test_log_exp_roundtrip_on_algebra(group, shape, sampler):
    # Near pi the math gives ~1e-15 here (atan2 angle, axis from the symmetric part);
    # the brief's allowance is 1e-9, we hold the same 1e-12 as elsewhere.
    x = tangent(group, shape, sampler)
    got = group.log(group.exp(x))
    assert got.shape == x.shape
    np.testing.assert_allclose(got, x, rtol=0, atol=1e-12)


@group_param
@shape_param
@params("sampler", list(SAMPLERS))
def test_exp_matches_scipy_expm(group, shape, sampler):
    x = tangent(group, shape, sampler)
    ref = scipy.linalg.expm(flat(group.hat(x), 2)).reshape(shape + (group.mat,) * 2)
    np.testing.assert_allclose(group.exp(x), ref, rtol=0, atol=1e-12)


@group_param
@params("sampler", ["uniform", "near_identity_1e-7", "near_pi_1e-7"])
def test_batched_equals_looped(group, sampler):
    shape = (3, 1, 2, 1)
    x = tangent(group, shape, sampler)
    X = group.exp(x)
    fx, fX = flat(x, 1), flat(X, 2)
    for fn, arg, out in [(group.exp, fx, X), (group.log, fX, group.log(X)),
                         (group.adjoint, fX, group.adjoint(X)),
                         (group.left_jacobian, fx, group.left_jacobian(x))]:
        looped = np.stack([fn(a) for a in arg])
        # the same formulas, but numpy's SIMD loops may treat a batch and a single element
        # (contiguous vs strided operands) differently in the last bit: a few ulps, not ==
        np.testing.assert_allclose(flat(out, looped.ndim - 1), looped, rtol=1e-14, atol=1e-15)


# -- hat / vee ---------------------------------------------------------------------------
@group_param
@shape_param
def test_hat_vee_inverse(group, shape):
    x = tangent(group, shape, "uniform")
    np.testing.assert_array_equal(group.vee(group.hat(x)), x)
    rng = np.random.default_rng(5)
    A = rng.normal(size=shape + (3, 3))
    W = A - np.swapaxes(A, -1, -2)  # a generic skew matrix not built by hat
    if group.dof == 3:
        X = W
    else:
        X = np.zeros(shape + (4, 4))
        X[..., :3, :3] = W
        X[..., :3, 3] = rng.normal(size=shape + (3,))
    np.testing.assert_allclose(group.hat(group.vee(X)), X, rtol=0, atol=1e-15)


def test_twist_order_is_omega_then_v():
    T = se3.exp([0.0, 0.0, 0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=0)
    np.testing.assert_allclose(T[:3, 3], [1.0, 2.0, 3.0], atol=0)
    T = se3.exp([0.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


# -- adjoint -----------------------------------------------------------------------------
@group_param
@shape_param
@params("sampler", ["uniform", "near_identity_1e-9", "near_pi_1e-9", "pi"])
def test_adjoint_is_a_homomorphism(group, shape, sampler):
    X = element(group, shape, sampler, seed=1)
    Y = element(group, shape, "uniform", seed=2)
    np.testing.assert_allclose(group.adjoint(X) @ group.adjoint(Y), group.adjoint(X @ Y),
                               rtol=0, atol=1e-12)


@group_param
@shape_param
@params("sampler", ["uniform", "near_identity_1e-9", "near_pi_1e-9", "pi"])
def test_adjoint_of_inverse(group, shape, sampler):
    X = element(group, shape, sampler, seed=3)
    np.testing.assert_allclose(np.linalg.inv(X), group.inverse(X), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.inv(group.adjoint(X)), group.adjoint(group.inverse(X)),
                               rtol=0, atol=1e-12)


@group_param
@shape_param
@params("sampler", ["uniform", "near_identity_1e-9", "near_pi_1e-9", "pi"])
def test_adjoint_definition(group, shape, sampler):
    """``hat(Ad_X xi) = X hat(xi) X^-1`` (eq 7), with X^-1 from numpy.linalg.inv."""
    X = element(group, shape, sampler, seed=4)
    xi = tangent(group, shape, "uniform", seed=5)
    lhs = group.hat(np.einsum("...ij,...j->...i", group.adjoint(X), xi))
    rhs = X @ group.hat(xi) @ np.linalg.inv(X)
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12)
    # ... and the blocks of eq 8, written out independently.
    ref = np.stack([group.ref_adjoint(a) for a in flat(X, 2)])
    np.testing.assert_allclose(flat(group.adjoint(X), 2), ref, rtol=0, atol=1e-15)


# -- left Jacobian -----------------------------------------------------------------------
def _ref_adjoint_expm(group: Group, x: np.ndarray, s: float) -> np.ndarray:
    """``Ad_{expm(s hat(x))}`` for a stack ``x`` ``(k, dof)`` -> ``(k, dof, dof)``."""
    return np.stack([group.ref_adjoint(X) for X in scipy.linalg.expm(s * group.hat(x))])


JAC_SAMPLERS = ["uniform", "identity", "near_identity_1e-5", "near_identity_1e-12",
                "near_pi_1e-5", "near_pi_1e-9", "pi"]


@group_param
@shape_param
@params("sampler", JAC_SAMPLERS)
def test_left_jacobian_is_integral_of_adjoint(group, shape, sampler):
    """``J_l(xi) = int_0^1 Ad_{exp(s xi)} ds`` (eq 13, 22-23) by adaptive quadrature."""
    x = tangent(group, shape, sampler)
    J = group.left_jacobian(x)
    assert J.shape == shape + (group.dof, group.dof)
    # One vector-valued quadrature over the whole batch (max-norm error control).
    ref, err = quad_vec(lambda s: _ref_adjoint_expm(group, flat(x, 1), s), 0.0, 1.0,
                        epsabs=1e-14, epsrel=1e-14, norm="max")
    assert err < 1e-12
    np.testing.assert_allclose(flat(J, 2), ref, rtol=0, atol=1e-12)


@group_param
@shape_param
@params("sampler", JAC_SAMPLERS)
def test_left_jacobian_is_derivative_of_exp(group, shape, sampler):
    """``d(exp(xi)) exp(-xi) = hat(J_l(xi) dxi)`` by central differences of expm."""
    x = tangent(group, shape, sampler)
    J = group.left_jacobian(x)
    h = 1e-5
    for xk, Jk in zip(flat(x, 1), flat(J, 2)):
        E_inv = scipy.linalg.expm(-group.hat(xk))
        cols = []
        for k in range(group.dof):
            e = h * np.eye(group.dof)[k]
            D = (scipy.linalg.expm(group.hat(xk + e)) - scipy.linalg.expm(group.hat(xk - e)))
            D = D / (2 * h) @ E_inv
            cols.append(group.vee(D))
        np.testing.assert_allclose(Jk, np.stack(cols, axis=-1), rtol=0, atol=1e-8)


@group_param
@shape_param
@params("sampler", JAC_SAMPLERS)
def test_left_jacobian_inverse(group, shape, sampler):
    x = tangent(group, shape, sampler)
    J, Jinv = group.left_jacobian(x), group.left_jacobian_inverse(x)
    eye = np.eye(group.dof)
    np.testing.assert_allclose(Jinv @ J, np.broadcast_to(eye, J.shape), rtol=0, atol=1e-12)
    np.testing.assert_allclose(Jinv, np.linalg.inv(J), rtol=0, atol=1e-12)


def test_so3_left_jacobian_is_the_translation_map_of_exp():
    """Lemma 1: the translation of ``exp((w, v))`` is ``A v`` with ``A = J_l(w)`` (eq 4)."""
    x = tangent(SE3, (3, 1, 2, 1), "uniform")
    T = se3.exp(x)
    np.testing.assert_allclose(
        T[..., :3, 3], np.einsum("...ij,...j->...i", so3.left_jacobian(x[..., :3]), x[..., 3:]),
        rtol=0, atol=1e-15)


# -- the two Modern Robotics failures from STYLE.md ---------------------------------------
def test_tiny_rotation_survives_exp_then_log():
    mr = importlib.import_module("modern_robotics")  # a declared test dependency: fail if missing
    w = np.array([1e-7, 0.0, 0.0])
    # Modern Robotics' 1e-6 cutoff sends it to zero ...
    R_mr = mr.MatrixExp3(mr.VecToso3(w))
    np.testing.assert_array_equal(mr.so3ToVec(mr.MatrixLog3(R_mr)), 0.0)
    # ... poecal keeps it to full relative precision.
    np.testing.assert_allclose(so3.log(so3.exp(w)), w, rtol=1e-12, atol=0)
    xi = np.array([1e-7, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(se3.log(se3.exp(xi)), xi, rtol=0, atol=1e-20)


def test_log_near_pi_is_accurate():
    mr = importlib.import_module("modern_robotics")  # a declared test dependency: fail if missing
    w = np.array([0.0, 0.0, np.pi - 1e-7])
    R = so3.exp(w)
    # Modern Robotics' arccos log is 0.037 rad off here ...
    err_mr = np.abs(mr.so3ToVec(mr.MatrixLog3(R)) - w).max()
    assert err_mr > 0.03
    # ... poecal's atan2 log is exact to rounding.
    np.testing.assert_allclose(so3.log(R), w, rtol=0, atol=1e-14)
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    for eps in (1e-5, 1e-7, 1e-9):
        w = (np.pi - eps) * axis
        np.testing.assert_allclose(so3.log(so3.exp(w)), w, rtol=0, atol=1e-14)


@group_param
@params("sampler", ["identity", "near_identity_1e-12", "pi"])
def test_no_floating_point_warnings_at_the_branch_ends(group, sampler):
    """0/0 in a discarded closed-form branch used to warn (the Q-block coefficients and
    left_jacobian_inverse_w2 at 0)."""
    x = tangent(group, (2,), sampler)
    with np.errstate(all="raise"):
        X = group.exp(x)
        group.log(X)
        group.left_jacobian(x)
        group.left_jacobian_inverse(x)


@group_param
def test_no_floating_point_warnings_in_a_batch_mixing_the_branch_ends(group):
    """A batch with an identity beside a half turn: the near-pi branch of log, computed
    for the whole batch, divided 0/0 on the identity row."""
    x = np.concatenate([tangent(group, (1,), "identity"), tangent(group, (1,), "pi"),
                        tangent(group, (2,), "uniform")])
    with np.errstate(all="raise"):
        X = group.exp(x)
        np.testing.assert_allclose(group.exp(group.log(X)), X, rtol=0, atol=1e-12)
        group.left_jacobian(x)
        group.left_jacobian_inverse(x)
