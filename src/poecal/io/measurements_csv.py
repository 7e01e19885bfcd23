"""Measurement and joint CSV files.

Format
------
A header row, then one row per measurement, separated by commas (or by ``;``
or tabs, as spreadsheet exports use, when the header has no comma; decimal
points stay ``.``).  Lines starting with ``#`` are comments and blank lines are
skipped (both still count for line numbers; the header is the first other line).
A cell may be quoted (``"smr 1"``, ``""`` for a quote inside), but must end on
its own line; cells are stripped of surrounding white space.

Numbers are plain ASCII decimals: an optional sign, digits ``0-9`` with an
optional ``.`` (``1``, ``-2.5``, ``3.``, ``.5``) and an optional exponent
(``1.5e-3``, ``2E+05``); no ``_`` separators, no other digits (Arabic-Indic,
full-width), no decimal commas.  ``nan``, ``inf`` and values beyond the range of
a double (``1e999``) are refused (the rules in full: :mod:`poecal.io.csv_table`).

* Joint columns: the model's joint names (``shoulder_pan, ...``) or ``q1..qn``.
* Then either a tool pose ``x, y, z, qx, qy, qz, qw`` (quaternion x, y, z, w) or a
  position ``x, y, z`` with an optional ``marker`` column naming one of the
  model's markers (an empty cell = the tool-frame origin).  Several rows with the
  same joints and different markers are several points of one configuration.
  A tracker export's point-name column is the marker column: ``marker``,
  ``marker_name``, ``point``, ``point_name`` (``Point Name``), ``pointname``,
  ``name``, ``target``, ``target_name`` or ``smr``.
* Optional ``sigma_position`` (m) and, for poses, ``sigma_rotation`` (rad)
  per-row standard deviations, each from 1e-9 to 1e6 (SI).
* Optional ``station`` (also ``station_name``, ``Station Name``): the instrument
  station (tracker placement) each row was measured from, any label text; the cell
  is stripped and must not be empty.  Each row's pose or position is in its own
  station's frame.  The stations are numbered in order of first appearance in the
  file (:attr:`Measurements.station`, :attr:`Measurements.station_names`): the
  station of the first data row is the reference station, the frame the model's
  ``base`` refers to.  Without the column all rows are from one station.

Column names ignore case (``Q1``, ``X_mm``, ``Marker``; joint names too, where
that is unambiguous), and spaces or ``-`` inside a name count as ``_``.  Units are
SI (m, rad) unless the name gives one, written as tracker and spreadsheet software
write it: ``x_mm``, ``x [mm]``, ``x (mm)`` or ``x mm`` (likewise ``q1_deg``,
``q1 [deg]``, ``q1 (°)``, ``sigma_position [mm]``, ``sigma_rotation_deg``); the SI
unit may be spelled out too (``x [m]``, ``q1 (rad)``, ``x_m``).  Lengths take mm or
m, angles deg or rad; prismatic joints are lengths, revolute joints angles.  Poses
and positions are in the measurement (instrument) frame.  (The full list of names
is in :mod:`poecal.io.csv_columns`.)

Checks
------
Each problem is a one-line :class:`poecal.errors.DataError`
``"<file>: line <k>: <problem>"``: missing or empty file, no header, duplicated or
unknown column, two columns for one quantity (``x`` and ``X [mm]``, ``x`` and ``X``,
``marker`` and ``Marker`` or ``point``, ``sigma_position`` and ``sigma_position_mm``),
a unit the quantity does not take (``q1 [mm]`` on a revolute joint), missing joint
columns (wrong joint count), a quote that opens a cell and is not closed on its line
(named where it opens), a cell over 131,072 characters, a row with the wrong number
of cells, an empty or non-numeric cell (``1_0.5`` and ``١٢`` are not numbers), NaN or
infinity, a quaternion whose norm is off by more
than 1e-3 (within that it is normalized), a marker the model does not have, an empty
station cell, rows of mixed kinds (a pose file with rows lacking the quaternion).  A
radians joint column with values beyond ``1.5 * 2 pi`` warns with
:class:`poecal.io.UnitsWarning` ("looks like degrees"), and a metres position
column beyond 20 m warns that it looks like millimetres.  Joint readings outside
the model's joint limits (``limits`` of a joint, more than 1e-9 rad or m past
them) warn with :class:`poecal.io.JointLimitWarning`: how many rows,
and the worst reading (the largest excess for its joint's range), in the file's
units: ``"<file>: 12 of 300 rows have joint values outside the model's limits;
worst: line 57, joint 'j3' (column 'q3') = 3.5 rad, 0.36 rad beyond its upper limit
3.14 rad"`` (:func:`load_measurements` and :func:`load_joints`; not when the
degrees warning explains it).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from poecal.data.kinds import PIXEL, POSE
from poecal.data.kinds import POSITION as POSITION_KIND
from poecal.data.measurements import Measurements, require_measurements
from poecal.errors import DataError
from poecal.geometry.target import Target
from poecal.io.atomic import atomic_write_text
from poecal.io.csv_columns import POSITION, QUATERNION, Columns, classify
from poecal.io.csv_measure import skip_vias
from poecal.io.csv_table import Table, csv_text, read_table
from poecal.io.csv_values import (
    column_numbers,
    column_text,
    joint_matrix,
    marker_index,
    positions,
    rotations,
    sigma_column,
    station_labels,
)
from poecal.io.image_points_csv import PIXEL_COLUMNS, check_label
from poecal.kinematics.checks import require_model, require_path
from poecal.kinematics.fk import check_joints, forward_kinematics, marker_positions
from poecal.kinematics.model import RobotModel
from poecal.lie import so3

__all__ = ["load_measurements", "dump_measurements", "load_joints", "dump_poses", "poses_csv"]

def load_joints(path: str | os.PathLike, model: RobotModel) -> np.ndarray:
    """Joint readings from a CSV with only joint columns, shape ``(m, n)``, SI units.

    Column names and units as in :func:`load_measurements`; rows with ``measure`` 0
    (via configurations, :mod:`poecal.io.csv_measure`) are left out, with a
    :class:`~poecal.io.csv_measure.ViaRowsWarning`.
    """
    require_model(model)
    t = read_table(path)
    cols = classify(t, model, mode="joints")
    t.load(cols.text_columns)
    skip_vias(t, cols.measure)
    return joint_matrix(t, model, cols, limits=True)


def load_measurements(path: str | os.PathLike, model: RobotModel, *,
                      target: Target | None = None, setup: str | None = None) -> Measurements:
    """Read a measurement CSV (format in the module docstring) for ``model``.

    Image points (a file with ``u, v`` columns) need the ``target`` they saw
    (:func:`poecal.io.load_target`: its ``point`` ids and coordinates) and the ``setup``
    (``"eye-in-hand"``, the default, or ``"eye-to-hand"``); other kinds ignore both.

    Returns
    -------
    Measurements
        SI values; ``rows`` are the 1-based line numbers, ``source`` the file.

    Raises
    ------
    DataError
        One line naming the file, the line and the problem.
    """
    require_model(model)
    t = read_table(path)
    cols = classify(t, model, mode="measurements")
    t.load(cols.text_columns)
    skip_vias(t, cols.measure)
    q = joint_matrix(t, model, cols, limits=True)
    pos = None if cols.pos is None else positions(t, cols)
    sp = sigma_column(t, cols.sigma_p, cols.sigma_p_unit)
    sr = sigma_column(t, cols.sigma_r, cols.sigma_r_unit)
    station, names = station_labels(t, cols.station)
    common = dict(sigma_position=sp, sigma_rotation=sr, source=t.source,
                  rows=np.array(t.lines), station=station, station_names=names)
    fields = _READERS[cols.kind](t, cols, model, pos, target=target, setup=setup)
    del t  # the text and the bulk block: not kept while the measurements are built
    return Measurements(q=q, kind=cols.kind, **fields, **common)


def _position_fields(t: Table, cols: Columns, model: RobotModel, pos: np.ndarray,
                     **_) -> dict:
    """The fields of position data: ``positions``, ``marker`` (index per row)."""
    return {"positions": pos, "marker": marker_index(t, cols.marker, model)}


def _pose_fields(t: Table, cols: Columns, model: RobotModel, pos: np.ndarray, **_) -> dict:
    """The fields of pose data: ``poses`` of the quaternion and position columns."""
    poses = np.tile(np.eye(4), (len(pos), 1, 1))
    poses[:, :3, :3] = rotations(t, cols)
    poses[:, :3, 3] = pos
    return {"poses": poses}


def _pixel_fields(t: Table, cols: Columns, model: RobotModel, pos: None, *,
                  target: Target | None, setup: str | None) -> dict:
    """The fields of image points: ``pixels``, the ``target_points`` of the ``point`` ids,
    ``point_ids``, ``view`` (the ``image`` labels), ``setup``, ``sigma_pixel``."""
    if target is None:
        raise DataError("image points (u, v) need the target they saw: give --target "
                        "TARGET.yaml (load_measurements(..., target=poecal.load_target(...)))",
                        source=t.source)
    kc = cols.kind_columns
    uv = np.stack([column_numbers(t, kc["u"]), column_numbers(t, kc["v"])], axis=1)
    ids = np.array(column_text(t, cols.marker), dtype=object)
    index = target.lookup(ids)
    for name, c in (("point", cols.marker), ("image", kc.get("image")),
                    ("camera", kc.get("camera"))):
        if c is None:
            continue
        cells = ids if c == cols.marker else np.array(column_text(t, c), dtype=object)
        empty = np.flatnonzero(cells == "")
        if empty.size:
            raise DataError(f"empty cell in column {t.header[c]!r}: every row needs its {name}",
                            source=t.source, where=f"line {t.lines[empty[0]]}")
    unknown = np.flatnonzero(index < 0)
    if unknown.size:
        i = int(unknown[0])
        raise DataError(f"point {ids[i]!r} is not a point of the target ({target.kind}, "
                        f"{len(target.ids)} points: ids {_id_range(target.ids)}; "
                        f"{unknown.size} rows)", source=t.source, where=f"line {t.lines[i]}")
    if "camera" in kc:
        labels = list(dict.fromkeys(column_text(t, kc["camera"])))
        if len(labels) > 1:
            raise DataError(f"{len(labels)} cameras ({', '.join(map(repr, labels[:3]))}): one "
                            "camera per file (split the file by camera)", source=t.source)
    view = np.array(column_text(t, kc["image"]), dtype=object) if "image" in kc else None
    return {"pixels": uv, "target_points": target.points[index], "point_ids": ids,
            "view": view, "setup": "eye-in-hand" if setup is None else setup, "target": target,
            "sigma_pixel": sigma_column(t, kc.get("sigma_pixel"), None)}


def _id_range(ids: tuple[str, ...]) -> str:
    return ", ".join(ids) if len(ids) <= 4 else f"{ids[0]}, {ids[1]}, ..., {ids[-1]}"


#: The reader of each measurement kind's rows (:mod:`poecal.data.kinds`), by its name.
_READERS = {POSE.name: _pose_fields, POSITION_KIND.name: _position_fields,
            PIXEL.name: _pixel_fields}


# -- writers ----------------------------------------------------------------------------
def _joint_header(model: RobotModel) -> list[str]:
    return list(model.joint_names)


def _write_csv(path, header: Sequence[str], rows: Iterable[Sequence[object]],
               inputs: Iterable) -> Path:
    return atomic_write_text(path, csv_text(header, rows), inputs=inputs)


def dump_measurements(meas: Measurements, model: RobotModel, path: str | os.PathLike, *,
                      inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write ``meas`` as a CSV that :func:`load_measurements` reads back (SI units).

    Joint columns are named after ``model``'s joints; floats are written with
    ``repr`` (exact), poses as ``x, y, z, qx, qy, qz, qw``; a ``station`` column when
    ``meas.station`` is set.

    Raises
    ------
    DataError
        Joint count differs from the model's; a station label with spaces at its ends.
    """
    require_path(path)
    require_measurements(meas)
    require_model(model)
    if meas.q.shape[1] != model.n_joints:
        raise DataError(f"measurements have {meas.q.shape[1]} joints, the model "
                        f"{model.name!r} has {model.n_joints}", source=meas.source)
    header, data = _WRITERS[meas.kind](meas, model)
    for name, val in (("sigma_position", meas.sigma_position),
                      ("sigma_rotation", meas.sigma_rotation),
                      ("sigma_pixel", meas.sigma_pixel)):
        if val is not None:
            header.append(name)
            for i in range(len(meas)):
                data[i].append(float(val[i]))
    if meas.station is not None:
        header.append("station")
        for i, label in enumerate(_station_cells(meas)):
            data[i].append(label)
    return _write_csv(path, header, data, inputs)


