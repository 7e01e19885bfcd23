"""Model selection: which non-geometric terms earn their place, by cross-validation.

:func:`select_terms` estimates the held-out error of the geometric model and of
every candidate extension (:data:`CANDIDATES`: compliance, harmonics of order 1
and 2, and their combinations) by k-fold cross-validation **grouped by
configuration** (all readings of one configuration fall in the same fold,
:func:`~poecal.calibration.fit.calibrate.configuration_folds`), decides, and
calibrates the chosen candidate on all the data.

Held-out fits.  By default (``refit=False``) the geometric model is calibrated
once on all data, and every candidate is then linearized at that solution: the
Gram matrix of ``[J | r]`` of each fold, with the candidate's blocks (extension
parameters at zero).  A fold's fit is one Gauss-Newton step from the geometric
solution on the Gram matrix of the other folds, and a candidate's all-data fit one
step on them all (the steps are small -- the extensions move the tool by tenths of
a millimetre -- so one step reaches the optimum to second order); held-out
errors are then evaluated exactly (FK of the fold model).  The chosen candidate
is finally calibrated to convergence on all data.  ``refit=True`` instead solves
every candidate and every fold to convergence.

Decision rule.  The score of a candidate is the mean over configurations of
``e_c``, the held-out squared position error of configuration ``c`` (mean over
its readings, m^2).  Differences are paired by configuration: for candidates
``a`` and ``b``, ``d_c = e_c(a) - e_c(b)`` has the mean ``mean(d)`` and the standard
error ``std(d) / sqrt(n_configurations)``.

1. An extension is *supported* when it lowers the geometric model's score by
   more than its uncertainty, taken as :data:`SUPPORT_Z` = 2 standard errors of
   that paired difference (the one-sided 95 % level; with five candidates, a
   looser threshold often keeps some extension on purely geometric data).
2. With no supported extension, the geometric model is chosen.  Otherwise, of
   the supported ones, the one with the fewest parameters whose score is within
   one standard error of the best supported score (the one-standard-error rule).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from poecal.calibration.fit.baseline import Baseline
from poecal.calibration.fit.calibrate import calibrate, configuration_folds, fit_settings
from poecal.calibration.fit.results import CalibrationResult
from poecal.calibration.identifiability.analysis import expected_rank
from poecal.calibration.identification.nongeometric import (
    Compliance,
    Harmonics,
    harmonic_joints,
    with_unit_load,
)
from poecal.calibration.identification.parameters import Block, apply_step, hold_priorities
from poecal.calibration.identification.residuals import (
    Sigmas,
    measurement_errors,
    residual_blocks,
)
from poecal.calibration.identification.settings import FitSettings
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.identification.svd import (
    full_rank_columns,
    gram_batch_last,
    svd_from_gram,
    svd_from_gram_columns,
)
from poecal.calibration.measurements import Measurements, require_folds, takes_measurements
from poecal.calibration.schema import CandidateDict, SelectionDict
from poecal.kinematics.model import RobotModel

__all__ = ["CANDIDATES", "Candidate", "Selection", "select_terms"]

#: Standard errors by which an extension must beat the geometric model (module docstring).
SUPPORT_Z = 2.0

CANDIDATES: tuple[tuple[str, ...], ...] = (
    (), ("compliance",), ("harmonics1",), ("harmonics2",),
    ("compliance", "harmonics1"), ("compliance", "harmonics2"),
)


@dataclass(frozen=True, eq=False)
class Candidate:
    """One candidate term set, cross-validated.

    Attributes
    ----------
    terms : tuple of str
        ``()`` is the geometric model.
    n_parameters, rank, expected_rank : int
        Its parameters, how many the data identify, how many generic data would.
    fit_position_rms : float
        Position RMS (m) of its all-data fit on the data.
    cv_position : ndarray, shape (m,)
        Held-out position error of every measurement (m).
    cv_rotation : ndarray or None
        Held-out rotation error (rad), pose data.
    configuration_mse : ndarray, shape (n_configurations,)
        ``e_c`` of the module docstring (m^2).
    result : CalibrationResult or None
        Its calibration to convergence on all data: the geometric and the chosen
        candidates (every candidate with ``refit=True``).
    """

    terms: tuple[str, ...]
    n_parameters: int
    rank: int
    expected_rank: int
    fit_position_rms: float
    cv_position: np.ndarray
    cv_rotation: np.ndarray | None
    configuration_mse: np.ndarray
    result: CalibrationResult | None = None

    @property
    def name(self) -> str:
        return "+".join(self.terms) if self.terms else "geometric"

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

    ``gain[i]`` and ``gain_se[i]``: how much candidate ``i`` lowers the geometric
    model's score, and its standard error; ``difference[i]``, ``difference_se[i]``:
    its score minus that of the best supported candidate (or of the geometric model
    if none is supported), and its standard error (m^2, module docstring).
    """

    candidates: tuple[Candidate, ...]
    chosen: int
    best: int
    gain: np.ndarray
    gain_se: np.ndarray
    supported: np.ndarray
    difference: np.ndarray
    difference_se: np.ndarray
    k: int
    refit: bool

    @property
    def result(self) -> CalibrationResult:
        """The chosen candidate's calibration on all data."""
        res = self.candidates[self.chosen].result
        assert res is not None  # select_terms always calibrates the chosen candidate
        return res

    @property
    def terms(self) -> tuple[str, ...]:
        return self.candidates[self.chosen].terms

    def as_dict(self) -> SelectionDict:
        rows: list[CandidateDict] = []
        for i, c in enumerate(self.candidates):
            rot = c.cv_rotation
            rows.append({
                "terms": list(c.terms), "name": c.name, "parameters": c.n_parameters,
                "rank": c.rank, "expected_rank": c.expected_rank,
                "identifiable": c.rank == c.n_parameters,
                "cv_position_rms": c.cv_position_rms, "cv_position_max": c.cv_position_max,
                "cv_rotation_rms": None if rot is None else float(np.sqrt(np.mean(rot**2))),
                "fit_position_rms": c.fit_position_rms,
                "score": c.score, "gain": float(self.gain[i]),
                "gain_se": float(self.gain_se[i]), "supported": bool(self.supported[i]),
                "difference": float(self.difference[i]),
                "difference_se": float(self.difference_se[i]), "chosen": i == self.chosen,
            })
        return {"k": self.k, "grouped_by": "configuration", "refit": self.refit,
                "rule": f"an extension must lower the geometric model's held-out mean "
                        f"squared position error by more than {SUPPORT_Z:g} standard errors; "
                        "of those, the fewest parameters within one standard error of the best",
                "chosen": list(self.terms), "candidates": rows}


