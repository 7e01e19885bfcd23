"""The assessment stage of a calibration: what the solution says about itself.

After :func:`~poecal.calibration.identification.solvers.solve`,
:func:`~poecal.calibration.fit.calibrate.calibrate`
judges its output here: the fit statistics (variance factor and its position and
rotation components, the a posteriori sigma unit, the outliers,
:func:`fit_statistics`), the identifiability at the solution with the hints that
explain a deficit (:func:`assess_identifiability`), and the check that the fit is
plausible for the robot's size (:func:`check_fit`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from poecal.calibration.identifiability.analysis import (
    Identifiability,
    data_hints,
    identifiability_from_svd,
    term_hints,
)
from poecal.calibration.identification.residuals import MeasurementErrors
from poecal.calibration.identification.solvers import SolveOutput
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.identification.svd import svd_from_gram
from poecal.calibration.measurements import Measurements
from poecal.calibration.simulate import random_configurations
from poecal.errors import DataError, IdentifiabilityError
from poecal.kinematics.fk import marker_positions
from poecal.kinematics.model import RobotModel
from poecal.numbers import short_quantity

__all__ = ["MAX_FIT_ERROR", "FitStatistics", "fit_statistics", "outlier_scale", "reach_m",
           "check_fit", "assess_identifiability"]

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


@dataclass(frozen=True, eq=False)
class FitStatistics:
    """The residual statistics of a solution.

    ``variance_factor`` is ``r'r / (m - n_free)`` of the sigma-scaled residuals
    (about 1 when the sigmas are right); ``components`` the same of the position
    rows and of the rotation rows alone (None for position data); ``scaled`` the RMS
    scaled residual per row of each measurement; ``scale`` the a posteriori sigma
    unit (:func:`outlier_scale`); ``outliers`` the measurements beyond
    ``threshold * scale``.
    """

    variance_factor: float
    components: dict
    scaled: np.ndarray
    scale: float
    outliers: np.ndarray


def fit_statistics(out: SolveOutput, threshold: float) -> FitStatistics:
    """:class:`FitStatistics` of the solver output ``out``, outliers beyond ``threshold``."""
    r = out.r
    n_free = int(out.free.sum())
    dof = max(r.size - n_free, 1)
    k = out.rows_per_measurement
    per_row = r.reshape(-1, k) ** 2
    scaled = np.sqrt(np.sum(per_row, axis=1) / k)
    scale = outlier_scale(scaled, k, n_free, threshold)
    # Position rows (the last 3 of a measurement) and rotation rows apart.
    rr = per_row * (r.size / dof)
    components = {"position": float(np.mean(rr[:, -3:])),
                  "rotation": float(np.mean(rr[:, :3])) if k == 6 else None}
    return FitStatistics(float(r @ r) / dof, components, scaled, scale,
                         np.flatnonzero(scaled > threshold * scale))


def reach_m(model: RobotModel) -> float:
    """The robot's reach (m): the farthest tool point or marker from the base origin over
    256 configurations within the joint limits (a fixed seed: repeatable)."""
    q = random_configurations(model, 256, np.random.default_rng(0))
    pts = None if not model.markers else model.marker_positions
    x = marker_positions(model, q, pts if pts is not None else np.zeros((1, 3)))
    return float(np.linalg.norm(x, axis=-1).max())


def check_fit(model: RobotModel, meas: Measurements, after: MeasurementErrors) -> None:
    """Refuse ``after`` (the fit's errors) if beyond :data:`MAX_FIT_ERROR` of ``model``'s reach."""
    # The median, so that a few gross outliers (a robust loss's business) do not trip it.
    median = float(np.median(after.position))
    rms = float(np.sqrt(np.mean(after.position ** 2)))
    if after.quantity == "pixel":
        _check_pixel_fit(model, meas, median, rms)
        return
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


def _check_pixel_fit(model: RobotModel, meas: Measurements, median: float, rms: float) -> None:
    """Image points: refuse a fit whose median reprojection error is beyond
    :data:`MAX_FIT_ERROR` of the image's diagonal (from the principal point without a
    size), where a converged fit is sub-pixel."""
    cam = model.camera
    w, h = (cam.width, cam.height) if cam.width else (2 * cam.cx, 2 * cam.cy)
    diagonal = float(np.hypot(w, h))
    if median <= MAX_FIT_ERROR * diagonal:
        return
    raise DataError(
        f"the calibrated model still misses the image points by {rms:.3g} px RMS (median "
        f"{median:.3g} px), more than {MAX_FIT_ERROR:.0%} of the image's diagonal "
        f"({diagonal:.0f} px): check the --setup (eye-in-hand or eye-to-hand), the target "
        "(its size and square, the point ids), the camera file and the joint order",
        source=meas.source)


def assess_identifiability(out: SolveOutput, start: RobotModel, meas: Measurements,
                           spec: ParameterSpec, expected: int, rtol: float, *,
                           fit_checked: bool, after: MeasurementErrors) -> Identifiability:
    """The identifiability at the solution ``out`` (started from ``start``), with the
    hints that explain a deficit; with ``fit_checked``, :func:`check_fit` of ``after``
    unless the data are deficient (they have a reason of their own to fit badly)."""
    svd = svd_from_gram(out.gram, rtol)
    if svd.rank == 0:
        raise IdentifiabilityError("no parameter is identifiable from these data",
                                   source=meas.source)
    ident = identifiability_from_svd(svd, out.blocks, meas, expected)
    ident = dataclasses.replace(ident, unidentifiable=~out.free)
    if fit_checked and not ident.data_deficient:
        check_fit(start, meas, after)
    hints = data_hints(out.model, meas) if svd.rank < expected else ()
    return dataclasses.replace(ident, hints=hints + term_hints(
        start, meas, spec, ident.unidentifiable_labels))
