"""Space and body Jacobians of the POE chain (eq 12), batched.

``J_s(q)`` maps joint rates to the spatial twist ``f' f^{-1}`` (eq 12): its
column ``i`` is ``Ad_{E_1 ... E_{i-1}} A_i``.  ``J_b = Ad_{f^{-1}} J_s`` is the
body Jacobian.  Twists are ``(omega, v)``.  A single configuration ``(n,)`` of a
geometric model takes the lean path of :mod:`poecal.kinematics.single`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poecal.kinematics import batch
from poecal.kinematics.fk import check_joints
from poecal.kinematics.joints import configuration_blocks
from poecal.kinematics.model import RobotModel
from poecal.kinematics.single import compiled_chain
from poecal.lie import se3

__all__ = ["jacobian_space", "jacobian_body", "space_jacobian_and_pose"]


def space_jacobian_and_pose(model: RobotModel, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(J_s, f)``: space Jacobian and tool pose (base frame) in one pass.

    Column ``i`` of ``J_s`` is ``Ad_P S_i`` with ``P`` the prefix ``E_1 ... E_{i-1}``
    (eq 12), computed for all columns at once from the prefixes of the chain.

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
    if q.ndim == 1:  # one configuration: the lean path (same result to round-off)
        chain = compiled_chain(model)
        if chain is not None:
            return chain.jacobian_and_pose(q)
    n = model.n_joints
    S = model.screws
    qf = q.reshape(-1, n)
    m = qf.shape[0]
    J = np.empty((m, 6, n))
    T = np.empty((m, 4, 4))
    width = batch.block_width(m)
    prefixes = np.empty((n, 3, 4, width))
    Jb = np.empty((6, n, width))
    for sl, t in configuration_blocks(model, qf):
        N = t.shape[1]
        P = prefixes[..., :N]
        Tb = batch.chain(batch.exponentials(model, t), model.home, prefixes=P)
        Jn = Jb[..., :N]
        Jn[:, 0] = S[0][:, None]
        batch.adjoint_columns(P[: n - 1], S[1:, :, None], out=Jn[:, 1:, None, :])
        J[sl] = Jn.transpose(2, 0, 1)
        batch.write_poses(T[sl], Tb)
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
