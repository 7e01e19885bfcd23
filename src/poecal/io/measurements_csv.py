"""Measurement and joint CSV files.

Format
------
A header row, then one row per measurement, separated by commas (or by ``;``
or tabs, as spreadsheet exports use, when the header has no comma; decimal
points stay ``.``).  Lines starting with ``#`` are comments (they still count
for line numbers; the header is the first other line).

* Joint columns: the model's joint names (``shoulder_pan, ...``) or ``q1..qn``.
* Then either a tool pose ``x, y, z, qx, qy, qz, qw`` (quaternion x, y, z, w) or a
  position ``x, y, z`` with an optional ``marker`` column naming one of the
  model's markers (an empty cell = the tool-frame origin).  Several rows with the
  same joints and different markers are several points of one configuration.
* Optional ``sigma_position`` (m) and, for poses, ``sigma_rotation`` (rad)
  per-row standard deviations.

Column names ignore case (``Q1``, ``X_mm``, ``Marker``; joint names too, where
that is unambiguous).  Units are SI (m, rad) unless a column name ends in ``_mm`` or ``_deg``
(``q1_deg``, ``x_mm``, ``sigma_position_mm``, ``sigma_rotation_deg``); prismatic
joints take ``_mm``, revolute joints ``_deg``.  Poses and positions are in the
measurement (instrument) frame.

Checks
------
Each problem is a one-line :class:`poecal.errors.DataError`
``"<file>: line <k>: <problem>"``: missing or empty file, no header, duplicated or
unknown column, missing joint columns (wrong joint count), a row with the wrong
number of cells, an empty or non-numeric cell, NaN or infinity, a quaternion
whose norm is off by more than 1e-3 (within that it is normalized), a marker the
model does not have, rows of mixed kinds (a pose file with rows lacking the
quaternion).  A radians joint column with values beyond ``1.5 * 2 pi`` warns with
:class:`poecal.io.UnitsWarning` ("looks like degrees"), and a metres position
column beyond 20 m warns that it looks like millimetres.
"""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from poecal.calibration.measurements import Measurements
from poecal.errors import DataError
from poecal.io._warnings import UnitsWarning
from poecal.io.atomic import atomic_write_text
from poecal.io.csv_table import Table, cell_float, check_widths, read_table
from poecal.kinematics.fk import forward_kinematics, marker_positions
from poecal.kinematics.model import RobotModel
from poecal.lie import so3

__all__ = ["load_measurements", "dump_measurements", "load_joints", "dump_poses", "poses_csv"]

QUAT_TOL = 1e-3
_RAD_WARN = 1.5 * 2 * math.pi
_M_WARN = 20.0
_POS = ("x", "y", "z")
_QUAT = ("qx", "qy", "qz", "qw")


def _split_unit(name: str) -> tuple[str, str | None]:
    for suf in ("_mm", "_deg"):
        if name.endswith(suf) and len(name) > len(suf):
            return name[: -len(suf)], suf[1:]
    return name, None


@dataclass
class _Columns:
    joints: list[int]              # column index per model joint
    joint_unit: list[str | None]   # "mm", "deg" or None (SI)
    pos: list[int] | None
    pos_unit: str | None
    quat: list[int] | None
    marker: int | None
    sigma_p: int | None
    sigma_p_unit: str | None
    sigma_r: int | None
    sigma_r_unit: str | None


