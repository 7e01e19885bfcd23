"""Forward kinematics of the POE chain (eq 10-11), batched over configurations.

``q`` has shape ``(..., n)``; results have the same leading dimensions.  The only
Python loops are over joints and over blocks of configurations.

Speed.  ``np.matmul`` on ``(N, 4, 4)`` stacks is slow for tiny matrices, so the
batched paths work batch-last: a block of ``N`` configurations is held as the
affine ``3 x 4`` part of each pose, shape ``(3, 4, N)``, every entry a contiguous
``(N,)`` vector.  Each joint's exponential is one small matrix product of cached
per-joint constants with ``[theta, sin theta, 1 - cos theta, theta - sin theta, 1]``
(see :func:`_exp_constants`), a product of two poses is one ``einsum`` over the
block plus a translation add, and the ``(..., 4, 4)`` layout is written once per
block.  Blocks of ``_BLOCK`` configurations keep the working set in cache.
"""

from __future__ import annotations

import weakref
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = [
    "joint_exponentials",
    "screw_powers",
    "forward_kinematics",
    "forward_kinematics_body",
    "link_poses",
    "marker_positions",
    "check_joints",
]

Frame = Literal["base", "world"]


def check_joints(model: RobotModel, q: ArrayLike, what: str = "q") -> np.ndarray:
    """``q`` as a float array of shape ``(..., n)``, or a :class:`DataError`."""
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise DataError("joint values must be numbers", where=what) from None
    if q.ndim == 0 or q.shape[-1] != model.n_joints:
        raise DataError(
            f"expected {model.n_joints} joint values per configuration "
            f"({', '.join(model.joint_names)}), got shape {q.shape}",
            where=what,
        )
    return q


def screw_powers(screws: ArrayLike) -> np.ndarray:
    """``[X, X^2, X^3]`` for each screw's 4x4 ``X = hat(S)``, shape ``(n, 3, 4, 4)``.

    For ``|omega| = 1`` (revolute, helical), ``exp(X t) = I + t X + (1 - cos t) X^2
    + (t - sin t) X^3``; for ``omega = 0`` (prismatic) ``exp(X t) = I + t X``.  Both
    equal Lemma 1 and turn each joint's exponential into one small matrix product.
    """
    X = se3.hat(np.asarray(screws, dtype=float))
    X2 = X @ X
    return np.stack([X, X2, X2 @ X], axis=1)


