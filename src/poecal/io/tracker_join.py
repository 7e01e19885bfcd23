"""A tracker point export joined with a controller joint log: one measurement set.

The laser tracker's software exports the measured points; the robot controller
logs its joint readings.  :func:`join_tracker` gives each tracker reading the joint
readings of the configuration it was measured at and returns the
:class:`~poecal.Measurements` of a measurement file (``dump_measurements`` writes it).

TRACKER file
------------
A CSV as the measurement files (:mod:`poecal.io.measurements_csv`: header, ``,`` or
``;``/tab, ``#`` comments, names ignoring case, units spelled ``X [mm]``, ``X (mm)``,
``X_mm`` or ``X mm``), one row per measured point:

* ``x, y, z`` (m or mm), in the tracker's frame;
* optionally the point name: ``marker``, ``point``, ``point_name`` (``Point Name``),
  ``name``, ``target``, ``smr`` (all names in :mod:`poecal.io.csv_columns`), one of
  the model's markers; an empty cell, or no column, is the tool-frame origin;
* optionally ``station`` and ``sigma_position``, passed through to the measurements;
* a time stamp column -- ``time``, ``timestamp``, ``time_stamp``, ``t``, ``stamp``,
  ``datetime`` (``time [s]``, ``time_ms``, ...) -- to match by time, and/or a
  sequence column -- ``seq``, ``sequence``, ``index``, ``idx``, ``n``, ``no``, ``nr``,
  ``sample`` -- to match by order.

(Position data only: 6-DoF probe poses are not joined.)

JOINTS file
-----------
The controller's joint log: the model's joint columns (names or ``q1..qn``, units as
in a measurement file) and a time stamp and/or sequence column, one row per logged
configuration, and optionally ``measure`` (a plan's column: rows with ``0``, via
configurations the robot passed through, are dropped before matching, with a
:class:`~poecal.io.ViaRowsWarning`; :mod:`poecal.io.csv_measure`).  Any other column,
in either file, is an error.

Time stamps
-----------
Numbers of seconds (of milliseconds in a ``ms`` column), or ISO 8601 date-times as
:meth:`datetime.datetime.fromisoformat` reads them (``2024-05-01T12:00:03.250``,
``2024-05-01 12:00:03.250+02:00``, ``...Z``).  Both files hold the same kind: numbers,
date-times with a time zone (compared as instants, so the files may use different
zones) or date-times without one.  The two clocks must count from the same origin.

Matching
--------
``by="time"``: each tracker row takes the joint-log row nearest to it in time, if
that is at most ``tolerance_s`` away; two joint-log rows equally near (within 1 µs)
with different joint readings are ambiguous, an error.  ``by="order"``: when both
files have a sequence column, each tracker row takes the joint-log row of its
sequence number (each number at most once in the joint log; integers); otherwise
tracker row ``i`` takes joint-log row ``i`` and the files must have as many rows.

Several tracker rows may take one joint-log row -- several markers measured at one
configuration -- but not two rows of the same marker from the same station: that is a
configuration missing from the joint log, or a point measured twice, and an error.
A tracker row without a match is an error (all of them listed by line, the first five
shown) unless ``drop_unmatched``; joint-log rows that no tracker row takes are normal
(a log of the whole motion).  The measurements are in time order (``by="time"``),
sequence order, or the tracker's row order, ties in the tracker's row order.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from datetime import datetime, timezone

import numpy as np

from poecal.data.measurements import Measurements
from poecal.errors import DataError
from poecal.io.csv_columns import Columns, classify, to_si
from poecal.io.csv_measure import skip_vias
from poecal.io.csv_table import NUMBER, Table, cell_float, is_number, read_table
from poecal.io.csv_values import (
    column_numbers,
    column_text,
    joint_matrix,
    marker_index,
    positions,
    sigma_column,
    station_labels,
)
from poecal.kinematics.checks import require_model, require_real
from poecal.kinematics.model import RobotModel

__all__ = ["TrackerJoin", "join_tracker", "TIE_S", "Nearest", "nearest_in_time"]

#: Two joint-log rows this close in their distance to a tracker reading are equally near.
TIE_S = 1e-6
_SHOWN = 5
_KINDS = {"seconds": "numbers of seconds", "naive": "date-times without a time zone",
          "aware": "date-times with a time zone"}
_ONE = {"seconds": "a number of seconds", "naive": "a date-time without a time zone",
        "aware": "a date-time with a time zone"}
_NAIVE_ORIGIN = datetime(2000, 1, 1)
_AWARE_ORIGIN = datetime(2000, 1, 1, tzinfo=timezone.utc)


@dataclass(frozen=True, eq=False)
class TrackerJoin:
    """The joined measurements and how they were matched.

    Attributes
    ----------
    measurements : Measurements
        Position data: the tracker's points with the matched joint readings, SI;
        ``source`` is the tracker file, ``rows`` its line numbers.
    joint_lines : ndarray of int, shape (m,)
        Line in the joint log of each measurement's joint readings.
    matched_by : {"time", "sequence", "row order"}
    dropped : ndarray of int
        Tracker lines without a match, left out (``drop_unmatched``).
    largest_gap_s : float or None
        ``by="time"``: the largest time between a reading and its joint-log row.
    """

    measurements: Measurements
    joint_lines: np.ndarray
    matched_by: str
    dropped: np.ndarray
    largest_gap_s: float | None

    @property
    def configurations(self) -> int:
        """Number of joint-log rows used."""
        return int(np.unique(self.joint_lines).size)


def join_tracker(tracker: str | os.PathLike, joints: str | os.PathLike, model: RobotModel, *,
                 by: str = "time", tolerance_s: float = 0.05,
                 drop_unmatched: bool = False) -> TrackerJoin:
    """Join a tracker point export with a joint log (formats and rules in the module
    docstring) into position measurements for ``model``.

    Parameters
    ----------
    tracker, joints : path-like
        The TRACKER export and the JOINTS log.
    by : {"time", "order"}
    tolerance_s : float
        ``by="time"``: the largest time between a reading and its joint-log row, s.
    drop_unmatched : bool
        Leave out tracker rows without a match (listed in ``dropped``) instead of failing.

    Raises
    ------
    DataError
        One line naming the file (and line) and the problem.
    """
    require_model(model)
    if by not in ("time", "order"):
        raise DataError(f"by must be 'time' or 'order', got {by!r}")
    require_real(tolerance_s, "tolerance_s", "a number of seconds")
    if by == "time" and not (tolerance_s > 0 and math.isfinite(tolerance_s)):
        raise DataError(f"the time tolerance must be a positive number of seconds, got "
                        f"{tolerance_s}")
    tr, jl = read_table(tracker), read_table(joints)
    tc, jc = classify(tr, model, mode="tracker"), classify(jl, model, mode="joint_log")
    tr.load(tc.text_columns)
    jl.load(jc.text_columns)
    skip_vias(jl, jc.measure)  # via configurations were passed through, not measured
    pos, marker = positions(tr, tc), marker_index(tr, tc.marker, model)
    sp = sigma_column(tr, tc.sigma_p, tc.sigma_p_unit)
    station, names = station_labels(tr, tc.station)
    q = joint_matrix(jl, model, jc)
    if by == "time":
        mt = _by_time(tr, tc, jl, jc, q, tolerance_s)
    elif tc.seq is not None and jc.seq is not None:
        mt = _by_sequence(tr, tc, jl, jc)
    elif len(tr) != len(jl):
        raise DataError(f"{tr.source} has {len(tr)} rows and {jl.source} has "
                        f"{len(jl)}: matched by row order, the rows pair one to one; "
                        "give both files a sequence column, or match them by time")
    else:
        mt = _Match("row order", np.arange(len(tr)), np.arange(len(tr)))
    match = mt.match
    bad = np.flatnonzero(match < 0)
    if bad.size and (not drop_unmatched or bad.size == len(match)):
        listed = ", ".join(f"line {tr.lines[i]}{mt.notes.get(i, '')}" for i in bad[:_SHOWN])
        more = f" and {bad.size - _SHOWN} more" if bad.size > _SHOWN else ""
        hint = mt.hint if bad.size == len(match) else ""
        fix = hint or ("; widen the time tolerance, or leave these rows out" if by == "time"
                       else "; leave these rows out")
        raise DataError(f"{bad.size} of {len(match)} tracker rows match no row of the joint "
                        f"log {jl.source}{mt.within}: {listed}{more}{fix}", source=tr.source)
    _check_repeats(tr, jl, model, match, marker, station)
    keep = np.flatnonzero(match >= 0)
    order = keep[np.argsort(mt.key[keep], kind="stable")]
    st, st_names = (None, ()) if station is None else \
        Measurements.station_index([names[k] for k in station[order]])
    meas = Measurements.from_positions(
        q[match[order]], pos[order], marker[order],
        sigma_position=None if sp is None else sp[order], source=tr.source,
        rows=np.array(tr.lines)[order], station=st, station_names=st_names)
    return TrackerJoin(meas, np.array(jl.lines)[match[order]], mt.how, np.array(tr.lines)[bad],
                       None if mt.gap is None else float(mt.gap[keep].max()))


@dataclass
class _Match:
    """Joint-log row per tracker row (-1: none), the output order's key, and for messages."""

    how: str
    match: np.ndarray
    key: np.ndarray
    gap: np.ndarray | None = None
    notes: dict[int, str] = field(default_factory=dict)  # per unmatched tracker row
    within: str = ""
    hint: str = ""