def _classify(t: Table, model: RobotModel, *, joints_only: bool) -> _Columns:
    n = model.n_joints
    where = f"line {t.header_line}"
    names = list(model.joint_names)
    qnames = [f"q{i + 1}" for i in range(n)]
    joints: dict[int, tuple[int, str | None]] = {}
    pos: dict[str, tuple[int, str | None]] = {}
    quat: dict[str, int] = {}
    marker = sigma_p = sigma_r = None
    sp_unit = sr_unit = None
    styles = set()

    def err(msg: str) -> DataError:
        return DataError(msg, source=t.source, where=where)

    # Joint names match exactly, or ignoring case when that is unambiguous; the
    # standard columns (q1, x, qx, marker, sigma_*, _mm, _deg) ignore case.
    lower = [name.lower() for name in names]
    by_lower = {nm: i for i, nm in enumerate(lower) if lower.count(nm) == 1}
    for c, h in enumerate(t.header):
        base, unit = _split_unit(h)
        if base not in names:
            base, unit = _split_unit(h.lower())
            if base in by_lower:
                base = names[by_lower[base]]
        key = h if h in names else h.lower()
        if base in names or base in qnames:
            k = names.index(base) if base in names else qnames.index(base)
            styles.add("names" if base in names else "q")
            jt = model.joints[k].type
            if unit == "mm" and jt != "prismatic":
                raise err(f"column {h!r}: joint {names[k]!r} is {jt}; use {base} (rad) or "
                          f"{base}_deg")
            if unit == "deg" and jt == "prismatic":
                raise err(f"column {h!r}: joint {names[k]!r} is prismatic; use {base} (m) or "
                          f"{base}_mm")
            if k in joints:
                raise err(f"column {h!r} and column {t.header[joints[k][0]]!r} are the same "
                          f"joint {names[k]!r}")
            joints[k] = (c, unit)
            continue
        if not joints_only:
            if base in _POS and unit in (None, "mm"):
                pos[base] = (c, unit)
                continue
            if key in _QUAT:
                quat[key] = c
                continue
            if key == "marker":
                marker = c
                continue
            if base == "sigma_position" and unit in (None, "mm"):
                sigma_p, sp_unit = c, unit
                continue
            if base == "sigma_rotation" and unit in (None, "deg"):
                sigma_r, sr_unit = c, unit
                continue
        m = _qnumber(base)
        if m is not None and m > n:
            raise err(f"unknown column {h!r}: the model {model.name!r} has {n} joints "
                      f"({', '.join(names)})")
        expected = (f"joint columns {', '.join(names)} or q1..q{n}" +
                    ("" if joints_only else ", x, y, z, qx, qy, qz, qw, marker, "
                     "sigma_position, sigma_rotation") + " (optionally ending in _mm/_deg)")
        raise err(f"unknown column {h!r}; expected {expected}")
    if len(styles) > 1:
        raise err("mixed joint column styles: use either the joint names or q1..qn")
    missing = [qnames[k] if "q" in styles else names[k] for k in range(n) if k not in joints]
    if missing:
        raise err(f"missing joint column(s) {', '.join(missing)}: the model {model.name!r} has "
                  f"{n} joints ({', '.join(names)}), the file has {len(joints)}")
    cols = _Columns([joints[k][0] for k in range(n)], [joints[k][1] for k in range(n)],
                    None, None, None, marker, sigma_p, sp_unit, sigma_r, sr_unit)
    if joints_only:
        return cols
    if len(pos) != 3:
        miss = [p for p in _POS if p not in pos]
        raise err(f"missing position column(s) {', '.join(miss)}")
    pos_units = {u for _, u in pos.values()}
    if len(pos_units) > 1:
        raise err("x, y, z must use the same unit (all in m or all _mm)")
    cols.pos, cols.pos_unit = [pos[p][0] for p in _POS], pos_units.pop()
    if quat:
        if len(quat) != 4:
            miss = ", ".join(q for q in _QUAT if q not in quat)
            raise err(f"incomplete quaternion: missing {miss}")
        cols.quat = [quat[q] for q in _QUAT]
        if marker is not None:
            raise err("a marker column goes with position data (x, y, z), not with poses")
    elif sigma_r is not None:
        raise err("sigma_rotation needs pose data (qx, qy, qz, qw columns)")
    return cols


def _qnumber(base: str) -> int | None:
    if len(base) > 1 and base[0] == "q" and base[1:].isdigit():
        return int(base[1:])
    return None


def _to_si(x: np.ndarray, unit: str | None) -> np.ndarray:
    """Values of a ``_mm``/``_deg``/SI column in SI (``/ 1000`` is correctly rounded)."""
    if unit == "mm":
        return x / 1000.0
    if unit == "deg":
        return np.deg2rad(x)
    return x


