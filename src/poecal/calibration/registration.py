"""Closed-form registration of the model's base frame to the measurement frame.

Before calibrating against data taken in an instrument's frame (a laser tracker
metres away and rotated), the nominal model is moved rigidly onto the data:
Kabsch/Horn on corresponding points, by SVD.  Poses contribute their origin and
three points along their axes, so orientation counts too.
"""

from __future__ import annotations

import numpy as np

from poecal.calibration.measurements import Measurements
from poecal.calibration.residuals import marker_points
from poecal.errors import IdentifiabilityError
from poecal.kinematics.data import station_poses
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = ["kabsch", "register_base", "corresponding_points"]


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
        offs = np.vstack([np.zeros(3), arm_m * np.eye(3)])  # origin and three axis points
        x = np.einsum("nij,kj->nki", T[:, :3, :3], offs) + T[:, None, :3, 3]
        y = (np.einsum("nij,kj->nki", meas.poses[:, :3, :3], offs)
             + meas.poses[:, None, :3, 3])
        return x.reshape(-1, 3), y.reshape(-1, 3)
    pts = marker_points(model, meas.marker)
    x = np.einsum("nij,jn->ni", T[:, :3, :3], pts) + T[:, :3, 3]
    return x, np.array(meas.positions)


def register_base(model: RobotModel, meas: Measurements, *, arm_m: float = 0.1) -> RobotModel:
    """The model with ``base`` set to the rigid fit of its predictions onto ``meas``.

    ``arm_m`` is the distance of the axis points used for pose data (metres).
    Readings from instrument stations are first moved into the measurement
    frame with the model's station poses (every station must have one).
    """
    x, y = corresponding_points(model, meas, arm_m)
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
