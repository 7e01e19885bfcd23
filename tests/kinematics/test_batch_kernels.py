"""The batch-last kernels against the batch-first Lie group functions, and the model cache."""

from __future__ import annotations

import gc
import weakref

import numpy as np

import poecal
from poecal.kinematics import batch
from poecal.kinematics.cache import per_model
from poecal.kinematics.data import chain_state
from poecal.lie import se3
from poecal.lie.vectors import cross, perpendicular_basis


def _blocks(T: np.ndarray) -> np.ndarray:
    """Poses ``(N, 4, 4)`` as affine blocks ``(3, 4, N)``."""
    return np.ascontiguousarray(np.moveaxis(T[:, :3, :], 0, -1))


def test_adjoint_columns_equal_se3_adjoint_with_leading_axes():
    rng = np.random.default_rng(0)
    T = se3.exp(rng.normal(size=(2, 5, 6)))  # 2 leading sets of 5 poses
    G = rng.normal(size=(2, 6, 3))
    P = np.stack([_blocks(T[k]) for k in range(2)])  # (2, 3, 4, 5)
    got = batch.adjoint_columns(P, G)  # (6, 2, 3, 5)
    ref = se3.adjoint(T) @ G[:, None]  # (2, 5, 6, 3)
    np.testing.assert_allclose(np.moveaxis(got, (0, 1, 2, 3), (2, 0, 3, 1)), ref, atol=1e-13)


def test_compose_chain_and_poses_round_trip():
    model = poecal.robots.load("panda")
    q = poecal.random_configurations(model, 9, np.random.default_rng(1))
    st = chain_state(model, q)
    np.testing.assert_allclose(st.poses(), poecal.forward_kinematics(model, q, frame="world"),
                               atol=1e-14)
    links = poecal.kinematics.link_poses(model, q)
    for k in range(1, model.n_joints + 1):
        np.testing.assert_allclose(st.poses(k), model.base @ links[:, k - 1], atol=1e-14)
    A, B = _blocks(st.poses(2)), _blocks(st.poses(3))
    np.testing.assert_allclose(batch.as_poses(batch.compose(A, B)),
                               st.poses(2) @ st.poses(3), atol=1e-13)


def test_cross_matches_numpy_for_vectors_and_batch_last_blocks():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=0, atol=1e-15)
    A, B = rng.normal(size=(3, 4, 7)), rng.normal(size=(3, 1, 7))
    np.testing.assert_allclose(cross(A, B), np.moveaxis(np.cross(A, B, axis=0), -1, -1),
                               atol=1e-15)


def test_perpendicular_basis_is_orthonormal_and_right_handed():
    for w in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 2.0, 3.0]) / np.sqrt(14)):
        a, b = perpendicular_basis(w)
        M = np.column_stack([a, b, w])
        np.testing.assert_allclose(M.T @ M, np.eye(3), atol=1e-15)
        assert np.linalg.det(M) > 0


def test_per_model_cache_computes_once_and_lets_the_model_go():
    calls = []

    @per_model
    def f(model, x):
        calls.append(x)
        return model.n_joints + x

    m = poecal.robots.load("ur5")
    assert f(m, 1) == 7 and f(m, 1) == 7 and f(m, 2) == 8
    assert calls == [1, 2]
    ref = weakref.ref(m)
    del m
    gc.collect()
    assert ref() is None  # the cache does not keep the model alive
