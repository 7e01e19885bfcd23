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

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from poecal.calibration.fit.assess import (
    MAX_FIT_ERROR,
    assess_identifiability,
    fit_statistics,
    outlier_scale,
    reach_m,
)
from poecal.calibration.fit.baseline import Baseline
from poecal.calibration.fit.results import (
    VARIANCE_FACTOR_RANGE,
    CalibrationResult,
    CrossValidation,
    ErrorStats,
)
from poecal.calibration.fit.start import Registration, start_registration
from poecal.calibration.identifiability.analysis import expected_rank
from poecal.calibration.identification.redundancy import require_redundancy
from poecal.calibration.identification.residuals import (
    MeasurementErrors,
    Sigmas,
    errors_from_residuals,
    measurement_errors,
    require_sigmas,
)
from poecal.calibration.identification.settings import FitSettings
from poecal.calibration.identification.solvers import Iteration, SolveOutput, solve
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.identification.stations import register_setup, register_stations
from poecal.calibration.identification.svd import DEFAULT_RTOL, free_covariance
from poecal.calibration.measurements import (
    Measurements,
    finite_errors,
    require_folds,
    require_measurements,
    require_options,
    takes_measurements,
)
from poecal.errors import IdentifiabilityError, PoecalError
from poecal.kinematics.checks import require_rng, type_error
from poecal.kinematics.model import RobotModel

__all__ = ["calibrate", "validate", "refit_base", "cross_validate", "configuration_folds",
           "FitSettings", "Problem", "Registration", "prepare", "solve_problem", "assess",
           "fit_settings", "reach_m", "outlier_scale", "MAX_FIT_ERROR",
           "VARIANCE_FACTOR_RANGE"]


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
    (:func:`~poecal.calibration.identification.redundancy.require_redundancy`).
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

    In closed form first (Kabsch/Horn,
    :func:`~poecal.calibration.identification.stations.register_setup`),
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


@dataclass(frozen=True, eq=False)
class Problem:
    """A calibration problem made ready to solve (:func:`prepare`).

    ``nominal`` is the model as given; ``model`` that model ready for the data (the
    unit load for compliance, the stations the model has no pose for located);
    ``spec`` the parameter set fitted, ``expected_rank`` its generic rank on such data;
    ``registration`` where the fit starts.
    """

    nominal: RobotModel
    model: RobotModel
    spec: ParameterSpec
    expected_rank: int
    registration: Registration

    @property
    def start(self) -> RobotModel:
        """The model the fit starts from (registered if it was)."""
        reg = self.registration.model
        return self.model if reg is None else reg


def _require_equations(model: RobotModel, meas: Measurements, spec: ParameterSpec,
                       settings: FitSettings) -> int:
    """The expected rank of ``spec`` on ``meas``, if the data give as many equations."""
    n_par = sum(b.size for b in spec.build(model, meas))
    exp_rank = expected_rank(model, meas, spec, settings.sigmas, settings.rtol)
    rows = meas.n_residuals
    if rows < exp_rank:
        raise IdentifiabilityError(
            f"{len(meas)} measurements give {rows} equations, fewer than the {exp_rank} "
            f"identifiable parameters ({n_par} in the '{settings.parameters}' set); "
            "measure more configurations",
            source=meas.source,
        )
    return exp_rank


def prepare(nominal: RobotModel, meas: Measurements, settings: FitSettings) -> Problem:
    """Stage 1: the parameter set, the start model and its registration."""
    model, spec = settings.spec().for_data(nominal, meas)
    exp_rank = _require_equations(model, meas, spec, settings)
    # Stations the model has no pose for are located in closed form in any case.
    model = register_stations(model, meas)
    return Problem(nominal, model, spec, exp_rank, start_registration(model, meas, settings))