def _stamps(t: Table, c: int | None, unit: str | None) -> tuple[np.ndarray, str]:
    """The time stamps of column ``c`` in seconds (date-times: from a fixed origin), and
    their kind: ``"seconds"``, ``"naive"`` or ``"aware"`` date-times."""
    if c is None:
        raise DataError("no time stamp column (time, timestamp, t, stamp, time [s], ...): "
                        "matching by time needs one in both files (or match them by order)",
                        source=t.source, where=f"line {t.header_line}")
    h, values, kinds = t.header[c], [], []
    for r, s in enumerate(column_text(t, c)):
        if s == "" or is_number(s):
            x = float(s) if NUMBER.fullmatch(s) else math.nan
            values.append(x if math.isfinite(x) else cell_float(t, r, c))  # or names it
            kinds.append("seconds")
        else:
            try:
                dt = datetime.fromisoformat(s)
            except ValueError:
                raise DataError(f"column {h!r}: {s!r} is neither a number of seconds nor an "
                                "ISO 8601 date-time (such as 2024-05-01T12:00:03.250)",
                                source=t.source, where=f"line {t.lines[r]}") from None
            if unit is not None:
                raise DataError(f"column {h!r} holds date-times, which need no unit; name "
                                "the column without one", source=t.source,
                                where=f"line {t.lines[r]}")
            kinds.append("naive" if dt.utcoffset() is None else "aware")
            values.append(dt)
        if kinds[-1] != kinds[0]:
            raise DataError(f"column {h!r}: line {t.lines[0]} holds {_ONE[kinds[0]]}, this "
                            f"line {_ONE[kinds[-1]]} ({s!r}); use one kind of time stamp",
                            source=t.source, where=f"line {t.lines[r]}")
    if kinds[0] == "seconds":
        return to_si(np.array(values, dtype=float), unit), "seconds"
    origin = _NAIVE_ORIGIN if kinds[0] == "naive" else _AWARE_ORIGIN
    return np.array([(v - origin).total_seconds() for v in values]), kinds[0]


