"""The errors a fit is judged by: before, after and held out, from one builder.

"Before" is the model the fit starts from: the nominal, its base registered when it
was (the raw figure of an instrument frame metres away says nothing); the errors of
the model as given are kept as ``unregistered`` when they differ.  A
:class:`Baseline` holds those of the calibration data and of the held-out data,
and makes every :class:`~poecal.calibration.fit.results.DataErrors` of a result from
them, so :func:`~poecal.calibration.fit.calibrate.calibrate` and
:func:`~poecal.calibration.selection.select_terms` (whose extensions start from the
geometric solution but report the geometric fit's "before") cannot disagree on it.
"""

from __future__ import annotations

from dataclasses import dataclass

from poecal.calibration.fit.results import CalibrationResult, DataErrors
from poecal.calibration.identification.residuals import MeasurementErrors, measurement_errors
from poecal.calibration.measurements import Measurements
from poecal.kinematics.model import RobotModel

__all__ = ["Baseline"]


@dataclass(frozen=True, eq=False)
class Baseline:
    """The starting model's errors on the calibration data and on the held-out data.

    ``unregistered`` and ``holdout_unregistered`` are those of the model as given,
    None when it was not registered (then they are ``before``'s) or cannot predict the
    data (image points of a model without its camera frames: targets behind the camera).
    """

    measurements: Measurements
    before: MeasurementErrors
    unregistered: MeasurementErrors | None = None
    holdout: Measurements | None = None
    holdout_before: MeasurementErrors | None = None
    holdout_unregistered: MeasurementErrors | None = None

    @classmethod
    def of(cls, meas: Measurements, before: MeasurementErrors,
           unregistered: MeasurementErrors | None, start: RobotModel,
           given: RobotModel | None, holdout: Measurements | None) -> Baseline:
        """``before`` (of ``start``) and ``unregistered`` (of ``given``, the model before
        its registration, None if not registered) on ``meas``; on ``holdout`` the errors
        of both models are evaluated here."""
        if holdout is None:
            return cls(meas, before, unregistered)
        return cls(meas, before, unregistered, holdout, measurement_errors(start, holdout),
                   None if given is None or unregistered is None
                   else measurement_errors(given, holdout))

    @classmethod
    def of_result(cls, result: CalibrationResult) -> Baseline:
        """The baseline ``result`` reports (its "before" figures)."""
        held = result.holdout
        data = result.data
        assert data.before is not None  # a calibration result always has its before
        return cls(data.measurements, data.before, data.unregistered,
                   None if held is None else held.measurements,
                   None if held is None else held.before,
                   None if held is None else held.unregistered)

    def data(self, after: MeasurementErrors) -> DataErrors:
        """The calibration data's errors, ``after`` those of the fitted model."""
        return DataErrors(self.measurements, after=after, before=self.before,
                          unregistered=self.unregistered)

    def held_out(self, model: RobotModel) -> DataErrors | None:
        """The held-out data's errors, after: of the fitted ``model`` (None without any)."""
        if self.holdout is None:
            return None
        return DataErrors(self.holdout, after=measurement_errors(model, self.holdout),
                          before=self.holdout_before, unregistered=self.holdout_unregistered)
