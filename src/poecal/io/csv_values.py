"""The values of a CSV table's columns: joints, positions, rotations, sigmas, markers,
stations, in SI, each checked.

Every column is read from the bulk block of the table (:meth:`Table.load`) when it is
there and every value is finite, and cell by cell otherwise (the reference, which
finds and names the problem), so the two give the same arrays and the same errors.
Warnings (:class:`~poecal.io.UnitsWarning`, :class:`JointLimitWarning`) start with
the file's name and name the line.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from poecal.data.measurements import Measurements
from poecal.errors import DataError
from poecal.io._warnings import UnitsWarning
from poecal.io.csv_columns import Columns, split_unit, to_si
from poecal.io.csv_table import Table, cell_float
from poecal.kinematics.model import RobotModel
from poecal.kinematics.values import MAX_COORDINATE
from poecal.lie import so3

__all__ = ["QUAT_TOL", "JointLimitWarning", "joint_matrix", "positions", "rotations",
           "sigma_column", "marker_index", "station_labels", "column_numbers", "column_text"]

QUAT_TOL = 1e-3
_RAD_WARN = 1.5 * 2 * math.pi
_M_WARN = 20.0
#: Joint readings this far (rad or m) beyond a limit count as outside it.
LIMIT_TOL = 1e-9


class JointLimitWarning(UserWarning):
    """Joint readings outside the model's joint limits (the data are read as they are)."""


def _block(t: Table, columns: list[int]) -> np.ndarray | None:
    """The columns of the bulk block when each value is finite, else None (read them
    cell by cell, which names the bad cell)."""
    if t.block is None:
        return None
    v = t.block[:, columns]
    return v if np.isfinite(v).all() else None


def _cells(t: Table, columns: list[int]) -> np.ndarray:
    return np.array([[cell_float(t, r, c) for c in columns] for r in range(len(t))])


def column_numbers(t: Table, c: int) -> np.ndarray:
    """The values of column ``c``, each a finite number (else a DataError naming it)."""
    v = _block(t, [c])
    return (_cells(t, [c]) if v is None else v)[:, 0]


def column_text(t: Table, c: int) -> list[str]:
    """The stripped cells of column ``c`` (a text column: its labels when read in bulk)."""
    coded = _labels(t, c)
    if coded is None:
        return [cells[c] for cells in t.rows]
    codes, labels = coded
    return [labels[k] for k in codes.tolist()]


def joint_matrix(t: Table, model: RobotModel, cols: Columns, *,
                 limits: bool = False) -> np.ndarray:
    """The joint readings of every row in SI, shape ``(m, n)``; warns on degrees in
    radians and, with ``limits``, on readings outside the model's joint limits."""
    q = _block(t, cols.joints)
    q = _cells(t, cols.joints) if q is None else q
    flagged = []
    for k, (c, unit) in enumerate(zip(cols.joints, cols.joint_unit)):
        if model.joints[k].type != "prismatic" and unit is None:
            big = np.flatnonzero(np.abs(q[:, k]) > _RAD_WARN)
            if big.size:
                flagged.append((int(big[0]), t.header[c], q[big[0], k]))
        q[:, k] = to_si(q[:, k], unit)
    _check_magnitude(t, cols, q)
    if flagged:
        line = t.lines[min(f[0] for f in flagged)]
        what = ", ".join(f"column {h!r} has {v:g} rad" for _, h, v in flagged)
        fix = ", ".join(f"{split_unit(h)[0]}_deg" for _, h, _ in flagged)
        warnings.warn(UnitsWarning(
            f"{t.source}: line {line}: {what}, which looks like degrees (more than "
            f"{_RAD_WARN:.3g}); rename the column(s) {fix}"), stacklevel=4)
    elif limits:
        _warn_limits(t, model, cols, q)
    return q


