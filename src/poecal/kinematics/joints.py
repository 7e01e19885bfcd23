"""Joint variables: readings plus offsets plus the non-geometric corrections.

Everything that evaluates the chain takes its joint variables from here, so a
model's compliance and transmission error (:mod:`poecal.kinematics.joint_errors`)
act the same in FK, Jacobians, residuals and inverse kinematics.  Batch-last
(see :mod:`poecal.kinematics.batch`).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from poecal.kinematics import batch
from poecal.kinematics.model import RobotModel
from poecal.lie.vectors import cross

__all__ = ["gravity_torques", "torques_at", "harmonic_terms", "joint_variables",
           "configuration_blocks"]


def gravity_torques(model: RobotModel, prefixes: tuple[np.ndarray, ...] | np.ndarray,
                    gravity: np.ndarray) -> np.ndarray:
    """Gravity torque about every joint, ``(n, N)`` (N m; N for prismatic joints).

    Parameters
    ----------
    prefixes : sequence of n + 1 affine blocks ``(3, 4, N)``
        ``start E_1 ... E_k`` for ``k = 0 .. n`` (``prefixes[0]`` the start frame).
    gravity : ndarray, shape (3,)
        Gravity (m/s^2) in the frame of the prefixes.

    ``tau_i = xi_i . sum_l (c_l x F_l, F_l)`` over the loads ``l`` joint ``i``
    carries, ``xi_i = Ad_{prefixes[i]} A_i`` its current screw, ``c_l`` the load's
    current position and ``F_l = m_l g`` (:mod:`poecal.kinematics.joint_errors`).
    Zero for a model without loads.
    """
    n = model.n_joints
    N = prefixes[0].shape[-1]
    tau = np.zeros((n, N))
    je = model.joint_errors
    if je is None or not je.loads:
        return tau
    S = model.screws
    wrench = np.zeros((6, N))
    by_joint: dict[int, list] = {}
    for ld in je.loads:
        by_joint.setdefault(ld.joint, []).append(ld)
    g = np.asarray(gravity, dtype=float)
    for i in range(max(by_joint), -1, -1):  # joints past the last load carry nothing
        for ld in by_joint.get(i, ()):
            P = prefixes[i + 1]
            c = np.einsum("ikn,k->in", P[:, :3], ld.point) + P[:, 3]  # (3, N)
            F = ld.mass_kg * g
            wrench[:3] += cross(c, F[:, None])
            wrench[3:] += F[:, None]
        xi = batch.adjoint_columns(prefixes[i], S[i][:, None])[:, 0]  # (6, N)
        tau[i] = np.einsum("in,in->n", xi, wrench)
    return tau


def harmonic_terms(q: np.ndarray) -> np.ndarray:
    """``(sin q, cos q, sin 2q, cos 2q)`` of readings ``q`` ``(n, N)``: ``(4, n, N)``."""
    s, c = np.sin(q), np.cos(q)
    return np.stack([s, c, 2.0 * s * c, c * c - s * s])


def torques_at(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """Gravity torques ``(n, N)`` at readings ``q`` ``(N, n)``: at ``q + o``, base frame."""
    t = np.ascontiguousarray((q + model.offsets).T)
    n, N = t.shape
    je = model.joint_errors
    if je is None or not je.loads:
        return np.zeros((n, N))
    prefixes = np.empty((n, 3, 4, N))
    start = np.zeros((3, 4, N))
    start[[0, 1, 2], [0, 1, 2]] = 1.0
    batch.chain(batch.exponentials(model, t), model.home, prefixes=prefixes)
    return gravity_torques(model, (start, *prefixes), je.gravity)


def joint_variables(model: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Joint variables ``t`` ``(n, N)`` of readings ``q`` ``(N, n)``, and the torques.

    ``t = q + o + c tau(q) + harmonics(q)``
    (:mod:`poecal.kinematics.joint_errors`); the torques ``(n, N)`` are those at
    ``q + o`` in the base frame (:func:`torques_at`), computed only when a
    compliance is not zero (None otherwise: a geometric chain costs one pass).
    """
    t = np.ascontiguousarray((q + model.offsets).T)
    je = model.joint_errors
    if je is None:
        return t, None
    tau = None
    if je.loads and np.any(je.compliance != 0.0):
        tau = torques_at(model, q)
        t = t + je.compliance[:, None] * tau
    if je.has_harmonics:
        H = harmonic_terms(q.T)
        t = t + np.einsum("jk,kjn->jn", je.harmonics, H)
    return np.ascontiguousarray(t), tau


def configuration_blocks(model: RobotModel, q: np.ndarray
                         ) -> Iterator[tuple[slice, np.ndarray]]:
    """``(slice, t)`` per block of at most :data:`~poecal.kinematics.batch.BLOCK` rows of
    ``q`` ``(m, n)``; ``t`` the block's joint variables (:func:`joint_variables`),
    batch-last ``(n, N)`` and contiguous."""
    for start in range(0, q.shape[0], batch.BLOCK):
        sl = slice(start, start + batch.BLOCK)
        yield sl, joint_variables(model, q[sl])[0]
