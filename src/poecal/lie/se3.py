"""SE(3): poses as batched ``(..., 4, 4)`` arrays, twists as ``(..., 6)`` vectors.

Twists are ordered ``(omega, v)`` -- rotation first -- as in the paper and in
Modern Robotics.  Every function broadcasts over leading dimensions.  Equation
numbers refer to Okamura & Park, "Kinematic Calibration and the Product of
Exponentials Formula".
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poecal.lie import numerics, so3

__all__ = [
    "hat",
    "vee",
    "exp",
    "log",
    "inverse",
    "distance",
    "adjoint",
    "ad",
    "left_jacobian",
    "left_jacobian_inverse",
    "from_rotation_translation",
    "identity",
]


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Identity poses of shape ``shape + (4, 4)``."""
    return np.broadcast_to(np.eye(4), tuple(shape) + (4, 4)).copy()


def from_rotation_translation(R: ArrayLike, p: ArrayLike) -> np.ndarray:
    """Pose from rotations ``(..., 3, 3)`` and translations ``(..., 3)`` (broadcast)."""
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = identity(shape)
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    return T


def hat(xi: ArrayLike) -> np.ndarray:
    """The 4x4 matrix ``[[ [omega], v ], [0, 0]]`` of se(3) from ``xi = (omega, v)``."""
    xi = np.asarray(xi, dtype=float)
    out = np.zeros(xi.shape[:-1] + (4, 4))
    out[..., :3, :3] = so3.hat(xi[..., :3])
    out[..., :3, 3] = xi[..., 3:]
    return out


def vee(X: ArrayLike) -> np.ndarray:
    """Inverse of :func:`hat`: ``(..., 4, 4) -> (..., 6)``."""
    X = np.asarray(X, dtype=float)
    return np.concatenate([so3.vee(X[..., :3, :3]), X[..., :3, 3]], axis=-1)


def exp(xi: ArrayLike) -> np.ndarray:
    """Lemma 1 (eq 2-4): ``exp([xi]) = [[exp[omega], A v], [0, 1]]``.

    Parameters
    ----------
    xi : array_like, shape (..., 6)
        Twist ``(omega, v)``; radians and metres (or any consistent length).

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    A quarter turn about z through the point (1, 0, 0):

    >>> import numpy as np
    >>> T = exp([0, 0, np.pi / 2, 0, -np.pi / 2, 0])
    >>> T.round(12)[:3]
    array([[ 0., -1.,  0.,  1.],
           [ 1.,  0.,  0., -1.],
           [ 0.,  0.,  1.,  0.]])
    >>> bool(np.allclose(log(T), [0, 0, np.pi / 2, 0, -np.pi / 2, 0]))
    True
    """
    xi = np.asarray(xi, dtype=float)
    w, v = xi[..., :3], xi[..., 3:]
    T = identity(xi.shape[:-1])
    T[..., :3, :3] = so3.exp(w)
    T[..., :3, 3] = np.einsum("...ij,...j->...i", so3.left_jacobian(w), v)
    return T


def log(T: ArrayLike) -> np.ndarray:
    """Lemma 2 (eq 5-6): the twist ``(omega, A^{-1} b)`` with ``|omega| <= pi``.

    Exact at ``|omega| = 0`` and ``|omega| = pi`` (see :func:`poecal.lie.so3.log`
    and :func:`poecal.lie.numerics.left_jacobian_inverse_w2`), where Lemma 2 is 0/0.

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)

    Returns
    -------
    ndarray, shape (..., 6)
    """
    T = np.asarray(T, dtype=float)
    w = so3.log(T[..., :3, :3])
    v = np.einsum("...ij,...j->...i", so3.left_jacobian_inverse(w), T[..., :3, 3])
    return np.concatenate([w, v], axis=-1)


def inverse(T: ArrayLike) -> np.ndarray:
    """``T^{-1} = [[R^T, -R^T p], [0, 1]]`` for poses ``(..., 4, 4)``."""
    T = np.asarray(T, dtype=float)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = identity(T.shape[:-2])
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    return out


