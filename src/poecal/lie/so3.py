"""SO(3): rotations as batched ``(..., 3, 3)`` arrays, so(3) as ``(..., 3)`` vectors.

Every function broadcasts over leading dimensions.  Equation numbers refer to
Okamura & Park, "Kinematic Calibration and the Product of Exponentials Formula".
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poecal.lie import numerics

__all__ = [
    "hat",
    "vee",
    "exp",
    "log",
    "left_jacobian",
    "left_jacobian_inverse",
    "from_quaternion_xyzw",
    "as_quaternion_xyzw",
    "from_rpy_radians",
    "as_rpy_radians",
    "project_to_so3",
]


def hat(w: ArrayLike) -> np.ndarray:
    """The skew-symmetric matrix ``[w]`` of eq 1.

    Parameters
    ----------
    w : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def vee(W: ArrayLike) -> np.ndarray:
    """Inverse of :func:`hat`: ``(..., 3, 3) -> (..., 3)`` (uses the skew part)."""
    W = np.asarray(W, dtype=float)
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]],
        axis=-1,
    )


def _hat_and_square(w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    W = hat(w)
    t2 = np.einsum("...i,...i->...", w, w)
    W2 = W @ W
    return W, W2, t2


def exp(w: ArrayLike) -> np.ndarray:
    """Rodrigues' formula, eq 3: ``exp([w]) = I + sin|w|/|w| [w] + (1-cos|w|)/|w|^2 [w]^2``.

    Parameters
    ----------
    w : array_like, shape (..., 3)
        Rotation vector (axis times angle), radians.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    w = np.asarray(w, dtype=float)
    W, W2, t2 = _hat_and_square(w)
    a = numerics.sinc(t2)[..., None, None]
    b = numerics.cosc(t2)[..., None, None]
    return np.eye(3) + a * W + b * W2


def log(R: ArrayLike) -> np.ndarray:
    """Rotation vector of ``R`` with angle in ``[0, pi]`` (Lemma 2).

    Lemma 2's ``phi / (2 sin phi) (R - R^T)`` divides 0 by 0 at ``phi = 0`` and
    at ``phi = pi`` and loses all digits close to pi.  Here the angle comes from
    ``atan2(|skew|, (tr - 1)/2)``, exact at both ends.  Beyond ~2.5 rad
    (``cos phi < -0.8``) the axis is read from the symmetric part
    ``(R + R^T)/2 = cos(phi) I + (1 - cos phi) n n^T``, which keeps full precision
    up to pi, with its sign taken from the skew part.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    R = np.asarray(R, dtype=float)
    s = vee(R)  # sin(phi) * n
    sin_phi = np.linalg.norm(s, axis=-1)
    cos_phi = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    phi = np.arctan2(sin_phi, cos_phi)

    # Regular branch: phi / sin(phi) * s, with the series of t/sin t near 0.
    w_reg = (1.0 / numerics.sinc(phi * phi))[..., None] * s

    # Near pi: n n^T = (sym - cos I) / (1 - cos), largest diagonal gives n up to sign.
    near_pi = cos_phi < -0.8
    if np.any(near_pi):
        sym = 0.5 * (R + np.swapaxes(R, -1, -2))
        one_minus_cos = np.where(near_pi, 1.0 - cos_phi, 1.0)[..., None, None]
        nnT = (sym - cos_phi[..., None, None] * np.eye(3)) / one_minus_cos
        diag = np.diagonal(nnT, axis1=-2, axis2=-1)
        k = np.argmax(diag, axis=-1)
        col = np.take_along_axis(nnT, k[..., None, None], axis=-1)[..., 0]
        n = col / np.sqrt(np.maximum(np.take_along_axis(diag, k[..., None], -1), 1e-300))
        # rows not near pi give n = 0 here and are discarded below: no 0/0 warning
        n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
        sign = np.where(np.einsum("...i,...i->...", n, s) < 0.0, -1.0, 1.0)
        w_pi = (sign * phi)[..., None] * n
        return np.where(near_pi[..., None], w_pi, w_reg)
    return w_reg


def left_jacobian(w: ArrayLike) -> np.ndarray:
    """``J_l(w) = int_0^1 exp([w] s) ds`` = the matrix ``A`` of eq 4 (and ``R`` of Lemma 3).

    Parameters
    ----------
    w : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    w = np.asarray(w, dtype=float)
    W, W2, t2 = _hat_and_square(w)
    a = numerics.cosc(t2)[..., None, None]
    b = numerics.sinc3(t2)[..., None, None]
    return np.eye(3) + a * W + b * W2


def left_jacobian_inverse(w: ArrayLike) -> np.ndarray:
    """``A^{-1}`` of eq 6: ``I - [w]/2 + D(|w|) [w]^2``, finite for ``|w| <= pi``."""
    w = np.asarray(w, dtype=float)
    W, W2, t2 = _hat_and_square(w)
    return np.eye(3) - 0.5 * W + numerics.left_jacobian_inverse_w2(t2)[..., None, None] * W2


def from_quaternion_xyzw(q: ArrayLike) -> np.ndarray:
    """Rotation matrices from unit quaternions ``(x, y, z, w)``, shape ``(..., 4)``.

    The quaternion is normalized first; callers that must reject far-from-unit
    input check the norm themselves (see :mod:`poecal.io`).
    """
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def as_quaternion_xyzw(R: ArrayLike) -> np.ndarray:
    """Unit quaternions ``(x, y, z, w)`` with ``w >= 0`` from rotations ``(..., 3, 3)``."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(R.shape[:-2] + (4,))
    return np.where(q[..., 3:4] < 0, -q, q)


def from_rpy_radians(rpy: ArrayLike) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` from ``(roll, pitch, yaw)``, as in URDF."""
    rpy = np.asarray(rpy, dtype=float)
    e = np.eye(3)
    return (
        exp(rpy[..., 2:3] * e[2]) @ exp(rpy[..., 1:2] * e[1]) @ exp(rpy[..., 0:1] * e[0])
    )


def as_rpy_radians(R: ArrayLike) -> np.ndarray:
    """Inverse of :func:`from_rpy_radians` (URDF convention), shape ``(..., 3)``."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    # scipy's extrinsic "xyz" equals Rz(yaw) Ry(pitch) Rx(roll).
    rpy = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_euler("xyz")
    return rpy.reshape(R.shape[:-2] + (3,))


def project_to_so3(R: ArrayLike) -> np.ndarray:
    """Nearest rotation matrix in the Frobenius norm (polar decomposition by SVD)."""
    R = np.asarray(R, dtype=float)
    U, _, Vt = np.linalg.svd(R)
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Vt
