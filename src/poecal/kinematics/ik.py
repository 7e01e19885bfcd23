"""Inverse kinematics on a POE model, batched, and compensation of a robot program.

:func:`inverse_kinematics` finds, for every target pose, the joint readings near a
seed at which the model reaches it: damped least squares (Levenberg-Marquardt,
one damping per row) on the analytic space Jacobian (eq 12), joint limits kept,
until the position error is below ``tolerance_m`` and the rotation error below
``tolerance_rad``.  Starting from the seed keeps the seed's branch of the
solution.  A row that does not get there is reported with its reason -- blocked
by a joint limit, at a singularity, or not reached -- never silently "solved".

:func:`compensate` is what a calibration is for on the robot: the corrected
joint readings at which the calibrated model reaches the poses the program asked
for (its own pose columns, or the poses the nominal model promised at the
program's joint readings).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError, ModelError
from poecal.kinematics.checks import (
    file_hint,
    require_count,
    require_model,
    require_real,
    type_error,
)
from poecal.kinematics.fk import check_joints, forward_kinematics
from poecal.kinematics.jacobian import space_jacobian_and_pose
from poecal.kinematics.model import RobotModel
from poecal.kinematics.rigid import first_non_rigid, rigid_rows
from poecal.kinematics.values import MAX_COORDINATE, first_bad_value
from poecal.lie import se3, so3
from poecal.numbers import short_quantity

__all__ = ["IKResult", "inverse_kinematics", "compensate", "check_values", "check_rigid"]

#: The former name of :data:`MAX_COORDINATE` (tests/hostile import it).
MAX_MAGNITUDE = MAX_COORDINATE

Frame = Literal["base", "world"]
#: Metres per radian when rotation and position errors share one least-squares step.
_LENGTH_SCALE = 1.0
_SINGULAR = 1e-6  # smallest singular value (m/rad) below which a configuration is singular
#: Largest change of one joint in one step (rad; m for prismatic joints): a trust region
#: that keeps the solution on the seed's branch instead of leaping through a singularity.
_MAX_STEP = {"revolute": 0.1, "helical": 0.1, "prismatic": 0.02}


@dataclass(frozen=True, eq=False)
class IKResult:
    """Solutions of :func:`inverse_kinematics`, one row per target.

    Attributes
    ----------
    q : ndarray, shape (N, n)
        Joint readings (rad; m for prismatic joints): the solution, or the best
        found for a row that was not reached.
    position_error : ndarray, shape (N,)
        Distance (m) of the reached tool origin from the target's.
    rotation_error : ndarray, shape (N,)
        Angle (rad) between the reached and the target orientation.
    reached : ndarray of bool, shape (N,)
        Within both tolerances.
    reasons : tuple of str
        Per row, why it was not reached ("" for reached rows).
    iterations : int
    warnings : tuple of str
        What :func:`compensate` found doubtful about the request (in the words of
        ``poecal compensate``: ``MODEL``, ``NOMINAL``, ``--frame``), for the caller to show.
    """

    q: np.ndarray
    position_error: np.ndarray
    rotation_error: np.ndarray
    reached: np.ndarray
    reasons: tuple[str, ...]
    iterations: int
    warnings: tuple[str, ...] = ()

    @property
    def unreached(self) -> np.ndarray:
        """Indices of the rows not reached."""
        return np.flatnonzero(~self.reached)


def _limits(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([-np.inf if j.limits is None else j.limits[0] for j in model.joints])
    hi = np.array([np.inf if j.limits is None else j.limits[1] for j in model.joints])
    return lo, hi


def _errors(model: RobotModel, q: np.ndarray, goal: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Error twist ``(rotation * L, position)`` (N, 6), base-frame Jacobian (N, 6, n), pose."""
    J, T = space_jacobian_and_pose(model, q)
    p = T[:, :3, 3]
    e = np.empty((len(q), 6))
    e[:, :3] = so3.log(goal[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2)) * _LENGTH_SCALE
    e[:, 3:] = goal[:, :3, 3] - p
    A = np.empty_like(J)
    A[:, :3] = J[:, :3] * _LENGTH_SCALE
    # the tool point moves by v + w x p per unit joint rate
    A[:, 3:] = J[:, 3:] + np.cross(J[:, :3], p[:, :, None], axis=1)
    return e, A, T


