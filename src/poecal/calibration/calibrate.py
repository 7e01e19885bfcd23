"""The calibration API: ``calibrate``, ``validate`` and ``cross_validate``.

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
from collections.abc import Callable

import numpy as np

from poecal.calibration.analysis import (
    data_hints,
    expected_rank,
    identifiability_from_svd,
    term_hints,
)
from poecal.calibration.measurements import (
    Measurements,
    finite_errors,
    require_folds,
    require_options,
    takes_measurements,
)
from poecal.calibration.redundancy import require_redundancy
from poecal.calibration.registration import register_base_errors
from poecal.calibration.residuals import (
    MeasurementErrors,
    Sigmas,
    errors_from_residuals,
    measurement_errors,
    require_sigmas,
)
from poecal.calibration.results import (
    VARIANCE_FACTOR_RANGE,
    CalibrationResult,
    CrossValidation,
    DataErrors,
    ErrorStats,
)
from poecal.calibration.simulate import random_configurations
from poecal.calibration.solvers import Iteration, solve
from poecal.calibration.spec import ParameterSpec
from poecal.calibration.stations import register_setup, register_stations
from poecal.calibration.svd import DEFAULT_RTOL, free_covariance, svd_from_gram
from poecal.errors import DataError, IdentifiabilityError, PoecalError
from poecal.kinematics.checks import require_rng
from poecal.kinematics.fk import marker_positions
from poecal.kinematics.model import RobotModel
from poecal.numbers import short_quantity

__all__ = ["calibrate", "validate", "refit_base", "cross_validate", "configuration_folds",
           "reach_m", "outlier_scale", "MAX_FIT_ERROR", "VARIANCE_FACTOR_RANGE"]


@takes_measurements
def validate(model: RobotModel, meas: Measurements, *, register: bool = False) -> ErrorStats:
    """Error statistics of ``model`` on ``meas``, without fitting anything.

    Position (m) and, for pose data, rotation (rad) errors of the model's
    prediction ``base @ f(q) [@ marker]`` against each measurement.  With
    ``register``, of the model with its base frame (and its station poses)
    fitted to ``meas`` first (:func:`refit_base`): the instrument may have moved
    since the calibration, the robot did not.  Registering needs redundancy: data
    whose equations (6 per pose, 3 per position, per station) do not exceed the 6
    parameters of the frame fitted to them are an IdentifiabilityError
    (:func:`~poecal.calibration.redundancy.require_redundancy`).
    """
    require_options(register=register)
    if register:
        require_redundancy(meas, "register")
        model = refit_base(model, meas)
    return ErrorStats.of(measurement_errors(model, meas))


@takes_measurements
def refit_base(model: RobotModel, meas: Measurements, *, sigmas: Sigmas = Sigmas(),
               max_iterations: int = 20) -> RobotModel:
    """``model`` with its base frame -- and the pose of every station of ``meas`` but the
    reference -- fitted to ``meas``; nothing else changes.

    In closed form first (Kabsch/Horn, :func:`~poecal.calibration.stations.register_setup`),
    then by least squares of the sigma-scaled errors over those 6 (+ 6 per other
    station) parameters alone.  What ``poecal validate --register`` checks a
    calibrated model with when the tracker was moved.
    """
    require_sigmas(sigmas)
    require_options(max_iterations=max_iterations)
    start = register_setup(model, meas)
    spec = ParameterSpec(axes=False, tool=False, base=True, markers=False)
    try:
        return solve(start, meas, spec, sigmas=sigmas, max_iterations=max_iterations).model
    except PoecalError as e:
        raise type(e)(e.message, source=e.source or meas.source, where=e.where) from None


def _registration(model: RobotModel, meas: Measurements, register: bool | str,
                  before: MeasurementErrors
                  ) -> tuple[RobotModel, MeasurementErrors] | tuple[None, None]:
    """The registered model and its errors on ``meas`` if registration is asked for (or,
    for "auto", pays), else ``(None, None)``.

    Registration fits the base (and every station but the reference) in closed form.
    For "auto", data that cannot be registered (points on one line) are not.
    """
    if register == "auto":
        try:
            registered = register_setup(model, meas)
        except IdentifiabilityError:
            return None, None
        rms = ErrorStats.of(before).position_rms
        errors = measurement_errors(registered, meas)
        if ErrorStats.of(errors).position_rms < 0.5 * rms:
            return registered, errors
        return None, None
    if not register:
        return None, None
    registered = register_setup(model, meas)
    return registered, measurement_errors(registered, meas)


def _auto_registration(model: RobotModel, meas: Measurements
                       ) -> tuple[RobotModel | None] | None:
    """``register="auto"`` for readings from one station, decided on the position errors
    of the registration's own points (:func:`register_base_errors`), so that neither
    model's errors need a chain evaluation of their own (the fit's first one gives
    them): ``(the registered model, or None if it does not pay,)``.  None when it
    cannot be decided so (points on one line, non-finite predictions): the caller
    takes :func:`_registration`'s path, which says why."""
    try:
        registered, reg, raw = register_base_errors(model, meas)
    except IdentifiabilityError:
        return None
    raw_rms, reg_rms = (float(np.sqrt(np.mean(e ** 2))) for e in (raw, reg))
    if not (np.isfinite(raw_rms) and np.isfinite(reg_rms)):
        return None
    return (registered if reg_rms < 0.5 * raw_rms else None,)


