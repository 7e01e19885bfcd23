"""Measurement sets: joint readings with measured tool poses or marker positions.

All values SI (metres, radians) and in the instrument's (world) frame; the
model's ``base`` maps the robot base frame into that frame.  Readers for files
live in :mod:`poecal.io.measurements_csv`, the calibration that uses them in
:mod:`poecal.calibration`; this module sits below both, so the file formats need
nothing of the calibration.

Checks
------
A :class:`Measurements` refuses, with a :class:`~poecal.errors.DataError` naming the
row (``line <k>`` of its ``source`` file, else ``row <i>``, the index into the
arrays) and the column: NaN or infinite values, and joint readings, positions or
pose entries beyond :data:`~poecal.kinematics.values.MAX_COORDINATE` (1e6: a thousand
kilometres, or a
million radians, is no robot's and no instrument's, even in the wrong unit, while
sums of squares of such numbers stay far from floating-point overflow); sigmas
outside ``[MIN_SIGMA, MAX_COORDINATE]``; marker indices below -1.
:func:`require_measurements` checks an argument's type (a :class:`TypeError` that
says what was expected and how to get it) and that the data fit the model (joint
count, marker indices: a DataError naming the row).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from poecal.data.kinds import KINDS, MeasurementKind, kind_of
from poecal.data.kinds.base import as_numbers, check_magnitude
from poecal.errors import DataError
from poecal.geometry.target import Target
from poecal.kinematics.checks import file_hint, require_type
from poecal.kinematics.model import RobotModel
from poecal.kinematics.values import MAX_COORDINATE

__all__ = ["Measurements", "Kind", "MIN_SIGMA", "require_measurements"]

Kind = Literal["pose", "position", "pixel"]

#: The smallest sigma (m or rad): 1e-9, a nanometre (a nanoradian), finer than any
#: instrument that measures a robot; one picometre row among micrometre rows would
#: outweigh all the others and make the rank test see too few parameters.
MIN_SIGMA = 1e-9


@dataclass(frozen=True, eq=False)
class Measurements:
    """A set of ``m`` measurements (immutable: every array is a read-only copy).

    Attributes
    ----------
    q : ndarray, shape (m, n)
        Joint readings (rad; m for prismatic joints).
    kind : {"pose", "position", "pixel"}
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
    pixels : ndarray, shape (m, 2), or None
        Image points ``(u, v)`` (px, OpenCV's convention: ``(0, 0)`` the centre of the
        top-left pixel; ``kind == "pixel"``, :mod:`poecal.data.kinds.pixel`).
    target_points : ndarray, shape (m, 3), or None
        The target point each pixel row saw, in the target frame (m).
    point_ids : ndarray of str, shape (m,), or None
        The target point's id of each pixel row (a corner index, a point's name).
    view : ndarray of str, shape (m,), or None
        The image (view) of each pixel row; given as None, one view per distinct
        joint reading (``"view 1"``, ... in order of first appearance).
    setup : {"eye-in-hand", "eye-to-hand"} or None
        Where the camera of pixel data is (:data:`~poecal.data.kinds.pixel.SETUPS`).
    sigma_pixel : ndarray, shape (m,), or None
        Per-row pixel standard deviation (px), pixel data only.
    target : Target or None
        The target pixel data saw (:class:`~poecal.geometry.target.Target`), when known:
        a board's front is checked to face the camera in every view.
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
        row's (:func:`poecal.calibration.identification.stations.reference_station`).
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
    pixels: np.ndarray | None = None
    target_points: np.ndarray | None = None
    point_ids: np.ndarray | None = None
    view: np.ndarray | None = None
    setup: str | None = None
    sigma_pixel: np.ndarray | None = None
    target: Target | None = None

    def __post_init__(self) -> None:
        q = as_numbers(self.q, "q")
        if q.ndim != 2:
            raise DataError(f"joint readings must be an (m, n) table, got shape {q.shape}",
                            source=self.source)
        m = q.shape[0]
        rows = np.arange(2, m + 2) if self.rows is None else np.array(self.rows, dtype=int)
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "q", q)
        self._check_magnitude(q, "joint reading", "joint")
        kind_of(self.kind, self.source).check_fields(self, m)
        for name in ("sigma_position", "sigma_rotation", "sigma_pixel"):
            val = getattr(self, name)
            if val is not None:
                val = np.broadcast_to(as_numbers(val, name), (m,)).copy()
                ok = (val >= MIN_SIGMA) & (val <= MAX_COORDINATE)
                if not np.all(ok):
                    bad = int(np.flatnonzero(~ok)[0])
                    raise DataError(f"{name} must be positive, from {MIN_SIGMA:g} to "
                                    f"{MAX_COORDINATE:g}, got {val[bad]:g}", source=self.source,
                                    where=self.where(bad))
                object.__setattr__(self, name, val)
        self._check_stations(m)
        # Immutable like the model: the arrays are this object's own copies, read-only.
        for name in ("q", "poses", "positions", "marker", "sigma_position", "sigma_rotation",
                     "rows", "station", "pixels", "target_points", "point_ids", "view",
                     "sigma_pixel"):
            val = getattr(self, name)
            if val is not None:
                val.setflags(write=False)

    def where(self, i: int) -> str:
        """Where row ``i`` (an index into the arrays) is: ``line <k>`` of the ``source``
        file, else ``row <i>``."""
        return f"line {self.rows[i]}" if self.source is not None else f"row {i}"

    def _check_magnitude(self, a: np.ndarray, what: str, column: str) -> None:
        """Refuse NaN, infinity and magnitudes beyond
        :data:`~poecal.kinematics.values.MAX_COORDINATE` in ``a`` (m, k)."""
        check_magnitude(self, a, what, column)

    def check_model(self, model: RobotModel) -> None:
        """Refuse (DataError) data that do not fit ``model``: a joint count other than
        ``model.n_joints``, a marker index beyond ``model.markers``."""
        n = self.q.shape[1]
        if n != model.n_joints:
            raise DataError(f"the data have {n} joint values per row, the model "
                            f"{model.name!r} has {model.n_joints} joints", source=self.source)
        self.measurement_kind.check_model(self, model)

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
    def measurement_kind(self) -> MeasurementKind:
        """What :attr:`kind` names (:mod:`poecal.data.kinds`): its residual rows, its
        Jacobian map, its file columns."""
        return KINDS[self.kind]

    @property
    def n_residuals(self) -> int:
        """Scalar equations the set contributes: 6 per pose, 3 per position."""
        return len(self) * self.measurement_kind.rows

    def subset(self, index: ArrayLike | slice) -> Measurements:
        """The measurements at ``index`` (integer or boolean array, or a slice).

        Rows of checked measurements need no new checks: the subset is made without
        them, and a slice gives read-only views (no copy), which is how the solvers
        walk a large data set chunk by chunk.
        """
        idx = index if isinstance(index, slice) else np.asarray(index)
        if not isinstance(idx, slice) and idx.ndim != 1:
            raise DataError(f"a subset takes a 1-d index array or a slice, got shape {idx.shape}",
                            source=self.source)
        sub = object.__new__(Measurements)
        for f in fields(self):
            val = getattr(self, f.name)
            if isinstance(val, np.ndarray):
                val = val[idx]
                val.setflags(write=False)
            object.__setattr__(sub, f.name, val)
        return sub

    @classmethod
    def from_poses(cls, q: ArrayLike, poses: ArrayLike, **kw) -> Measurements:
        return cls(q=q, kind="pose", poses=poses, **kw)

    @classmethod
    def from_positions(cls, q: ArrayLike, positions: ArrayLike, marker: ArrayLike | None = None,
                       **kw) -> Measurements:
        return cls(q=q, kind="position", positions=positions, marker=marker, **kw)

    @classmethod
    def from_image_points(cls, q: ArrayLike, pixels: ArrayLike, target_points: ArrayLike,
                          point_ids: ArrayLike, view: ArrayLike | None = None, *,
                          setup: str = "eye-in-hand", **kw) -> Measurements:
        """Image points: joint readings ``q`` (m, n) of each row's image, ``pixels``
        (m, 2) px, the ``target_points`` (m, 3) m they saw (target frame), their
        ``point_ids`` and ``view`` labels (None: one view per joint reading)."""
        return cls(q=q, kind="pixel", pixels=pixels, target_points=target_points,
                   point_ids=point_ids, view=view, setup=setup, **kw)


def require_measurements(obj: object, arg: str = "meas",
                         model: RobotModel | None = None) -> Measurements:
    """``obj`` if it is :class:`Measurements` (fitting ``model``, if given:
    :meth:`Measurements.check_model`), else a TypeError saying how to get them (for a
    file name: the ``load_measurements`` call that reads it)."""
    hint = (file_hint(obj, "read it with poecal.load_measurements({}, model)") or
            "read a file with poecal.load_measurements(path, model) or build them with "
            "poecal.Measurements.from_poses(q, poses) or .from_positions(q, positions, marker)")
    require_type(obj, Measurements, arg, "Measurements", hint)
    if model is not None:
        obj.check_model(model)  # type: ignore[union-attr]
    return obj  # type: ignore[return-value]
