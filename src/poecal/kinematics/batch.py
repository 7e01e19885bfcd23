"""Batch-last kernels of the POE chain: the arithmetic that FK, Jacobians and residuals share.

``np.matmul`` on ``(N, 4, 4)`` stacks is slow for tiny matrices, so the hot paths
work *batch-last*: the configurations are the last axis and every entry of a
small matrix is a contiguous ``(N,)`` row.  Shapes used throughout:

* affine block: the ``3 x 4`` part ``[R | p]`` of ``N`` poses, ``(..., 3, 4, N)``
  (the implied last row is ``[0, 0, 0, 1]``);
* joint variables ``t = q + offsets``: ``(n, N)``;
* twist columns: ``(6, ..., g, N)``, components ``(omega, v)`` first;
* points and vectors: ``(3, ..., N)``.

Each joint's exponential is one small matrix product of cached per-joint constants
with ``[theta, sin theta, 1 - cos theta, theta - sin theta, 1]``
(:func:`exp_constants`), a product of two poses is one ``einsum`` plus a
translation add (:func:`compose`), and configurations are processed in blocks of
:data:`BLOCK` so the working set stays in cache
(:func:`poecal.kinematics.joints.configuration_blocks`).
Within the package these are public; they are not part of poecal's API.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poecal.kinematics.cache import per_model
from poecal.kinematics.model import RobotModel
from poecal.lie import se3
from poecal.lie.vectors import cross

__all__ = [
    "BLOCK",
    "screw_powers",
    "exp_constants",
    "exponentials",
    "compose",
    "chain",
    "times_home",
    "block_width",
    "write_poses",
    "as_poses",
    "adjoint_columns",
]

BLOCK = 4096  # configurations per block; 2k-8k perform about the same on a 2-core Xeon


def screw_powers(screws: ArrayLike) -> np.ndarray:
    """``[X, X^2, X^3]`` for each screw's 4x4 ``X = hat(S)``, shape ``(n, 3, 4, 4)``.

    For ``|omega| = 1`` (revolute, helical), ``exp(X t) = I + t X + (1 - cos t) X^2
    + (t - sin t) X^3``; for ``omega = 0`` (prismatic) ``exp(X t) = I + t X``.  Both
    equal Lemma 1 and turn each joint's exponential into one small matrix product.
    """
    X = se3.hat(np.asarray(screws, dtype=float))
    X2 = X @ X
    return np.stack([X, X2, X2 @ X], axis=1)


@per_model
def exp_constants(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint constants of the exponentials (read-only, cached per model).

    Returns ``K`` of shape ``(n, 12, 5)`` and rates ``r`` of shape ``(n,)`` such that
    the affine ``3 x 4`` part of ``exp([S_i] t)``, flattened row-major, is
    ``K[i] @ [theta, sin theta, 1 - cos theta, theta - sin theta, 1]`` with
    ``theta = r_i t``.  With ``r = |omega|`` and ``X = hat(S) / r`` the axis is
    exactly unit, so ``exp(X theta) = I + theta X + (1 - cos theta) X^2 +
    (theta - sin theta) X^3`` holds even for the near-unit axes the model accepts;
    the rotation block uses ``X^3 = -X`` there, i.e. ``I + sin theta [w] +
    (1 - cos theta) [w]^2`` (eq 3).  Prismatic: ``exp(X t) = I + t X``.
    """
    n = model.n_joints
    K = np.zeros((n, 3, 4, 5))
    K[:, [0, 1, 2], [0, 1, 2], 4] = 1.0  # the identity
    r = np.ones(n)
    for i, (joint, S) in enumerate(zip(model.joints, model.screws)):
        if joint.type == "prismatic":
            K[i, :, 3, 0] = S[3:]
            continue
        r[i] = np.linalg.norm(S[:3])
        X, X2, X3 = screw_powers(S[None] / r[i])[0]
        K[i, :, :3, 1] = X[:3, :3]
        K[i, :, :3, 2] = X2[:3, :3]
        K[i, :, 3, 0] = X[:3, 3]
        K[i, :, 3, 2] = X2[:3, 3]
        K[i, :, 3, 3] = X3[:3, 3]
    K = K.reshape(n, 12, 5)
    K.setflags(write=False)
    r.setflags(write=False)
    return K, r


