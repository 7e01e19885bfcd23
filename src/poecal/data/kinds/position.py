"""Marker position measurements: a measured point per reading, three residual rows.

Rows per measurement: ``(x_model - x_meas) / sigma_pos`` with ``x_model = R p + t``,
``p`` the row's marker in the tool frame (the tool origin for marker ``-1``).  A world
twist ``(w, v)`` of the tool moves the point by ``w x x + v``.  In a file: ``x, y, z``
with an optional ``marker`` column (a tracker export's point name) and optional
``sigma_position``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from poecal.data.kinds.base import (
    POINT,
    CsvColumn,
    MeasurementFields,
    MeasurementKind,
    RowMap,
    as_numbers,
    check_magnitude,
    point_pose_maps,
    point_twist_rows,
)
from poecal.errors import DataError

if TYPE_CHECKING:
    from poecal.kinematics.data import ChainState
    from poecal.kinematics.model import RobotModel

__all__ = ["POSITION", "PositionKind", "MARKER_NAMES", "marker_points"]

#: The names of the marker column (normalized: lower case, ``_``): a tracker export's
#: point name.
MARKER_NAMES = ("marker", "marker_name", "point", "point_name", "pointname", "name", "target",
                "target_name", "smr")

_COLUMNS = (
    *(CsvColumn(p, "length", True, f"coordinate {p!r}") for p in POINT),
    CsvColumn("marker", None, False, "marker (point name)", aliases=MARKER_NAMES,
              misplaced="a marker column goes with position data (x, y, z), not with poses"),
    CsvColumn("sigma_position", "length", False, "sigma_position"),
)


def marker_points(model: RobotModel, marker: np.ndarray) -> np.ndarray:
    """Tool-frame point of each row's marker index, batch-last ``(3, N)`` (origin for ``-1``)."""
    pts = np.zeros((3, len(marker)))
    if model.markers:
        mp = model.marker_positions
        has = marker >= 0
        pts[:, has] = mp[marker[has]].T
    return pts


@dataclass(frozen=True)
class PositionKind(MeasurementKind):
    """Measured marker positions (:attr:`Measurements.positions`, :attr:`Measurements.marker`)."""

    def check_fields(self, meas: MeasurementFields, m: int) -> None:
        if meas.positions is None or np.shape(meas.positions) != (m, 3):
            raise DataError("position data need positions of shape (m, 3)",
                            source=meas.source)
        positions = as_numbers(meas.positions, "positions")
        check_magnitude(meas, positions, "position", "xyz")
        object.__setattr__(meas, "positions", positions)
        marker = np.full(m, -1) if meas.marker is None else as_numbers(meas.marker, "marker")
        if np.any(marker != np.round(marker)):
            raise TypeError("Measurements.marker: expected integer indices into "
                            "model.markers (-1: the tool-frame origin)")
        marker = marker.astype(int)
        if marker.shape != (m,):
            raise DataError(f"marker must be one index per row, shape ({m},), got shape "
                            f"{marker.shape}", source=meas.source)
        below = np.flatnonzero(marker < -1)
        if below.size:
            raise DataError(f"marker index {marker[below[0]]} is not an index into the "
                            "model's markers (-1: the tool-frame origin)",
                            source=meas.source, where=meas.where(int(below[0])))
        object.__setattr__(meas, "marker", marker)

    def check_model(self, meas: MeasurementFields, model: RobotModel) -> None:
        if not len(meas):
            return
        beyond = np.flatnonzero(meas.marker >= len(model.markers))
        if beyond.size:
            i = int(beyond[0])
            raise DataError(f"marker index {meas.marker[i]} is beyond the "
                            f"{len(model.markers)} markers of the model {model.name!r} "
                            f"(indices 0 to {len(model.markers) - 1}; -1: the tool-frame "
                            f"origin; {beyond.size} of the {len(meas)} rows)",
                            source=meas.source, where=meas.where(i))

    def residual(self, st: ChainState, meas: MeasurementFields, sp: np.ndarray, sr: np.ndarray,
                 out: np.ndarray) -> RowMap:
        T = st.T
        pts = marker_points(st.model, meas.marker)
        x = np.einsum("ikn,kn->in", T[:, :3], pts) + T[:, 3]
        np.divide(x - meas.positions.T, sp, out=out)
        return RowMap(self, x, None, 1.0 / sp, 1.0 / sr)

    def twist_rows(self, rows: RowMap, tw: np.ndarray) -> np.ndarray:
        return point_twist_rows(rows, tw)

    def pose_maps(self, rows: RowMap, P: np.ndarray, out: np.ndarray, tmp: np.ndarray,
                  u: np.ndarray, fresh: bool) -> None:
        point_pose_maps(rows, P, out, tmp, u)

    def place_point_columns(self, out: np.ndarray, direct: np.ndarray) -> None:
        out[...] = direct.transpose(1, 0, 2)

    def error_sizes(self, e: np.ndarray, sp: np.ndarray, sr: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray | None]:
        return np.linalg.norm(e, axis=1) * sp, None


#: The position kind (a file without quaternion columns).
POSITION = PositionKind("position", rows=3, csv_columns=_COLUMNS)
