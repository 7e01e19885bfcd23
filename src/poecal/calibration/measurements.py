"""Measurement sets: joint readings with measured tool poses or marker positions.

All values SI (metres, radians) and in the instrument's (world) frame; the
model's ``base`` maps the robot base frame into that frame.  Readers for files
live in :mod:`poecal.io.measurements_csv`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError

__all__ = ["Measurements"]

Kind = Literal["pose", "position"]


@dataclass(frozen=True, eq=False)
class Measurements:
    """A set of ``m`` measurements (immutable: every array is a read-only copy).

    Attributes
    ----------
    q : ndarray, shape (m, n)
        Joint readings (rad; m for prismatic joints).
    kind : {"pose", "position"}
    poses : ndarray, shape (m, 4, 4), or None
        Measured tool poses (``kind == "pose"``).
    positions : ndarray, shape (m, 3), or None
        Measured marker positions (``kind == "position"``).
    marker : ndarray of int, shape (m,), or None
        Index into ``model.markers`` of the marker each row measured
        (``kind == "position"``; ``-1`` means the tool-frame origin).
    sigma_position : ndarray, shape (m,), or None
        Per-row position standard deviation (m); ``None`` uses the solver default.
    sigma_rotation : ndarray, shape (m,), or None
        Per-row rotation standard deviation (rad), pose data only.
    source : str or None
        File the data came from, for messages.
    rows : ndarray of int, shape (m,)
        1-based line numbers in ``source`` (header = line 1), for messages.
    station : ndarray of int, shape (m,), or None
        Index into ``station_names`` of the instrument station (tracker
        placement) each row was measured from; None: one station, the frame
        the model's ``base`` refers to.  Each row's pose or position is in its
        own station's frame.
    station_names : tuple of str
        Station labels (from a file: in order of first appearance).  The
        reference station, whose frame is the measurement frame, is the first
        row's (:func:`poecal.calibration.stations.reference_station`).
    """

    q: np.ndarray
    kind: Kind
    poses: np.ndarray | None = None
    positions: np.ndarray | None = None
    marker: np.ndarray | None = None
    sigma_position: np.ndarray | None = None
    sigma_rotation: np.ndarray | None = None
    source: str | None = None
    rows: np.ndarray = field(default=None)  # type: ignore[assignment]
    station: np.ndarray | None = None
    station_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=float)
        if q.ndim != 2:
            raise DataError(f"joint readings must be an (m, n) table, got shape {q.shape}",
                            source=self.source)
        m = q.shape[0]
        rows = np.arange(2, m + 2) if self.rows is None else np.array(self.rows, dtype=int)
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "q", q)
        if self.kind == "pose":
            if self.poses is None or np.shape(self.poses) != (m, 4, 4):
                raise DataError("pose data need poses of shape (m, 4, 4)", source=self.source)
            object.__setattr__(self, "poses", np.array(self.poses, dtype=float))
        elif self.kind == "position":
            if self.positions is None or np.shape(self.positions) != (m, 3):
                raise DataError("position data need positions of shape (m, 3)",
                                source=self.source)
            object.__setattr__(self, "positions", np.array(self.positions, dtype=float))
            marker = np.full(m, -1) if self.marker is None else np.array(self.marker, int)
            object.__setattr__(self, "marker", marker)
        else:
            raise DataError(f"unknown measurement kind {self.kind!r}", source=self.source)
        for name in ("sigma_position", "sigma_rotation"):
            val = getattr(self, name)
            if val is not None:
                val = np.broadcast_to(np.asarray(val, dtype=float), (m,)).copy()
                if np.any(~np.isfinite(val)) or np.any(val <= 0):
                    bad = int(np.flatnonzero(~(np.isfinite(val) & (val > 0)))[0])
                    raise DataError(f"{name} must be positive", source=self.source,
                                    where=f"row {rows[bad]}")
                object.__setattr__(self, name, val)
        self._check_stations(m)
        # Immutable like the model: the arrays are this object's own copies, read-only.
        for name in ("q", "poses", "positions", "marker", "sigma_position", "sigma_rotation",
                     "rows", "station"):
            val = getattr(self, name)
            if val is not None:
                val.setflags(write=False)

    def _check_stations(self, m: int) -> None:
        names = self.station_names
        if not isinstance(names, (tuple, list)) or not all(isinstance(n, str) for n in names):
            raise DataError(f"station_names must be a tuple of labels, got {names!r}",
                            source=self.source)
        object.__setattr__(self, "station_names", tuple(names))
        if self.station is None:
            if names:
                raise DataError("station_names given without a station index per row",
                                source=self.source)
            return
        st = np.asarray(self.station)
        if st.shape != (m,) or (m and not np.issubdtype(st.dtype, np.integer)):
            raise DataError(f"station must be one integer index per row, shape ({m},), got "
                            f"{st.dtype} of shape {st.shape} (labels: use "
                            "Measurements.station_index)", source=self.source)
        st = st.astype(int)
        bad = np.flatnonzero((st < 0) | (st >= len(names)))
        if bad.size:
            raise DataError(f"station index {st[bad[0]]} is not one of the {len(names)} "
                            "station_names", source=self.source,
                            where=f"row {self.rows[bad[0]]}")
        if len(set(names)) != len(names):
            raise DataError(f"station names repeat: {list(names)}", source=self.source)
        object.__setattr__(self, "station", st)

    @classmethod
    def station_index(cls, labels: ArrayLike) -> tuple[np.ndarray, tuple[str, ...]]:
        """``(station, station_names)`` of per-row labels, names in order of first appearance."""
        labels = [str(x) for x in np.asarray(labels, dtype=object).reshape(-1)]
        names: dict[str, int] = {}
        idx = np.array([names.setdefault(x, len(names)) for x in labels], dtype=int)
        return idx, tuple(names)

    @property
    def n_stations(self) -> int:
        """Number of instrument stations (1 without a station column)."""
        return max(len(self.station_names), 1)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def n_residuals(self) -> int:
        """Scalar equations the set contributes: 6 per pose, 3 per position."""
        return len(self) * (6 if self.kind == "pose" else 3)

    def subset(self, index: ArrayLike) -> Measurements:
        """The measurements at ``index`` (integer or boolean array)."""
        idx = np.asarray(index)

        def pick(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[idx]

        return Measurements(q=self.q[idx], kind=self.kind, poses=pick(self.poses),
                            positions=pick(self.positions), marker=pick(self.marker),
                            sigma_position=pick(self.sigma_position),
                            sigma_rotation=pick(self.sigma_rotation), source=self.source,
                            rows=self.rows[idx], station=pick(self.station),
                            station_names=self.station_names)

    @classmethod
    def from_poses(cls, q: ArrayLike, poses: ArrayLike, **kw) -> Measurements:
        return cls(q=np.asarray(q, float), kind="pose", poses=np.asarray(poses, float), **kw)

    @classmethod
    def from_positions(cls, q: ArrayLike, positions: ArrayLike, marker: ArrayLike | None = None,
                       **kw) -> Measurements:
        return cls(q=np.asarray(q, float), kind="position",
                   positions=np.asarray(positions, float),
                   marker=None if marker is None else np.asarray(marker, int), **kw)