def _pose_rows(meas: Measurements, model: RobotModel) -> tuple[list[str], list[list]]:
    """Header and rows of pose data: joints, ``x, y, z, qx, qy, qz, qw``."""
    quat = so3.as_quaternion_xyzw(meas.poses[:, :3, :3])
    data = [list(meas.q[i]) + list(meas.poses[i, :3, 3]) + list(quat[i])
            for i in range(len(meas))]
    return _joint_header(model) + list(POSITION) + list(QUATERNION), data


def _position_rows(meas: Measurements, model: RobotModel) -> tuple[list[str], list[list]]:
    """Header and rows of position data: joints, ``x, y, z`` and, when a row measured a
    marker, ``marker`` (its name; empty for the tool origin)."""
    header = _joint_header(model) + list(POSITION)
    data = [list(meas.q[i]) + list(meas.positions[i]) for i in range(len(meas))]
    if np.any(meas.marker >= 0):
        if meas.marker.max() >= len(model.markers):
            raise DataError("marker index beyond the model's markers", source=meas.source)
        header.append("marker")
        for i in range(len(meas)):
            k = int(meas.marker[i])
            data[i].append(model.markers[k].name if k >= 0 else "")
    return header, data


def _pixel_rows(meas: Measurements, model: RobotModel) -> tuple[list[str], list[list]]:
    """Header and rows of image points: joints, ``image, point, u, v``
    (:mod:`poecal.io.image_points_csv`, the file ``poecal detect`` writes)."""
    for name in ("view", "point_ids"):
        for label in dict.fromkeys(getattr(meas, name).tolist()):
            try:
                check_label(label, name)
            except DataError as e:
                raise DataError(e.message, source=meas.source, where=e.where) from None
    data = [list(meas.q[i]) + [meas.view[i], meas.point_ids[i], *meas.pixels[i]]
            for i in range(len(meas))]
    return _joint_header(model) + list(PIXEL_COLUMNS[:4]), data


