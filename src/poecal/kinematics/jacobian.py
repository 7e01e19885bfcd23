"""Space and body Jacobians of the POE chain (eq 12), batched.

``J_s(q)`` maps joint rates to the spatial twist ``f' f^{-1}`` (eq 12): its
column ``i`` is ``Ad_{E_1 ... E_{i-1}} A_i``.  ``J_b = Ad_{f^{-1}} J_s`` is the
body Jacobian.  Twists are ``(omega, v)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poecal.kinematics.fk import _prefixes, joint_exponentials
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = ["jacobian_space", "jacobian_body", "adjoint_apply", "space_jacobian_and_pose"]


def adjoint_apply(T: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``Ad_T xi`` without forming the 6x6: ``(R w, p x R w + R v)``.

    ``T`` has shape ``(..., 4, 4)``; ``xi`` has shape ``(..., 6)`` or ``(6, k)``
    columns broadcast as ``(..., 6, k)`` when ``xi`` is 2-D with a leading 6.
    """
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    if xi.ndim == 2 and xi.shape[0] == 6:  # columns
        Rw = R @ xi[:3]
        Rv = R @ xi[3:]
        return np.concatenate([Rw, np.cross(p[..., :, None], Rw, axis=-2) + Rv], axis=-2)
    Rw = np.einsum("...ij,...j->...i", R, xi[..., :3])
    Rv = np.einsum("...ij,...j->...i", R, xi[..., 3:])
    return np.concatenate([Rw, np.cross(p, Rw) + Rv], axis=-1)


def space_jacobian_and_pose(model: RobotModel, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(J_s, f)``: space Jacobian ``(..., 6, n)`` and tool pose ``(..., 4, 4)`` (base frame)."""
    E = joint_exponentials(model, q)
    P = _prefixes(E)
    S = model.screws
    n = model.n_joints
    J = np.empty(E.shape[:-3] + (6, n))
    J[..., :, 0] = S[0]
    for i in range(1, n):
        T = P[i - 1]
        R = T[..., :3, :3]
        Rw = R @ S[i, :3]
        J[..., :3, i] = Rw
        J[..., 3:, i] = np.cross(T[..., :3, 3], Rw) + R @ S[i, 3:]
    return J, P[-1] @ model.home


def jacobian_space(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """Space Jacobian of eq 12 in the robot base frame, shape ``(..., 6, n)``.

    Column ``i`` is ``Ad_{exp(A_1 x_1) ... exp(A_{i-1} x_{i-1})} A_i``.
    """
    return space_jacobian_and_pose(model, q)[0]


def jacobian_body(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """Body Jacobian ``Ad_{f(q)^{-1}} J_s(q)`` in the tool frame, shape ``(..., 6, n)``."""
    J, T = space_jacobian_and_pose(model, q)
    return se3.adjoint(se3.inverse(T)) @ J