def _fold_grams(model: RobotModel, blocks: tuple[Block, ...], meas: Measurements,
                folds: list[np.ndarray], weights: np.ndarray, sigmas: Sigmas
                ) -> list[np.ndarray]:
    """Gram matrix of ``[J | r]`` (with robust ``weights``) of every fold at ``model``."""
    out = []
    for rows in folds:
        r, J = residual_blocks(model, meas.subset(rows), blocks, sigmas)
        out.append(gram_batch_last(J, r, np.sqrt(weights[rows])))
    return out


@dataclass(frozen=True)
class _Context:
    meas: Measurements
    fold_of: np.ndarray
    config: np.ndarray
    k: int
    settings: FitSettings  #: of every fold's fit (no held-out data, no terms)

    @property
    def folds(self) -> list[np.ndarray]:
        return [np.flatnonzero(self.fold_of == f) for f in range(self.k)]

    def errors(self, fold_models: list[RobotModel]) -> tuple[np.ndarray, np.ndarray | None]:
        """Held-out errors of every measurement, each by its fold's model."""
        pos = np.empty(len(self.meas))
        rot = None if self.meas.kind != "pose" else np.empty(len(self.meas))
        for test, fit in zip(self.folds, fold_models):
            e = measurement_errors(fit, self.meas.subset(test))
            pos[test] = e.position
            if rot is not None:
                rot[test] = e.rotation
        return pos, rot

    def candidate(self, terms: tuple[str, ...], pos: np.ndarray, rot: np.ndarray | None,
                  n_parameters: int, rank: int, expected: int, fit_rms: float,
                  result: CalibrationResult | None) -> Candidate:
        n_conf = int(self.config.max()) + 1
        mse = np.bincount(self.config, pos**2, n_conf) / np.bincount(self.config,
                                                                     minlength=n_conf)
        return Candidate(terms, n_parameters, rank, expected, fit_rms, pos, rot, mse, result)


