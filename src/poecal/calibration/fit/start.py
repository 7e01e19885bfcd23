"""Where a calibration starts: the registration stage of
:func:`~poecal.calibration.fit.calibrate.prepare`.

The model as given, or its base (and stations) registered to the data in closed form
(Kabsch/Horn), or the start a measurement kind makes itself (image points: the camera
and target frames from per-view PnP and a hand-eye solution); ``register="auto"`` takes
a start only when it at least halves the error of the model as given
(:data:`AUTO_GAIN`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.fit.results import ErrorStats
from poecal.calibration.identification.registration import register_base_errors
from poecal.calibration.identification.residuals import MeasurementErrors, measurement_errors
from poecal.calibration.identification.settings import FitSettings
from poecal.calibration.identification.stations import register_setup
from poecal.calibration.measurements import Measurements
from poecal.errors import DataError, IdentifiabilityError
from poecal.kinematics.model import RobotModel

__all__ = ["Registration", "AUTO_GAIN", "start_registration"]


@dataclass(frozen=True, eq=False)
class Registration:
    """Where a fit starts: ``model``, the registered model (None: the model as given), and
    the errors on the data of that start (``before``) and of the model as given
    (``raw``); both None when the fit's first evaluation gives them."""

    model: RobotModel | None
    before: MeasurementErrors | None = None
    raw: MeasurementErrors | None = None


#: ``register="auto"`` takes a start only when it leaves at most this share of the position
#: (or reprojection) RMS of the model as given.
AUTO_GAIN = 0.5


def _halves(errors: MeasurementErrors, raw: MeasurementErrors) -> bool:
    """Whether ``errors`` are at most :data:`AUTO_GAIN` of ``raw`` in RMS (the "auto" rule)."""
    return ErrorStats.of(errors).position_rms < AUTO_GAIN * ErrorStats.of(raw).position_rms


def _registration(model: RobotModel, meas: Measurements, register: bool | str
                  ) -> Registration:
    """Registration (the base, and every station but the reference, in closed form) if it
    is asked for or, for "auto", pays: at least halves the position RMS.  For "auto",
    data that cannot be registered (points on one line) are not."""
    raw = measurement_errors(model, meas)
    if not register:
        return Registration(None, raw, raw)
    try:
        registered = register_setup(model, meas)
    except IdentifiabilityError:
        if register != "auto":
            raise
        return Registration(None, raw, raw)
    errors = measurement_errors(registered, meas)
    if register == "auto" and not _halves(errors, raw):
        return Registration(None, raw, raw)
    return Registration(registered, errors, raw)


def _auto_registration(model: RobotModel, meas: Measurements) -> Registration | None:
    """``register="auto"`` for readings from one station, decided on the position errors
    of the registration's own points (:func:`register_base_errors`), so that neither
    model's errors need a chain evaluation of their own (the fit's first one gives
    them).  None when it cannot be decided so (points on one line, non-finite
    predictions): the caller takes :func:`_registration`'s path, which says why."""
    try:
        registered, reg, raw = register_base_errors(model, meas)
    except IdentifiabilityError:
        return None
    raw_rms, reg_rms = (float(np.sqrt(np.mean(e ** 2))) for e in (raw, reg))
    if not (np.isfinite(raw_rms) and np.isfinite(reg_rms)):
        return None
    return Registration(registered if reg_rms < AUTO_GAIN * raw_rms else None)


def _kind_start(model: RobotModel, meas: Measurements, register: bool | str
                ) -> Registration | None:
    """The start the measurement kind makes in closed form
    (:meth:`~poecal.data.kinds.base.MeasurementKind.start`: image points' camera and
    target frames), taken when asked or, for "auto", when the model as given predicts the
    data at least twice as badly (or cannot: a target behind its camera); None when the
    kind has none (the generic registration applies)."""
    start = meas.measurement_kind.start(model, meas) if register else None
    if start is None:
        return None
    errors = measurement_errors(start, meas)
    try:
        raw = measurement_errors(model, meas)
    except DataError:  # the model as given does not see the target (NaN errors)
        return Registration(start, errors, None)
    if register == "auto" and not _halves(errors, raw):
        return Registration(None, raw, raw)
    return Registration(start, errors, raw)


def start_registration(model: RobotModel, meas: Measurements, settings: FitSettings
                       ) -> Registration:
    """The registration stage: the kind's own start (:func:`_kind_start`) if it has one,
    :func:`_auto_registration` where it can decide (one station, exact joint readings),
    else :func:`_registration`."""
    own = _kind_start(model, meas, settings.register)
    if own is not None:
        return own
    if (settings.register == "auto" and meas.station is None
            and settings.sigmas.joint is None):
        quick = _auto_registration(model, meas)
        if quick is not None:
            return quick
    return _registration(model, meas, settings.register)
