"""Measurement planning: which N configurations to measure (optimal experimental design).

The calibration is linearized at the nominal model.  Configuration ``i`` gives the
scaled Jacobian rows ``A_i`` (``k x p``, the rows of
:func:`~poecal.calibration.residuals.residual_blocks` divided by their sigmas; ``k``
is 6 for a pose, 3 per measured marker), a design ``X`` the information
``sum_{i in X} A_i^T A_i``.  Columns are scaled by ``D``, 1 / their RMS norm over the
candidates (one scaling for every design, so criteria compare), and the information
is restricted to the identifiable subspace: ``P`` (``p x r``), the right singular
vectors of the scaled candidate pool above the rank threshold, ``r`` checked against
:func:`~poecal.calibration.analysis.expected_rank`.  With ``B_i = A_i D P`` (``k x r``)
a design has the information ``M = sum B_i^T B_i`` and the parameter covariance
``D P M^-1 P^T D`` (for an estimable quantity such as a predicted position, the same
as :func:`~poecal.calibration.analysis.analyze`'s, which holds redundant parameters).

Criteria (:data:`CRITERIA`):

* ``I`` (default; I- or V-optimality, Atkinson, Donev & Tobias, *Optimum Experimental
  Designs*, 2007, sec. 10.6): the mean predicted position variance over the workspace,
  ``mean_e trace(K_e M^-1 K_e^T) = trace(M^-1 W)``, ``K_e = J_p(e) D P`` the point
  Jacobian at evaluation point ``e`` (random configurations within the joint limits;
  the measured markers, or the tool point for poses), ``W = mean_e K_e^T K_e``: the
  mean of :func:`~poecal.calibration.analysis.predicted_position_std` squared (m^2).
* ``D`` (Kiefer & Wolfowitz 1959): ``log det M``.
* ``O1`` (Borm & Menq 1991): ``(s_1 ... s_r)^(1/r) / sqrt(m)``, the singular values of
  the column-scaled Jacobian in the identifiable subspace (columns of unit RMS norm
  over the ``N`` configurations, as ``analyze`` scales them) and ``m`` measurements:
  ``exp(log det M / 2r) / sqrt(N m)``, so at a given ``N`` it ranks designs as ``D``.
* ``O3`` (Nahvi & Hollerbach 1996; E-optimality): the smallest of those singular
  values, ``sqrt(lambda_min(M) / N)``.

All candidates are scored in one batched call.  Adding the rows ``B`` of one
configuration (``S = B M^-1 B^T``, ``k x k``): ``log det(M + B^T B) = log det M + log
det(I + S)`` (matrix determinant lemma) and ``trace((M + B^T B)^-1 W) = I - trace((I +
S)^-1 B H B^T)``, ``H = M^-1 W M^-1`` (Woodbury); deleting, ``I - S`` and the opposite
sign.  ``O3`` has no low-rank formula: one batched ``eigvalsh`` of the updated
matrices.  ``M^-1`` is recomputed from the design after every change (no drift).

The exchange is DETMAX (Mitchell, Technometrics 16, 1974): a sequential D-optimal
start (a tiny ridge while ``M`` is singular), then excursions -- add the best ``d``
candidates one at a time, then delete the ``d`` points whose removal hurts least
(or delete first, then add) -- kept when they improve the criterion; after a failed
excursion ``d`` grows, up to ``max_depth``.  ``I`` and ``O3`` start from the
D-optimal design.  A design holds distinct configurations, optionally at least
``min_distance`` apart (Euclidean, revolute joints, rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.analysis import expected_rank
from poecal.calibration.measurements import Measurements
from poecal.calibration.parameters import Block
from poecal.calibration.planning.workspace import (
    Stages,
    Tracker,
    candidate_configurations,
    joint_bounds,
    measured_points,
    planned_measurements,
)
from poecal.calibration.residuals import Sigmas, require_sigmas, residual_blocks
from poecal.calibration.schema import PlanDict
from poecal.calibration.spec import ParameterSpec
from poecal.calibration.svd import DEFAULT_RTOL
from poecal.errors import DataError, IdentifiabilityError
from poecal.kinematics import checks
from poecal.kinematics.model import RobotModel
from poecal.numbers import short

__all__ = ["CRITERIA", "DesignSpace", "Plan", "design_space", "exchange", "update_objectives",
           "plan_configurations"]

CRITERIA = ("I", "D", "O1", "O3")


@dataclass(frozen=True, eq=False)
class DesignSpace:
    """The linearized calibration at every candidate (module docstring).

    Attributes
    ----------
    q : ndarray, shape (C, n)
        The candidate configurations; a design is an index array into them.
    rows : ndarray, shape (C, k, r)
        Each candidate's ``B_i = A_i D P``.
    weight : ndarray, shape (r, r)
        ``W``: the I-criterion is ``trace(M^-1 W)`` (m^2).
    basis : ndarray, shape (p, r)
        ``D P``: the parameters are ``basis @ reduced``.
    blocks : tuple of Block
        The parameter blocks of ``model`` that were linearized.
    model : RobotModel
    kind : {"pose", "position"}
    markers : ndarray of int
        The measured points (model marker indices, ``-1`` the tool origin; empty for poses).
    rank, expected_rank : int
        Dimension of the identifiable subspace; what generic data reach.
    revolute : ndarray of bool, shape (n,)
        The joints counted in the distance between configurations.
    """

    q: np.ndarray
    rows: np.ndarray
    weight: np.ndarray
    basis: np.ndarray
    blocks: tuple[Block, ...]
    model: RobotModel
    kind: str
    markers: np.ndarray
    rank: int
    expected_rank: int
    revolute: np.ndarray

    def information(self, design: np.ndarray) -> np.ndarray:
        """``M = sum_{i in design} B_i^T B_i``, ``(r, r)``."""
        B = self.rows[np.asarray(design, int)].reshape(-1, self.rank)
        return B.T @ B

    def covariance(self, design: np.ndarray) -> np.ndarray:
        """Parameter covariance ``D P M^-1 P^T D`` of a design, ``(p, p)``."""
        return self.basis @ np.linalg.solve(self.information(design), self.basis.T)

    def objective(self, M: np.ndarray, criterion: str) -> float:
        """The criterion of ``M``, lower is better (``inf`` if singular): ``I``;
        ``-log det M`` (``D``, ``O1``); ``-lambda_min(M)`` (``O3``)."""
        if criterion == "O3":
            return -float(np.linalg.eigvalsh(M)[0])
        try:
            L = np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            return float("inf")
        if criterion == "I":
            Li = np.linalg.solve(L, np.eye(self.rank))
            return float(np.trace(Li @ self.weight @ Li.T))
        return -2.0 * float(np.sum(np.log(np.diag(L))))

    def value(self, design: np.ndarray, criterion: str) -> float:
        """A design's criterion as reported: ``I`` (m^2), ``D`` (log det M), ``O1``, ``O3``."""
        n, obj = len(design), self.objective(self.information(design), criterion)
        if criterion in ("I", "D"):
            return obj if criterion == "I" else -obj
        if criterion == "O1":
            return float(np.exp(-obj / (2 * self.rank)) / np.sqrt(n * n * max(self.markers.size,
                                                                                1)))
        return float(np.sqrt(max(-obj, 0.0) / n))