#: The writer of each measurement kind's columns (:mod:`poecal.data.kinds`), by its name.
_WRITERS = {POSE.name: _pose_rows, POSITION_KIND.name: _position_rows,
            PIXEL.name: _pixel_rows}


def _station_cells(meas: Measurements) -> list[str]:
    """The station label of every row; refuses labels the file would not read back as they
    are.  (The file numbers the stations by first appearance, which keeps the reference:
    the first row's station.)"""
    labels = [meas.station_names[k] for k in meas.station]
    for label in meas.station_names:
        if label != label.strip() or not label:
            raise DataError(f"station label {label!r} would not read back (empty, or spaces "
                            "at its ends)", source=meas.source)
    return labels


def dump_poses(model: RobotModel, q: ArrayLike, path: str | os.PathLike, *,
               kind: str = "pose", frame: str = "world",
               inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write :func:`poses_csv` to ``path`` atomically.

    The file is itself a measurement file (:func:`load_measurements` reads it).
    """
    require_path(path)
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
    q = check_joints(model, q)
    if q.ndim == 1:
        q = q[None]
    if frame not in ("world", "base"):
        raise DataError(f"frame must be 'world' or 'base', got {frame!r}")
    header = _joint_header(model) + list(POSITION)
    if kind == "pose":
        T = forward_kinematics(model, q, frame=frame)
        quat = so3.as_quaternion_xyzw(T[:, :3, :3])
        header += list(QUATERNION)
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
    return csv_text(header, data)