def solve_problem(problem: Problem, meas: Measurements, settings: FitSettings,
                  callback: Callable[[Iteration], None] | None = None) -> SolveOutput:
    """Stage 2: the solver from the start model; its errors name the data."""
    s = settings
    try:
        return solve(problem.start, meas, problem.spec, method=s.method, sigmas=s.sigmas,
                     loss=s.loss, f_scale=s.f_scale, rtol=s.rtol,
                     max_iterations=s.max_iterations, ftol=s.ftol, xtol=s.xtol,
                     callback=callback)
    except PoecalError as e:  # e.g. "no parameter is identifiable": name the data
        if e.source is not None or meas.source is None:
            raise
        raise type(e)(e.message, source=meas.source, where=e.where) from None


def _before(problem: Problem, meas: Measurements, sigmas: Sigmas, out: SolveOutput
            ) -> tuple[MeasurementErrors, MeasurementErrors | None]:
    """The start's errors on ``meas`` and, if registered, the given model's: from the
    registration stage or else from the fit's first evaluation."""
    reg = problem.registration
    if reg.before is not None:
        return reg.before, None if reg.model is None else reg.raw
    before = finite_errors(errors_from_residuals(out.initial_r, meas, sigmas), meas,
                           problem.start)
    return before, None if reg.model is None else measurement_errors(problem.model, meas)


def assess(problem: Problem, meas: Measurements, settings: FitSettings,
           out: SolveOutput) -> CalibrationResult:
    """Stage 3: the errors before and after, the identifiability (and the fit check),
    the statistics and outliers, the held-out errors; what was kept fixed is the
    result's :attr:`~CalibrationResult.kept_fixed`."""
    sigmas = settings.sigmas
    before, unregistered = _before(problem, meas, sigmas, out)
    # The residuals give the errors without a new FK, unless they are whitened.
    after = finite_errors(errors_from_residuals(out.r, meas, sigmas) if sigmas.joint is None
                          else measurement_errors(out.model, meas), meas, out.model)
    ident = assess_identifiability(out, problem.start, meas, problem.spec,
                                   problem.expected_rank, settings.rtol,
                                   fit_checked=settings.check_fit, after=after)
    stats = fit_statistics(out, settings.outlier_threshold)
    registered = problem.registration.model is not None
    baseline = Baseline.of(meas, before, unregistered, problem.start,
                           problem.model if registered else None, settings.holdout)
    return CalibrationResult(
        model=out.model, nominal=problem.nominal, start=problem.start, registered=registered,
        data=baseline.data(after), holdout=baseline.held_out(out.model),
        identifiability=ident, blocks=out.blocks,
        # At the solution, over the parameters solved for (held ones have none),
        # with the final robust weights if any.
        covariance=free_covariance(out.gram, out.free, settings.rtol),
        variance_factor=stats.variance_factor, change=out.total_step, history=out.history,
        converged=out.converged, message=out.message, outliers=stats.outliers,
        scaled_errors=stats.scaled, measurement_weights=out.measurement_weights,
        outlier_scale=stats.scale, settings=settings,
        variance_components=stats.components)


def fit_settings(settings: FitSettings | None, **keywords) -> FitSettings:
    """``settings`` if given (then no keyword may leave its default: one or the other),
    else the settings of ``keywords``."""
    given = FitSettings(**keywords)
    if settings is None:
        return given
    if not isinstance(settings, FitSettings):
        raise type_error(settings, "settings", "FitSettings")
    both = given.differs_from_default()
    if both:
        raise TypeError(f"give the settings or the keywords {', '.join(both)}, not both")
    return settings