def _check_magnitude(t: Table, cols: Columns, q: np.ndarray) -> None:
    """Refuse (DataError naming the file, line and column) a joint reading beyond
    :data:`~poecal.kinematics.values.MAX_COORDINATE` (rad or m), the rule of
    :class:`~poecal.data.measurements.Measurements`."""
    bad = ~(np.abs(q) <= MAX_COORDINATE)
    if not bad.any():
        return
    r, k = (int(x[0]) for x in np.nonzero(bad))
    raise DataError(f"column {t.header[cols.joints[k]]!r} is {q[r, k]:g} (SI: rad or m), beyond "
                    f"±{MAX_COORDINATE:g}", source=t.source, where=f"line {t.lines[r]}")


def _warn_limits(t: Table, model: RobotModel, cols: Columns, q: np.ndarray) -> None:
    """Warn (:class:`JointLimitWarning`) with the count of rows outside the model's
    joint limits and the worst reading (the largest excess for its joint's range)."""
    count, worst = np.zeros(len(q), dtype=bool), (0.0, 0, -1)
    for k, joint in enumerate(model.joints):  # a column at a time: no (m, n) temporaries
        if joint.limits is None:
            continue
        lo, hi = joint.limits
        excess = np.maximum(lo - q[:, k], q[:, k] - hi)
        out = excess > LIMIT_TOL
        if out.any():
            count |= out
            r = int(np.argmax(excess))
            rel = excess[r] / max(hi - lo, LIMIT_TOL)
            if rel > worst[0]:
                worst = (rel, r, k)
    if worst[2] < 0:
        return
    _, r, k = worst
    joint, col, unit = model.joints[k], t.header[cols.joints[k]], cols.joint_unit[k]
    lo, hi = joint.limits
    shown = unit or ("m" if joint.type == "prismatic" else "rad")
    scale = {"deg": 180.0 / math.pi, "mm": 1000.0}.get(unit, 1.0)
    side, limit = ("upper", hi) if q[r, k] > hi else ("lower", lo)
    name = f"joint {joint.name!r}" + (f" (column {col!r})" if col != joint.name else "")
    warnings.warn(JointLimitWarning(
        f"{t.source}: {int(np.count_nonzero(count))} of {len(q)} rows have joint values "
        f"outside the model's limits; worst: line {t.lines[r]}, {name} = "
        f"{q[r, k] * scale:.3g} {shown}, {abs(q[r, k] - limit) * scale:.3g} {shown} beyond "
        f"its {side} limit {limit * scale:.3g} {shown}"), stacklevel=4)


def positions(t: Table, cols: Columns) -> np.ndarray:
    """The ``x, y, z`` of every row in metres, shape ``(m, 3)``; warns on millimetres."""
    pos = _block(t, cols.pos)
    pos = to_si(_cells(t, cols.pos) if pos is None else pos, cols.pos_unit)
    if cols.pos_unit is None and np.any(np.abs(pos) > _M_WARN):
        r = int(np.flatnonzero(np.any(np.abs(pos) > _M_WARN, axis=1))[0])
        warnings.warn(UnitsWarning(
            f"{t.source}: line {t.lines[r]}: positions up to {np.abs(pos).max():g} m look like "
            "millimetres; rename the columns x_mm, y_mm, z_mm"), stacklevel=3)
    return pos


def rotations(t: Table, cols: Columns) -> np.ndarray:
    """The ``qx, qy, qz, qw`` of every row as rotation matrices, ``(m, 3, 3)``.

    A quaternion whose norm is off by more than :data:`QUAT_TOL` is an error; within it
    is normalized.
    """
    quats = _block(t, cols.quat)
    # a norm near the tolerance is checked row by row, as the cell-by-cell reading does
    if quats is None or np.any(np.abs(np.linalg.norm(quats, axis=1) - 1.0) >
                               QUAT_TOL * (1 - 1e-6)):
        quats = _quaternions(t, cols)
    return so3.from_quaternion_xyzw(quats)  # normalizes


