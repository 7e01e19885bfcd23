"""What every measurement kind is: its residual rows, their Jacobian map, its CSV columns.

A kind (:mod:`poecal.data.kinds.pose`, :mod:`poecal.data.kinds.position`) is one
module holding everything that depends on what a measurement measured:

* the rows it adds to the residual (:attr:`MeasurementKind.rows` per measurement) and
  the model's prediction behind them (:meth:`MeasurementKind.residual`, which also
  gives the :class:`RowMap` of the Jacobian);
* the linear map from a world twist of the tool to those rows
  (:meth:`MeasurementKind.twist_rows`, :meth:`MeasurementKind.pose_maps`), where the
  columns of a marker's own coordinates go (:meth:`MeasurementKind.place_point_columns`),
  and the error sizes of its rows (:meth:`MeasurementKind.error_sizes`);
* its columns of a measurement file (:attr:`MeasurementKind.csv_columns`, read by
  :mod:`poecal.io.csv_columns`);
* the field checks of :class:`~poecal.data.measurements.Measurements` of this kind.

The solver (:mod:`poecal.calibration.identification.residuals`,
:mod:`poecal.calibration.identification.rows`) asks
the kind object and never compares a kind's name, so a new kind is a new module here
and an entry in the registry (:mod:`poecal.data.kinds`).  All arrays are batch-last
(:mod:`poecal.kinematics.batch`): components first, measurements last.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics.values import first_bad_value
from poecal.lie.vectors import cross

if TYPE_CHECKING:
    from poecal.kinematics.data import ChainState
    from poecal.kinematics.model import RobotModel

__all__ = ["MeasurementKind", "RowMap", "CsvColumn", "MeasurementFields", "POINT", "as_numbers",
           "check_magnitude", "point_twist_rows", "point_pose_maps"]

class MeasurementFields(Protocol):
    """What a kind reads of :class:`poecal.data.measurements.Measurements` (which imports
    the kinds, so they name it by this protocol)."""

    q: np.ndarray
    poses: np.ndarray | None
    positions: np.ndarray | None
    marker: np.ndarray | None
    pixels: np.ndarray | None
    target_points: np.ndarray | None
    point_ids: np.ndarray | None
    view: np.ndarray | None
    setup: str | None
    source: str | None

    def __len__(self) -> int: ...

    def where(self, i: int) -> str: ...


#: The columns of a measured point (tool origin or marker), every kind's: metres or mm.
POINT = ("x", "y", "z")


@dataclass(frozen=True)
class CsvColumn:
    """One column of a measurement file that a kind reads.

    ``name`` as the reader compares it (lower case, ``_``); ``aliases`` other names of
    the same quantity; ``quantity`` the class of its unit (``"length"``: m or mm,
    ``"angle"``: rad or deg; None: no unit); ``required`` whether a file of this kind
    must have it; ``meaning`` how a message names it; ``misplaced`` the message when a
    file of another kind has it.
    """

    name: str
    quantity: Literal["length", "angle"] | None
    required: bool
    meaning: str
    aliases: tuple[str, ...] = ()
    misplaced: str = ""


@dataclass(frozen=True, eq=False)
class RowMap:
    """Maps world tool twists to the scaled residual rows of one evaluation.

    ``x`` ``(3, N)``: the model's point (tool origin or marker) in the world frame;
    ``rot`` ``(3, N)``: the rotation error (pose data; None otherwise); ``inv_sp``,
    ``inv_sr``: ``1 / sigma`` of the position and rotation rows.
    """

    kind: MeasurementKind
    x: np.ndarray
    rot: np.ndarray | None
    inv_sp: np.ndarray
    inv_sr: np.ndarray

    @property
    def rows(self) -> int:
        """Residual rows per measurement."""
        return self.kind.rows

    def map(self, tw: np.ndarray) -> np.ndarray:
        """Rows ``(k, g, N)`` of twist columns ``(6, g, N)``."""
        return self.kind.twist_rows(self, tw)


@dataclass(frozen=True)
class MeasurementKind:
    """What one kind of measurement is (the interface; see the module docstring).

    ``name`` is the value of :attr:`Measurements.kind`; ``rows`` its residual rows per
    measurement; ``csv_columns`` its columns of a measurement file, ``csv_selects`` the names whose
    presence makes a file one of this kind (none: the kind of a file without them).
    """

    name: str
    rows: int
    csv_columns: tuple[CsvColumn, ...]
    csv_selects: tuple[str, ...] = ()
    #: The Measurements fields of the per-row sigmas of the point rows and the rotation
    #: rows, and the Sigmas attributes of their defaults (residuals.row_sigmas).
    sigma_fields: tuple[str, str] = ("sigma_position", "sigma_rotation")
    sigma_defaults: tuple[str, str] = ("position_m", "rotation_rad")
    #: What the error sizes measure: "length" (m) or "pixel" (px).
    error_quantity: str = "length"
    #: The kind whose generic rank these data share ("pose" or "position"; "" for the
    #: kind itself): image points determine what full poses do, one per view.
    rank_like: str = ""

    @property
    def rank_kind(self) -> str:
        """The kind the generic rank is computed for (:attr:`rank_like`, else this one)."""
        return self.rank_like or self.name

    # -- Measurements ---------------------------------------------------------------
    def check_fields(self, meas: MeasurementFields, m: int) -> None:
        """Check and set (read-only copies) the fields of ``m`` measurements of this kind."""
        raise NotImplementedError

    def check_model(self, meas: MeasurementFields, model: RobotModel) -> None:
        """Refuse (DataError) rows that do not fit ``model`` beyond the joint count."""

    # -- residual and Jacobian --------------------------------------------------------
    def residual(self, st: ChainState, meas: MeasurementFields, sp: np.ndarray, sr: np.ndarray,
                 out: np.ndarray) -> RowMap:
        """Write the scaled residual rows ``(k, N)`` into ``out``; the row map at ``st``."""
        raise NotImplementedError

    def twist_rows(self, rows: RowMap, tw: np.ndarray) -> np.ndarray:
        """Rows ``(k, g, N)`` of world twist columns ``tw`` ``(6, g, N)``."""
        raise NotImplementedError

    def pose_maps(self, rows: RowMap, P: np.ndarray, out: np.ndarray, tmp: np.ndarray,
                  u: np.ndarray, fresh: bool) -> None:
        """``(L Ad_P)^T`` of poses ``P`` ``(K, 3, 4, N)`` into ``out`` ``(K, 6, k, N)``
        (:func:`poecal.calibration.identification.rows.row_maps`); ``tmp``, ``u`` ``(K, 3, N)``
        scratch,
        ``fresh``: ``out`` is new (rows the maps never write must be zeroed)."""
        raise NotImplementedError

    def place_point_columns(self, out: np.ndarray, direct: np.ndarray) -> None:
        """Write columns ``direct`` ``(3, g, N)`` of the measured point's position rows
        (a marker's own coordinates) into ``out`` ``(g, k, N)``, zero in the other rows."""
        raise NotImplementedError

    def error_sizes(self, e: np.ndarray, sp: np.ndarray, sr: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray | None]:
        """``(position, rotation or None)`` error sizes of residual rows ``e`` ``(N, k)``
        scaled by ``sp``, ``sr`` (scaled back: m, rad)."""
        raise NotImplementedError

    def as_poses(self, model: RobotModel, meas: MeasurementFields
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The data as measured tool poses in the world frame, for a closed-form
        registration of the base: ``(q (k, n), poses (k, 4, 4), rows (k,))``, one per
        configuration; None when the data are points or poses already (the registration
        reads them as they are).  Image points: each view's pose by PnP."""
        return None

    def start(self, model: RobotModel, meas: MeasurementFields) -> RobotModel | None:
        """Where a fit on these data starts when the model's frames cannot be registered
        from the data in closed form by the generic registration (image points: the
        camera and target frames from per-view PnP and a hand-eye solution); None: the
        generic registration applies."""
        return None


def as_numbers(a: ArrayLike, name: str) -> np.ndarray:
    """``a`` as a float array (a copy), or a TypeError naming the field ``name``."""
    try:
        return np.array(a, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"Measurements.{name}: expected an array of numbers, got "
                        f"{type(a).__name__}") from None


def check_magnitude(meas: MeasurementFields, a: np.ndarray, what: str, column: str) -> None:
    """Refuse NaN, infinity and magnitudes beyond
    :data:`~poecal.kinematics.values.MAX_COORDINATE` in ``a`` (m, k) of ``meas``."""
    bad = first_bad_value(a)
    if bad is None:
        return
    i, j, problem = bad
    label = column[j] if column in ("xyz", "uv") else f"{column} {j + 1}"
    raise DataError(f"{what} ({label}) is {problem}", source=meas.source, where=meas.where(i))


def point_twist_rows(rows: RowMap, tw: np.ndarray) -> np.ndarray:
    """Position rows ``(3, g, N)`` of world twists ``(w, v)`` ``(6, g, N)``: the twist
    moves the point ``x`` by ``w x x + v``, over ``sigma_pos``."""
    w, v = tw[:3], tw[3:]
    return (v + cross(w, rows.x[:, None])) * rows.inv_sp


def point_pose_maps(rows: RowMap, P: np.ndarray, pos: np.ndarray, tmp: np.ndarray,
                    u: np.ndarray) -> None:
    """Position rows of ``(L Ad_P)^T`` into ``pos`` ``(K, 6, 3, N)``: with ``u = p - x``,
    ``[u] R w + R v`` over ``sigma_pos`` for a twist ``(w, v)`` in the frame of ``P``."""
    R = P[:, :, :3]
    np.subtract(P[:, :, 3], rows.x, out=u)
    u *= rows.inv_sp
    # ([u] R)[i, j] = (u x R[:, j])_i; temporaries in ``tmp`` (see ``scratch``)
    for i, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
        o = np.multiply(u[:, a, None], R[:, b], out=pos[:, :3, i])
        o -= np.multiply(u[:, b, None], R[:, a], out=tmp)
    np.multiply(R.transpose(0, 2, 1, 3), rows.inv_sp, out=pos[:, 3:])
