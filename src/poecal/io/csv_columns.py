"""Which column of a CSV file is what: joints, position, quaternion, marker, sigmas, station,
time stamps and sequence numbers.

Shared by :mod:`poecal.io.measurements_csv`, :mod:`poecal.io.targets_csv` and
:mod:`poecal.io.tracker_join`.  Every problem is a one-line
:class:`~poecal.errors.DataError` naming the file and the line.

Column names
------------
A header is a name and, optionally, a unit, spelled any of the ways tracker and
controller software write them -- ``X_mm``, ``X [mm]``, ``X (mm)``, ``X mm`` -- in any
case.  Units: ``mm`` or ``m`` for lengths, ``deg`` (or ``°``) or ``rad`` for angles,
``s`` or ``ms`` for time stamps; a name without a unit is SI (m, rad, s), and the SI
unit may be spelled out too (``x [m]``, ``q1 (rad)``, ``x_m``).  Names ignore case,
and inside a name spaces and ``-`` count as ``_`` (``Point Name`` is ``point_name``,
``Sigma Position [mm]`` is ``sigma_position_mm``).

* joint k: the model's joint name (exactly, or ignoring case where that is
  unambiguous) or ``qk``; revolute (and helical) joints in rad or deg, prismatic
  joints in m or mm;
* position: ``x``, ``y``, ``z`` (m or mm, the same for all three);
* quaternion: ``qx``, ``qy``, ``qz``, ``qw`` (no unit);
* marker, the point name of a tracker export: ``marker``, ``marker_name``, ``point``,
  ``point_name``, ``pointname``, ``name``, ``target``, ``target_name``, ``smr``;
* station: ``station``, ``station_name``;
* ``sigma_position`` (m or mm), ``sigma_rotation`` (rad or deg);
* time stamp (joins only): ``time``, ``timestamp``, ``time_stamp``, ``t``, ``stamp``,
  ``datetime``, ``date_time`` (s or ms; or ISO 8601 date-times, no unit);
* sequence number (joins only): ``seq``, ``sequence``, ``index``, ``idx``, ``n``,
  ``no``, ``nr``, ``sample``;
* ``measure`` (joints files, measurement files, joint logs, targets; no unit): ``1`` for a
  configuration to measure, ``0`` for a via configuration the robot only passes
  through; readers drop the ``0`` rows (:mod:`poecal.io.csv_measure`).

A unit the quantity does not take (``q1 [mm]`` on a revolute joint, ``x [deg]``,
``x [in]``) is an error, and so are two columns for one quantity (``x`` and
``X [mm]``, ``marker`` and ``point``).  Which quantities a file may hold depends on
the file (:data:`Mode`); any other column is an error.

The position, quaternion, marker and sigma columns of a measurement file are the
measurement kinds' own (:attr:`~poecal.data.kinds.base.MeasurementKind.csv_columns`
of :mod:`poecal.data.kinds`: name, aliases, unit class, whether required, meaning);
:func:`classify` reads them from there and names the file's kind (:attr:`Columns.kind`):
the first kind whose ``csv_selects`` columns the file has (pose: the quaternion), else
the kind without such columns (position).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from poecal.data.kinds import KINDS, POSE
from poecal.data.kinds import POSITION as POSITION_KIND
from poecal.data.kinds.base import POINT, CsvColumn
from poecal.data.kinds.pose import QUATERNION
from poecal.errors import DataError
from poecal.io.csv_table import Table
from poecal.kinematics.model import RobotModel

__all__ = ["POSITION", "QUATERNION", "ALIASES", "Columns", "Mode", "classify", "split_unit",
           "to_si", "from_si", "RESERVED_NAMES", "normalize_name"]

POSITION = POINT
#: Every column a measurement kind reads (:attr:`~poecal.data.kinds.base.MeasurementKind.
#: csv_columns`), by name: the kinds' own data, not repeated here.
_KIND_COLUMNS: dict[str, CsvColumn] = {}
for _kind in KINDS.values():
    for _c in _kind.csv_columns:
        _KIND_COLUMNS.setdefault(_c.name, _c)
#: The names of the quantities that have more than one (normalized: lower case, ``_``).
ALIASES: dict[str, tuple[str, ...]] = {
    **{c.name: c.aliases for c in _KIND_COLUMNS.values() if c.aliases},
    "station": ("station", "station_name"),
    "time": ("time", "timestamp", "time_stamp", "t", "stamp", "datetime", "date_time"),
    "seq": ("seq", "sequence", "index", "idx", "n", "no", "nr", "sample"),
}
_QUANTITY = {name: q for q, names in ALIASES.items() for name in names}
_QUANTITY["measure"] = "measure"
_QUANTITY.update({c: c for c in _KIND_COLUMNS if c not in ALIASES})
#: Every column name with a meaning of its own (normalized: lower case, ``_``); a joint
#: may not be named so (:mod:`poecal.io.names`).
RESERVED_NAMES: frozenset[str] = frozenset(_QUANTITY)
# class of a unit -> (SI unit, the other unit); units as written -> as stored (None = SI)
_UNIT_CLASSES = {"length": ("m", "mm"), "angle": ("rad", "deg"), "time": ("s", "ms")}
_UNIT_OK = {uc: {None: None, si: None, other: other} for uc, (si, other) in _UNIT_CLASSES.items()}
_UNIT_OK[None] = {None: None}
_UNIT_CLASS = {**{c.name: c.quantity for c in _KIND_COLUMNS.values() if c.quantity},
               "time": "time"}
_WHAT = {**{c.name: c.meaning for c in _KIND_COLUMNS.values()},
         "station": "station", "time": "time stamp", "seq": "sequence number",
         "measure": "measure flag"}
_UNIT_SPELLINGS = {"mm": "mm", "m": "m", "deg": "deg", "°": "deg", "rad": "rad", "s": "s",
                   "ms": "ms"}
_BRACKETED = re.compile(r"^(?P<name>.*?\S)\s*(?:\[(?P<b>[^\[\]]*)\]|\((?P<p>[^()]*)\))$")
_SUFFIXED = re.compile(r"^(?P<name>.+?)(?:_|\s+)(?P<unit>mm|ms|m|deg|rad|s)$", re.IGNORECASE)
_SEPARATORS = re.compile(r"[\s\-]+")

Mode = Literal["joints", "measurements", "targets", "tracker", "joint_log"]
_JOINT = "joint"
_ALLOWED: dict[str, set[str]] = {
    "joints": {_JOINT, "measure"},
    "targets": {_JOINT, *(c.name for c in POSE.csv_columns if c.required), "measure"},
    "measurements": {_JOINT, *_KIND_COLUMNS, "station", "measure"},
    "tracker": {*(c.name for c in POSITION_KIND.csv_columns), "station", "time", "seq"},
    "joint_log": {_JOINT, "time", "seq", "measure"},
}


def split_unit(header: str) -> tuple[str, str | None]:
    """``(name, unit)`` of a column header: ``"X [mm]"``, ``"X (mm)"``, ``"X_mm"`` and
    ``"X mm"`` all give ``("X", "mm")``; ``"X"`` gives ``("X", None)``.

    The unit is lower case, ``°`` is ``"deg"``; a bracketed unit poecal does not know
    is returned as written (the caller refuses it).
    """
    m = _BRACKETED.match(header)
    if m:
        unit = (m["b"] if m["b"] is not None else m["p"]).strip()
        return m["name"], _UNIT_SPELLINGS.get(unit.lower(), unit)
    m = _SUFFIXED.match(header)
    if m:
        return m["name"], m["unit"].lower()
    return header, None


def _norm(name: str) -> str:
    return _SEPARATORS.sub("_", name.strip().lower())


def normalize_name(header: str) -> str:
    """A header's name as the reader compares it: unit removed, lower case, ``_``."""
    return _norm(split_unit(header)[0])