def _joint_matrix(t: Table, model: RobotModel, cols: _Columns) -> np.ndarray:
    q = np.array([[cell_float(t, r, c) for c in cols.joints] for r in range(len(t.rows))])
    flagged = []
    for k, (c, unit) in enumerate(zip(cols.joints, cols.joint_unit)):
        if model.joints[k].type != "prismatic" and unit is None:
            big = np.flatnonzero(np.abs(q[:, k]) > _RAD_WARN)
            if big.size:
                flagged.append((int(big[0]), t.header[c], q[big[0], k]))
        q[:, k] = _to_si(q[:, k], unit)
    if flagged:
        line = t.lines[min(f[0] for f in flagged)]
        what = ", ".join(f"column {h!r} has {v:g} rad" for _, h, v in flagged)
        fix = ", ".join(f"{h}_deg" for _, h, _ in flagged)
        warnings.warn(UnitsWarning(
            f"{t.source}: line {line}: {what}, which looks like degrees (more than "
            f"{_RAD_WARN:.3g}); rename the column(s) {fix}"), stacklevel=3)
    return q


def load_joints(path: str | os.PathLike, model: RobotModel) -> np.ndarray:
    """Joint readings from a CSV with only joint columns, shape ``(m, n)``, SI units.

    Column names and units as in :func:`load_measurements`.
    """
    t = read_table(path)
    cols = _classify(t, model, joints_only=True)
    check_widths(t)
    return _joint_matrix(t, model, cols)


def load_measurements(path: str | os.PathLike, model: RobotModel) -> Measurements:
    """Read a measurement CSV (format in the module docstring) for ``model``.

    Returns
    -------
    Measurements
        SI values; ``rows`` are the 1-based line numbers, ``source`` the file.

    Raises
    ------
    DataError
        One line naming the file, the line and the problem.
    """
    t = read_table(path)
    cols = _classify(t, model, joints_only=False)
    check_widths(t)
    q = _joint_matrix(t, model, cols)
    m = len(t.rows)
    pos = _to_si(np.array([[cell_float(t, r, c) for c in cols.pos] for r in range(m)]),
                 cols.pos_unit)
    if cols.pos_unit is None and np.any(np.abs(pos) > _M_WARN):
        r = int(np.flatnonzero(np.any(np.abs(pos) > _M_WARN, axis=1))[0])
        warnings.warn(UnitsWarning(
            f"{t.source}: line {t.lines[r]}: positions up to {np.abs(pos).max():g} m look like "
            "millimetres; rename the columns x_mm, y_mm, z_mm"), stacklevel=2)

    def sigma(c: int | None, unit: str | None, name: str) -> np.ndarray | None:
        if c is None:
            return None
        s = _to_si(np.array([cell_float(t, r, c) for r in range(m)]), unit)
        bad = np.flatnonzero(s <= 0)
        if bad.size:
            raise DataError(f"{name} must be positive, got {t.rows[bad[0]][c]}",
                            source=t.source, where=f"line {t.lines[bad[0]]}")
        return s

    sp = sigma(cols.sigma_p, cols.sigma_p_unit, t.header[cols.sigma_p or 0])
    sr = sigma(cols.sigma_r, cols.sigma_r_unit, t.header[cols.sigma_r or 0])
    common = dict(sigma_position=sp, sigma_rotation=sr, source=t.source,
                  rows=np.array(t.lines))
    if cols.quat is None:
        marker = np.full(m, -1)
        if cols.marker is not None:
            mnames = list(model.marker_names)
            for r in range(m):
                s = t.rows[r][cols.marker]
                if s == "":
                    continue
                if s not in mnames:
                    raise DataError(f"marker {s!r} is not in the model (it has "
                                    f"{', '.join(mnames) or 'no markers'})", source=t.source,
                                    where=f"line {t.lines[r]}")
                marker[r] = mnames.index(s)
        return Measurements.from_positions(q, pos, marker, **common)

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
    poses = np.tile(np.eye(4), (m, 1, 1))
    poses[:, :3, :3] = so3.from_quaternion_xyzw(quats)  # normalizes
    poses[:, :3, 3] = pos
    return Measurements.from_poses(q, poses, **common)


