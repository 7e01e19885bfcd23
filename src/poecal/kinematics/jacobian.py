"""Space and body Jacobians of the POE chain (eq 12), batched.

``J_s(q)`` maps joint rates to the spatial twist ``f' f^{-1}`` (eq 12): its
column ``i`` is ``Ad_{E_1 ... E_{i-1}} A_i``.  ``J_b = Ad_{f^{-1}} J_s`` is the
body Jacobian.  Twists are ``(omega, v)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poecal.kinematics.fk import _block_width, _blocks, _chain_blocks, _to_poses, check_joints
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = ["jacobian_space", "jacobian_body", "space_jacobian_and_pose"]


def _space_jacobian_block(model: RobotModel, t: np.ndarray, prefixes: np.ndarray,
                          J: np.ndarray) -> np.ndarray:
    """Batch-last ``J_s`` into ``J`` ``(6, n, >= N)``; returns ``f`` ``(3, 4, N)``.

    Column ``i`` is ``Ad_P S_i = (R w, p x R w + R v)`` with ``P = [R | p]`` the
    prefix ``E_1 ... E_{i-1}`` (eq 12), computed for all columns at once.
    ``prefixes`` ``(n, 3, 4, >= N)`` is scratch space.
    """
    S = model.screws
    n, N = t.shape
    T = _chain_blocks(model, t, prefixes)
    J = J[..., :N]
    J[:, 0] = S[0][:, None]
    P = prefixes[: n - 1, ..., :N]  # the prefixes of columns 1..n-1
    # [R w, R v] for every column and row: (n-1, 1, 2, 3) @ (n-1, 3, 3, N) -> (n-1, 3, 2, N)
    RwRv = np.matmul(S[1:].reshape(n - 1, 1, 2, 3), P[:, :, :3])
    a = RwRv[:, :, 0].swapaxes(0, 1)  # R w, (3, n-1, N)
    p = P[:, :, 3].swapaxes(0, 1)
    J[:3, 1:] = a
    v = J[3:, 1:]
    v[...] = RwRv[:, :, 1].swapaxes(0, 1)  # R v, then + p x R w
    v[0] += p[1] * a[2] - p[2] * a[1]
    v[1] += p[2] * a[0] - p[0] * a[2]
    v[2] += p[0] * a[1] - p[1] * a[0]
    return T


def space_jacobian_and_pose(model: RobotModel, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(J_s, f)``: space Jacobian and tool pose (base frame) in one pass.

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (..., n)

    Returns
    -------
    J_s : ndarray, shape (..., 6, n)
        As :func:`jacobian_space` (eq 12).
    f : ndarray, shape (..., 4, 4)
        As :func:`poecal.kinematics.fk.forward_kinematics` (eq 10).
    """
    q = check_joints(model, q)
    n = model.n_joints
    qf = q.reshape(-1, n)
    m = qf.shape[0]
    J = np.empty((m, 6, n))
    T = np.empty((m, 4, 4))
    width = _block_width(m)
    prefixes = np.empty((n, 3, 4, width))
    Jb = np.empty((6, n, width))
    for sl, t in _blocks(model, qf):
        Tb = _space_jacobian_block(model, t, prefixes, Jb)
        J[sl] = Jb[..., : t.shape[1]].transpose(2, 0, 1)
        _to_poses(T[sl], Tb)
    return J.reshape(q.shape[:-1] + (6, n)), T.reshape(q.shape[:-1] + (4, 4))


def jacobian_space(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """Space Jacobian of eq 12 in the robot base frame, shape ``(..., 6, n)``.

    Column ``i`` is ``Ad_{exp(A_1 x_1) ... exp(A_{i-1} x_{i-1})} A_i``.
    """
    return space_jacobian_and_pose(model, q)[0]


def jacobian_body(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """Body Jacobian ``Ad_{f(q)^{-1}} J_s(q)`` in the tool frame, shape ``(..., 6, n)``."""
    J, T = space_jacobian_and_pose(model, q)
    return se3.adjoint(se3.inverse(T)) @ J