def design_space(model: RobotModel, candidates: np.ndarray, *, evaluation: np.ndarray,
                 kind: str | None = None, markers=None, parameters: str | ParameterSpec = "full",
                 sigmas: Sigmas = Sigmas(), rtol: float = DEFAULT_RTOL) -> DesignSpace:
    """Linearize the calibration of ``parameters`` at the ``candidates`` ``(C, n)``, and
    the I-criterion's weight at the ``evaluation`` configurations ``(E, n)``."""
    kind, idx = measured_points(model, kind, markers)
    pool = planned_measurements(model, candidates, kind, markers)
    spec = parameters if isinstance(parameters, ParameterSpec) else ParameterSpec.named(parameters)
    model, spec = spec.for_data(model, pool)
    blocks = spec.build(model, pool)
    C = len(candidates)
    A = np.moveaxis(residual_blocks(model, pool, blocks, sigmas)[1], -1, 0)
    A = A.reshape(C, -1, A.shape[-1])  # (C, k, p): each configuration's rows
    G = np.einsum("cki,ckj->ij", A, A) / C
    norms = np.sqrt(np.maximum(np.diag(G), 0.0))
    D = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
    lam, V = np.linalg.eigh(G * np.outer(D, D))
    s = np.sqrt(np.maximum(lam[::-1], 0.0))
    rank = int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0
    expected = expected_rank(model, pool, spec, sigmas, rtol)
    if rank < expected:
        raise IdentifiabilityError(
            f"the {C} candidate configurations determine only {rank} of the {expected} "
            "identifiable parameters: widen the constraints or measure other markers")
    basis = D[:, None] * V[:, ::-1][:, :rank]
    pts = idx if idx.size else np.array([-1])  # unscaled point Jacobians at the evaluation
    ev = Measurements.from_positions(np.repeat(evaluation, pts.size, axis=0),
                                     np.zeros((len(evaluation) * pts.size, 3)),
                                     np.tile(pts, len(evaluation)))
    K = np.moveaxis(residual_blocks(model, ev, blocks, None)[1], -1, 0) @ basis  # (E, 3, r)
    return DesignSpace(np.array(candidates, float), A @ basis,
                       np.einsum("eki,ekj->ij", K, K) / len(K), basis, blocks, model, kind,
                       idx, rank, expected, np.array([j.type != "prismatic"
                                                      for j in model.joints]))


