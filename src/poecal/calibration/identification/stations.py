"""Several instrument stations in one calibration: their poses as parameters.

A tracker moved to ``S`` places measures in ``S`` frames
(:mod:`poecal.kinematics.stations`).  The *reference* station -- that of the
first reading -- keeps its pose (identity when
new: its frame becomes the measurement frame, and the model's ``base`` is
registered to it); every other station gets 6 parameters, registered in closed
form first (:func:`register_stations`, Kabsch/Horn on the model's predictions)
and then refined with the robot in one fit (:class:`Stations`).

Parameters of station ``s`` with pose ``(R, t)``: a rotation ``w`` about its own
axes and a shift ``v`` of its origin in the measurement frame, ``R <- R exp(w)``,
``t <- t + v`` -- so their standard errors read directly as "the station's
orientation is known to x mrad, its position to y mm".  The robot base in the
station frame is ``B_s = inverse(X_s) base``; to first order the step moves it
by the station-frame twist ``(-w, -R^T v)``, the block's Jacobian columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.parameters import Block
from poecal.calibration.identification.registration import (
    corresponding_points,
    kabsch,
    register_base,
)
from poecal.calibration.measurements import Measurements
from poecal.errors import DataError, IdentifiabilityError
from poecal.kinematics.data import ChainState
from poecal.kinematics.model import RobotModel
from poecal.lie import se3, so3

__all__ = ["Stations", "reference_station", "estimated_stations", "register_stations",
           "register_setup", "station_errors"]

_AXES = "xyz"


def reference_station(meas: Measurements) -> str | None:
    """The station whose pose is held: the first row's (so a subset written to a file
    and read back keeps it)."""
    if meas.station is None or not len(meas):
        return None
    return meas.station_names[int(meas.station[0])]


def estimated_stations(meas: Measurements) -> tuple[str, ...]:
    """The stations with readings other than the reference, in ``station_names`` order."""
    if meas.station is None:
        return ()
    used = set(np.unique(meas.station).tolist())
    ref = reference_station(meas)
    return tuple(n for i, n in enumerate(meas.station_names) if i in used and n != ref)


@dataclass(frozen=True, eq=False)
class Stations(Block):
    """Poses of the non-reference instrument stations, 6 each (see the module docstring)."""

    hold_priority = 4.0
    names: tuple[str, ...] = ()

    @classmethod
    def build(cls, model: RobotModel, names: tuple[str, ...]) -> Stations:
        labels, units = [], []
        for n in names:
            labels += [f"station {n}: rotation about {a} (station axes)" for a in _AXES]
            labels += [f"station {n}: position {a} (measurement frame)" for a in _AXES]
            units += ["rad"] * 3 + ["m"] * 3
        return cls("stations", tuple(labels), tuple(units), tuple(names))

    def twist_columns(self, st: ChainState) -> np.ndarray:
        out = np.zeros((6, self.size, st.n_configurations))
        if st.station is None:  # a prediction in the measurement frame
            return out
        for k, name in enumerate(self.names):
            if name not in st.station_names:
                continue
            rows = st.station == st.station_names.index(name)
            R = st.model.station_pose(name)[:3, :3]
            out[:3, 6 * k : 6 * k + 3, rows] = -np.eye(3)[:, :, None]
            out[3:, 6 * k + 3 : 6 * k + 6, rows] = -R.T[:, :, None]
        return out

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        poses = {}
        for k, name in enumerate(self.names):
            X = np.array(model.station_pose(name))
            X[:3, :3] = X[:3, :3] @ so3.exp(delta[6 * k : 6 * k + 3])
            X[:3, 3] += delta[6 * k + 3 : 6 * k + 6]
            poses[name] = X
        return model.with_station_poses(poses)


def _station_rows(meas: Measurements, name: str) -> Measurements:
    return meas.subset(np.flatnonzero(meas.station == meas.station_names.index(name)))


def _register_one(model: RobotModel, meas: Measurements, name: str, arm_m: float) -> np.ndarray:
    """Pose of station ``name`` that best maps the model's predictions onto its readings."""
    part = _station_rows(meas, name)
    need = "1 pose" if meas.kind == "pose" else "3 points that are not on one line"
    if meas.kind == "position" and len(part) < 3:
        raise DataError(f"station {name!r} has {len(part)} reading(s); a station needs at least "
                        f"{need} to be located", source=meas.source,
                        where=f"line {part.rows[0]}" if len(part) else None)
    x, y = corresponding_points(model, part, arm_m, frame="world")
    try:
        K = kabsch(x, y)  # y ~ K x: the measurement frame seen from the station
    except IdentifiabilityError:
        raise DataError(f"station {name!r}: its {len(part)} readings lie on one line; a "
                        f"station needs at least {need} to be located", source=meas.source,
                        where=f"line {part.rows[0]}") from None
    return se3.inverse(K)


def register_stations(model: RobotModel, meas: Measurements, *, only_missing: bool = True,
                      arm_m: float = 0.1) -> RobotModel:
    """``model`` with a pose for every station of ``meas``, in closed form.

    A new reference station gets the identity (its frame is the measurement
    frame); every other station is registered by Kabsch/Horn of the model's
    predictions onto its readings -- only those the model has no pose for with
    ``only_missing``, all of them otherwise.
    """
    ref = reference_station(meas)
    if ref is None:
        return model
    poses = {} if model.station_pose(ref) is not None else {ref: np.eye(4)}
    model = model.with_station_poses(poses) if poses else model
    for name in estimated_stations(meas):
        if only_missing and model.station_pose(name) is not None:
            continue
        model = model.with_station_poses({name: _register_one(model, meas, name, arm_m)})
    return model


def register_setup(model: RobotModel, meas: Measurements, *, arm_m: float = 0.1) -> RobotModel:
    """The closed-form registration of the whole setup: the base on the reference
    station's readings, then every other station onto the registered robot.  Data that
    are not points or poses (image points) are registered as the poses they give
    (:meth:`~poecal.data.kinds.base.MeasurementKind.as_poses`)."""
    poses = meas.measurement_kind.as_poses(model, meas)
    if poses is not None:
        q, T, rows = poses
        meas = Measurements.from_poses(q, T, source=meas.source, rows=rows)
    model = register_stations(model, meas, arm_m=arm_m)
    ref = reference_station(meas)
    rows = meas if ref is None else _station_rows(meas, ref)
    model = register_base(model, rows, arm_m=arm_m)
    return register_stations(model, meas, only_missing=False, arm_m=arm_m)


def station_errors(blocks: tuple[Block, ...], std_errors: np.ndarray
                   ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``(rotation_std, position_std)`` of each estimated station, from the standard
    errors of the concatenated ``blocks`` (rad about the station axes; m)."""
    out = {}
    col = 0
    for b in blocks:
        if isinstance(b, Stations):
            for k, n in enumerate(b.names):
                s = std_errors[col + 6 * k : col + 6 * k + 6]
                out[n] = (s[:3], s[3:])
        col += b.size
    return out
