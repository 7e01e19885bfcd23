"""Solvers: the paper's iterated least squares and Levenberg-Marquardt.

Both iterate on the model itself: at each iteration the parameter blocks are
rebuilt at the current model, the step is found in the identifiable subspace of
the scaled Jacobian (see :mod:`poecal.calibration.identifiability`) and applied
through each block's retraction (``P' = P + p`` of eq 25, with the
revolute/prismatic constraints kept exactly).  When the data cannot determine
some directions, one parameter per unidentifiable direction (the pivot of
:func:`~poecal.calibration.identifiability.null_pivots`) is held at its
starting value and the rest is solved in full rank, so nothing drifts.

Robust losses (Huber, soft-L1, Cauchy) are applied by iteratively reweighting
whole measurements (one weight per pose or per marker reading), with
``scipy.optimize.least_squares``' definitions of ``rho(z)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from poecal.calibration.identifiability import ScaledSVD, null_pivots, scaled_svd
from poecal.calibration.measurements import Measurements
from poecal.calibration.parameters import Block
from poecal.calibration.residuals import Residuals, Weights, residuals
from poecal.calibration.spec import ParameterSpec
from poecal.errors import PoecalError
from poecal.kinematics.model import RobotModel

__all__ = ["Iteration", "SolveOutput", "solve", "LOSSES", "robust_weights"]

LOSSES = ("linear", "huber", "soft_l1", "cauchy")


def robust_weights(z: np.ndarray, loss: str) -> np.ndarray:
    """``rho'(z)`` for ``z = (e / f_scale)^2`` -- the IRLS weight of each measurement."""
    if loss == "linear":
        return np.ones_like(z)
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "cauchy":
        return 1.0 / (1.0 + z)
    raise PoecalError(f"unknown loss {loss!r}; choose one of {', '.join(LOSSES)}")


@dataclass(frozen=True)
class Iteration:
    """One solver iteration: cost before the step, step size, damping."""

    iteration: int
    cost: float
    step_norm: float
    damping: float
    accepted: bool


@dataclass(frozen=True, eq=False)
class SolveOutput:
    model: RobotModel
    blocks: tuple[Block, ...]
    svd: ScaledSVD
    residuals: Residuals
    history: tuple[Iteration, ...]
    converged: bool
    message: str
    total_step: np.ndarray
    measurement_weights: np.ndarray
    free: np.ndarray


def _apply(model: RobotModel, blocks: tuple[Block, ...], dp: np.ndarray) -> RobotModel:
    pos = 0
    for b in blocks:
        model = b.apply(model, dp[pos : pos + b.size])
        pos += b.size
    return model