@dataclass
class Columns:
    """Column indices (and units: \"mm\", \"deg\", \"ms\" or None for SI) of each quantity."""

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
    station: int | None = None
    time: int | None = None
    time_unit: str | None = None   # "ms" or None (s)
    seq: int | None = None
    kind: str | None = None        # measurements: the kind the columns hold (poecal.data.kinds)
    measure: int | None = None     # 1 measure, 0 via (poecal.io.csv_measure)
    #: the other columns of the file's kind (image points: u, v, image, camera, sigma_pixel)
    kind_columns: dict[str, int] = field(default_factory=dict)

    #: the kind columns that hold labels
    _TEXT = ("image", "camera")

    @property
    def text_columns(self) -> list[int]:
        """The columns that hold labels or date-times (or a measure flag, read as written),
        not numbers."""
        return [c for c in (self.marker, self.station, self.time, self.measure,
                            *(self.kind_columns.get(n) for n in self._TEXT))
                if c is not None]


def _joint(h: str, base: str, names: list[str], by_lower: dict[str, int],
           qnames: list[str]) -> tuple[int, bool, str] | None:
    """``(joint index, whether the unit of the header applies, style)``, or None."""
    if h in names:
        return names.index(h), False, "names"
    if base in names:
        return names.index(base), True, "names"
    if h.lower() in by_lower:
        return by_lower[h.lower()], False, "names"
    if base.lower() in by_lower:
        return by_lower[base.lower()], True, "names"
    if _norm(base) in qnames:
        return qnames.index(_norm(base)), True, "q"
    return None


