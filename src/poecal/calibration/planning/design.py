"""The linearized calibration at the candidates, the design criteria and their updates.

The calibration is linearized at the nominal model.  Configuration ``i`` gives the
scaled Jacobian rows ``A_i`` (``k x p``, the rows of
:func:`~poecal.calibration.identification.residuals.residual_blocks` divided by their sigmas; ``k``
is 6 for a pose, 3 per measured marker, 2 per target point an image sees), a design
``X`` the information ``sum_{i in X} A_i^T A_i``.  Columns are scaled by ``D``, 1 / their
RMS norm over the candidates (one scaling for every design, so criteria compare), and
the information is restricted to the identifiable subspace: ``P`` (``p x r``), the right singular
vectors of the scaled candidate pool above the rank threshold, ``r`` checked against
:func:`~poecal.calibration.identifiability.analysis.expected_rank`.
With ``B_i = A_i D P`` (``k x r``)
a design has the information ``M = sum B_i^T B_i`` and the parameter covariance
``D P M^-1 P^T D`` (for an estimable quantity such as a predicted position, the same
as :func:`~poecal.calibration.identifiability.analysis.analyze`'s,
which holds redundant parameters).  Only ``B_i^T B_i`` enters the criteria and their
updates, so where a configuration's rows outnumber the rank of its information (an
image: a hundred rows of corners, the rank of a pose), :attr:`DesignSpace.rows` holds
the smaller factor ``sqrt(L) V^T`` of ``B_i^T B_i = V L V^T`` instead, as many rows as
the largest such rank (images that see fewer points are padded with zero rows first).

Criteria (:data:`CRITERIA`):

* ``I`` (default; I- or V-optimality, Atkinson, Donev & Tobias, *Optimum Experimental
  Designs*, 2007, sec. 10.6): the mean predicted position variance over the workspace,
  ``mean_e trace(K_e M^-1 K_e^T) = trace(M^-1 W)``, ``K_e = J_p(e) D P`` the point
  Jacobian at evaluation point ``e`` (random configurations within the joint limits;
  the measured markers, or the tool point for poses), ``W = mean_e K_e^T K_e``: the
  mean of :func:`~poecal.calibration.identifiability.analysis.predicted_position_std` squared (m^2).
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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.identifiability.analysis import expected_rank
from poecal.calibration.identification.parameters import Block
from poecal.calibration.identification.residuals import Sigmas, residual_blocks
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.identification.svd import DEFAULT_RTOL
from poecal.calibration.measurements import Measurements
from poecal.calibration.planning.workspace import measured_points, planned_rows
from poecal.errors import IdentifiabilityError
from poecal.geometry.target import Target
from poecal.kinematics.model import RobotModel

__all__ = ["CRITERIA", "DesignSpace", "design_space", "spd_inverse", "update_objectives"]

#: The design criteria a plan minimizes or maximizes (module docstring); ``"I"`` is the default.
CRITERIA = ("I", "D", "O1", "O3")


@dataclass(frozen=True, eq=False)
class DesignSpace:
    """The linearized calibration at every candidate (module docstring).

    Attributes
    ----------
    q : ndarray, shape (C, n)
        The candidate configurations; a design is an index array into them.
    rows : ndarray, shape (C, k, r)
        Each candidate's ``B_i = A_i D P`` (or a factor of the same ``B_i^T B_i`` with
        fewer rows: module docstring).
    weight : ndarray, shape (r, r)
        ``W``: the I-criterion is ``trace(M^-1 W)`` (m^2).
    basis : ndarray, shape (p, r)
        ``D P``: the parameters are ``basis @ reduced``.
    blocks : tuple of Block
        The parameter blocks of ``model`` that were linearized.
    model : RobotModel
    kind : {"pose", "position", "pixel"}
    markers : ndarray of int
        The measured points (model marker indices, ``-1`` the tool origin; empty for poses
        and image points).
    rank, expected_rank : int
        Dimension of the identifiable subspace; what generic data reach.
    revolute : ndarray of bool, shape (n,)
        The joints counted in the distance between configurations.
    target : Target or None
        The target the images see (image points).
    setup : str or None
        Image points: ``"eye-in-hand"`` or ``"eye-to-hand"``.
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
    target: Target | None = None
    setup: str | None = None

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
                 sigmas: Sigmas = Sigmas(), rtol: float = DEFAULT_RTOL,
                 target: Target | None = None, setup: str = "eye-in-hand") -> DesignSpace:
    """Linearize the calibration of ``parameters`` at the ``candidates`` ``(C, n)``, and
    the I-criterion's weight at the ``evaluation`` configurations ``(E, n)``; image
    points of ``target`` in ``setup`` given a target
    (:func:`~poecal.calibration.planning.workspace.planned_measurements`)."""
    kind, idx = measured_points(model, kind, markers, target)
    pool, owner = planned_rows(model, candidates, kind, markers, target=target, setup=setup)
    spec = parameters if isinstance(parameters, ParameterSpec) else ParameterSpec.named(parameters)
    model, spec = spec.for_data(model, pool)
    blocks = spec.build(model, pool)
    C = len(candidates)
    A = _per_candidate(np.moveaxis(residual_blocks(model, pool, blocks, sigmas)[1], -1, 0),
                       owner, C)  # (C, k, p): each configuration's rows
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
    return DesignSpace(np.array(candidates, float), _folded(A @ basis),
                       np.einsum("eki,ekj->ij", K, K) / len(K), basis, blocks, model, kind,
                       idx, rank, expected, np.array([j.type != "prismatic"
                                                      for j in model.joints]),
                       target, setup if target is not None else None)


def _per_candidate(rows: np.ndarray, owner: np.ndarray, C: int) -> np.ndarray:
    """``(C, k, p)`` from the measurements' rows ``(M, j, p)`` of the candidates
    ``owner`` ``(M,)`` (ascending): each candidate's ``j x`` its count of rows, padded
    with zero rows to the most any candidate has (zero rows add no information)."""
    counts = np.bincount(owner, minlength=C)
    if np.all(counts == counts[0]):
        return rows.reshape(C, -1, rows.shape[-1])
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out = np.zeros((C, int(counts.max()), *rows.shape[1:]))
    out[owner, np.arange(len(owner)) - first[owner]] = rows
    return out.reshape(C, -1, rows.shape[-1])


def _folded(B: np.ndarray) -> np.ndarray:
    """``B`` ``(C, k, r)``, or where the rank of the candidates' information is below
    ``k`` the factor ``sqrt(L) V^T`` of ``B_i^T B_i = V L V^T`` with as many rows as the
    largest rank (module docstring): the same information and criteria, fewer rows."""
    C, k, r = B.shape
    if k <= 6:  # a pose's rows, or fewer: as they are
        return B
    lam, V = np.linalg.eigh(np.einsum("cki,ckj->cij", B, B))  # ascending
    lam = np.maximum(lam, 0.0)
    tol = 1e-12 * float(lam[:, -1].max()) if lam.size else 0.0
    keep = int((lam > tol).sum(axis=1).max()) if lam.size else 0
    if keep >= k:
        return B
    keep = max(keep, 1)
    return np.sqrt(lam[:, ::-1][:, :keep])[:, :, None] * np.swapaxes(V[:, :, ::-1][:, :, :keep],
                                                                    1, 2)


def spd_inverse(M: np.ndarray) -> np.ndarray | None:
    """``M^-1`` of a symmetric positive definite ``M`` (by Cholesky), None if it is not."""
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
    Minv = spd_inverse(M)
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