def _weighted(res: Residuals, w_meas: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    w_rows = np.repeat(np.sqrt(w_meas), res.rows_per_measurement)
    J = None if res.J is None else res.J * w_rows[:, None]
    return res.r * w_rows, J


def solve(model: RobotModel, meas: Measurements, spec: ParameterSpec, *,
          method: str = "ils", weights: Weights = Weights(), loss: str = "linear",
          f_scale: float = 3.0, rtol: float = 1e-9, max_iterations: int = 50,
          ftol: float = 1e-12, xtol: float = 1e-12,
          callback: Callable[[Iteration], None] | None = None) -> SolveOutput:
    """Minimize the scaled residuals of ``meas`` over the blocks of ``spec``.

    Parameters
    ----------
    method : {"ils", "lm"}
        ``"ils"``: the paper's iterated least squares (Gauss-Newton, eq 25),
        with step halving if a step increases the cost.  ``"lm"``:
        Levenberg-Marquardt with the analytic Jacobian.
    loss : {"linear", "huber", "soft_l1", "cauchy"}
    f_scale : float
        Scaled residual (per measurement, in sigmas) where the robust loss bends.
    rtol : float
        Relative singular-value threshold of the identifiable subspace.
    ftol, xtol : float
        Stop when the relative cost decrease is below ``ftol`` or the scaled
        step below ``xtol`` times the scaled parameter size.
    """
    if method not in ("ils", "lm"):
        raise PoecalError(f"unknown method {method!r}; choose 'ils' or 'lm'")
    robust_weights(np.zeros(1), loss)  # validates the name
    rpm = 6 if meas.kind == "pose" else 3
    history: list[Iteration] = []
    w_meas = np.ones(len(meas))
    lam = 1e-3
    converged = False
    message = "maximum number of iterations reached"
    start = model
    blocks = spec.build(model, meas, start)
    res = residuals(model, meas, blocks, weights)
    total = np.zeros(res.J.shape[1])

    def reweight(r: np.ndarray) -> np.ndarray:
        e2 = np.sum(r.reshape(-1, rpm) ** 2, axis=1) / rpm
        return robust_weights(e2 / f_scale**2, loss)

    def cost_of(r: np.ndarray, w: np.ndarray) -> float:
        return 0.5 * float(np.sum(w * np.sum(r.reshape(-1, rpm) ** 2, axis=1)))

    # Parameters the data cannot determine are held at their starting value:
    # the pivots of the null space (see describe_null_space) leave the problem.
    free = np.ones(total.size, dtype=bool)
    priority = np.concatenate([np.full(b.size, b.hold_priority) for b in blocks])

    def reduced_svd(J: np.ndarray, r: np.ndarray) -> ScaledSVD:
        while True:
            svd = scaled_svd(J[:, free], rtol, r)
            if svd.rank == 0:
                raise PoecalError("no parameter is identifiable from these data")
            if svd.rank == int(free.sum()):
                return svd
            idx = np.flatnonzero(free)
            free[idx[null_pivots(svd, priority[free])]] = False

    for it in range(max_iterations):
        if loss != "linear":
            w_meas = reweight(res.r)
        r, J = _weighted(res, w_meas)
        svd = reduced_svd(J, r)
        cost = 0.5 * float(r @ r)
        accepted = False
        step = np.zeros_like(total)
        new_model, new_res, new_blocks = model, res, blocks
        # Candidates are evaluated with their Jacobian, so an accepted step
        # costs one chain evaluation per iteration.
        if method == "ils":
            alpha = 1.0
            full = np.zeros_like(total)
            full[free] = svd.solve()
            for _ in range(8):
                step = alpha * full
                cand = _apply(model, blocks, step)
                cblocks = spec.build(cand, meas, start)
                cres = residuals(cand, meas, cblocks, weights)
                if cost_of(cres.r, w_meas) <= cost * (1 + 1e-12) or alpha < 0.01:
                    accepted = True
                    new_model, new_res, new_blocks = cand, cres, cblocks
                    break
                alpha *= 0.5
        else:
            for _ in range(12):
                step = np.zeros_like(total)
                step[free] = svd.solve(damping=lam * svd.s[0] ** 2)
                cand = _apply(model, blocks, step)
                cblocks = spec.build(cand, meas, start)
                cres = residuals(cand, meas, cblocks, weights)
                if cost_of(cres.r, w_meas) < cost or cost == 0.0:
                    accepted = True
                    new_model, new_res, new_blocks = cand, cres, cblocks
                    lam = max(lam / 10.0, 1e-12)
                    break
                lam *= 10.0
        scaled_step = float(np.linalg.norm(step[free] / np.where(svd.col_scale > 0,
                                                                   svd.col_scale, 1)))
        info = Iteration(it, cost, scaled_step, 0.0 if method == "ils" else lam, accepted)
        history.append(info)
        if callback is not None:
            callback(info)
        if not accepted:
            converged = True
            message = "no step lowers the cost further"
            break
        total = total + step
        model, blocks, res = new_model, new_blocks, new_res
        new_cost = cost_of(res.r, w_meas)
        if cost - new_cost <= ftol * max(cost, 1e-300):
            converged, message = True, "relative cost decrease below ftol"
            break
        if scaled_step <= xtol * (1.0 + float(np.linalg.norm(total))):
            converged, message = True, "step below xtol"
            break
    if loss != "linear":
        w_meas = reweight(res.r)
    r, J = _weighted(res, w_meas)
    svd = scaled_svd(J, rtol, r)
    history.append(Iteration(len(history), 0.5 * float(r @ r), 0.0, 0.0, True))
    return SolveOutput(model=model, blocks=blocks, svd=svd, residuals=res,
                       history=tuple(history), converged=converged, message=message,
                       total_step=total, measurement_weights=w_meas, free=free)
