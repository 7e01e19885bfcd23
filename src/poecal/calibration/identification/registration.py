"""Closed-form registration of the model's base frame to the measurement frame.

Before calibrating against data taken in an instrument's frame (a laser tracker
metres away and rotated), the nominal model is moved rigidly onto the data:
Kabsch/Horn on corresponding points, by SVD.  Poses contribute their origin and
three points along their axes, so orientation counts too.
"""

from __future__ import annotations

import numpy as np

from poecal.calibration.identification.residuals import marker_points
from poecal.calibration.measurements import Measurements
from poecal.errors import IdentifiabilityError
from poecal.kinematics.data import station_poses
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = ["kabsch", "register_base", "register_base_errors", "corresponding_points"]


def kabsch(x: np.ndarray, y: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """Rigid transform ``T`` minimizing ``sum w |T x - y|^2`` (Kabsch/Horn), ``(4, 4)``.

    Parameters
    ----------
    x, y : ndarray, shape (k, 3)
        Corresponding points, ``k >= 3`` not collinear.
    """
    w = np.ones(len(x)) if w is None else np.asarray(w, float)
    w = w / w.sum()
    cx = w @ x
    cy = w @ y
    H = (x - cx).T @ ((y - cy) * w[:, None])
    U, s, Vt = np.linalg.svd(H)
    if s[1] < 1e-12 * max(s[0], 1e-300):
        raise IdentifiabilityError(
            "cannot register the model to the data: the measured points are collinear"
        )
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return se3.from_rotation_translation(R, cy - R @ cx)


def corresponding_points(model: RobotModel, meas: Measurements, arm_m: float = 0.1, *,
                         frame: str = "base") -> tuple[np.ndarray, np.ndarray]:
    """Predicted points (robot ``frame``: "base" or "world") and the measured ones, ``(k, 3)``.

    A position reading is one point; a pose is its origin and three points
    ``arm_m`` metres along its axes, so orientation counts too.  Measured points
    stay in the frame of their own station.
    """
    T = forward_kinematics(model, meas.q, frame=frame)
    if meas.kind == "pose":
        return _axis_points(T, arm_m), _axis_points(meas.poses, arm_m)
    pts = marker_points(model, meas.marker)
    x = np.einsum("nij,jn->ni", T[:, :3, :3], pts) + T[:, :3, 3]
    return x, np.array(meas.positions)


def _axis_points(T: np.ndarray, arm_m: float) -> np.ndarray:
    """Origin and the three points ``arm_m`` along the axes of each pose ``(N, 4, 4)``,
    ``(4 N, 3)``: ``t``, then ``t + arm_m R[:, k]``."""
    t = T[:, :3, 3]
    out = np.empty((len(T), 4, 3))
    out[:, 0] = t
    np.multiply(T[:, :3, :3].transpose(0, 2, 1), arm_m, out=out[:, 1:])
    out[:, 1:] += t[:, None]
    return out.reshape(-1, 3)


def register_base(model: RobotModel, meas: Measurements, *, arm_m: float = 0.1) -> RobotModel:
    """The model with ``base`` set to the rigid fit of its predictions onto ``meas``.

    ``arm_m`` is the distance of the axis points used for pose data (metres).
    Readings from instrument stations are first moved into the measurement
    frame with the model's station poses (every station must have one).
    """
    return _fit_base(model, meas, *corresponding_points(model, meas, arm_m))


def register_base_errors(model: RobotModel, meas: Measurements, *, arm_m: float = 0.1
                         ) -> tuple[RobotModel, np.ndarray, np.ndarray]:
    """:func:`register_base` and the position error of each reading ``(m,)`` (m) of the
    registered model and of ``model``, from the points the fit used: no other
    evaluation of the chain.  Equal to those of
    :func:`~poecal.calibration.identification.residuals.measurement_errors` to round-off.  Readings
    from one station only (``meas.station`` None)."""
    if meas.station is not None:
        raise ValueError("register_base_errors: readings from one station only")
    x, y = corresponding_points(model, meas, arm_m)
    registered = _fit_base(model, meas, x, y)
    per = 4 if meas.kind == "pose" else 1  # a pose's origin is its first point
    x, y = np.ascontiguousarray(x[::per].T), np.ascontiguousarray(y[::per].T)  # (3, m)

    def position(B: np.ndarray) -> np.ndarray:
        d = B[:3, :3] @ x
        d += B[:3, 3, None]
        d -= y
        d *= d
        return np.sqrt(d[0] + d[1] + d[2])

    return registered, position(registered.base), position(model.base)


def _fit_base(model: RobotModel, meas: Measurements, x: np.ndarray, y: np.ndarray
              ) -> RobotModel:
    if meas.station is not None:
        per = 4 if meas.kind == "pose" else 1
        pose = station_poses(model, meas.station, meas.station_names)[
            np.repeat(meas.station, per)]
        y = np.einsum("kij,kj->ki", pose[:, :3, :3], y) + pose[:, :3, 3]
    try:
        return model.replace(base=kabsch(x, y))
    except IdentifiabilityError as e:
        raise IdentifiabilityError(
            f"{e.message} (all {len(meas)} readings{_station_words(meas)}); the base "
            "frame needs points that are not on one line: measure more varied "
            "configurations, or do not register the base first (--no-register)",
            source=meas.source, where=_line_range(meas)) from None


def _station_words(meas: Measurements) -> str:
    if meas.station is None:
        return ""
    names = sorted({meas.station_names[i] for i in np.unique(meas.station)})
    return f" of station{'s' if len(names) > 1 else ''} {', '.join(map(repr, names))}"


def _line_range(meas: Measurements) -> str | None:
    """``"lines 2-41"``: the rows of ``meas`` in their file (None without a file)."""
    if not len(meas) or meas.source is None:
        return None
    lo, hi = int(np.min(meas.rows)), int(np.max(meas.rows))
    return f"line {lo}" if lo == hi else f"lines {lo}-{hi}"
