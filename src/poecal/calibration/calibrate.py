"""The calibration API: ``calibrate``, ``validate``, ``analyze`` and their results.

A typical session::

    import poecal
    nominal = poecal.robots.load("puma560")
    meas = poecal.io.load_measurements("tracker.csv", nominal)
    result = poecal.calibrate(nominal, meas)
    print(result.before.position_rms, "->", result.after.position_rms)
    poecal.io.dump_model(result.model, "calibrated.yaml")
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from poecal.calibration.chain import chain_state, cross_bl
from poecal.calibration.identifiability import (
    DEFAULT_RTOL,
    NullDirection,
    ScaledSVD,
    describe_null_space,
    gram,
    null_pivots,
    observability_indices,
    svd_from_gram,
    svd_from_gram_columns,
)
from poecal.calibration.measurements import Measurements
from poecal.calibration.parameters import Block, hold_priorities
from poecal.calibration.registration import register_base
from poecal.calibration.residuals import (
    Weights,
    errors_from_residuals,
    measurement_errors,
    residuals,
)
from poecal.calibration.solvers import Iteration, solve
from poecal.calibration.spec import ParameterSpec
from poecal.errors import IdentifiabilityError
from poecal.kinematics.model import RobotModel

__all__ = [
    "ErrorStats",
    "Identifiability",
    "CalibrationResult",
    "calibrate",
    "validate",
    "analyze",
    "expected_rank",
    "predicted_position_std",
    "CrossValidation",
    "cross_validate",
]


@dataclass(frozen=True)
class ErrorStats:
    """Error statistics of a model on a measurement set (SI units)."""

    n: int
    position_rms: float
    position_max: float
    position_mean: float
    rotation_rms: float | None = None
    rotation_max: float | None = None

    @classmethod
    def of(cls, errors: dict[str, np.ndarray]) -> ErrorStats:
        p = errors["position"]
        rot = errors.get("rotation")
        return cls(
            n=int(p.size),
            position_rms=float(np.sqrt(np.mean(p**2))),
            position_max=float(p.max()),
            position_mean=float(p.mean()),
            rotation_rms=None if rot is None else float(np.sqrt(np.mean(rot**2))),
            rotation_max=None if rot is None else float(rot.max()),
        )

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in
                ("n", "position_rms", "position_max", "position_mean", "rotation_rms",
                 "rotation_max")}


def validate(model: RobotModel, meas: Measurements) -> ErrorStats:
    """Error statistics of ``model`` on ``meas`` without fitting anything."""
    return ErrorStats.of(measurement_errors(model, meas))


@dataclass(frozen=True, eq=False)
class Identifiability:
    """What the data can determine about the chosen parameters.

    Attributes
    ----------
    n_parameters : int
    rank : int
        Numerical rank of the scaled identification Jacobian on the data.
    expected_rank : int
        Rank the same parameters reach with generic, plentiful data of this kind
        (e.g. ``4r + 2p + 6`` for the full set with full-pose data).
    condition_number : float
    singular_values : ndarray
    observability : dict
        O1-O5.
    null_directions : list of NullDirection
    labels : tuple of str
    unidentifiable : ndarray of bool
        One parameter per unidentifiable direction: these are held at their
        starting value, the others are solved for.
    """

    n_parameters: int
    rank: int
    expected_rank: int
    condition_number: float
    singular_values: np.ndarray
    observability: dict
    null_directions: list[NullDirection]
    labels: tuple[str, ...]
    unidentifiable: np.ndarray
    model: RobotModel | None = None
    blocks: tuple[Block, ...] = ()
    covariance: np.ndarray | None = None
    hints: tuple[str, ...] = ()

    def predicted_accuracy(self, q: np.ndarray, point: np.ndarray | None = None, *,
                           marker: str | int | None = None) -> np.ndarray:
        """Position std (m) at ``q`` that a calibration on these data would reach.

        From the covariance at the model analyzed (set by :func:`analyze`), with
        the a priori sigmas; unidentifiable parameters contribute nothing.
        """
        if self.covariance is None or self.model is None:
            raise IdentifiabilityError("no covariance: use poecal.analyze()")
        return predicted_position_std(self.model, self.blocks, self.covariance, q, point,
                                      marker=marker)

    @property
    def data_deficient(self) -> bool:
        """True when the data see fewer directions than generic data would."""
        return self.rank < self.expected_rank

    def describe(self) -> list[str]:
        return [d.describe() for d in self.null_directions]

    def as_dict(self) -> dict:
        return {
            "parameters": self.n_parameters,
            "rank": self.rank,
            "expected_rank": self.expected_rank,
            "condition_number": self.condition_number,
            "observability": self.observability,
            "singular_values": self.singular_values.tolist(),
            "unidentifiable_directions": self.describe(),
            "hints": list(self.hints),
        }


def _labels(blocks: tuple[Block, ...]) -> tuple[str, ...]:
    return tuple(lab for b in blocks for lab in b.labels)


def expected_rank(model: RobotModel, meas: Measurements, spec: ParameterSpec,
                  weights: Weights = Weights(), rtol: float = DEFAULT_RTOL,
                  rng: np.random.Generator | None = None) -> int:
    """Generic rank of the chosen parameters for data of ``meas``' kind and markers.

    Evaluated on simulated, noise-free data at random configurations within the
    joint limits, for the model with small random errors (0.1 mm, 0.1 mrad):
    nominal designs often have exact coincidences (a tool point on the last
    axis, parallel axes) that a real robot does not, and "expected" means what
    plentiful data on a real robot of this design can determine.  ``rng``
    defaults to a fixed seed, so the answer is repeatable.
    """
    markers = tuple(np.unique(meas.marker).tolist()) if meas.kind == "position" else ()
    if rng is None:  # deterministic: cached per (immutable) model and data layout
        return _expected_rank_cached(model, meas.kind, markers, spec, weights, rtol)
    return _expected_rank(model, meas.kind, markers, spec, weights, rtol, rng)


@functools.lru_cache(maxsize=32)
def _expected_rank_cached(model: RobotModel, kind: str, markers: tuple[int, ...],
                          spec: ParameterSpec, weights: Weights, rtol: float) -> int:
    return _expected_rank(model, kind, markers, spec, weights, rtol,
                          np.random.default_rng(12345))


def _expected_rank(model: RobotModel, kind: str, markers: tuple[int, ...], spec: ParameterSpec,
                   weights: Weights, rtol: float, rng: np.random.Generator) -> int:
    from poecal.calibration.simulate import Perturbation, perturb_model, random_configurations

    generic = perturb_model(model, rng, Perturbation(position_m=1e-4, angle_rad=1e-4,
                                                     offset_rad=0.0, marker_m=1e-4))
    mk = np.array(markers, dtype=int)

    def simulated(n_conf: int) -> Measurements:
        q = random_configurations(generic, n_conf, rng)
        if kind == "pose":
            return Measurements.from_poses(q, np.broadcast_to(np.eye(4), (n_conf, 4, 4)))
        qq = np.repeat(q, len(mk), axis=0)
        return Measurements.from_positions(qq, np.zeros((len(qq), 3)), np.tile(mk, n_conf))

    blocks = spec.build(generic, simulated(1))
    p = sum(b.size for b in blocks)
    rows_per_conf = 6 if kind == "pose" else 3 * len(mk)
    # 60 configurations, more if needed to keep the problem well overdetermined
    sim = simulated(max(60, int(np.ceil(2 * p / rows_per_conf))))
    res = residuals(generic, sim, blocks, weights)
    return svd_from_gram(gram(res.J, res.r), rtol).rank


def data_hints(model: RobotModel, meas: Measurements) -> tuple[str, ...]:
    """Plain-language reasons the data may not determine the geometry.

    Joints whose readings never change, too few distinct configurations, and
    measured points lying on the last joint axis (a rotation about it moves
    nothing that is measured).
    """
    hints = []
    span = np.ptp(meas.q, axis=0)
    for j, sp in zip(model.joints, span):
        if sp < 1e-9:
            hints.append(f"joint {j.name} does not move in these data: its axis cannot be "
                         "identified")
    distinct = len(np.unique(meas.q, axis=0))
    if distinct < len(meas) and distinct < 2 * model.n_joints:
        hints.append(f"only {distinct} distinct configurations among {len(meas)} "
                     "measurements: repeated poses add no geometry")
    if meas.kind == "position":
        last = model.joints[-1]
        if last.type != "prismatic":
            st = chain_state(model, meas.q[:1])
            for k in np.unique(meas.marker):
                pt = np.zeros(3) if k < 0 else model.marker_positions[k]
                name = "the tool origin" if k < 0 else f"marker {model.markers[k].name}"
                x = st.T[:, :3, 0] @ pt + st.T[:, 3, 0]  # world point at the first reading
                prefix = st.prefix[-2][:, :, 0]  # frame before the last joint
                axis = prefix[:, :3] @ last.axis
                on = prefix[:, :3] @ last.point + prefix[:, 3]
                d = np.linalg.norm(np.cross(x - on, axis))
                if d < 1e-3:
                    hints.append(f"{name} lies {d * 1e3:.2g} mm from joint {last.name}'s axis: "
                                 f"rotating that joint does not move it, so the axis' "
                                 "direction cannot be seen; use points off the axis")
    return tuple(hints)


def _identifiability(svd: ScaledSVD, blocks: tuple[Block, ...], n_meas: int,
                     expected: int) -> Identifiability:
    s = svd.s[: svd.n_parameters]
    labels = _labels(blocks)
    priority = hold_priorities(blocks)
    return Identifiability(
        n_parameters=svd.n_parameters,
        rank=svd.rank,
        expected_rank=expected,
        condition_number=svd.condition_number,
        singular_values=s,
        # Singular values below the rank threshold are numerically zero.
        observability=observability_indices(np.where(np.arange(s.size) < svd.rank, s, 0.0),
                                            n_meas),
        null_directions=describe_null_space(svd, labels, priority=priority),
        labels=labels,
        unidentifiable=np.isin(np.arange(svd.n_parameters), null_pivots(svd, priority)),
    )


def analyze(model: RobotModel, meas: Measurements, parameters: str | ParameterSpec = "full", *,
            weights: Weights = Weights(), rtol: float = DEFAULT_RTOL) -> Identifiability:
    """Identifiability of ``parameters`` from the configurations of ``meas``, without fitting.

    Only the joint readings (and which markers are read) matter, so this
    answers "are my poses good enough?" before a measurement campaign.
    """
    spec = parameters if isinstance(parameters, ParameterSpec) else ParameterSpec.named(parameters)
    blocks = spec.build(model, meas)
    res = residuals(model, meas, blocks, weights)
    G = gram(res.J, res.r)
    svd = svd_from_gram(G, rtol)
    expected = expected_rank(model, meas, spec, weights, rtol)
    ident = _identifiability(svd, blocks, len(meas), expected)
    free = ~ident.unidentifiable
    cov = np.zeros((free.size, free.size))
    if free.any():
        cov[np.ix_(free, free)] = svd_from_gram_columns(G, free, rtol).covariance()
    return dataclasses.replace(ident, model=model, blocks=blocks, covariance=cov,
                               hints=data_hints(model, meas))


def predicted_position_std(model: RobotModel, blocks: tuple[Block, ...], covariance: np.ndarray,
                           q: np.ndarray, point: np.ndarray | None = None, *,
                           marker: str | int | None = None) -> np.ndarray:
    """Standard deviation (m) of the predicted world position of a tool point at ``q``.

    ``sqrt(trace(J_p C J_p^T))`` with ``J_p`` the derivative of the point's world
    position with respect to the parameters and ``C`` their covariance; shape
    ``(N,)`` for ``q`` of shape ``(N, n)``.  The point is ``point`` (tool frame,
    default the tool origin) or the model's ``marker`` (name or index), whose
    own estimated coordinates then count too.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N = q.shape[0]
    st = chain_state(model, q)
    mk = -1
    if marker is not None:
        mk = marker if isinstance(marker, int) else model.marker_names.index(marker)
        pt = model.marker_positions[mk]
    else:
        pt = np.zeros(3) if point is None else np.asarray(point, float)
    x = np.einsum("ikn,k->in", st.T[:, :3], pt) + st.T[:, 3]
    cols = []
    for b in blocks:
        tw = b.twist_columns(st)
        if tw is None:
            cols.append(b.marker_columns(st, np.full(N, mk)))
            continue
        cols.append(tw[3:] + cross_bl(tw[:3], x))
    Jp = np.moveaxis(np.concatenate(cols, axis=1), -1, 0)  # (N, 3, p)
    var = np.einsum("nip,pq,niq->n", Jp, covariance, Jp)
    return np.sqrt(np.maximum(var, 0.0))


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Everything a calibration produced.

    Attributes
    ----------
    model : RobotModel
        The calibrated model (predicts the data through ``base @ f(q) @ marker``).
    nominal : RobotModel
        The model calibration started from, as given.
    start : RobotModel
        The starting model after registration (equal to ``nominal`` if none).
    registered : bool
    before, after : ErrorStats
        Errors of ``nominal`` and of ``model`` on the calibration data.
    identifiability : Identifiability
        At the solution.
    blocks : tuple of Block
        The parameter blocks at the solution (the covariance refers to them).
    covariance : ndarray, shape (p, p)
        ``(J^T J)^+`` of the sigma-scaled problem (a priori sigmas).
    variance_factor : float
        ``chi^2 / (rows - rank)``: about 1 when the sigmas are right.
    change : ndarray, shape (p,)
        Total parameter change from ``start`` (sum of the steps).
    history : tuple of Iteration
    converged : bool
    message : str
    outliers : ndarray of int
        Indices of measurements whose scaled residual exceeds ``outlier_threshold``.
    measurement_weights : ndarray
        Final robust-loss weights (all 1 for the linear loss).
    options : dict
    """

    model: RobotModel
    nominal: RobotModel
    start: RobotModel
    registered: bool
    before: ErrorStats
    after: ErrorStats
    identifiability: Identifiability
    blocks: tuple[Block, ...]
    covariance: np.ndarray
    variance_factor: float
    change: np.ndarray
    history: tuple[Iteration, ...]
    converged: bool
    message: str
    outliers: np.ndarray
    scaled_errors: np.ndarray
    measurement_weights: np.ndarray
    options: dict = field(default_factory=dict)

    @property
    def iterations(self) -> int:
        return max(len(self.history) - 1, 0)

    @property
    def labels(self) -> tuple[str, ...]:
        return _labels(self.blocks)

    @property
    def standard_errors(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    @property
    def correlations(self) -> np.ndarray:
        s = self.standard_errors
        with np.errstate(invalid="ignore", divide="ignore"):
            C = self.covariance / np.outer(s, s)
        return np.where(np.outer(s, s) > 0, C, 0.0)

    def predicted_accuracy(self, q: np.ndarray, point: np.ndarray | None = None, *,
                           marker: str | int | None = None) -> np.ndarray:
        """Position standard deviation (m) of the calibrated model at configurations ``q``.

        Of the tool origin, a tool-frame ``point``, or one of the model's markers.
        Parameters held at their starting value (unidentifiable) contribute
        nothing, so on data-deficient problems this is a lower bound.
        """
        return predicted_position_std(self.model, self.blocks, self.covariance, q, point,
                                      marker=marker)

    def parameter_table(self) -> list[dict]:
        """One row per parameter: label, unit, change, standard error, identifiable."""
        units = [u for b in self.blocks for u in b.units]
        se = self.standard_errors
        return [
            {"parameter": lab, "unit": u, "change": float(c), "std_error": float(s),
             "identifiable": not bool(bad)}
            for lab, u, c, s, bad in zip(self.labels, units, self.change, se,
                                         self.identifiability.unidentifiable)
        ]

    def summary(self) -> dict:
        """The JSON summary of ``poecal calibrate --json``."""
        ident = self.identifiability
        return {
            "poses": int(self.before.n),
            "parameters": ident.n_parameters,
            "identifiable": ident.rank,
            "expected_identifiable": ident.expected_rank,
            "iterations": self.iterations,
            "converged": self.converged,
            "message": self.message,
            "registered": self.registered,
            "before": self.before.as_dict(),
            "after": self.after.as_dict(),
            "variance_factor": self.variance_factor,
            "identifiability": ident.as_dict(),
            "outliers": self.outliers.tolist(),
            "parameter_table": self.parameter_table(),
            "history": [{"iteration": h.iteration, "cost": h.cost, "step": h.step_norm,
                         "damping": h.damping} for h in self.history],
            "options": self.options,
        }


def _registration(model: RobotModel, meas: Measurements, register: bool | str,
                  before: ErrorStats) -> RobotModel | None:
    """The registered model if registration is asked for (or, for "auto", pays), else None."""
    if register == "auto":
        registered = register_base(model, meas)
        return registered if validate(registered, meas).position_rms < 0.5 * before.position_rms \
            else None
    return register_base(model, meas) if register else None


def calibrate(model: RobotModel, meas: Measurements, *,
              parameters: str | ParameterSpec = "full", method: str = "ils",
              loss: str = "linear", f_scale: float = 3.0, weights: Weights = Weights(),
              register: bool | str = "auto", estimate_markers: bool = True,
              rtol: float = DEFAULT_RTOL, max_iterations: int = 50, ftol: float = 1e-12,
              xtol: float = 1e-12, outlier_threshold: float = 3.0,
              callback: Callable[[Iteration], None] | None = None) -> CalibrationResult:
    """Calibrate ``model`` on ``meas``.

    Parameters
    ----------
    model : RobotModel
        Nominal model; its ``base`` maps the robot base into the measurement frame.
    meas : Measurements
        Full poses or marker positions in the measurement frame.
    parameters : str or ParameterSpec
        ``"full"`` (default, minimal identifiable POE set), ``"offsets"``,
        ``"offsets+tool"``, ``"offsets+base+tool"``, ``"full+base"`` or ``"paper"``
        (the paper's ``7n + 6`` with the rank-revealing solve).
    method : {"ils", "lm"}
        The paper's iterated least squares or Levenberg-Marquardt.
    loss : {"linear", "huber", "soft_l1", "cauchy"}
        Robust loss, per measurement, bending at ``f_scale`` sigmas.
    weights : Weights
        Default measurement sigmas (overridden by per-row sigmas in ``meas``).
    register : bool or "auto"
        First fit the base frame in closed form (Kabsch/Horn).  ``"auto"`` does
        so when it at least halves the initial position error.
    rtol : float
        Relative singular-value threshold of the identifiable subspace.
    outlier_threshold : float
        A measurement whose RMS scaled residual per row exceeds this (in sigmas)
        is reported as an outlier.

    Returns
    -------
    CalibrationResult
    """
    if isinstance(parameters, ParameterSpec):
        spec = parameters
    else:
        spec = ParameterSpec.named(parameters, markers=estimate_markers)
    blocks0 = spec.build(model, meas)
    n_par = sum(b.size for b in blocks0)
    exp_rank = expected_rank(model, meas, spec, weights, rtol)
    rows = meas.n_residuals
    if rows < exp_rank:
        raise IdentifiabilityError(
            f"{len(meas)} measurements give {rows} equations, fewer than the {exp_rank} "
            f"identifiable parameters ({n_par} in the '{parameters}' set); "
            "measure more configurations",
            source=meas.source,
        )
    before = validate(model, meas)
    reg = _registration(model, meas, register, before)
    registered = reg is not None
    start = reg if registered else model
    out = solve(start, meas, spec, method=method, weights=weights, loss=loss, f_scale=f_scale,
                rtol=rtol, max_iterations=max_iterations, ftol=ftol, xtol=xtol,
                callback=callback)
    svd = out.svd(rtol)
    if svd.rank == 0:
        raise IdentifiabilityError("no parameter is identifiable from these data",
                                   source=meas.source)
    ident = _identifiability(svd, out.blocks, len(meas), exp_rank)
    ident = dataclasses.replace(ident, unidentifiable=~out.free,
                                hints=data_hints(out.model, meas) if svd.rank < exp_rank else ())
    # Covariance at the solution over the parameters that were solved for
    # (held ones have none), with the final robust weights if any.
    free = out.free
    cov = np.zeros((free.size, free.size))
    cov[np.ix_(free, free)] = out.svd(rtol, columns=free).covariance()
    r = out.r
    dof = max(r.size - int(free.sum()), 1)
    rpm = out.rows_per_measurement
    scaled = np.sqrt(np.sum(r.reshape(-1, rpm) ** 2, axis=1) / rpm)
    return CalibrationResult(
        model=out.model,
        nominal=model,
        start=start,
        registered=registered,
        before=before,
        after=ErrorStats.of(errors_from_residuals(out.r, meas, weights)),  # no new FK
        identifiability=ident,
        blocks=out.blocks,
        covariance=cov,
        variance_factor=float(r @ r) / dof,
        change=out.total_step,
        history=out.history,
        converged=out.converged,
        message=out.message,
        outliers=np.flatnonzero(scaled > outlier_threshold),
        scaled_errors=scaled,
        measurement_weights=out.measurement_weights,
        options={"parameters": parameters if isinstance(parameters, str) else "custom",
                 "method": method, "loss": loss, "f_scale": f_scale,
                 "sigma_position_m": weights.position_m,
                 "sigma_rotation_rad": weights.rotation_rad, "rtol": rtol,
                 "register": register, "estimate_markers": estimate_markers},
    )


@dataclass(frozen=True)
class CrossValidation:
    """k-fold held-out errors: every measurement is predicted by a model fitted without it.

    ``before`` is the starting model on all measurements (nothing is fitted, so
    nothing is held out); ``after`` pools the held-out errors of the k fits.
    """

    k: int
    before: ErrorStats
    after: ErrorStats
    fold_after: tuple[ErrorStats, ...]

    def as_dict(self) -> dict:
        return {"k": self.k, "before": self.before.as_dict(), "after": self.after.as_dict(),
                "folds": [f.as_dict() for f in self.fold_after]}


def cross_validate(model: RobotModel, meas: Measurements, k: int = 5,
                   rng: np.random.Generator | None = None, **options) -> CrossValidation:
    """k-fold cross-validation of :func:`calibrate` with ``options``.

    Measurements are shuffled with ``rng`` (default: a fixed seed) and split in
    ``k`` folds; each fold is predicted by the calibration on the other ``k - 1``.
    Rows that share a configuration (several markers) stay in the same fold.
    """
    if k < 2:
        raise IdentifiabilityError("cross-validation needs k >= 2 folds")
    rng = np.random.default_rng(0) if rng is None else rng
    _, config = np.unique(meas.q, axis=0, return_inverse=True)
    config = config.reshape(-1)
    perm = rng.permutation(config.max() + 1)
    fold_of = (np.argsort(perm) % k)[config]
    errs: dict[str, list[np.ndarray]] = {}
    folds = []
    for f in range(k):
        test = fold_of == f
        res = calibrate(model, meas.subset(np.flatnonzero(~test)), **options)
        e = measurement_errors(res.model, meas.subset(np.flatnonzero(test)))
        folds.append(ErrorStats.of(e))
        for key, val in e.items():
            errs.setdefault(key, []).append(val)
    pooled = {key: np.concatenate(v) for key, v in errs.items()}
    return CrossValidation(k=k, before=validate(model, meas), after=ErrorStats.of(pooled),
                           fold_after=tuple(folds))