def distance(A: ArrayLike, B: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Position (length units of the poses) and rotation (rad) distance of poses ``A``
    from ``B``: ``|p_A - p_B|`` and the angle of ``R_A R_B^T``, shape ``(...)`` each."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    pos = np.linalg.norm(A[..., :3, 3] - B[..., :3, 3], axis=-1)
    rot = np.linalg.norm(so3.log(A[..., :3, :3] @ np.swapaxes(B[..., :3, :3], -1, -2)), axis=-1)
    return pos, rot


def adjoint(T: ArrayLike) -> np.ndarray:
    """The 6x6 adjoint ``Ad_T = [[R, 0], [[p] R, R]]`` of eq 8.

    Defined by ``hat(Ad_T xi) = T hat(xi) T^{-1}`` (eq 7).

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)

    Returns
    -------
    ndarray, shape (..., 6, 6)
    """
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    out = np.zeros(T.shape[:-2] + (6, 6))
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., 3:, :3] = so3.hat(T[..., :3, 3]) @ R
    return out


def ad(xi: ArrayLike) -> np.ndarray:
    """The small adjoint ``ad_xi = [[ [w], 0 ], [ [v], [w] ]]``: ``ad_x y = [x, y]``."""
    xi = np.asarray(xi, dtype=float)
    W = so3.hat(xi[..., :3])
    out = np.zeros(xi.shape[:-1] + (6, 6))
    out[..., :3, :3] = W
    out[..., 3:, 3:] = W
    out[..., 3:, :3] = so3.hat(xi[..., 3:])
    return out


def _q_block(xi: np.ndarray) -> np.ndarray:
    """Lower-left 3x3 block of the SE(3) left Jacobian (Barfoot's ``Q``)."""
    w, v = xi[..., :3], xi[..., 3:]
    W, V = so3.hat(w), so3.hat(v)
    t2 = np.einsum("...i,...i->...", w, w)[..., None, None]
    WV, VW = W @ V, V @ W
    WVW = WV @ W
    WWV = W @ WV
    VWW = VW @ W
    c1 = numerics.sinc3(t2)
    c2 = numerics.q_block_wwv(t2)
    c3 = numerics.q_block_wvww(t2)
    return (
        0.5 * V
        + c1 * (WV + VW + WVW)
        + c2 * (WWV + VWW - 3.0 * WVW)
        + c3 * (WVW @ W + W @ WVW)
    )


def left_jacobian(xi: ArrayLike) -> np.ndarray:
    """``J_l(xi) = int_0^1 Ad_{exp(xi s)} ds`` in closed form (Lemma 3, eq 13, 15-16, 22-23).

    The integral of eq 22-23; ``d(exp(xi)) exp(-xi) = J_l(xi) dxi``.

    Parameters
    ----------
    xi : array_like, shape (..., 6)

    Returns
    -------
    ndarray, shape (..., 6, 6)
    """
    xi = np.asarray(xi, dtype=float)
    Jw = so3.left_jacobian(xi[..., :3])
    out = np.zeros(xi.shape[:-1] + (6, 6))
    out[..., :3, :3] = Jw
    out[..., 3:, 3:] = Jw
    out[..., 3:, :3] = _q_block(xi)
    return out


def left_jacobian_inverse(xi: ArrayLike) -> np.ndarray:
    """Inverse of :func:`left_jacobian`, ``(..., 6) -> (..., 6, 6)``, for ``|omega| < 2 pi``."""
    xi = np.asarray(xi, dtype=float)
    Jw_inv = so3.left_jacobian_inverse(xi[..., :3])
    out = np.zeros(xi.shape[:-1] + (6, 6))
    out[..., :3, :3] = Jw_inv
    out[..., 3:, 3:] = Jw_inv
    out[..., 3:, :3] = -Jw_inv @ _q_block(xi) @ Jw_inv
    return out