# -- writers ----------------------------------------------------------------------------
def _joint_header(model: RobotModel) -> list[str]:
    return list(model.joint_names)


def _csv_text(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([repr(float(x)) if isinstance(x, (float, np.floating)) else x for x in row])
    return buf.getvalue()


def _write_csv(path, header: Sequence[str], rows: Iterable[Sequence[object]],
               inputs: Iterable) -> Path:
    return atomic_write_text(path, _csv_text(header, rows), inputs=inputs)


def dump_measurements(meas: Measurements, model: RobotModel, path: str | os.PathLike, *,
                      inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write ``meas`` as a CSV that :func:`load_measurements` reads back (SI units).

    Joint columns are named after ``model``'s joints; floats are written with
    ``repr`` (exact), poses as ``x, y, z, qx, qy, qz, qw``.
    """
    if meas.q.shape[1] != model.n_joints:
        raise DataError(f"measurements have {meas.q.shape[1]} joints, the model "
                        f"{model.name!r} has {model.n_joints}", source=meas.source)
    header = _joint_header(model) + list(_POS)
    if meas.kind == "pose":
        header += list(_QUAT)
        quat = so3.as_quaternion_xyzw(meas.poses[:, :3, :3])
        data = [list(meas.q[i]) + list(meas.poses[i, :3, 3]) + list(quat[i])
                for i in range(len(meas))]
    else:
        data = [list(meas.q[i]) + list(meas.positions[i]) for i in range(len(meas))]
        if np.any(meas.marker >= 0):
            if meas.marker.max() >= len(model.markers):
                raise DataError("marker index beyond the model's markers", source=meas.source)
            header.append("marker")
            for i in range(len(meas)):
                k = int(meas.marker[i])
                data[i].append(model.markers[k].name if k >= 0 else "")
    for name, val in (("sigma_position", meas.sigma_position),
                      ("sigma_rotation", meas.sigma_rotation)):
        if val is not None:
            header.append(name)
            for i in range(len(meas)):
                data[i].append(float(val[i]))
    return _write_csv(path, header, data, inputs)


def dump_poses(model: RobotModel, q: ArrayLike, path: str | os.PathLike, *,
               kind: str = "pose", frame: str = "world",
               inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write :func:`poses_csv` to ``path`` atomically.

    The file is itself a measurement file (:func:`load_measurements` reads it).
    """
    return atomic_write_text(path, poses_csv(model, q, kind=kind, frame=frame), inputs=inputs)


def poses_csv(model: RobotModel, q: ArrayLike, *, kind: str = "pose",
              frame: str = "world") -> str:
    """CSV text of predicted tool poses or marker positions for joint readings ``q``.

    Parameters
    ----------
    q : array_like, shape (m, n)
    kind : {"pose", "position"}
        ``"pose"``: one row per configuration, ``x, y, z, qx, qy, qz, qw``.
        ``"position"``: one row per configuration and model marker with a
        ``marker`` column (the tool origin if the model has no markers).
    frame : {"world", "base"}
        Measurement frame (``model.base @ f(q)``, default) or robot base frame.
    """
    q = np.asarray(q, float)
    if q.ndim == 1:
        q = q[None]
    if frame not in ("world", "base"):
        raise DataError(f"frame must be 'world' or 'base', got {frame!r}")
    header = _joint_header(model) + list(_POS)
    if kind == "pose":
        T = forward_kinematics(model, q, frame=frame)
        quat = so3.as_quaternion_xyzw(T[:, :3, :3])
        header += list(_QUAT)
        data = [list(q[i]) + list(T[i, :3, 3]) + list(quat[i]) for i in range(len(q))]
    elif kind == "position":
        if model.markers:
            P = marker_positions(model, q, frame=frame)
            header.append("marker")
            data = [list(q[i]) + list(P[i, k]) + [mk.name]
                    for i in range(len(q)) for k, mk in enumerate(model.markers)]
        else:
            T = forward_kinematics(model, q, frame=frame)
            data = [list(q[i]) + list(T[i, :3, 3]) for i in range(len(q))]
    else:
        raise DataError(f"kind must be 'pose' or 'position', got {kind!r}")
    return _csv_text(header, data)