_BLOCK = 4096  # configurations per block; 2k-8k perform about the same on a 2-core Xeon
_CONSTANTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _exp_constants(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint constants of the exponentials, cached per (immutable) model.

    Returns ``K`` of shape ``(n, 12, 5)`` and rates ``r`` of shape ``(n,)`` such that
    the affine ``3 x 4`` part of ``exp([S_i] t)``, flattened row-major, is
    ``K[i] @ [theta, sin theta, 1 - cos theta, theta - sin theta, 1]`` with
    ``theta = r_i t``.  With ``r = |omega|`` and ``X = hat(S) / r`` the axis is
    exactly unit, so ``exp(X theta) = I + theta X + (1 - cos theta) X^2 +
    (theta - sin theta) X^3`` holds even for the near-unit axes the model accepts;
    the rotation block uses ``X^3 = -X`` there, i.e. ``I + sin theta [w] +
    (1 - cos theta) [w]^2`` (eq 3).  Prismatic: ``exp(X t) = I + t X``.
    """
    cached = _CONSTANTS.get(model)
    if cached is not None:
        return cached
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
    _CONSTANTS[model] = (K, r)
    return K, r


def _exp_blocks(model: RobotModel, t: np.ndarray) -> np.ndarray:
    """Affine parts of ``exp([S_i] t_i)`` batch-last: ``t`` ``(n, N)`` -> ``(n, 3, 4, N)``."""
    K, r = _exp_constants(model)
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
    return np.matmul(K, C).reshape(n, 3, 4, N)


def _compose(A: np.ndarray, B: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``A B`` for affine blocks ``(3, 4, N)`` (the implied last rows are ``[0, 0, 0, 1]``)."""
    out = np.einsum("ikn,kjn->ijn", A[:, :3], B, out=out)  # ~2x faster than broadcasting
    out[:, 3] += A[:, 3]
    return out


def _block_width(m: int) -> int:
    """Columns of the scratch buffers for ``m`` configurations."""
    return min(m, _BLOCK)


def _blocks(model: RobotModel, q: np.ndarray):
    """Yield ``(slice, t)`` with ``t = (q + offsets)`` of one block, batch-last ``(n, N)``."""
    for start in range(0, q.shape[0], _BLOCK):
        sl = slice(start, start + _BLOCK)
        yield sl, np.ascontiguousarray((q[sl] + model.offsets).T)


def _to_poses(out: np.ndarray, A: np.ndarray) -> None:
    """Write affine blocks ``(..., 3, 4, N)`` into poses ``out`` ``(N, ..., 4, 4)``."""
    out[..., :3, :] = A.transpose(-1, *range(A.ndim - 1))  # np.moveaxis, cheaper
    out[..., 3, :] = (0.0, 0.0, 0.0, 1.0)


def joint_exponentials(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """``exp([S_i](q_i + o_i))`` for every joint, shape ``(..., n, 4, 4)``.

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (..., n)
        Joint readings (rad; m for prismatic joints).

    Returns
    -------
    ndarray, shape (..., n, 4, 4)
        Equal to ``se3.exp(model.screws * (q + model.offsets)[..., None])``.
    """
    q = check_joints(model, q)
    qf = q.reshape(-1, model.n_joints)
    E = np.empty(qf.shape + (4, 4))
    for sl, t in _blocks(model, qf):
        _to_poses(E[sl], _exp_blocks(model, t))
    return E.reshape(q.shape + (4, 4))


def _chain_blocks(model: RobotModel, t: np.ndarray, prefixes: np.ndarray | None = None
                  ) -> np.ndarray:
    """``E_1 ... E_n M`` as an affine block ``(3, 4, N)`` from ``t`` ``(n, N)``.

    If given, ``prefixes`` ``(n, 3, 4, >= N)`` receives the partial products
    ``E_1 ... E_i`` (i = 1..n) in ``prefixes[i - 1, ..., :N]``; a buffer reused
    across blocks keeps the working set in cache.
    """
    E = _exp_blocks(model, t)
    T = E[0]
    if prefixes is not None:
        P = prefixes[..., : t.shape[1]]
        P[0] = T
    for i in range(1, model.n_joints):
        T = _compose(T, E[i], out=None if prefixes is None else P[i])
    # T M, row by row: (T M)[i] = M^T T[i]; M's last row [0, 0, 0, 1] carries T's translation.
    return np.matmul(model.home.T, T)


def _prefixes(E: np.ndarray) -> list[np.ndarray]:
    """``[E_1, E_1 E_2, ..., E_1 ... E_n]`` from ``E`` of shape ``(..., n, 4, 4)``."""
    out = [E[..., 0, :, :]]
    for i in range(1, E.shape[-3]):
        out.append(out[-1] @ E[..., i, :, :])
    return out


def link_poses(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """Partial products ``E_1 ... E_i`` for ``i = 1..n``, shape ``(..., n, 4, 4)``."""
    return np.stack(_prefixes(joint_exponentials(model, q)), axis=-3)


def forward_kinematics(model: RobotModel, q: ArrayLike, *, frame: Frame = "base") -> np.ndarray:
    """Tool pose ``f(q) = exp([S_1](q_1+o_1)) ... exp([S_n](q_n+o_n)) M`` (eq 10).

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (..., n)
        Joint readings; the model's offsets are added.
    frame : {"base", "world"}
        ``"base"``: in the robot base frame (eq 10).  ``"world"``: in the
        measurement frame, ``model.base @ f(q)``.

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> from poecal import robots
    >>> m = robots.load("elbow3r")
    >>> forward_kinematics(m, [0.0, 0.0, 0.0]).round(3)[:3, 3]
    array([2., 0., 0.])
    """
    q = check_joints(model, q)
    qf = q.reshape(-1, model.n_joints)
    T = np.empty((qf.shape[0], 4, 4))
    for sl, t in _blocks(model, qf):
        _to_poses(T[sl], _chain_blocks(model, t))
    T = T.reshape(q.shape[:-1] + (4, 4))
    return model.base @ T if frame == "world" else T


def forward_kinematics_body(model: RobotModel, q: ArrayLike, *,
                            frame: Frame = "base") -> np.ndarray:
    """Tool pose from the body form ``M exp([B_1] x_1) ... exp([B_n] x_n)`` (eq 11).

    Equal to :func:`forward_kinematics`; kept as an independent check of eq 11.
    """
    q = check_joints(model, q)
    t = q + model.offsets
    B = model.body_screws
    T = np.broadcast_to(model.home, q.shape[:-1] + (4, 4)).copy()
    for i in range(model.n_joints):
        T = T @ se3.exp(B[i] * t[..., i : i + 1])
    return model.base @ T if frame == "world" else T


def marker_positions(model: RobotModel, q: ArrayLike, markers: ArrayLike | None = None, *,
                     frame: Frame = "base") -> np.ndarray:
    """Positions of tool-frame points ``f(q) @ marker``, shape ``(..., k, 3)``.

    Parameters
    ----------
    markers : array_like, shape (k, 3), optional
        Tool-frame points (m); the model's markers by default.
    """
    T = forward_kinematics(model, q, frame=frame)
    m = model.marker_positions if markers is None else np.asarray(markers, float).reshape(-1, 3)
    return np.einsum("...ij,kj->...ki", T[..., :3, :3], m) + T[..., None, :3, 3]