def _inverse(M: np.ndarray) -> np.ndarray | None:
    try:
        Li = np.linalg.inv(np.linalg.cholesky(M))
    except np.linalg.LinAlgError:
        return None
    return Li.T @ Li


def update_objectives(space: DesignSpace, M: np.ndarray, index: np.ndarray, criterion: str,
                      sign: int = 1) -> np.ndarray:
    """The objective of ``M`` plus (``sign=1``) or less (``-1``) the rows of each
    configuration ``index``, all at once ``(len(index),)``: determinant lemma (D, O1),
    Woodbury (I), batched eigenvalues (O3); ``inf`` where the result is singular."""
    B = space.rows[index]
    Bt = np.swapaxes(B, 1, 2)
    if criterion == "O3":
        return -np.linalg.eigvalsh(M + sign * (Bt @ B))[:, 0]
    Minv = _inverse(M)
    if Minv is None:
        return np.full(len(B), np.inf)
    S = np.eye(B.shape[1]) + sign * (B @ Minv @ Bt)  # I +- B M^-1 B^T
    det_sign, logdet = np.linalg.slogdet(S)
    bad = (det_sign <= 0) | (logdet < np.log(1e-10))
    if criterion == "I":
        S[bad] = np.eye(B.shape[1])
        T = B @ (Minv @ space.weight @ Minv) @ Bt
        out = np.trace(Minv @ space.weight) - sign * np.trace(np.linalg.solve(S, T),
                                                               axis1=1, axis2=2)
    else:
        out = space.objective(M, "D") - logdet
    return np.where(bad, np.inf, out)


def _add(space: DesignSpace, design: np.ndarray, criterion: str, min_distance: float,
         ridge: float) -> np.ndarray | None:
    """``design`` and its best allowed candidate (while ``M`` is singular: the best for
    ``log det(M + ridge I)``, the sequential D-optimal start); None if none is allowed."""
    ok = np.ones(len(space.q), dtype=bool)
    ok[design] = False
    if min_distance > 0 and len(design):
        d = space.q[:, None, space.revolute] - space.q[design][None, :, space.revolute]
        ok &= np.all(np.linalg.norm(d, axis=-1) >= min_distance, axis=1)
    cand = np.flatnonzero(ok)
    if not cand.size:
        return None
    M = space.information(design)
    if _inverse(M) is None:
        M, criterion = M + ridge * np.eye(space.rank), "D"
    return np.append(design, cand[int(np.argmin(update_objectives(space, M, cand, criterion)))])


def _drop(space: DesignSpace, design: np.ndarray, criterion: str) -> np.ndarray | None:
    scores = update_objectives(space, space.information(design), design, criterion, -1)
    return np.delete(design, int(np.argmin(scores))) if np.isfinite(scores).any() else None


def _excursions(space: DesignSpace, design: np.ndarray, criterion: str, min_distance: float,
                ridge: float, max_depth: int) -> tuple[np.ndarray, int]:
    best = space.objective(space.information(design), criterion)
    depth, accepted = 1, 0
    for _ in range(500):  # a bound; each accepted excursion improves the criterion
        if depth > max_depth:
            break
        improved = False
        for up in (True, False):  # up to n + depth and back, or down to n - depth and back
            trial: np.ndarray | None = design
            for adding in [up] * depth + [not up] * depth:
                trial = (_add(space, trial, criterion, min_distance, ridge) if adding
                         else _drop(space, trial, criterion))
                if trial is None:
                    break
            if trial is None or _inverse(space.information(trial)) is None:
                continue
            f = space.objective(space.information(trial), criterion)
            if f < best - 1e-9 * abs(best):
                design, best, improved = trial, f, True
                break
        depth = 1 if improved else depth + 1
        accepted += improved
    return design, accepted


