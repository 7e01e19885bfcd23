"""Model selection: which non-geometric terms earn their place, by cross-validation.

:func:`select_terms` fits the geometric model and every candidate extension
(:data:`CANDIDATES`: compliance, harmonics of order 1 and 2, and their
combinations) on all the data, then estimates each fit's held-out error by
k-fold cross-validation **grouped by configuration** (all readings of one
configuration fall in the same fold, :func:`~poecal.calibration.calibrate.configuration_folds`).

Held-out fits.  By default each fold's fit is one Gauss-Newton step from the
all-data solution using the Gram matrix of the other folds (the data change by
a fraction 1/k, so the fold optimum is a small step away and one step reaches it
to second order); the held-out errors are then evaluated exactly (FK of the fold
model).  ``refit=True`` solves every fold to convergence instead.

Decision rule (the one-standard-error rule).  The score of a candidate is the
mean over configurations of ``e_c``, the held-out squared position error of
configuration ``c`` (mean over its readings, m^2).  With ``best`` the candidate
of lowest score and ``d_c = e_c(candidate) - e_c(best)``, a candidate is
*within uncertainty* when ``mean(d) <= std(d) / sqrt(n_configurations)``.  The
chosen candidate is the one with the fewest parameters within uncertainty of the
best; so an extension is kept only if it lowers the held-out error of the
geometric model by more than the standard error of that difference.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from poecal.calibration.calibrate import calibrate, configuration_folds
from poecal.calibration.measurements import Measurements
from poecal.calibration.nongeometric import compliance_joints, with_unit_load
from poecal.calibration.parameters import Block
from poecal.calibration.residuals import Sigmas, measurement_errors, residual_blocks
from poecal.calibration.results import CalibrationResult, DataErrors
from poecal.calibration.schema import CandidateDict, SelectionDict
from poecal.calibration.spec import ParameterSpec
from poecal.calibration.svd import DEFAULT_RTOL, svd_from_gram_columns
from poecal.errors import IdentifiabilityError
from poecal.kinematics.model import RobotModel

__all__ = ["CANDIDATES", "Candidate", "Selection", "select_terms"]

CANDIDATES: tuple[tuple[str, ...], ...] = (
    (), ("compliance",), ("harmonics1",), ("harmonics2",),
    ("compliance", "harmonics1"), ("compliance", "harmonics2"),
)


@dataclass(frozen=True, eq=False)
class Candidate:
    """One candidate term set, fitted on all data and cross-validated.

    Attributes
    ----------
    terms : tuple of str
        ``()`` is the geometric model.
    result : CalibrationResult
        The fit on all data.
    cv_position : ndarray, shape (m,)
        Held-out position error of every measurement (m).
    cv_rotation : ndarray or None
        Held-out rotation error (rad), pose data.
    configuration_mse : ndarray, shape (n_configurations,)
        ``e_c`` of the module docstring (m^2).
    """

    terms: tuple[str, ...]
    result: CalibrationResult
    cv_position: np.ndarray
    cv_rotation: np.ndarray | None
    configuration_mse: np.ndarray

    @property
    def name(self) -> str:
        return "+".join(self.terms) if self.terms else "geometric"

    @property
    def n_parameters(self) -> int:
        return self.result.identifiability.n_parameters

    @property
    def rank(self) -> int:
        return self.result.identifiability.rank

    @property
    def score(self) -> float:
        return float(np.mean(self.configuration_mse))

    @property
    def cv_position_rms(self) -> float:
        return float(np.sqrt(np.mean(self.cv_position**2)))

    @property
    def cv_position_max(self) -> float:
        return float(self.cv_position.max())


@dataclass(frozen=True, eq=False)
class Selection:
    """The table :func:`select_terms` decided from, and its choice.

    ``difference[i]`` and ``difference_se[i]`` are ``mean(d)`` and its standard
    error for candidate ``i`` against the best (m^2, module docstring).
    """

    candidates: tuple[Candidate, ...]
    chosen: int
    best: int
    difference: np.ndarray
    difference_se: np.ndarray
    k: int
    refit: bool

    @property
    def result(self) -> CalibrationResult:
        """The chosen candidate's calibration on all data."""
        return self.candidates[self.chosen].result

    @property
    def terms(self) -> tuple[str, ...]:
        return self.candidates[self.chosen].terms

    def as_dict(self) -> SelectionDict:
        rows: list[CandidateDict] = []
        for i, c in enumerate(self.candidates):
            rot = c.cv_rotation
            rows.append({
                "terms": list(c.terms), "name": c.name, "parameters": c.n_parameters,
                "rank": c.rank, "expected_rank": c.result.identifiability.expected_rank,
                "identifiable": c.rank == c.n_parameters,
                "cv_position_rms": c.cv_position_rms, "cv_position_max": c.cv_position_max,
                "cv_rotation_rms": None if rot is None else float(np.sqrt(np.mean(rot**2))),
                "fit_position_rms": c.result.after.position_rms,
                "score": c.score, "difference": float(self.difference[i]),
                "difference_se": float(self.difference_se[i]), "chosen": i == self.chosen,
            })
        return {"k": self.k, "grouped_by": "configuration", "refit": self.refit,
                "rule": "fewest parameters within one standard error of the best "
                        "held-out mean squared position error",
                "chosen": list(self.terms), "candidates": rows}


def _apply(model: RobotModel, blocks: tuple[Block, ...], dp: np.ndarray) -> RobotModel:
    pos = 0
    for b in blocks:
        model = b.apply(model, dp[pos : pos + b.size])
        pos += b.size
    return model


