"""Solvers: the paper's iterated least squares and Levenberg-Marquardt.

Both iterate on the model itself: at each iteration the parameter blocks are
rebuilt at the current model, the step is found in the identifiable subspace of
the scaled Jacobian (see :mod:`poecal.calibration.identification.svd`) and applied through each
block's retraction (``P' = P + p`` of eq 25, with the revolute/prismatic
constraints kept exactly).  When the data cannot determine some directions, one
parameter per unidentifiable direction (the pivot of
:func:`~poecal.calibration.identification.svd.null_pivots`) is held at its starting value and
the rest is solved in full rank (:func:`~poecal.calibration.identification.svd.full_rank_columns`),
so nothing drifts.

Robust losses (Huber, soft-L1, Cauchy) are applied by iteratively reweighting
whole measurements (one weight per pose or per marker reading), with
``scipy.optimize.least_squares``' definitions of ``rho(z)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.parameters import Block, apply_step, hold_priorities
from poecal.calibration.identification.residuals import (
    Sigmas,
    residual_system,
    rows_per_measurement,
)
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.identification.svd import (
    DEFAULT_RTOL,
    ScaledSVD,
    full_rank_columns,
    gram_system,
)
from poecal.calibration.measurements import Measurements
from poecal.errors import PoecalError
from poecal.kinematics.data import Buffers
from poecal.kinematics.model import RobotModel

__all__ = ["Iteration", "SolveOutput", "solve", "LOSSES", "METHODS", "robust_weights",
           "chunk_size", "CHUNK_BYTES", "weighted_gram"]

#: The losses of a fit (``loss``): least squares, or a robust loss (module docstring).
LOSSES = ("linear", "huber", "soft_l1", "cauchy")
#: The solvers (``method``): the paper's iterated least squares, Levenberg-Marquardt.
METHODS = ("ils", "lm")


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
    """Result of :func:`solve`.

    Attributes
    ----------
    model : RobotModel
    blocks : tuple of Block
        Parameter blocks at the solution.
    gram : ndarray, shape (p + 1, p + 1)
        ``A^T A`` of the weighted ``A = [J | r]`` at the solution.
    r : ndarray
        Unweighted scaled residuals at the solution.
    rows_per_measurement : int
    free : ndarray of bool
        Parameters solved for (the others were held: unidentifiable).
    initial_r : ndarray
        Unweighted scaled residuals of the starting model (its errors, without a new
        chain evaluation).
    """

    model: RobotModel
    blocks: tuple[Block, ...]
    gram: np.ndarray
    r: np.ndarray
    rows_per_measurement: int
    history: tuple[Iteration, ...]
    converged: bool
    message: str
    total_step: np.ndarray
    measurement_weights: np.ndarray
    free: np.ndarray
    initial_r: np.ndarray


@dataclass(frozen=True, eq=False)
class _Evaluation:
    model: RobotModel
    blocks: tuple[Block, ...]
    G: np.ndarray  # Gram matrix of [J_w | r_w] with the evaluation's own weights
    r: np.ndarray  # unweighted scaled residuals
    weights: np.ndarray  # robust weights from these residuals
    cost_with: float  # 0.5 sum w_given e^2, with the weights passed in

    @property
    def cost(self) -> float:
        """``0.5 |r_w|^2`` with the evaluation's own weights (the Gram matrix's corner)."""
        return 0.5 * float(self.G[-1, -1])


#: ``evaluate(model, weights) -> _Evaluation``: one chain evaluation with the Jacobian.
Evaluate = Callable[[RobotModel, np.ndarray], _Evaluation]


#: Working memory of one chunk of measurements (row maps, Jacobian and residual rows).
#: 16 MiB (~4,000 poses of a 6-joint arm): the fastest on 100,000 poses here; smaller
#: chunks pay numpy's per-call overhead (1 MiB: 1.6x the time), larger ones fall out of
#: the cache (64 MiB: 1.4x).
CHUNK_BYTES = 16 << 20


def chunk_size(meas: Measurements, blocks: tuple[Block, ...]) -> int:
    """Measurements per chunk so that one chunk's arrays stay within :data:`CHUNK_BYTES`:
    the row maps of the chain's ``n + 3`` poses (``6 k`` each) and the ``p + 1``
    columns of ``[J | r]``, ``k`` rows per measurement, 8 bytes a number."""
    k = rows_per_measurement(meas)
    p = sum(b.size for b in blocks)
    per_measurement = 8 * k * (6 * (meas.q.shape[1] + 3) + p + 1)
    return max(64, CHUNK_BYTES // per_measurement)


def _chunks(meas: Measurements, size: int):
    """``(slice, subset)`` per chunk of ``size`` measurements; the subsets are views, so
    that the data are never held twice."""
    if len(meas) <= size:
        yield slice(0, len(meas)), meas
        return
    for i in range(0, len(meas), size):
        sl = slice(i, min(i + size, len(meas)))
        yield sl, meas.subset(sl)


def weighted_gram(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...],
                  sigmas: Sigmas, weights: np.ndarray | None = None) -> np.ndarray:
    """``[J | r]^T W [J | r]`` of ``blocks`` at ``model``, chunk by chunk as the solver
    forms it (never the whole Jacobian); ``weights`` (N,), one per measurement
    (None: 1)."""
    G = 0.0
    work = Buffers()  # arrays reused from one chunk to the next
    for sl, part in _chunks(meas, chunk_size(meas, blocks)):
        A = residual_system(model, part, blocks, sigmas, work=work)
        G = G + gram_system(A, None if weights is None else np.sqrt(np.asarray(weights)[sl]))
    return G  # type: ignore[return-value]


def _evaluator(meas: Measurements, spec: ParameterSpec, start: RobotModel, sigmas: Sigmas,
               loss: str, f_scale: float, chunk: int | None) -> Evaluate:
    """The residual evaluation of :func:`solve`: chunks folded into ``[J | r]^T [J | r]``.

    ``[J | r]`` of a chunk is one contiguous array
    (:func:`~poecal.calibration.identification.residuals.residual_system`) and its Gram matrix one
    symmetric BLAS product, so each evaluation runs the chain once per measurement
    and never holds the whole Jacobian.
    """
    k = rows_per_measurement(meas)
    work = Buffers()  # arrays reused from one chunk and evaluation to the next

    def evaluate(m: RobotModel, w_given: np.ndarray) -> _Evaluation:
        blocks = spec.build(m, meas, start)
        size = chunk_size(meas, blocks) if chunk is None else chunk
        G = 0.0
        rs, ws = [], []
        cost = 0.0
        for sl, part in _chunks(meas, size):
            A = residual_system(m, part, blocks, sigmas, work=work)
            r = A[-1]
            e2 = np.sum(r * r, axis=0)
            cost += 0.5 * float(w_given[sl] @ e2)
            w = robust_weights(e2 / k / f_scale**2, loss)
            rs.append(r.T.reshape(-1))  # a copy, before the weights scale A
            G = G + gram_system(A, None if loss == "linear" else np.sqrt(w))
            ws.append(w)
        return _Evaluation(m, blocks, G, np.concatenate(rs), np.concatenate(ws), cost)

    return evaluate


def _ils_step(evaluate: Evaluate, cur: _Evaluation, svd: ScaledSVD, free: np.ndarray
              ) -> tuple[np.ndarray, _Evaluation | None]:
    """The paper's Gauss-Newton step (eq 25), halved until it does not raise the cost.

    Returns the step taken and the evaluation there (None if no step was accepted).
    """
    full = np.zeros(free.size)
    full[free] = svd.solve()
    alpha = 1.0
    step = full
    for _ in range(8):
        step = alpha * full
        cand = evaluate(apply_step(cur.model, cur.blocks, step), cur.weights)
        if cand.cost_with <= cur.cost * (1 + 1e-12) or alpha < 0.01:
            return step, cand
        alpha *= 0.5
    return step, None


def _lm_step(evaluate: Evaluate, cur: _Evaluation, svd: ScaledSVD, free: np.ndarray,
             lam: float) -> tuple[np.ndarray, _Evaluation | None, float]:
    """A Levenberg-Marquardt step: damping raised tenfold until the cost goes down.

    Returns the step, the evaluation there (None if none was accepted) and the
    damping for the next iteration.
    """
    step = np.zeros(free.size)
    for _ in range(12):
        step = np.zeros(free.size)
        step[free] = svd.solve(damping=lam * svd.s[0] ** 2)
        cand = evaluate(apply_step(cur.model, cur.blocks, step), cur.weights)
        if cand.cost_with < cur.cost or cur.cost == 0.0:
            return step, cand, max(lam / 10.0, 1e-12)
        lam *= 10.0
    return step, None, lam


def solve(model: RobotModel, meas: Measurements, spec: ParameterSpec, *,
          method: str = "ils", sigmas: Sigmas = Sigmas(), loss: str = "linear",
          f_scale: float = 3.0, rtol: float = DEFAULT_RTOL, max_iterations: int = 50,
          ftol: float = 1e-12, xtol: float = 1e-12, chunk: int | None = None,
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
    chunk : int, optional
        Measurements per block of Jacobian rows (default: :func:`chunk_size`,
        bounded in bytes by :data:`CHUNK_BYTES`).  The Jacobian is never held
        whole: each chunk is folded into the ``(p+1) x (p+1)`` Gram matrix of
        ``[J | r]``, so memory does not grow with the number of measurements
        (beyond the residual vector and the weights, ``k + 1`` numbers per
        measurement).
    """
    if method not in METHODS:
        raise PoecalError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    robust_weights(np.zeros(1), loss)  # validates the name
    evaluate = _evaluator(meas, spec, model, sigmas, loss, f_scale, chunk)
    history: list[Iteration] = []
    lam = 1e-3
    converged = False
    message = "maximum number of iterations reached"
    cur = evaluate(model, np.ones(len(meas)))
    initial_r = cur.r
    p = cur.G.shape[0] - 1
    total = np.zeros(p)
    free = np.ones(p, dtype=bool)
    priority = hold_priorities(cur.blocks)
    for it in range(max_iterations):
        # Parameters the data cannot determine are held at their starting value.
        svd, free = full_rank_columns(cur.G, free, priority, rtol)
        if svd.rank == 0:
            raise PoecalError("no parameter is identifiable from these data")
        cost = cur.cost
        # The Gauss-Newton step would lower the cost by |U^T r|^2 / 2 at most:
        # when that is below ftol, the current point is the solution.
        if it > 0 and 0.5 * float(svd.Utr[: svd.rank] @ svd.Utr[: svd.rank]) <= ftol * cost:
            converged, message = True, "predicted cost decrease below ftol"
            break
        # Candidates are evaluated with their Jacobian, so an accepted step
        # costs one chain evaluation per iteration.
        if method == "ils":
            step, nxt = _ils_step(evaluate, cur, svd, free)
        else:
            step, nxt, lam = _lm_step(evaluate, cur, svd, free, lam)
        # Steps measured in the column-scaled variables (units of residual
        # change), the same for the step and for the total, as xtol needs.
        norms = np.zeros(p)
        norms[free] = np.where(svd.col_scale > 0, 1.0 / np.where(svd.col_scale > 0,
                                                                 svd.col_scale, 1.0), 0.0)
        scaled_step = float(np.linalg.norm(step * norms))
        info = Iteration(it, cost, scaled_step, 0.0 if method == "ils" else lam, nxt is not None)
        history.append(info)
        if callback is not None:
            callback(info)
        if nxt is None:
            converged, message = True, "no step lowers the cost further"
            break
        total = total + step
        cur = nxt
        if cost - nxt.cost_with <= ftol * max(cost, 1e-300):
            converged, message = True, "relative cost decrease below ftol"
            break
        if scaled_step <= xtol * (xtol + float(np.linalg.norm(total * norms))):
            converged, message = True, "step below xtol"
            break
    history.append(Iteration(len(history), cur.cost, 0.0, 0.0, True))
    return SolveOutput(model=cur.model, blocks=cur.blocks, gram=cur.G, r=cur.r,
                       rows_per_measurement=rows_per_measurement(meas),
                       history=tuple(history), converged=converged, message=message,
                       total_step=total, measurement_weights=cur.weights, free=free,
                       initial_r=initial_r)