def exponentials(model: RobotModel, t: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Affine blocks of ``exp([S_i] t_i)`` (Lemma 1): ``t`` ``(n, N)`` -> ``(n, 3, 4, N)``
    (into ``out`` if given)."""
    K, r = exp_constants(model)
    n, N = t.shape
    C = np.empty((n, 5, N))
    theta = np.multiply(t, r[:, None], out=C[:, 0])
    # Half-angle tangent u = tan(theta/2): sin = 2u/(1+u^2), 1 - cos = u sin.  Exact to
    # ~2 ulp for every theta (u stays finite at theta = pi), 1 - cos keeps its relative
    # precision near 0, and numpy's float64 tan is SIMD while sin and cos are ~10x slower.
    u = np.tan(0.5 * theta)
    d = np.multiply(u, u)
    d += 1.0
    np.divide(2.0 * u, d, out=C[:, 1])
    np.multiply(u, C[:, 1], out=C[:, 2])
    np.subtract(theta, C[:, 1], out=C[:, 3])
    C[:, 4] = 1.0
    if out is None:
        return np.matmul(K, C).reshape(n, 3, 4, N)
    np.matmul(K, C, out=out.reshape(n, 12, N))
    return out


def compose(A: np.ndarray, B: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``A B`` for affine blocks ``(3, 4, N)``."""
    out = np.einsum("ikn,kjn->ijn", A[:, :3], B, out=out)  # ~2x faster than broadcasting
    out[:, 3] += A[:, 3]
    return out


def times_home(T: np.ndarray, home: np.ndarray) -> np.ndarray:
    """``T M`` for an affine block ``T`` ``(3, 4, N)`` and a constant pose ``M`` ``(4, 4)``.

    Row by row, ``(T M)[i] = M^T T[i]``: one BLAS product; ``M``'s last row
    ``[0, 0, 0, 1]`` carries ``T``'s translation.
    """
    return np.matmul(home.T, T)


def chain(E: np.ndarray, home: np.ndarray, *, start: np.ndarray | None = None,
          prefixes: np.ndarray | None = None) -> np.ndarray:
    """The product ``start E_1 ... E_n M`` (eq 10) as an affine block ``(3, 4, N)``.

    Parameters
    ----------
    E : ndarray, shape (n, 3, 4, N)
        The joint exponentials (:func:`exponentials`).
    home : ndarray, shape (4, 4)
        ``M``.
    start : ndarray, shape (3, 4, N), optional
        A pose block applied first (the model's ``base`` for world-frame chains).
    prefixes : ndarray, shape (n, 3, 4, N), optional
        Receives the partial products ``start E_1 ... E_i`` in ``prefixes[i - 1]``.
    """
    n = E.shape[0]
    T = E[0] if start is None else compose(start, E[0])
    if prefixes is not None:
        prefixes[0] = T
    for i in range(1, n):
        T = compose(T, E[i], out=None if prefixes is None else prefixes[i])
    return times_home(T, home)


def block_width(m: int) -> int:
    """Columns of the scratch buffers for ``m`` configurations."""
    return min(m, BLOCK)


def write_poses(out: np.ndarray, A: np.ndarray) -> None:
    """Write affine blocks ``A`` ``(..., 3, 4, N)`` into poses ``out`` ``(N, ..., 4, 4)``."""
    out[..., :3, :] = A.transpose(-1, *range(A.ndim - 1))  # np.moveaxis, cheaper
    out[..., 3, :] = (0.0, 0.0, 0.0, 1.0)


def as_poses(A: np.ndarray) -> np.ndarray:
    """Affine blocks ``(..., 3, 4, N)`` as new poses ``(N, ..., 4, 4)``."""
    out = np.empty((A.shape[-1],) + A.shape[:-3] + (4, 4))
    write_poses(out, A)
    return out


def adjoint_columns(P: np.ndarray, G: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``Ad_P G`` (eq 8) for pose blocks ``P`` and constant twists ``G``, batch-last.

    Parameters
    ----------
    P : ndarray, shape (..., 3, 4, N)
        Affine blocks ``[R | p]``.
    G : ndarray, shape (..., 6, g)
        Twists ``(omega, v)`` as columns, one set per leading index of ``P``.
    out : ndarray, shape (6, ..., g, N), optional

    Returns
    -------
    ndarray, shape (6, ..., g, N)
        ``(R w, R v + p x R w)`` per column and configuration.
    """
    g, N = G.shape[-1], P.shape[-1]
    lead = P.shape[:-3]
    WV = np.concatenate([G[..., :3, :], G[..., 3:, :]], axis=-1)  # (..., 3, 2g): [w | v]
    # row i of R against every w and v at once: (..., 1, 2g, 3) @ (..., 3, 3, N)
    RwRv = np.matmul(np.swapaxes(WV, -1, -2)[..., None, :, :], P[..., :, :3, :])
    if out is None:
        out = np.empty((6,) + lead + (g, N))
    Rw = np.moveaxis(RwRv[..., :g, :], -3, 0)  # (3, ..., g, N)
    out[:3] = Rw
    v = out[3:]
    v[...] = np.moveaxis(RwRv[..., g:, :], -3, 0)
    v += cross(np.moveaxis(P[..., :, 3, :], -2, 0)[..., None, :], Rw)  # p (3, ..., 1, N)
    return out
