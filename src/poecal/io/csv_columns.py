"""Which column of a CSV file is what: joints, position, quaternion, marker, sigmas.

Shared by :mod:`poecal.io.measurements_csv` and :mod:`poecal.io.targets_csv`.
Column names ignore case (joint names too, where unambiguous); a ``_mm`` or
``_deg`` suffix gives the unit (prismatic joints and lengths ``_mm``, revolute
joints and angles ``_deg``); everything else is SI.  Every problem is a
one-line :class:`~poecal.errors.DataError` naming the file and the line.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from poecal.errors import DataError
from poecal.io._warnings import UnitsWarning
from poecal.io.csv_table import Table, cell_float
from poecal.kinematics.model import RobotModel
from poecal.lie import so3

__all__ = ["QUAT_TOL", "POSITION", "QUATERNION", "Columns", "classify", "to_si", "from_si",
           "joint_matrix", "positions", "rotations"]

QUAT_TOL = 1e-3
_RAD_WARN = 1.5 * 2 * math.pi
_M_WARN = 20.0
POSITION = ("x", "y", "z")
QUATERNION = ("qx", "qy", "qz", "qw")


def _split_unit(name: str) -> tuple[str, str | None]:
    for suf in ("_mm", "_deg"):
        if name.endswith(suf) and len(name) > len(suf):
            return name[: -len(suf)], suf[1:]
    return name, None


@dataclass
class Columns:
    """Column indices (and units: \"mm\", \"deg\" or None for SI) of each quantity."""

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


Mode = Literal["joints", "measurements", "targets"]


def classify(t: Table, model: RobotModel, *, mode: Mode) -> Columns:
    """The columns of ``t``: ``joints`` (joint columns only), ``measurements`` (joints and
    a position, a quaternion or a marker, sigmas) or ``targets`` (joints and, optionally,
    a whole pose ``x, y, z, qx, qy, qz, qw``)."""
    joints_only = mode == "joints"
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
            if base in POSITION and unit in (None, "mm"):
                pos[base] = (c, unit)
                continue
            if key in QUATERNION:
                quat[key] = c
                continue
            if mode == "measurements":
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
        others = {"joints": "", "targets": ", x, y, z, qx, qy, qz, qw",
                  "measurements": ", x, y, z, qx, qy, qz, qw, marker, sigma_position, "
                                  "sigma_rotation"}[mode]
        expected = (f"joint columns {', '.join(names)} or q1..q{n}{others} (optionally ending "
                    "in _mm/_deg)")
        raise err(f"unknown column {h!r}; expected {expected}")
    if len(styles) > 1:
        raise err("mixed joint column styles: use either the joint names or q1..qn")
    missing = [qnames[k] if "q" in styles else names[k] for k in range(n) if k not in joints]
    if missing:
        raise err(f"missing joint column(s) {', '.join(missing)}: the model {model.name!r} has "
                  f"{n} joints ({', '.join(names)}), the file has {len(joints)}")
    cols = Columns([joints[k][0] for k in range(n)], [joints[k][1] for k in range(n)],
                    None, None, None, marker, sigma_p, sp_unit, sigma_r, sr_unit)
    if joints_only or (mode == "targets" and not pos and not quat):
        return cols
    if mode == "targets" and (len(pos) != 3 or len(quat) != 4):
        miss = [c for c in POSITION + QUATERNION if c not in pos and c not in quat]
        raise err(f"incomplete target pose: missing {', '.join(miss)} (give all of x, y, z, qx, "
                  "qy, qz, qw, or none for the nominal model's poses)")
    if len(pos) != 3:
        miss = [p for p in POSITION if p not in pos]
        raise err(f"missing position column(s) {', '.join(miss)}")
    pos_units = {u for _, u in pos.values()}
    if len(pos_units) > 1:
        raise err("x, y, z must use the same unit (all in m or all _mm)")
    cols.pos, cols.pos_unit = [pos[p][0] for p in POSITION], pos_units.pop()
    if quat:
        if len(quat) != 4:
            miss = ", ".join(q for q in QUATERNION if q not in quat)
            raise err(f"incomplete quaternion: missing {miss}")
        cols.quat = [quat[q] for q in QUATERNION]
        if marker is not None:
            raise err("a marker column goes with position data (x, y, z), not with poses")
    elif sigma_r is not None:
        raise err("sigma_rotation needs pose data (qx, qy, qz, qw columns)")
    return cols


def _qnumber(base: str) -> int | None:
    if len(base) > 1 and base[0] == "q" and base[1:].isdigit():
        return int(base[1:])
    return None


def to_si(x: np.ndarray, unit: str | None) -> np.ndarray:
    """Values of a ``_mm``/``_deg``/SI column in SI (``/ 1000`` is correctly rounded)."""
    if unit == "mm":
        return x / 1000.0
    if unit == "deg":
        return np.deg2rad(x)
    return x


def joint_matrix(t: Table, model: RobotModel, cols: Columns) -> np.ndarray:
    """The joint readings of every row in SI, shape ``(m, n)``; warns on degrees in radians."""
    q = np.array([[cell_float(t, r, c) for c in cols.joints] for r in range(len(t.rows))])
    flagged = []
    for k, (c, unit) in enumerate(zip(cols.joints, cols.joint_unit)):
        if model.joints[k].type != "prismatic" and unit is None:
            big = np.flatnonzero(np.abs(q[:, k]) > _RAD_WARN)
            if big.size:
                flagged.append((int(big[0]), t.header[c], q[big[0], k]))
        q[:, k] = to_si(q[:, k], unit)
    if flagged:
        line = t.lines[min(f[0] for f in flagged)]
        what = ", ".join(f"column {h!r} has {v:g} rad" for _, h, v in flagged)
        fix = ", ".join(f"{h}_deg" for _, h, _ in flagged)
        warnings.warn(UnitsWarning(
            f"{t.source}: line {line}: {what}, which looks like degrees (more than "
            f"{_RAD_WARN:.3g}); rename the column(s) {fix}"), stacklevel=4)
    return q




def from_si(x: np.ndarray, unit: str | None) -> np.ndarray:
    """SI values in the unit of a ``_mm``/``_deg``/SI column (inverse of :func:`to_si`)."""
    if unit == "mm":
        return x * 1000.0
    if unit == "deg":
        return np.rad2deg(x)
    return x


def positions(t: Table, cols: Columns) -> np.ndarray:
    """The ``x, y, z`` of every row in metres, shape ``(m, 3)``; warns on millimetres."""
    m = len(t.rows)
    pos = to_si(np.array([[cell_float(t, r, c) for c in cols.pos] for r in range(m)]),
                 cols.pos_unit)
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
    m = len(t.rows)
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
    return so3.from_quaternion_xyzw(quats)  # normalizes