@dataclass(frozen=True, eq=False)
class _Superset:
    """Every candidate's blocks at once, linearized at the geometric solution.

    The blocks of every candidate are a subset of the columns of the geometric
    blocks, one :class:`Compliance` and one :class:`Harmonics` of the highest order
    (order 1 is the first two columns per joint of order 2), so one evaluation
    gives every candidate's Gram matrices.
    """

    start: RobotModel
    geometric: tuple[Block, ...]
    compliance: Compliance | None
    harmonics: Harmonics | None
    grams: list[np.ndarray]  # per fold, of [J | r] over all the superset's columns

    @classmethod
    def build(cls, ctx: _Context, specs: list[ParameterSpec], geometric: CalibrationResult,
              joints: tuple[int, ...]) -> _Superset:
        compliance = any(s.compliance for s in specs)
        start = with_unit_load(geometric.model) if compliance else geometric.model
        comp = Compliance.build(start, joints) if compliance and joints else None
        order = max(s.harmonics for s in specs)
        hj = harmonic_joints(start)
        harm = Harmonics.build(start, hj, order) if order and hj else None
        blocks = geometric.blocks + tuple(b for b in (comp, harm) if b is not None)
        grams = _fold_grams(start, blocks, ctx.meas, ctx.folds, geometric.measurement_weights,
                            ctx.settings.sigmas)
        return cls(start, geometric.blocks, comp, harm, grams)

    def columns(self, spec: ParameterSpec) -> tuple[tuple[Block, ...], np.ndarray]:
        """The blocks of ``spec`` and their columns in the superset's parameters."""
        n_geo = sum(b.size for b in self.geometric)
        cols = [np.arange(n_geo)]
        blocks = list(self.geometric)
        pos = n_geo
        if self.compliance is not None:
            if spec.compliance:
                blocks.append(self.compliance)
                cols.append(pos + np.arange(self.compliance.size))
            pos += self.compliance.size
        if self.harmonics is not None and spec.harmonics:
            h = self.harmonics
            blocks.append(Harmonics.build(self.start, h.joints, spec.harmonics))
            per = 2 * h.order
            cols.append(pos + (np.arange(len(h.joints))[:, None] * per
                               + np.arange(2 * spec.harmonics)).reshape(-1))
        return tuple(blocks), np.concatenate(cols)


def _linearized(ctx: _Context, terms: tuple[str, ...], spec: ParameterSpec, sup: _Superset,
                result: CalibrationResult | None = None) -> Candidate:
    """A candidate cross-validated by one-step fits from the geometric solution."""
    sigmas, rtol = ctx.settings.sigmas, ctx.settings.rtol
    blocks, cols = sup.columns(spec)
    idx = np.append(cols, sup.grams[0].shape[0] - 1)  # and the residual column
    grams = [G[np.ix_(idx, idx)] for G in sup.grams]
    total = sum(grams)
    p = cols.size
    rank = svd_from_gram(total, rtol).rank
    svd, free = full_rank_columns(total, np.ones(p, dtype=bool), hold_priorities(blocks), rtol)

    def stepped(G: np.ndarray) -> RobotModel:
        step = np.zeros(p)
        step[free] = svd_from_gram_columns(G, free, rtol).solve()
        return apply_step(sup.start, blocks, step)

    pos, rot = ctx.errors([stepped(total - G) for G in grams])
    if result is not None:
        expected, fit_rms = result.identifiability.expected_rank, result.after.position_rms
    else:
        expected = expected_rank(sup.start, ctx.meas, spec, sigmas, rtol)
        fit_rms = float(np.sqrt(np.mean(measurement_errors(stepped(total),
                                                           ctx.meas).position ** 2)))
    return ctx.candidate(terms, pos, rot, p, rank, expected, fit_rms, result)


def _refitted(ctx: _Context, terms: tuple[str, ...], spec: ParameterSpec,
              res: CalibrationResult) -> Candidate:
    """A candidate cross-validated by fits to convergence from its all-data solution."""
    settings = ctx.settings.replace(parameters=spec, register=False)
    fits = [calibrate(res.model, ctx.meas.subset(np.flatnonzero(ctx.fold_of != f)),
                      settings=settings).model for f in range(ctx.k)]
    pos, rot = ctx.errors(fits)
    ident = res.identifiability
    return ctx.candidate(terms, pos, rot, ident.n_parameters, ident.rank, ident.expected_rank,
                         res.after.position_rms, res)


def _extension_fit(model: RobotModel, meas: Measurements, spec: ParameterSpec,
                   geometric: CalibrationResult, settings: FitSettings) -> CalibrationResult:
    """Calibrate an extension from the geometric solution.

    Its "before" figures (calibration and held-out data, registered and as given) are
    the geometric calibration's (:meth:`Baseline.of_result`), so ``--select`` and
    ``calibrate`` on the same data report the same starting model: the nominal, base
    registered if it was.  The held-out errors are added to the chosen one only."""
    start = with_unit_load(geometric.model) if spec.compliance else geometric.model
    res = calibrate(start, meas, settings=settings.replace(parameters=spec, register=False))
    return dataclasses.replace(res, nominal=model, start=geometric.start,
                               registered=geometric.registered,
                               data=Baseline.of_result(geometric).data(res.data.after))