def _quaternions(t: Table, cols: Columns) -> np.ndarray:
    m = len(t)
    quats = np.zeros((m, 4))
    for r in range(m):
        cells = [t.rows[r][c] for c in cols.quat]
        if all(s == "" for s in cells):
            raise DataError("rows of mixed kinds: this row has no quaternion but the file holds "
                            "poses (qx, qy, qz, qw); put position-only rows in a separate file",
                            source=t.source, where=f"line {t.lines[r]}")
        quats[r] = [cell_float(t, r, c) for c in cols.quat]
        nq = float(np.linalg.norm(quats[r]))
        if abs(nq - 1.0) > QUAT_TOL:
            raise DataError(f"quaternion (qx, qy, qz, qw) has norm {nq:.6g}, expected 1 within "
                            f"{QUAT_TOL:g}", source=t.source, where=f"line {t.lines[r]}")
    return quats


def sigma_column(t: Table, c: int | None, unit: str | None) -> np.ndarray | None:
    """The standard deviations of column ``c`` in SI, each checked positive (None: no column)."""
    if c is None:
        return None
    s = _block(t, [c])
    s = to_si((_cells(t, [c]) if s is None else s)[:, 0], unit)
    bad = np.flatnonzero(s <= 0)
    if bad.size:
        raise DataError(f"{t.header[c]} must be positive, got {t.rows[bad[0]][c]}",
                        source=t.source, where=f"line {t.lines[bad[0]]}")
    return s


def _labels(t: Table, c: int) -> tuple[np.ndarray, list[str]] | None:
    """``(code per row, stripped label per code)`` of text column ``c`` from the bulk
    block, or None."""
    if t.block is None or c not in t.labels:
        return None
    return t.block[:, c].astype(np.intp), [s.strip() for s in t.labels[c]]


def marker_index(t: Table, c: int | None, model: RobotModel) -> np.ndarray:
    """Index into ``model.markers`` of the marker cell of every row (-1: empty or no column)."""
    marker = np.full(len(t), -1)
    if c is None:
        return marker
    mnames = list(model.marker_names)
    coded = _labels(t, c)
    if coded is not None:
        codes, labels = coded
        lut = np.array([-1 if s == "" else mnames.index(s) if s in mnames else -2
                        for s in labels], dtype=marker.dtype)
        if not np.any(lut == -2):
            return lut[codes]
    for r in range(len(t)):
        s = t.rows[r][c]
        if s == "":
            continue
        if s not in mnames:
            hint = ("; a URDF's markers are the links named with --marker-links A,B,C "
                    "(Python: marker_links=)" if model.urdf is not None else "")
            raise DataError(f"marker {s!r} is not in the model (it has "
                            f"{', '.join(mnames) or 'no markers'}){hint}", source=t.source,
                            where=f"line {t.lines[r]}")
        marker[r] = mnames.index(s)
    return marker


def station_labels(t: Table, c: int | None) -> tuple[np.ndarray | None, tuple[str, ...]]:
    """``(station, station_names)`` of the station column ``c`` (``(None, ())`` without one)."""
    if c is None:
        return None, ()
    coded = _labels(t, c)
    if coded is not None and "" not in coded[1]:
        codes, labels = coded
        used, first = np.unique(codes, return_index=True)
        names: dict[str, int] = {}
        lut = np.zeros(len(labels), dtype=int)
        for k in used[np.argsort(first)]:  # in order of first appearance
            lut[k] = names.setdefault(labels[k], len(names))
        return lut[codes], tuple(names)
    for r, cells in enumerate(t.rows):
        if cells[c] == "":
            raise DataError(f"empty cell in column {t.header[c]!r}: every row needs the label "
                            "of the station it was measured from", source=t.source,
                            where=f"line {t.lines[r]}")
    return Measurements.station_index([cells[c] for cells in t.rows])