#: The largest median position error a calibrated model may leave, as a fraction of
#: the robot's reach (a calibration brings a robot to well under 0.1 %).
MAX_FIT_ERROR = 0.01


def outlier_scale(scaled: np.ndarray, rows: int, n_free: int, threshold: float = 3.0,
                  max_rounds: int = 20) -> float:
    """The a posteriori sigma unit ``s0`` outliers are judged against (1 = the a priori).

    ``s0^2`` is the variance factor ``r'Wr / (m - rank)`` of the measurements that
    are not outliers: starting from all of them, the ones beyond ``threshold * s0``
    are set aside and ``s0`` recomputed until the set stops changing (so a few
    gross errors do not inflate the scale that should expose them).

    Parameters
    ----------
    scaled : ndarray, shape (N,)
        RMS scaled residual per row of each measurement (a priori sigmas).
    rows : int
        Residual rows per measurement (6 for poses, 3 for positions).
    n_free : int
        Parameters solved for (the rank).
    """
    e2 = rows * np.asarray(scaled, float) ** 2  # each measurement's r'Wr
    keep = np.ones(e2.size, dtype=bool)
    s0 = 1.0
    for _ in range(max_rounds):
        dof = rows * int(keep.sum()) - n_free
        if dof <= 0:
            break
        s0 = float(np.sqrt(e2[keep].sum() / dof))
        if s0 <= 0:
            return 1.0
        new = scaled <= threshold * s0
        if np.array_equal(new, keep):
            break
        keep = new
    return s0 if s0 > 0 and np.isfinite(s0) else 1.0


def reach_m(model: RobotModel) -> float:
    """The robot's reach (m): the farthest tool point or marker from the base origin over
    256 configurations within the joint limits (a fixed seed: repeatable)."""
    q = random_configurations(model, 256, np.random.default_rng(0))
    pts = None if not model.markers else model.marker_positions
    x = marker_positions(model, q, pts if pts is not None else np.zeros((1, 3)))
    return float(np.linalg.norm(x, axis=-1).max())


def _check_fit(model: RobotModel, meas: Measurements, after: MeasurementErrors) -> None:
    """Refuse ``after`` (the fit's errors) if beyond :data:`MAX_FIT_ERROR` of ``model``'s reach."""
    # The median, so that a few gross outliers (a robust loss's business) do not trip it.
    median = float(np.median(after.position))
    rms = float(np.sqrt(np.mean(after.position ** 2)))
    reach = reach_m(model)
    if median <= MAX_FIT_ERROR * reach:
        return
    seen = ("from one place" if meas.station is None
            else f"from these {meas.n_stations} stations")
    fix = ("if the tracker was moved during the campaign, give each reading its station in "
           "a 'station' column; else " if meas.station is None else "")
    raise DataError(
        f"the calibrated model still misses the data by {short_quantity(rms, 'mm')} RMS "
        f"(median {short_quantity(median, 'mm')}), more than {MAX_FIT_ERROR:.0%} of the "
        f"robot's reach ({short_quantity(reach, 'm')}): these data cannot come "
        f"from the robot {model.name!r} measured {seen}; {fix}check the units, the joint "
        "order and the model", source=meas.source)