@takes_measurements
def calibrate(model: RobotModel, meas: Measurements, *,
              parameters: str | ParameterSpec = "full", method: str = "ils",
              loss: str = "linear", f_scale: float = 3.0, sigmas: Sigmas = Sigmas(),
              register: bool | str = "auto", estimate_markers: bool = True,
              rtol: float = DEFAULT_RTOL, max_iterations: int = 50, ftol: float = 1e-12,
              xtol: float = 1e-12, outlier_threshold: float = 3.0,
              holdout: Measurements | None = None, terms: str | tuple[str, ...] = (),
              check_fit: bool = True, intrinsics: bool = False,
              settings: FitSettings | None = None,
              callback: Callable[[Iteration], None] | None = None) -> CalibrationResult:
    """Calibrate ``model`` on ``meas``.

    In three stages: :func:`prepare` (the parameter set, the start model and its
    registration), :func:`solve_problem`, :func:`assess`.

    Parameters
    ----------
    model : RobotModel
        Nominal model; its ``base`` maps the robot base into the measurement frame.
    meas : Measurements
        Full poses or marker positions in the measurement frame, or image points
        (:mod:`poecal.data.kinds.pixel`: the model needs its ``camera``; the fit starts
        from the camera and target frames that per-view PnP and a hand-eye solution
        give on ``model``'s kinematics, so no guess of them is needed).
    parameters : str or ParameterSpec
        ``"full"`` (default, minimal identifiable POE set), ``"offsets"``,
        ``"offsets+tool"``, ``"offsets+base+tool"``, ``"full+base"``, ``"paper"``
        (the paper's ``7n + 6`` with the rank-revealing solve) or ``"frames"`` (the
        base and tool frames alone: hand-eye / robot-world calibration).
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
        :mod:`poecal.calibration.identification.nongeometric`).  Compliance without loads in the
        model uses a unit load at the wrist centre.
    check_fit : bool
        Refuse (:class:`~poecal.errors.DataError`) a fit that still misses the
        data by more than :data:`MAX_FIT_ERROR` of the robot's reach (median
        position error): such data cannot come from this robot measured from the
        given stations (a moved tracker without a ``station`` column, wrong
        units, joint order or robot); for image points, a median reprojection error
        beyond that fraction of the image's diagonal.
    intrinsics : bool
        Refine the model camera's intrinsics too (image points).
    settings : FitSettings, optional
        All of the above at once, instead of the keywords (not with them).
    callback : callable, optional
        Called with each solver :class:`Iteration` (a progress bar).

    Returns
    -------
    CalibrationResult
    """
    settings = fit_settings(
        settings, parameters=parameters, method=method, loss=loss, f_scale=f_scale,
        sigmas=sigmas, register=register, estimate_markers=estimate_markers, rtol=rtol,
        max_iterations=max_iterations, ftol=ftol, xtol=xtol,
        outlier_threshold=outlier_threshold, holdout=holdout, terms=terms,
        check_fit=check_fit, intrinsics=intrinsics)
    if settings.holdout is not None:  # given in the settings, not checked on the way in
        require_measurements(settings.holdout, "holdout", model)
    problem = prepare(model, meas, settings)
    out = solve_problem(problem, meas, settings, callback)
    return assess(problem, meas, settings, out)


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
                   rng: np.random.Generator | None = None, *,
                   settings: FitSettings | None = None,
                   callback: Callable[[Iteration], None] | None = None,
                   **keywords) -> CrossValidation:
    """k-fold cross-validation of :func:`calibrate` with ``settings`` (or the keywords
    of :func:`calibrate` that make them).

    Measurements are shuffled with ``rng`` (default: a fixed seed) and split in
    ``k`` folds; each fold is predicted by the calibration on the other ``k - 1``.
    Rows that share a configuration (several markers) stay in the same fold.
    """
    k = require_folds(meas, k)
    fold_of, _ = configuration_folds(meas, k, rng)
    settings = fit_settings(settings, **keywords)
    position, rotation, folds = [], [], []
    for f in range(k):
        test = fold_of == f
        res = calibrate(model, meas.subset(np.flatnonzero(~test)), settings=settings,
                        callback=callback)
        e = measurement_errors(res.model, meas.subset(np.flatnonzero(test)))
        folds.append(ErrorStats.of(e))
        position.append(e.position)
        rotation.append(e.rotation)
    pooled = MeasurementErrors(np.concatenate(position),
                               None if rotation[0] is None else np.concatenate(rotation),
                               e.quantity)
    return CrossValidation(k=k, before=validate(register_stations(model, meas), meas),
                           after=ErrorStats.of(pooled),
                           fold_after=tuple(folds))