def _unit_problem(h: str, q: str | None, unit_class: str | None) -> str:
    """What is wrong with the unit of column ``h`` (quantity ``q`` or a joint)."""
    base = split_unit(h)[0]
    if unit_class is None:
        return f"column {h!r}: the {_WHAT.get(q, q)} has no unit; name the column {base}"
    si, other = _UNIT_CLASSES[unit_class]
    article = "an" if unit_class == "angle" else "a"
    return (f"column {h!r}: {base} is {article} {unit_class}; use {base} ({si}) or "
            f"{base}_{other}")


def classify(t: Table, model: RobotModel, *, mode: Mode) -> Columns:
    """The columns of ``t``: ``joints`` (joint columns only), ``measurements`` (joints and
    a position, a quaternion or a marker, sigmas, station) or ``targets`` (joints and,
    optionally, a whole pose ``x, y, z, qx, qy, qz, qw``); for joins, ``tracker`` (a
    position, marker, station, sigma_position, time stamp, sequence number) and
    ``joint_log`` (joints, time stamp, sequence number)."""
    allowed = _ALLOWED[mode]
    n = model.n_joints
    where = f"line {t.header_line}"
    names = list(model.joint_names)
    qnames = [f"q{i + 1}" for i in range(n)]
    joints: dict[int, tuple[int, str | None]] = {}
    found: dict[str, tuple[int, str | None]] = {}
    styles = set()

    def err(msg: str) -> DataError:
        return DataError(msg, source=t.source, where=where)

    # Joint names match exactly, or ignoring case when that is unambiguous; the
    # standard columns (q1, x, qx, marker, sigma_*, units) ignore case.
    lower = [name.lower() for name in names]
    by_lower = {nm: i for i, nm in enumerate(lower) if lower.count(nm) == 1}
    for c, h in enumerate(t.header):
        base, unit = split_unit(h)
        hit = _joint(h, base, names, by_lower, qnames) if _JOINT in allowed else None
        if hit is not None:
            k, has_unit, style = hit
            unit = unit if has_unit else None
            base = base if has_unit else h
            styles.add(style)
            jt = model.joints[k].type
            uc = "length" if jt == "prismatic" else "angle"
            if unit not in _UNIT_OK[uc]:
                si, other = _UNIT_CLASSES[uc]
                raise err(f"column {h!r}: joint {names[k]!r} is {jt}; use {base} ({si}) or "
                          f"{base}_{other}")
            if k in joints:
                raise err(f"column {h!r} and column {t.header[joints[k][0]]!r} are the same "
                          f"joint {names[k]!r}")
            joints[k] = (c, _UNIT_OK[uc][unit])
            continue
        q = _QUANTITY.get(_norm(base))
        if q in allowed:
            units = _UNIT_OK[_UNIT_CLASS.get(q)]
            if unit not in units:
                raise err(_unit_problem(h, q, _UNIT_CLASS.get(q)))
            if q in found:
                raise err(f"column {h!r} and column {t.header[found[q][0]]!r} are the same "
                          f"{_WHAT.get(q, q)}; keep one of them")
            found[q] = (c, units[unit])
            continue
        raise err(_unknown(h, _norm(base), model, mode))
    if len(styles) > 1:
        raise err("mixed joint column styles: use either the joint names or q1..qn")
    missing = [qnames[k] if "q" in styles else names[k] for k in range(n) if k not in joints]
    if missing and _JOINT in allowed:
        raise err(f"missing joint column(s) {', '.join(missing)}: the model {model.name!r} has "
                  f"{n} joints ({', '.join(names)}), the file has {len(joints)}")

    def col(q: str) -> int | None:
        return found[q][0] if q in found else None

    def unit_of(q: str) -> str | None:
        return found[q][1] if q in found else None

    cols = Columns([joints[k][0] for k in sorted(joints)], [joints[k][1] for k in sorted(joints)],
                   None, None, None, col("marker"), col("sigma_position"),
                   unit_of("sigma_position"), col("sigma_rotation"), unit_of("sigma_rotation"),
                   col("station"), col("time"), unit_of("time"), col("seq"),
                   measure=col("measure"))
    if mode in ("joints", "joint_log") or (mode == "targets" and not
                                          any(c in found for c in POSITION + QUATERNION)):
        return cols
    kind = KINDS[_measured_kind(found, err)] if mode == "measurements" else POSE
    if POINT[0] in {c.name for c in kind.csv_columns}:
        _pose_columns(cols, found, mode, err)
    if mode == "measurements":
        cols.kind = kind.name
        cols.kind_columns = {c.name: found[c.name][0] for c in kind.csv_columns
                             if c.name in found and c.name not in POINT + QUATERNION
                             and c.name not in ("marker", "sigma_position", "sigma_rotation")}
        missing = [c.meaning for c in kind.csv_columns
                   if c.required and c.name not in found and c.name not in POINT + QUATERNION]
        if missing:
            raise err(f"missing column(s) for {kind.name} data: {', '.join(missing)}")
    return cols