@takes_measurements
def calibrate(model: RobotModel, meas: Measurements, *,
              parameters: str | ParameterSpec = "full", method: str = "ils",
              loss: str = "linear", f_scale: float = 3.0, sigmas: Sigmas = Sigmas(),
              register: bool | str = "auto", estimate_markers: bool = True,
              rtol: float = DEFAULT_RTOL, max_iterations: int = 50, ftol: float = 1e-12,
              xtol: float = 1e-12, outlier_threshold: float = 3.0,
              holdout: Measurements | None = None, terms: str | tuple[str, ...] = (),
              check_fit: bool = True,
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
    sigmas : Sigmas
        Default measurement standard deviations (overridden by per-row sigmas in ``meas``).
    register : bool or "auto"
        First fit the base frame in closed form (Kabsch/Horn).  ``"auto"`` does
        so when it at least halves the initial position error.  The result's
        ``before`` errors are those of the model the fit starts from (registered
        if it was; the raw ones are ``data.unregistered``).
    rtol : float
        Relative singular-value threshold of the identifiable subspace.
    outlier_threshold : float
        A measurement whose RMS scaled residual per row exceeds this many a
        posteriori sigmas (:func:`outlier_scale` times the a priori ones) is
        reported as an outlier.
    holdout : Measurements, optional
        Held-out measurements, never fitted: the errors of ``model`` and of the
        calibrated model on them are part of the result.
    terms : str or tuple of str
        Non-geometric terms on top of ``parameters``: ``"compliance"``,
        ``"harmonics1"``, ``"harmonics2"`` (a tuple or a comma list; see
        :mod:`poecal.calibration.nongeometric`).  Compliance without loads in the
        model uses a unit load at the wrist centre.
    check_fit : bool
        Refuse (:class:`~poecal.errors.DataError`) a fit that still misses the
        data by more than :data:`MAX_FIT_ERROR` of the robot's reach (median
        position error): such data cannot come from this robot measured from the
        given stations (a moved tracker without a ``station`` column, wrong
        units, joint order or robot).
    callback : callable, optional
        Called with each solver :class:`Iteration` (a progress bar).

    Returns
    -------
    CalibrationResult
    """
    require_options(register=register, max_iterations=max_iterations)
    require_sigmas(sigmas)
    if isinstance(parameters, ParameterSpec):
        spec = parameters
    else:
        spec = ParameterSpec.named(parameters, markers=estimate_markers)
    if terms:
        spec = spec.with_terms(terms)
    nominal = model
    model, spec = spec.for_data(model, meas)
    n_par = sum(b.size for b in spec.build(model, meas))
    exp_rank = expected_rank(model, meas, spec, sigmas, rtol)
    rows = meas.n_residuals
    if rows < exp_rank:
        raise IdentifiabilityError(
            f"{len(meas)} measurements give {rows} equations, fewer than the {exp_rank} "
            f"identifiable parameters ({n_par} in the '{parameters}' set); "
            "measure more configurations",
            source=meas.source,
        )
    # Stations the model has no pose for are located in closed form in any case.
    model = register_stations(model, meas)
    quick = (_auto_registration(model, meas) if register == "auto" and meas.station is None
             and sigmas.joint is None else None)
    if quick is None:
        raw = measurement_errors(model, meas)
        reg, reg_errors = _registration(model, meas, register, raw)
        # "before" is the model the fit starts from: the nominal with its base registered
        # when it was (the raw figure of an instrument frame metres away says nothing).
        before: MeasurementErrors | None = raw if reg_errors is None else reg_errors
    else:  # "before" (and "raw" if not registered): from the fit's first evaluation
        reg, raw, before = quick[0], None, None
    start = model if reg is None else reg
    try:
        out = solve(start, meas, spec, method=method, sigmas=sigmas, loss=loss,
                    f_scale=f_scale, rtol=rtol, max_iterations=max_iterations, ftol=ftol,
                    xtol=xtol, callback=callback)
    except PoecalError as e:  # e.g. "no parameter is identifiable": name the data
        if e.source is not None or meas.source is None:
            raise
        raise type(e)(e.message, source=meas.source, where=e.where) from None
    if before is None:
        before = finite_errors(errors_from_residuals(out.initial_r, meas, sigmas), meas, start)
        raw = before if reg is None else measurement_errors(model, meas)
    # The residuals give the errors without a new FK, unless they are whitened.
    after = finite_errors(errors_from_residuals(out.r, meas, sigmas) if sigmas.joint is None
                          else measurement_errors(out.model, meas), meas, out.model)
    svd = svd_from_gram(out.gram, rtol)
    if svd.rank == 0:
        raise IdentifiabilityError("no parameter is identifiable from these data",
                                   source=meas.source)
    ident = identifiability_from_svd(svd, out.blocks, meas, exp_rank)
    ident = dataclasses.replace(ident, unidentifiable=~out.free)
    # Deficient data have a reason of their own to fit badly, said by their hints.
    if check_fit and not ident.data_deficient:
        _check_fit(start, meas, after)
    hints = data_hints(out.model, meas) if svd.rank < exp_rank else ()
    ident = dataclasses.replace(ident, hints=hints + term_hints(
        start, meas, spec, ident.unidentifiable_labels))
    r = out.r
    dof = max(r.size - int(out.free.sum()), 1)
    k = out.rows_per_measurement
    scaled = np.sqrt(np.sum(r.reshape(-1, k) ** 2, axis=1) / k)
    scale = outlier_scale(scaled, k, int(out.free.sum()), outlier_threshold)
    # Position rows (the last 3 of a measurement) and rotation rows apart.
    rr = r.reshape(-1, k) ** 2 * (r.size / dof)
    components = {"position": float(np.mean(rr[:, -3:])),
                  "rotation": float(np.mean(rr[:, :3])) if k == 6 else None}
    held = None
    if holdout is not None:
        held = DataErrors(holdout, after=measurement_errors(out.model, holdout),
                          before=measurement_errors(start, holdout),
                          unregistered=None if reg is None
                          else measurement_errors(model, holdout))
    return CalibrationResult(
        model=out.model,
        nominal=nominal,
        start=start,
        registered=reg is not None,
        data=DataErrors(meas, after=after, before=before,
                        unregistered=None if reg is None else raw),
        holdout=held,
        identifiability=ident,
        blocks=out.blocks,
        # At the solution, over the parameters solved for (held ones have none),
        # with the final robust weights if any.
        covariance=free_covariance(out.gram, out.free, rtol),
        variance_factor=float(r @ r) / dof,
        change=out.total_step,
        history=out.history,
        converged=out.converged,
        message=out.message,
        outliers=np.flatnonzero(scaled > outlier_threshold * scale),
        scaled_errors=scaled,
        measurement_weights=out.measurement_weights,
        outlier_scale=scale,
        sigmas=sigmas,
        variance_components=components,
        options={"parameters": parameters if isinstance(parameters, str) else "custom",
                 "method": method, "loss": loss, "f_scale": f_scale,
                 "sigma_position_m": sigmas.position_m,
                 "sigma_rotation_rad": sigmas.rotation_rad,
                 "sigma_joint": (None if sigmas.joint is None
                                 else sigmas.joint_sigmas(model.n_joints).tolist()),
                 "rtol": rtol, "outlier_threshold": outlier_threshold,
                 "register": register, "estimate_markers": estimate_markers,
                 "terms": list(spec.terms)},
    )


def configuration_folds(meas: Measurements, k: int, rng: np.random.Generator | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Fold (``0 .. k-1``) and configuration index of every measurement.

    Distinct joint configurations are numbered in ``np.unique`` order, shuffled
    with ``rng`` (default: a fixed seed, so folds are repeatable) and dealt to the
    folds in turn: rows sharing a configuration (several markers) share a fold.
    """
    rng = require_rng(rng, default_seed=0)
    _, config = np.unique(meas.q, axis=0, return_inverse=True)
    config = config.reshape(-1)
    perm = rng.permutation(config.max() + 1)
    return (np.argsort(perm) % k)[config], config


@takes_measurements
def cross_validate(model: RobotModel, meas: Measurements, k: int = 5,
                   rng: np.random.Generator | None = None, **options) -> CrossValidation:
    """k-fold cross-validation of :func:`calibrate` with ``options``.

    Measurements are shuffled with ``rng`` (default: a fixed seed) and split in
    ``k`` folds; each fold is predicted by the calibration on the other ``k - 1``.
    Rows that share a configuration (several markers) stay in the same fold.
    """
    k = require_folds(meas, k)
    fold_of, _ = configuration_folds(meas, k, rng)
    position, rotation, folds = [], [], []
    for f in range(k):
        test = fold_of == f
        res = calibrate(model, meas.subset(np.flatnonzero(~test)), **options)
        e = measurement_errors(res.model, meas.subset(np.flatnonzero(test)))
        folds.append(ErrorStats.of(e))
        position.append(e.position)
        rotation.append(e.rotation)
    pooled = MeasurementErrors(np.concatenate(position),
                               None if rotation[0] is None else np.concatenate(rotation))
    return CrossValidation(k=k, before=validate(register_stations(model, meas), meas),
                           after=ErrorStats.of(pooled),
                           fold_after=tuple(folds))