def exchange(space: DesignSpace, n: int, criterion: str = "I", *, min_distance: float = 0.0,
             max_depth: int = 4) -> tuple[np.ndarray, int]:
    """DETMAX (module docstring): ``n`` candidate indices, sorted, and the number of
    excursions that improved the design."""
    if criterion not in CRITERIA:
        raise DataError(f"unknown criterion {criterion!r}; choose {', '.join(CRITERIA)}",
                        where="criterion")
    ridge = 1e-8 * np.trace(space.information(np.arange(len(space.q)))) / len(space.q)
    design = np.zeros(0, dtype=int)
    while len(design) < n:
        design = _add(space, design, "D", min_distance, ridge)
        if design is None:
            raise DataError(f"fewer than {n} of the {len(space.q)} candidates are at least "
                            f"{short(min_distance, 'deg', 6)} deg apart", where="min_distance")
    if _inverse(space.information(design)) is None:
        reached = np.linalg.matrix_rank(space.information(design), hermitian=True)
        raise DataError(f"{n} configurations determine only {reached} of the {space.rank} "
                        "identifiable parameters; plan more", where="n")
    accepted = 0
    for crit in ("D",) + ((criterion,) if criterion in ("I", "O3") else ()):
        design, k = _excursions(space, design, crit, min_distance, ridge, max_depth)
        accepted += k
    return np.sort(design), accepted


@dataclass(frozen=True, eq=False)
class Plan:
    """A measurement plan and what it is predicted to achieve (:func:`plan_configurations`).

    Attributes
    ----------
    q : ndarray, shape (N, n)
        The configurations to measure (rad; m for prismatic joints).
    criterion : str
    value : float
        The plan's criterion (:meth:`DesignSpace.value`).
    position_std_rms : float
        ``sqrt(I)``: the RMS predicted 1-sigma position error over the workspace (m).
    random_value, random_position_std_rms : float
        The same, median over ``random_draws`` random N-subsets of the candidates.
    random_draws : int
        Subsets drawn per count: ``random_draws``, or 1 when the plan takes every candidate
        (then the only N-subset is the plan's).
    random_equivalent : int or None
        The fewest random candidates whose median ``sqrt(I)`` reaches
        ``position_std_rms``; None if not even all of them do.
    stages : tuple of (constraint, description, remaining)
        The candidates left after each constraint.
    excursions : int
        DETMAX excursions that improved the design.
    n_evaluation : int
        Configurations the I-criterion averages over.
    space : DesignSpace
    """

    q: np.ndarray
    criterion: str
    value: float
    position_std_rms: float
    random_value: float
    random_position_std_rms: float
    random_draws: int
    random_equivalent: int | None
    stages: Stages
    excursions: int
    n_evaluation: int
    space: DesignSpace

    def as_dict(self) -> PlanDict:
        sp = self.space
        return {
            "kind": sp.kind, "markers": ["" if k < 0 else sp.model.marker_names[k]
                                         for k in sp.markers],
            "configurations": len(self.q), "parameters": int(sp.basis.shape[0]),
            "rank": sp.rank, "expected_rank": sp.expected_rank, "candidates": len(sp.q),
            "constraints": [{"constraint": a, "description": b, "remaining": c}
                            for a, b, c in self.stages],
            "criterion": self.criterion, "value": self.value,
            "position_std_rms": self.position_std_rms, "random_value": self.random_value,
            "random_position_std_rms": self.random_position_std_rms,
            "random_draws": self.random_draws, "random_equivalent": self.random_equivalent,
            "evaluation_configurations": self.n_evaluation, "excursions": self.excursions,
            "q": self.q.tolist()}


def _random_median(space: DesignSpace, n: int, rng: np.random.Generator, draws: int,
                   criterion: str) -> float:
    """Median criterion of ``draws`` random ``n``-subsets of the candidates."""
    C = len(space.q)
    return float(np.median([space.value(rng.choice(C, n, replace=False), criterion)
                            for _ in range(draws if n < C else 1)]))


#: Relative tolerance of "reaches the plan's accuracy": the same configurations in another
#: order sum to another last bit (all the candidates when the plan takes them all).
REACH_RTOL = 1e-9