def _pose_columns(cols: Columns, found: dict[str, tuple[int, str | None]], mode: Mode,
                  err: Callable[[str], DataError]) -> None:
    """Set the position (all of x, y, z in one unit) and quaternion (all or none of qx, qy,
    qz, qw) columns of ``cols``; a target pose needs both."""
    pos = {p: found[p] for p in POSITION if p in found}
    quat = {p: found[p][0] for p in QUATERNION if p in found}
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


def _measured_kind(found: dict[str, tuple[int, str | None]],
                   err: Callable[[str], DataError]) -> str:
    """The measurement kind of a file's columns ``found``: the first whose ``csv_selects``
    columns it has, else the kind without such columns; a column of another kind only
    is that column's ``misplaced`` error."""
    kind = next((k for k in KINDS.values() if any(c in found for c in k.csv_selects)),
                next(k for k in KINDS.values() if not k.csv_selects))
    own = {c.name for c in kind.csv_columns}
    for name, c in _KIND_COLUMNS.items():
        if name in found and name not in own:
            raise err(c.misplaced or f"column {name!r} does not go with {kind.name} data "
                      f"({', '.join(c.name for c in kind.csv_columns)})")
    return kind.name


def _unknown(h: str, base: str, model: RobotModel, mode: Mode) -> str:
    names, n = list(model.joint_names), model.n_joints
    m = _qnumber(base)
    if m is not None and m > n and _JOINT in _ALLOWED[mode]:
        return (f"unknown column {h!r}: the model {model.name!r} has {n} joints "
                f"({', '.join(names)})")
    others = {"joints": ", measure", "joint_log": ", a time stamp (time, timestamp, t, "
                                                  "stamp), a sequence number (seq, sequence, "
                                                  "index, n) or measure",
              "targets": ", x, y, z, qx, qy, qz, qw",
              "measurements": ", x, y, z, qx, qy, qz, qw, marker, sigma_position, "
                              "sigma_rotation, station, measure (or image points: u, v, point, "
                              "image, camera, sigma_pixel)"}
    if mode == "tracker":
        return (f"unknown column {h!r}; expected x, y, z, a point name (marker, point, name, "
                "target), station, sigma_position, a time stamp (time, timestamp, t, stamp) or "
                "a sequence number (seq, sequence, index, n)")
    expected = (f"joint columns {', '.join(names)} or q1..q{n}{others[mode]} (optionally ending "
                "in _mm/_deg)")
    return f"unknown column {h!r}; expected {expected}"


def _qnumber(base: str) -> int | None:
    if len(base) > 1 and base[0] == "q" and base[1:].isdigit():
        return int(base[1:])
    return None


def to_si(x: np.ndarray, unit: str | None) -> np.ndarray:
    """Values of a ``mm``/``deg``/``ms``/SI column in SI (``/ 1000`` is correctly rounded)."""
    if unit in ("mm", "ms"):
        return x / 1000.0
    if unit == "deg":
        return np.deg2rad(x)
    return x


def from_si(x: np.ndarray, unit: str | None) -> np.ndarray:
    """SI values in the unit of a ``mm``/``deg``/``ms``/SI column (inverse of :func:`to_si`)."""
    if unit in ("mm", "ms"):
        return x * 1000.0
    if unit == "deg":
        return np.rad2deg(x)
    return x