def _sizes(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.linalg.norm(e[:, 3:], axis=1), np.linalg.norm(e[:, :3], axis=1) / _LENGTH_SCALE


def inverse_kinematics(model: RobotModel, T_target: ArrayLike, q_seed: ArrayLike, *,
                       frame: Frame = "world", tolerance_m: float = 1e-6,
                       tolerance_rad: float = 1e-6, max_iterations: int = 100,
                       respect_limits: bool = True) -> IKResult:
    """Joint readings at which ``model`` reaches ``T_target``, from ``q_seed`` (batched).

    Parameters
    ----------
    model : RobotModel
    T_target : array_like, shape (N, 4, 4)
        Target tool poses, in the measurement frame (``frame="world"``, the
        model's ``base`` applied, as :func:`forward_kinematics` ``frame="world"``)
        or the robot base frame (``frame="base"``).  Each must be a rigid
        transform (rotation block orthonormal with det +1, within
        :data:`~poecal.kinematics.rigid.RIGID_TOL` and ``DET_TOL``, bottom row
        ``[0, 0, 0, 1]``), else a DataError naming the row (0-based); within the
        tolerance it is re-orthonormalized.
    q_seed : array_like, shape (N, n)
        Starting readings; the solution is the one on their branch.
    tolerance_m, tolerance_rad : float
        A row is reached when the position error is at most ``tolerance_m`` and the
        rotation error at most ``tolerance_rad``.
    max_iterations : int
    respect_limits : bool
        Keep every joint within its limits (joints without limits are free).

    Returns
    -------
    IKResult
    """
    q, goal, lo, hi = _checked_request(model, T_target, q_seed, frame, tolerance_m,
                                       tolerance_rad, max_iterations, respect_limits)
    max_step = np.array([_MAX_STEP[j.type] for j in model.joints])
    e, A, _ = _errors(model, q, goal)
    damping = np.full(len(q), 1e-6)
    active = np.ones(len(q), dtype=bool)
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007 - reported below
        pe, re = _sizes(e)
        active &= ~((pe <= tolerance_m) & (re <= tolerance_rad))
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        rejected = _damped_step(model, idx, q, e, A, damping, goal, lo, hi, max_step)
        # a row whose damping has run away makes no progress: stop trying it
        active[rejected[damping[rejected] > 1e6]] = False
    pe, re = _sizes(e)
    reached = (pe <= tolerance_m) & (re <= tolerance_rad)
    reasons = _reasons(model, q, e, A, reached, lo, hi, pe, re)
    return IKResult(q=q, position_error=pe, rotation_error=re, reached=reached,
                    reasons=reasons, iterations=iterations)


def _checked_request(model: RobotModel, T_target: ArrayLike, q_seed: ArrayLike, frame: Frame,
                     tolerance_m: float, tolerance_rad: float, max_iterations: int,
                     respect_limits: bool
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The arguments of :func:`inverse_kinematics` checked (a DataError naming the first
    bad one): the seed clipped into the limits ``(N, n)``, the targets in the robot base
    frame ``(N, 4, 4)``, and the lower and upper limits ``(n,)`` (infinite without
    ``respect_limits`` and for joints without limits)."""
    q = check_joints(model, q_seed, "q_seed")
    if q.ndim != 2:
        raise DataError(f"q_seed must be an (N, n) table, got shape {q.shape}")
    check_values(q, "q_seed", "joint value")
    goal = rigid_rows(_checked_targets(T_target, len(q), "T_target", "q_seed"))
    if frame not in ("world", "base"):
        raise DataError(f"frame must be 'world' or 'base', got {frame!r}")
    if not (require_real(tolerance_m, "tolerance_m") > 0
            and require_real(tolerance_rad, "tolerance_rad") > 0):
        raise DataError("tolerances must be positive")
    require_count(max_iterations, "max_iterations")
    if frame == "world":
        goal = se3.inverse(model.base) @ goal
    lo, hi = _limits(model) if respect_limits else (np.full(model.n_joints, -np.inf),
                                                      np.full(model.n_joints, np.inf))
    return np.clip(q, lo, hi), goal, lo, hi


def _damped_step(model: RobotModel, idx: np.ndarray, q: np.ndarray, e: np.ndarray,
                 A: np.ndarray, damping: np.ndarray, goal: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray, max_step: np.ndarray) -> np.ndarray:
    """One damped least-squares (Levenberg-Marquardt) step of the rows ``idx``, in place.

    The step solves ``(A^T A + lambda I) dq = A^T e`` per row (``A`` the tool-point
    Jacobian of :func:`_errors`, from the space Jacobian of eq 12), is shortened so that
    no joint moves more than ``max_step`` and is clipped into ``[lo, hi]``; a row takes it
    (its ``q``, ``e``, ``A`` updated, its damping divided by 3, at least 1e-12) when it
    lowers the squared error, else its damping grows tenfold.  Returns the rows that
    rejected their step."""
    n = q.shape[1]
    Ai, ei, lam = A[idx], e[idx], damping[idx]
    H = np.einsum("kri,krj->kij", Ai, Ai)
    H[:, range(n), range(n)] += lam[:, None]
    g = np.einsum("kri,kr->ki", Ai, ei)
    step = np.linalg.solve(H, g[..., None])[..., 0]
    scale = np.min(max_step / np.maximum(np.abs(step), 1e-300), axis=1)
    step *= np.minimum(1.0, scale)[:, None]
    cand = np.clip(q[idx] + step, lo, hi)
    e2, A2, _ = _errors(model, cand, goal[idx])
    better = np.sum(e2 * e2, axis=1) < np.sum(ei * ei, axis=1)
    take = idx[better]
    q[take], e[take], A[take] = cand[better], e2[better], A2[better]
    damping[take] = np.maximum(damping[take] / 3.0, 1e-12)
    rejected = idx[~better]
    damping[rejected] *= 10.0
    return rejected


def check_values(a: np.ndarray, what: str, name: str) -> None:
    """Refuse (DataError naming ``what`` and the row) NaN, infinite values and magnitudes
    beyond :data:`~poecal.kinematics.values.MAX_COORDINATE` in the (N, k) table ``a``."""
    bad = first_bad_value(a)
    if bad is not None:
        i, j, problem = bad
        raise DataError(f"{name} {j + 1} is {problem}", where=f"{what} row {i}")


def check_rigid(T: np.ndarray, what: str) -> None:
    """Refuse (DataError naming ``what`` and the row) a matrix of the finite
    ``(N, 4, 4)`` batch ``T`` that is not a rigid transform
    (:func:`~poecal.kinematics.rigid.first_non_rigid`: orthonormal rotation block with
    det +1, within :data:`~poecal.kinematics.rigid.RIGID_TOL` and ``DET_TOL``; bottom row
    ``[0, 0, 0, 1]``): a robot cannot take such a pose, and the IK would report a
    meaningless rotation error for it."""
    bad = first_non_rigid(T)
    if bad is not None:
        raise DataError(bad[1], where=f"{what} row {bad[0]}")


def _reasons(model: RobotModel, q, e, A, reached, lo, hi, pe, re) -> tuple[str, ...]:
    out = [""] * len(q)
    bad = np.flatnonzero(~reached)
    if bad.size == 0:
        return tuple(out)
    s_min = np.linalg.svd(A[bad], compute_uv=False)[:, -1] if A.shape[2] >= 6 else \
        np.zeros(bad.size)
    # the unconstrained descent direction, to see whether a limit is what stops a row
    grad = np.einsum("kri,kr->ki", A[bad], e[bad])
    for k, i in enumerate(bad):
        size = f"error {short_quantity(pe[i], 'mm')}, {short_quantity(re[i], 'mrad')}"
        blocked = [model.joints[j].name for j in range(model.n_joints)
                   if (q[i, j] <= lo[j] + 1e-12 and grad[k, j] < 0)
                   or (q[i, j] >= hi[j] - 1e-12 and grad[k, j] > 0)]
        if blocked:
            out[i] = f"blocked by the limit of joint {', '.join(blocked)} ({size})"
        elif A.shape[2] < 6:
            out[i] = f"not reached: {model.n_joints} joints cannot reach every pose ({size})"
        elif s_min[k] < _SINGULAR:
            out[i] = f"at a singularity (smallest singular value {s_min[k]:.2g}; {size})"
        else:
            out[i] = f"not reached, probably out of reach ({size})"
    return tuple(out)


def _checked_targets(targets: ArrayLike, n: int, arg: str = "targets",
                     joints: str = "q") -> np.ndarray:
    """``targets`` (the argument ``arg``) as an ``(n, 4, 4)`` array of rigid transforms,
    one per row of the joint table ``joints``, or an error naming ``arg`` and the row."""
    if targets is None or isinstance(targets, (str, bytes, os.PathLike)):
        raise type_error(targets, arg, "an (N, 4, 4) array of numbers", file_hint(
            targets, "read it with poecal.load_targets({}, model).poses"))
    try:
        goal = np.asarray(targets, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{arg}: expected an (N, 4, 4) array of numbers, got "
                        f"{type(targets).__name__}") from None
    if goal.shape != (n, 4, 4):
        raise DataError(f"{arg} must have shape ({n}, 4, 4) to match {joints}, got "
                        f"{goal.shape}")
    check_values(goal.reshape(n, 16), arg, "pose entry")
    check_rigid(goal, arg)
    return goal


#: Robot bases further apart than this (m) in the measurement frame make :func:`compensate`
#: warn when the desired poses are the nominal model's there: the two models then disagree
#: about where the robot stands, not only about its geometry.
BASE_GAP_M = 0.01


def _base_gap_warnings(model: RobotModel, nominal: RobotModel) -> tuple[str, ...]:
    gap = np.linalg.norm(nominal.base[:3, 3] - model.base[:3, 3])
    if not gap > BASE_GAP_M:
        return ()
    return (f"NOMINAL and MODEL place the robot base {gap:.3g} m apart in the measurement "
            "frame; --frame base takes their robot base frames as one",)


def compensate(model: RobotModel, q: ArrayLike, *, nominal: RobotModel | None = None,
               targets: ArrayLike | None = None, frame: Frame = "world",
               unreached: Literal["best", "seed"] = "best", **ik_options) -> IKResult:
    """Corrected joint readings at which ``model`` (the calibrated robot) does what the
    program asked for.

    Parameters
    ----------
    model : RobotModel
        The calibrated model: what the robot really does.
    q : array_like, shape (N, n)
        The program's joint targets; they also seed the solution.
    nominal : RobotModel, optional
        The model the program was planned on: without ``targets``, the desired
        poses are its FK at ``q`` ("make the real robot do what the nominal one
        promised").
    targets : array_like, shape (N, 4, 4), optional
        The desired tool poses themselves: rigid transforms (a zero, scaled,
        sheared or reflected rotation block is a DataError naming the row,
        ``targets row 3: ...``, as in :func:`inverse_kinematics`).
    frame : {"world", "base"}
        The frame of the desired poses: the measurement frame (each model's
        ``base`` applied) or the robot base frame (``nominal``'s and ``model``'s
        own base frames taken as the same frame).
    unreached : {"best", "seed"}
        What a row that is not reached gets in ``q``: the best solution found
        (``"best"``, as :func:`inverse_kinematics`), or the program's reading
        unchanged (``"seed"``: a robot program must not run a half-way solution --
        at a singularity it can be far from the seed; ``position_error`` and
        ``rotation_error`` are then those of the seed, ``reasons`` still say why and
        how close the best solution came).
    **ik_options
        Passed to :func:`inverse_kinematics` (tolerances, iterations, limits).

    Notes
    -----
    The result's ``warnings`` name robot bases more than :data:`BASE_GAP_M` apart when
    the desired poses are ``nominal``'s in the measurement frame.
    """
    require_model(model)
    if nominal is not None:
        require_model(nominal, "nominal")
    if unreached not in ("best", "seed"):
        raise DataError(f"unreached must be 'best' or 'seed', got {unreached!r}")
    q = check_joints(model, q)
    if q.ndim != 2:
        raise DataError(f"q must be an (N, n) table, got shape {q.shape}")
    check_values(q, "q", "joint value")
    warnings: tuple[str, ...] = ()
    if targets is None:
        if nominal is None:
            raise ModelError("compensation needs the desired poses: give targets, or the "
                             "nominal model the program was planned on")
        if nominal.n_joints != model.n_joints:
            raise ModelError(f"the nominal model {nominal.name!r} has {nominal.n_joints} "
                             f"joints, the model {model.name!r} has {model.n_joints}",
                             where="nominal")
        targets = forward_kinematics(nominal, q, frame=frame)
        check_values(targets.reshape(len(q), 16), "nominal pose", "pose entry")
        if frame == "world":
            warnings = _base_gap_warnings(model, nominal)
    else:
        targets = _checked_targets(targets, len(q))
    res = replace(inverse_kinematics(model, targets, q, frame=frame, **ik_options),
                  warnings=warnings)
    bad = res.unreached
    if unreached == "best" or bad.size == 0:
        return res
    goal = rigid_rows(targets[bad])  # checked above
    if frame == "world":
        goal = se3.inverse(model.base) @ goal
    pe, re = _sizes(_errors(model, q[bad], goal)[0])
    out_q, out_pe, out_re = res.q.copy(), res.position_error.copy(), res.rotation_error.copy()
    out_q[bad], out_pe[bad], out_re[bad] = q[bad], pe, re
    return replace(res, q=out_q, position_error=out_pe, rotation_error=out_re)
