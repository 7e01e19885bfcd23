"""Compensation targets in, compensated joint readings out (the files of ``poecal compensate``).

TARGETS file
------------
A CSV as the measurement files (:mod:`poecal.io.measurements_csv`: header, ``,`` or
``;``/tab, ``#`` comments, names ignoring case): one row per target of a robot
program, with

* the joint columns (the model's joint names or ``q1..qn``; ``_deg`` for revolute,
  ``_mm`` for prismatic joints): the program's joint readings, which also seed
  the solution;
* optionally the desired tool pose ``x, y, z, qx, qy, qz, qw`` (``x_mm, ...``
  allowed; quaternion x, y, z, w), in the frame the command's ``--frame`` names.
  Without them the desired poses are the nominal model's FK at the joint readings.
  A coordinate beyond 1e6 m is an error naming the line and the column (as in a
  measurement file); the quaternion is normalized (a norm off by more than 1e-3 is
  an error), so every pose is a rigid transform;
* optionally ``measure`` (``1`` or ``0``, as a plan file writes it: a measured or a via
  configuration): every row is a target all the same (a via is driven too), and the
  column is written back after the joint columns.

Any other column is an error.  Every problem names the file and its line
(``program.csv: line 7: ...``).

Compensated file
----------------
The same joint columns as the input -- the same names, units (deg or rad, mm or m)
and order, even where that order is not the model's -- then the input's ``measure``
column when it had one (its values unchanged), then, in this order:

``position_error``, ``rotation_error``
    Distance (m) and angle (rad) of the model's tool pose at the joint readings
    written on the row from the desired pose.
``status``
    ``reached``, or why the row was not (``blocked by the limit of joint ...``, ``at a
    singularity ...``, ``not reached ...``; the error named there is that of the best
    solution found).
``compensated``
    ``1``: the joint columns hold the corrected readings (the row was reached);
    ``0``: the row was not reached and its joint columns hold the program's readings
    unchanged (the seed), never a half-way solution (``compensate
    --allow-unreached``; the errors are then those of the unchanged readings).

One row per input row, in order.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poecal.errors import DataError
from poecal.io.atomic import atomic_write_text
from poecal.io.csv_columns import Columns, classify, from_si
from poecal.io.csv_measure import measure_flags
from poecal.io.csv_table import Table, csv_text, read_table
from poecal.io.csv_values import joint_matrix, positions, rotations
from poecal.kinematics.checks import require_model, require_path
from poecal.kinematics.ik import IKResult
from poecal.kinematics.model import RobotModel
from poecal.kinematics.values import MAX_COORDINATE, first_bad_value

__all__ = ["Targets", "load_targets", "compensation_csv", "dump_compensation"]


@dataclass(frozen=True, eq=False)
class Targets:
    """A robot program's targets.

    Attributes
    ----------
    q : ndarray, shape (m, n)
        Joint readings, SI (rad; m for prismatic joints), in the model's joint order.
    poses : ndarray, shape (m, 4, 4), or None
        Desired tool poses, if the file has them.
    joint_columns : tuple of str
        The header of each joint's column (model order), as written in the file.
    joint_units : tuple of str or None
        ``"deg"``, ``"mm"`` or None (SI) per joint column (model order).
    source : str
    rows : ndarray of int
        1-based line numbers of the rows.
    joint_positions : tuple of int
        The 0-based position of each joint's column in the file (model order), so
        the output keeps the file's column order; ``()`` means model order.
    measure : ndarray of bool, shape (m,), or None
        The file's ``measure`` column (True: 1, a measured configuration; False: 0, a
        via), None without one; written back by :func:`compensation_csv`.
    """

    q: np.ndarray
    poses: np.ndarray | None
    joint_columns: tuple[str, ...]
    joint_units: tuple[str | None, ...]
    source: str
    rows: np.ndarray
    joint_positions: tuple[int, ...] = ()
    measure: np.ndarray | None = None

    def file_order(self) -> np.ndarray:
        """Indices of the model's joints in the order of the file's joint columns."""
        if not self.joint_positions:
            return np.arange(len(self.joint_columns))
        return np.argsort(self.joint_positions, kind="stable")


def load_targets(path: str | os.PathLike, model: RobotModel) -> Targets:
    """Read a TARGETS file (format in the module docstring) for ``model``."""
    require_model(model)
    t = read_table(path)
    cols = classify(t, model, mode="targets")
    t.load(cols.text_columns)
    q = joint_matrix(t, model, cols)
    measure = measure_flags(t, cols.measure)
    poses = None
    if cols.pos is not None:
        poses = np.tile(np.eye(4), (len(q), 1, 1))
        poses[:, :3, :3] = rotations(t, cols)
        poses[:, :3, 3] = positions(t, cols)
        _check_positions(t, cols, poses[:, :3, 3])
    return Targets(q=q, poses=poses, joint_columns=tuple(t.header[c] for c in cols.joints),
                   joint_units=tuple(cols.joint_unit), source=t.source, rows=np.array(t.lines),
                   joint_positions=tuple(cols.joints), measure=measure)


def _check_positions(t: Table, cols: Columns, p: np.ndarray) -> None:
    """Refuse (DataError naming the file, line and column) a desired position beyond
    :data:`~poecal.kinematics.values.MAX_COORDINATE` metres, the rule of the IK's
    targets, so that it is named here and not as an IK row."""
    bad = first_bad_value(p)
    if bad is not None:
        r, k, _ = bad
        raise DataError(f"column {t.header[cols.pos[k]]!r} is {t.rows[r][cols.pos[k]]} "
                        f"({p[r, k]:g} m), beyond ±{MAX_COORDINATE:g} m",
                        source=t.source, where=f"line {t.lines[r]}")


COLUMNS_AFTER_JOINTS = ("position_error", "rotation_error", "status", "compensated")


def compensation_csv(targets: Targets, result: IKResult) -> str:
    """CSV text of the compensated readings (format in the module docstring): the
    joint columns in the file's order, names and units."""
    order = targets.file_order()
    q = np.column_stack([from_si(result.q[:, k], targets.joint_units[k]) for k in order])
    flags = [] if targets.measure is None else ["measure"]
    header = [targets.joint_columns[k] for k in order] + flags + list(COLUMNS_AFTER_JOINTS)
    return csv_text(header, ([*q[i], *([] if targets.measure is None
                                       else [int(targets.measure[i])]),
                              result.position_error[i], result.rotation_error[i],
                              result.reasons[i] or "reached", int(result.reached[i])]
                             for i in range(len(q))))


def dump_compensation(targets: Targets, result: IKResult, path: str | os.PathLike, *,
                      inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write :func:`compensation_csv` to ``path`` atomically."""
    require_path(path)
    return atomic_write_text(path, compensation_csv(targets, result), inputs=inputs)