def _fold_grams(res: CalibrationResult, meas: Measurements, folds: list[np.ndarray],
                sigmas: Sigmas) -> list[np.ndarray]:
    """Gram matrix of ``[J | r]`` (robust weights of the fit) of every fold at the solution."""
    out = []
    for rows in folds:
        part = meas.subset(rows)
        r, J = residual_blocks(res.model, part, res.blocks, sigmas)
        sw = np.sqrt(res.measurement_weights[rows])
        A = np.concatenate([J, r[:, None]], axis=1) * sw  # (k, p + 1, N)
        out.append(np.einsum("kin,kjn->ij", A, A))
    return out


def _held_out(res: CalibrationResult, meas: Measurements, fold_of: np.ndarray, k: int,
              spec: ParameterSpec, refit: bool, options: dict
              ) -> tuple[np.ndarray, np.ndarray | None]:
    folds = [np.flatnonzero(fold_of == f) for f in range(k)]
    pos = np.empty(len(meas))
    rot = None if meas.kind != "pose" else np.empty(len(meas))
    sigmas = options.get("sigmas", Sigmas())
    rtol = options.get("rtol", DEFAULT_RTOL)
    if not refit:
        grams = _fold_grams(res, meas, folds, sigmas)
        total = sum(grams)
        free = ~res.identifiability.unidentifiable
    for f, test in enumerate(folds):
        if refit:
            train = np.flatnonzero(fold_of != f)
            fit = calibrate(res.model, meas.subset(train), parameters=spec,
                            **{**options, "register": False}).model
        else:
            step = np.zeros(free.size)
            step[free] = svd_from_gram_columns(total - grams[f], free, rtol).solve()
            fit = _apply(res.model, res.blocks, step)
        e = measurement_errors(fit, meas.subset(test))
        pos[test] = e.position
        if rot is not None:
            rot[test] = e.rotation
    return pos, rot


def select_terms(model: RobotModel, meas: Measurements, *,
                 candidates: tuple[tuple[str, ...], ...] = CANDIDATES, k: int = 5,
                 parameters: str = "full", refit: bool = False,
                 rng: np.random.Generator | None = None, holdout: Measurements | None = None,
                 **options) -> Selection:
    """Fit every candidate term set and keep the one cross-validation supports (module doc).

    Parameters
    ----------
    candidates : tuple of term tuples
        The geometric set ``()`` is always included.
    k : int
        Folds, grouped by configuration.
    parameters : str
        The geometric parameter set all candidates build on.
    refit : bool
        Solve each fold to convergence instead of one step from the all-data fit.
    holdout : Measurements, optional
        Held-out data, never used to choose: the chosen result carries its errors.
    options :
        Passed to :func:`~poecal.calibration.calibrate.calibrate`.
    """
    if k < 2:
        raise IdentifiabilityError("cross-validation needs k >= 2 folds")
    fold_of, config = configuration_folds(meas, k, rng)
    if config.max() + 1 < k:
        raise IdentifiabilityError(f"{config.max() + 1} distinct configurations cannot make "
                                   f"{k} folds", source=meas.source)
    options = {key: v for key, v in options.items()
               if key not in ("terms", "holdout", "parameters", "callback")}
    cands = tuple(dict.fromkeys(((),) + tuple(tuple(c) for c in candidates)))
    loaded = with_unit_load(model)
    base = ParameterSpec.named(parameters, markers=options.get("estimate_markers", True))
    fitted: list[Candidate] = []
    geometric: CalibrationResult | None = None
    specs = {}
    for terms in cands:
        spec = base.with_terms(terms)
        if spec.compliance:
            spec = dataclasses.replace(spec, compliance_joints=compliance_joints(loaded, meas.q))
        specs[terms] = spec
        if geometric is None:
            res = geometric = calibrate(model, meas, parameters=spec, **options)
        else:
            # Extensions start from the geometric solution: a few iterations, not a fit from
            # scratch.  Its errors before and its starting point are the geometric fit's.
            start = with_unit_load(geometric.model) if spec.compliance else geometric.model
            res = calibrate(start, meas, parameters=spec, **{**options, "register": False})
            res = dataclasses.replace(res, nominal=model, start=geometric.start,
                                      registered=geometric.registered,
                                      data=dataclasses.replace(res.data,
                                                               before=geometric.data.before))
        pos, rot = _held_out(res, meas, fold_of, k, spec, refit, options)
        n_conf = config.max() + 1
        mse = np.bincount(config, pos**2, n_conf) / np.bincount(config, minlength=n_conf)
        fitted.append(Candidate(terms, res, pos, rot, mse))
    scores = np.array([c.score for c in fitted])
    best = int(np.argmin(scores))
    d = np.array([c.configuration_mse - fitted[best].configuration_mse for c in fitted])
    diff = d.mean(axis=1)
    se = d.std(axis=1, ddof=1) / np.sqrt(d.shape[1]) if d.shape[1] > 1 else np.zeros(len(d))
    within = [i for i in range(len(fitted)) if diff[i] <= se[i]]
    chosen = min(within, key=lambda i: (fitted[i].n_parameters, scores[i]))
    if holdout is not None:
        c = fitted[chosen]
        held = DataErrors(holdout, after=measurement_errors(c.result.model, holdout),
                          before=measurement_errors(model, holdout))
        fitted[chosen] = dataclasses.replace(c, result=dataclasses.replace(c.result,
                                                                           holdout=held))
    return Selection(tuple(fitted), chosen, best, diff, se, k, refit)