def _random_equivalent(space: DesignSpace, n: int, accuracy: float, rng: np.random.Generator,
                       draws: int) -> int | None:
    """Fewest random candidates (>= n) whose median ``sqrt(I)`` reaches ``accuracy``
    (within :data:`REACH_RTOL`): doubling, then bisection; None if all the candidates
    do not."""
    C = len(space.q)

    def good(m: int) -> bool:
        return np.sqrt(_random_median(space, m, rng, draws, "I")) <= accuracy * (1 + REACH_RTOL)

    lo, hi = n - 1, n
    while not good(hi):
        if hi == C:
            return None
        lo, hi = hi, min(2 * hi, C)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if good(mid) else (mid, hi)
    return hi


def plan_configurations(model: RobotModel, n: int, *, kind: str | None = None, markers=None,
                        parameters: str | ParameterSpec = "full", criterion: str = "I",
                        candidates: np.ndarray | None = None, n_candidates: int = 2000,
                        margin: float = 0.05, tracker: Tracker | None = None,
                        min_distance: float = 0.0, sigmas: Sigmas = Sigmas(),
                        n_evaluation: int = 500, random_draws: int = 20,
                        rng: np.random.Generator | None = None) -> Plan:
    """``n`` configurations to measure to calibrate ``parameters`` (module docstring).

    The candidates are ``candidates`` ``(C, n_joints)`` or ``n_candidates`` random
    draws, kept if a ``margin`` (fraction of each range) inside the joint limits and
    visible to the ``tracker``; chosen ones are ``min_distance`` (rad) apart.  ``I``
    averages over ``n_evaluation`` random configurations within the limits.  ``kind``
    and ``markers`` as in :func:`planned_measurements`; ``rng`` defaults to seed 0.
    Errors name the argument at fault in ``where``.
    """
    checks.require_model(model)
    n = checks.require_count(n, "n")
    if candidates is not None:
        candidates = checks.require_array(
            candidates, "candidates", (None, model.n_joints), what="joint values",
            hint=checks.file_hint(candidates, "read it with poecal.load_joints({}, model)"))
    n_candidates = checks.require_count(n_candidates, "n_candidates")
    margin = checks.require_number(margin, "margin", 0.0, 0.5, below=True)
    checks.require_type(tracker, Tracker, "tracker", "a Tracker or None", "e.g. poecal."
                        "Tracker(position=(2.5, 0, 0.8), range_m=(1.5, 6))", optional=True)
    min_distance = checks.require_number(min_distance, "min_distance", 0.0, unit="rad")
    require_sigmas(sigmas)
    n_evaluation = checks.require_count(n_evaluation, "n_evaluation")
    random_draws = checks.require_count(random_draws, "random_draws")
    rng = checks.require_rng(rng, default_seed=0)
    if criterion not in CRITERIA:
        raise DataError(f"unknown criterion {criterion!r}; choose {', '.join(CRITERIA)}",
                        where="criterion")
    q, stages = candidate_configurations(model, n_candidates, rng, margin=margin,
                                         tracker=tracker, kind=kind, markers=markers,
                                         given=candidates)
    for name, _, left in stages:
        if left < n:
            told = ", ".join(f"{c} {d}" for _, d, c in stages)
            raise DataError(f"only {stages[-1][2]} candidate configurations are left ({told}); "
                            f"{n} are needed", where=name)
    lo, hi = joint_bounds(model)
    space = design_space(model, q, evaluation=rng.uniform(lo, hi, (n_evaluation, len(lo))),
                         kind=kind, markers=markers, parameters=parameters, sigmas=sigmas)
    k = space.rows.shape[1]
    if n * k < space.rank:
        raise DataError(f"{n} configurations give {n * k} equations for {space.rank} "
                        f"identifiable parameters; plan at least {-(-space.rank // k)}", where="n")
    design, accepted = exchange(space, n, criterion, min_distance=min_distance)
    acc = float(np.sqrt(space.value(design, "I")))
    rand = np.random.default_rng(rng.integers(2**63))
    random_acc = float(np.sqrt(_random_median(space, n, rand, random_draws, "I")))
    random_value = (random_acc**2 if criterion == "I" else
                    _random_median(space, n, rand, random_draws, criterion))
    return Plan(space.q[design], criterion, space.value(design, criterion), acc, random_value,
                random_acc, random_draws if n < len(space.q) else 1,
                _random_equivalent(space, n, acc, rand, random_draws),
                stages, accepted, n_evaluation, space)
