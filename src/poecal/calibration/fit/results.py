"""What calibration, validation and cross-validation return, and their JSON form.

The JSON form of each result (``as_dict()``, keys in :mod:`poecal.calibration.schema`)
is built here and only here; the report layer adds the run's header and renders
it, the CLI prints from the same objects.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from poecal.calibration.fit.advice import VARIANCE_FACTOR_RANGE, fit_warnings
from poecal.calibration.fit.changes import frame_change, geometry
from poecal.calibration.fit.pixels import camera_dict
from poecal.calibration.fit.spatial import data_vectors
from poecal.calibration.identifiability.analysis import (
    Identifiability,
    accuracy_summary,
    predicted_position_std,
)
from poecal.calibration.identifiability.undetermined import kept_fixed
from poecal.calibration.identification.parameters import Block
from poecal.calibration.identification.residuals import (
    MeasurementErrors,
    Sigmas,
    measurement_errors,
)
from poecal.calibration.identification.settings import FitSettings
from poecal.calibration.identification.solvers import Iteration
from poecal.calibration.identification.stations import (
    reference_station,
    register_stations,
    station_errors,
)
from poecal.calibration.measurements import Measurements
from poecal.calibration.schema import (
    CalibrationDict,
    CrossValidationDict,
    DataBlockDict,
    ErrorsDict,
    ErrorStatsDict,
    KeptFixedDict,
    ParameterRowDict,
    RegistrationDict,
    StationDict,
    ValidationDict,
)
from poecal.errors import printable
from poecal.kinematics.model import RobotModel

__all__ = ["ErrorStats", "DataErrors", "CalibrationResult", "CrossValidation", "geometry",
           "validation_as_dict", "registration_dict", "VARIANCE_FACTOR_RANGE"]


@dataclass(frozen=True)
class ErrorStats:
    """Error statistics of a model on a measurement set (m, rad; for image points the
    ``position_*`` are reprojection errors in pixels: ``quantity`` "pixel")."""

    n: int
    position_rms: float
    position_max: float
    position_mean: float
    rotation_rms: float | None = None
    rotation_max: float | None = None
    quantity: str = "length"

    @classmethod
    def of(cls, errors: MeasurementErrors) -> ErrorStats:
        p, rot = errors.position, errors.rotation
        return cls(
            n=int(p.size),
            position_rms=float(np.sqrt(np.mean(p**2))),
            position_max=float(p.max()),
            position_mean=float(p.mean()),
            rotation_rms=None if rot is None else float(np.sqrt(np.mean(rot**2))),
            rotation_max=None if rot is None else float(rot.max()),
            quantity=errors.quantity,
        )

    def as_dict(self) -> ErrorStatsDict:
        return {"n": self.n, "position_rms": self.position_rms, "position_max": self.position_max,
                "position_mean": self.position_mean, "rotation_rms": self.rotation_rms,
                "rotation_max": self.rotation_max, "quantity": self.quantity}


def _stats_dict(stats: ErrorStats | None) -> ErrorStatsDict | None:
    return None if stats is None else stats.as_dict()


def _rows(e: MeasurementErrors | None, rows: np.ndarray) -> MeasurementErrors:
    assert e is not None
    return MeasurementErrors(e.position[rows], None if e.rotation is None else e.rotation[rows],
                             e.quantity)


def _errors_dict(e: MeasurementErrors) -> ErrorsDict:
    out: ErrorsDict = {"position": e.position.tolist()}
    if e.rotation is not None:
        out["rotation"] = e.rotation.tolist()
    return out


@dataclass(frozen=True, eq=False)
class DataErrors:
    """A measurement set with the errors of the final (and the starting) model on it.

    Attributes
    ----------
    measurements : Measurements
    after : MeasurementErrors
        Of the calibrated (or validated) model.
    before : MeasurementErrors or None
        Of the starting model (the nominal, its base registered if it was); None
        for a validation.
    unregistered : MeasurementErrors or None
        Of the nominal model as given, when the start is its registration.
    """

    measurements: Measurements
    after: MeasurementErrors
    before: MeasurementErrors | None = None
    unregistered: MeasurementErrors | None = None

    @property
    def after_stats(self) -> ErrorStats:
        return ErrorStats.of(self.after)

    @property
    def before_stats(self) -> ErrorStats | None:
        return None if self.before is None else ErrorStats.of(self.before)

    @property
    def unregistered_stats(self) -> ErrorStats | None:
        return None if self.unregistered is None else ErrorStats.of(self.unregistered)

    def as_dict(self, marker_names: tuple[str, ...],
                models: tuple[RobotModel | None, RobotModel] | None = None) -> DataBlockDict:
        """The data block of the summary; with ``models`` (those of ``before``, None for
        a validation, and ``after``) also the measured points and error vectors, for image
        points the pixel keys too (:func:`~poecal.calibration.fit.spatial.data_vectors`)."""
        meas = self.measurements
        d: DataBlockDict = {
            "source": None if meas.source is None else printable(meas.source),
            "kind": meas.kind, "rows": meas.rows.tolist(),
            "q": meas.q.tolist(),
            "marker": ([marker_names[i] if i >= 0 else "" for i in meas.marker]
                       if meas.kind == "position" else None),
        }
        if meas.station is not None:
            d["station"] = [meas.station_names[i] for i in meas.station]
        if self.before is None:
            d["errors"] = _errors_dict(self.after)
        else:
            d["before"] = _errors_dict(self.before)
            d["after"] = _errors_dict(self.after)
        if models is not None:
            block, per_set = data_vectors(meas, models, self.before, self.after)
            d.update(block)  # type: ignore[typeddict-item]
            for k, keys in per_set.items():
                d[k].update(keys)  # type: ignore[literal-required]
        return d


def validation_as_dict(model: RobotModel, data: DataErrors,
                       registration: RegistrationDict | None = None) -> ValidationDict:
    """The JSON summary of ``poecal validate --json`` (without the run header);
    ``registration`` (:func:`registration_dict`) with ``--register``."""
    d: ValidationDict = {"kind": data.measurements.kind, "model_name": model.name,
                         "poses": len(data.measurements), "errors": data.after_stats.as_dict(),
                         "data": {"calibration": data.as_dict(model.marker_names,
                                                              (None, model))}}
    if registration is not None:
        d["registration"] = registration
    if data.measurements.kind == "pixel":
        d["camera"] = camera_dict(model.camera, False)  # type: ignore[arg-type]
    return d


def registration_dict(given: RobotModel, registered: RobotModel,
                      meas: Measurements) -> RegistrationDict:
    """How :func:`~poecal.calibration.fit.calibrate.refit_base` moved ``given`` onto ``meas``:
    the base frame's shift and turn, the stations refitted, the errors before."""
    ref = reference_station(meas)
    names = [] if meas.station is None else [
        meas.station_names[i] for i in np.unique(meas.station)
        if meas.station_names[i] != ref]
    change = frame_change(given.base, registered.base)
    return {"base_shift_m": change["position_change_m"],
            "base_rotation_rad": change["rotation_change_rad"], "stations": names,
            "before": ErrorStats.of(measurement_errors(register_stations(given, meas),
                                                       meas)).as_dict()}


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
    data : DataErrors
        The calibration measurements with the errors of ``nominal`` (before) and
        of ``model`` (after).
    holdout : DataErrors or None
        The held-out measurements (never fitted), if given, with the same errors.
    identifiability : Identifiability
        At the solution.
    blocks : tuple of Block
        The parameter blocks at the solution (the covariance refers to them).
    covariance : ndarray, shape (p, p)
        ``(J^T J)^+`` of the sigma-scaled problem (a priori sigmas).
    variance_factor : float
        ``chi^2 / (rows - rank)``: about 1 when the sigmas are right; outside
        :data:`VARIANCE_FACTOR_RANGE` it is one of the :attr:`warnings`.
    change : ndarray, shape (p,)
        Total parameter change from ``start`` (sum of the steps).
    history : tuple of Iteration
    converged : bool
    message : str
    outliers : ndarray of int
        Indices of measurements whose scaled residual exceeds ``outlier_threshold``
        a posteriori sigmas (``outlier_threshold * outlier_scale`` a priori ones).
    scaled_errors : ndarray
        RMS scaled residual per row of each measurement, in a priori sigmas.
    measurement_weights : ndarray
        Final robust-loss weights (all 1 for the linear loss).
    outlier_scale : float
        The a posteriori sigma unit (1 = the a priori sigmas):
        :func:`~poecal.calibration.fit.calibrate.outlier_scale`.
    settings : FitSettings
        How the fit was made; :attr:`sigmas` (the a priori sigmas) and :attr:`options`
        (the JSON summary's record) come from them.
    variance_components : dict
        The variance factor of the position rows and of the rotation rows alone
        (``"position"``, ``"rotation"``; None for position data).
    """

    model: RobotModel
    nominal: RobotModel
    start: RobotModel
    registered: bool
    data: DataErrors
    holdout: DataErrors | None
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
    outlier_scale: float = 1.0
    settings: FitSettings = FitSettings()
    variance_components: dict = field(default_factory=dict)

    @property
    def sigmas(self) -> Sigmas:
        """The a priori sigmas of the fit."""
        return self.settings.sigmas

    @property
    def options(self) -> dict:
        """The settings as the JSON summary records them (:meth:`FitSettings.as_dict`)."""
        return self.settings.as_dict(self.model.n_joints)

    @property
    def before(self) -> ErrorStats:
        """Errors of ``nominal`` on the calibration data."""
        return ErrorStats.of(self.data.before)  # type: ignore[arg-type]

    @property
    def after(self) -> ErrorStats:
        """Errors of the calibrated ``model`` on the calibration data."""
        return self.data.after_stats

    @property
    def iterations(self) -> int:
        return max(len(self.history) - 1, 0)

    @property
    def variance_factor_ok(self) -> bool:
        """The variance factor is within :data:`VARIANCE_FACTOR_RANGE`."""
        lo, hi = VARIANCE_FACTOR_RANGE
        return bool(lo <= self.variance_factor <= hi)

    @property
    def warnings(self) -> list[str]:
        """What the user of this fit must know, in words
        (:func:`~poecal.calibration.fit.advice.fit_warnings`)."""
        return fit_warnings(self)

    @functools.cached_property
    def kept_fixed(self) -> list[KeptFixedDict]:
        """The frames and markers the fit left where they started, and why
        (:func:`~poecal.calibration.identifiability.undetermined.kept_fixed`)."""
        ident = self.identifiability
        return kept_fixed(self.model, self.data.measurements, self.blocks,
                          ~np.asarray(ident.unidentifiable, bool), sigmas=self.sigmas,
                          weights=self.measurement_weights,
                          parameter_set=self.settings.parameter_set,
                          registered=self.registered, rtol=self.settings.rtol)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(lab for b in self.blocks for lab in b.labels)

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

    def parameter_table(self) -> list[ParameterRowDict]:
        """One row per parameter: label, unit, start and calibrated value, change,
        standard error, identifiable."""
        units = [u for b in self.blocks for u in b.units]
        start = np.concatenate([b.values(self.start) for b in self.blocks])
        return [
            {"parameter": lab, "unit": u, "nominal": float(v0), "calibrated": float(v0 + c),
             "change": float(c), "std_error": float(s), "identifiable": not bool(bad)}
            for lab, u, v0, c, s, bad in zip(self.labels, units, start, self.change,
                                             self.standard_errors,
                                             self.identifiability.unidentifiable)
        ]

    def station_table(self) -> list[StationDict]:
        """Every station with readings: its pose, standard errors and own errors
        (empty for data without a station column)."""
        meas = self.data.measurements
        if meas.station is None:
            return []
        std = station_errors(self.blocks, self.standard_errors)
        ref = reference_station(meas)
        out: list[StationDict] = []
        for i, name in enumerate(meas.station_names):
            rows = np.flatnonzero(meas.station == i)
            if not rows.size:
                continue
            pose = self.model.station_pose(name)
            rot, pos = std.get(name, (None, None))
            out.append({"name": name, "reference": name == ref, "readings": int(rows.size),
                        "pose": np.asarray(pose).tolist(), "position": pose[:3, 3].tolist(),
                        "position_std": None if pos is None else pos.tolist(),
                        "rotation_std": None if rot is None else rot.tolist(),
                        "before": ErrorStats.of(_rows(self.data.before, rows)).as_dict(),
                        "after": ErrorStats.of(_rows(self.data.after, rows)).as_dict()})
        return out

    def as_dict(self) -> CalibrationDict:
        """The JSON summary of ``poecal calibrate --json`` (without the run header)."""
        ident = self.identifiability
        meas = self.data.measurements
        names = self.nominal.marker_names
        sets = {"calibration": self.data}
        if self.holdout is not None:
            sets["holdout"] = self.holdout
        d: CalibrationDict = {
            "kind": meas.kind,
            "model_name": self.nominal.name,
            "poses": len(meas),
            "parameters": ident.n_parameters,
            "identifiable": ident.rank,
            "expected_identifiable": ident.expected_rank,
            "iterations": self.iterations,
            "converged": self.converged,
            "message": self.message,
            "registered": self.registered,
            "before": self.before.as_dict(),
            "before_unregistered": _stats_dict(self.data.unregistered_stats),
            "after": self.after.as_dict(),
            "variance_factor": self.variance_factor,
            "variance_factor_position": self.variance_components.get("position"),
            "variance_factor_rotation": self.variance_components.get("rotation"),
            "variance_factor_ok": self.variance_factor_ok,
            "outlier_scale": self.outlier_scale,
            "warnings": self.warnings,
            "kept_fixed": self.kept_fixed,
            "identifiability": ident.as_dict(),
            "outliers": [{"index": int(i), "row": int(meas.rows[i]),
                          "scaled_error": float(self.scaled_errors[i]),
                          "normalized_error": float(self.scaled_errors[i] / self.outlier_scale)}
                         for i in self.outliers],
            "parameter_table": self.parameter_table(),
            "history": [{"iteration": h.iteration, "cost": h.cost, "step": h.step_norm,
                         "damping": h.damping} for h in self.history],
            "options": self.options,
            "data": {k: v.as_dict(names, (self.start, self.model)) for k, v in sets.items()},
            "predicted_accuracy": {
                k: accuracy_summary(self.predicted_accuracy(np.unique(v.measurements.q, axis=0)))
                for k, v in sets.items()},
            "geometry": geometry(self.nominal, self.model, self.start),
            "stations": self.station_table(),
        }
        if self.holdout is not None:
            d["holdout"] = {"poses": len(self.holdout.measurements),
                            "before": self.holdout.before_stats.as_dict(),  # type: ignore[union-attr]
                            "before_unregistered": _stats_dict(self.holdout.unregistered_stats),
                            "after": self.holdout.after_stats.as_dict()}
        if meas.kind == "pixel":
            d["camera"] = camera_dict(self.model.camera, self.settings.intrinsics,  # type: ignore
                                      self.nominal.camera)
        return d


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

    def as_dict(self) -> CrossValidationDict:
        return {"k": self.k, "before": self.before.as_dict(), "after": self.after.as_dict(),
                "folds": [f.as_dict() for f in self.fold_after]}