def _by_time(tr: Table, tc: Columns, jl: Table, jc: Columns, q: np.ndarray,
             tol: float) -> _Match:
    ts, tkind = _stamps(tr, tc.time, tc.time_unit)
    js, jkind = _stamps(jl, jc.time, jc.time_unit)
    if tkind != jkind:
        raise DataError(f"the time stamps of {tr.source} are {_KINDS[tkind]}, those of "
                        f"{jl.source} {_KINDS[jkind]}: both files need the same kind")
    near = nearest_in_time(ts, js, tol)
    mt = _Match("time", near.match.copy(), ts, near.gap, within=f" within {tol:g} s")
    for i in np.flatnonzero(near.match < 0):
        mt.notes[int(i)] = f" (nearest {near.gap[i]:.3g} s away)"
    for i in np.flatnonzero(near.ties):
        rows = near.equally_near(int(i))
        differ = [k for k in rows[1:] if np.any(q[k] != q[rows[0]])]
        if differ:
            raise DataError(f"ambiguous match: the reading is as near in time "
                            f"({near.gap[i]:.3g} s) to line {jl.lines[rows[0]]} as to line "
                            f"{jl.lines[differ[0]]} of the joint log {jl.source}, and they "
                            "hold different joint readings", source=tr.source,
                            where=f"line {tr.lines[i]}")
    mt.hint = (f"; no tracker time is near a joint-log time (tracker {_span(tr, tc.time, ts)}"
                  f", joint log {_span(jl, jc.time, js)}): do both clocks count from the same "
               "origin?")
    return mt


@dataclass(frozen=True, eq=False)
class Nearest:
    """The joint time nearest to each reading time (:func:`nearest_in_time`).

    Attributes
    ----------
    match : ndarray of int, shape (m,)
        Index into the joint times of each reading's nearest, -1 when none is within the
        tolerance; of several equally near (within :data:`TIE_S`), the lowest index.
    gap : ndarray, shape (m,)
        Time from each reading to its nearest joint time, s (inf without joint times).
    ties : ndarray of bool, shape (m,)
        Matched readings with several joint times equally near.
    """

    match: np.ndarray
    gap: np.ndarray
    ties: np.ndarray
    order: np.ndarray  # the joint times' stable sort order
    lo: np.ndarray     # per reading: the equally near joint times are order[lo:hi]
    hi: np.ndarray

    def equally_near(self, i: int) -> np.ndarray:
        """Indices of the joint times as near to reading ``i`` as its match, ascending."""
        return np.sort(self.order[self.lo[i]:self.hi[i]])