@takes_measurements
def select_terms(model: RobotModel, meas: Measurements, *,
                 candidates: tuple[tuple[str, ...], ...] = CANDIDATES, k: int = 5,
                 parameters: str = "full", refit: bool = False,
                 rng: np.random.Generator | None = None, holdout: Measurements | None = None,
                 settings: FitSettings | None = None, **keywords) -> Selection:
    """Cross-validate every candidate term set and keep the one the data support (module doc).

    Parameters
    ----------
    candidates : tuple of term tuples
        The geometric set ``()`` is always included (first).
    k : int
        Folds, grouped by configuration.
    parameters : str
        The geometric parameter set all candidates build on.
    refit : bool
        Solve every candidate and fold to convergence instead of one step from the
        geometric solution.
    holdout : Measurements, optional
        Held-out data, never used to choose: the chosen result carries its errors.
    settings : FitSettings, optional
        Of the fits (their ``parameters`` and ``holdout`` for the two above, their
        ``terms`` unused), instead of ``parameters``, ``holdout`` and the keywords.
    keywords :
        Those of :func:`~poecal.calibration.fit.calibrate.calibrate` that make the
        settings (``terms`` and ``callback`` are not used).
    """
    k = require_folds(meas, k)
    keywords = {key: v for key, v in keywords.items() if key not in ("terms", "callback")}
    settings = fit_settings(settings, parameters=parameters, holdout=holdout, **keywords)
    fold_of, config = configuration_folds(meas, k, rng)
    holdout = settings.holdout
    settings = settings.replace(holdout=None, terms=())
    ctx = _Context(meas, fold_of, config, k, settings)
    cands = tuple(dict.fromkeys(((),) + tuple(tuple(c) for c in candidates)))
    base = settings.spec()
    specs = {t: base.with_terms(t) for t in cands}
    joints: tuple[int, ...] = ()
    compliant = [s for s in specs.values() if s.compliance]
    if compliant:  # every compliance candidate gets the joints of the first
        joints = compliant[0].for_data(model, meas)[1].compliance_joints or ()
        specs = {t: dataclasses.replace(s, compliance_joints=joints) if s.compliance else s
                 for t, s in specs.items()}
    # The held-out data go to the geometric fit only for their "before" errors (of its
    # start, registered or not): the chosen result reports those, as calibrate does.
    geometric = calibrate(model, meas, settings=settings.replace(parameters=specs[()],
                                                                 holdout=holdout))
    sup = None if refit else _Superset.build(ctx, list(specs.values()), geometric, joints)
    fitted: list[Candidate] = []
    for terms in cands:
        if sup is None:
            res = geometric if not terms else _extension_fit(model, meas, specs[terms],
                                                             geometric, settings)
            fitted.append(_refitted(ctx, terms, specs[terms], res))
        else:
            fitted.append(_linearized(ctx, terms, specs[terms], sup,
                                      None if terms else geometric))
    scores = np.array([c.score for c in fitted])
    gain, gain_se = _paired(fitted, 0)
    gain = -gain  # geometric minus candidate
    supported = gain > SUPPORT_Z * gain_se
    supported[0] = False
    pool = np.flatnonzero(supported)
    best = int(pool[np.argmin(scores[pool])]) if pool.size else 0
    diff, se = _paired(fitted, best)
    within = pool[diff[pool] <= se[pool]] if pool.size else np.array([0])
    chosen = int(min(within, key=lambda i: (fitted[i].n_parameters, scores[i])))
    c = fitted[chosen]
    res = c.result if c.result is not None else _extension_fit(model, meas, specs[c.terms],
                                                               geometric, settings)
    if holdout is not None and res is not geometric:
        res = dataclasses.replace(res, holdout=Baseline.of_result(geometric).held_out(res.model))
    fitted[chosen] = dataclasses.replace(c, result=res)
    return Selection(tuple(fitted), chosen, best, gain, gain_se, supported, diff, se, k, refit)


def _paired(fitted: list[Candidate], ref: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean paired difference of every candidate's ``e_c`` against ``ref``'s, and its SE."""
    d = np.array([c.configuration_mse - fitted[ref].configuration_mse for c in fitted])
    n = d.shape[1]
    se = d.std(axis=1, ddof=1) / np.sqrt(n) if n > 1 else np.zeros(len(d))
    return d.mean(axis=1), se