def nearest_in_time(reading_s: np.ndarray, joint_s: np.ndarray, tolerance_s: float) -> Nearest:
    """For each reading time ``reading_s`` (m,), the nearest of the joint times ``joint_s``
    (k,), any order, s: the matching rule of ``by="time"`` (the module docstring), shared
    with :mod:`poecal.io.rosbag`.  A joint time more than ``tolerance_s`` (+ 1e-12 s for
    rounding) away is no match."""
    ts, js = np.asarray(reading_s, dtype=float), np.asarray(joint_s, dtype=float)
    order = np.argsort(js, kind="stable")
    s, m = js[order], len(ts)
    if not len(s):
        none = np.zeros(m, dtype=int)
        return Nearest(none - 1, np.full(m, np.inf), none.astype(bool), order, none, none)
    p = np.searchsorted(s, ts)
    left = np.where(p > 0, np.abs(ts - s[np.maximum(p - 1, 0)]), np.inf)
    right = np.where(p < len(s), np.abs(s[np.minimum(p, len(s) - 1)] - ts), np.inf)
    gap = np.minimum(left, right)
    lo = np.searchsorted(s, ts - gap - TIE_S)
    hi = np.searchsorted(s, ts + gap + TIE_S, "right")
    ok = gap <= tolerance_s + 1e-12
    match = np.where(ok, order[np.minimum(lo, len(s) - 1)], -1)
    ties = ok & (hi - lo > 1)
    for i in np.flatnonzero(ties):  # rare: the lowest index of the equally near
        match[i] = order[lo[i]:hi[i]].min()
    return Nearest(match, gap, ties, order, lo, hi)


def _span(t: Table, c: int, values: np.ndarray) -> str:
    cells = column_text(t, c)
    return f"{cells[int(np.argmin(values))]} to {cells[int(np.argmax(values))]}"


def _sequence(t: Table, c: int) -> np.ndarray:
    x = column_numbers(t, c)
    bad = np.flatnonzero((x != np.trunc(x)) | (np.abs(x) >= 2.0**53))
    if bad.size:
        r = int(bad[0])
        raise DataError(f"column {t.header[c]!r}: {t.rows[r][c]!r} is not a sequence number "
                        "(an integer)", source=t.source, where=f"line {t.lines[r]}")
    return x.astype(int)


def _by_sequence(tr: Table, tc: Columns, jl: Table, jc: Columns) -> _Match:
    ts, js = _sequence(tr, tc.seq), _sequence(jl, jc.seq)
    row: dict[int, int] = {}
    for k, n in enumerate(js):
        if n in row:
            raise DataError(f"sequence number {n} appears twice in column "
                            f"{jl.header[jc.seq]!r} (lines {jl.lines[row[n]]} and "
                            f"{jl.lines[k]}): each logged configuration needs its own",
                            source=jl.source, where=f"line {jl.lines[k]}")
        row[int(n)] = k
    match = np.array([row.get(int(n), -1) for n in ts], dtype=int)
    notes = {int(i): f" ({tr.header[tc.seq]} {ts[i]})" for i in np.flatnonzero(match < 0)}
    return _Match("sequence", match, ts, notes=notes, within=" with its sequence number")


def _check_repeats(tr: Table, jl: Table, model: RobotModel, match: np.ndarray,
                   marker: np.ndarray, station: np.ndarray | None) -> None:
    """One reading per marker, station and configuration (joint-log row)."""
    seen: dict[tuple[int, int, int], int] = {}
    for i in np.flatnonzero(match >= 0):
        key = (int(match[i]), int(marker[i]), 0 if station is None else int(station[i]))
        if key in seen:
            what = "the tool origin" if marker[i] < 0 else \
                f"marker {model.markers[marker[i]].name!r}"
            raise DataError(f"{what} is measured again at the configuration of line "
                            f"{tr.lines[seen[key]]} (both match line {jl.lines[match[i]]} of "
                            f"the joint log {jl.source}): a configuration is missing from the "
                            "joint log, or the point was measured twice; remove one reading",
                            source=tr.source, where=f"line {tr.lines[i]}")
        seen[key] = i
