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

Any other column is an error.

Compensated file
----------------
The same joint columns, with the same names, units and order as the input, holding
the corrected readings; then ``position_error`` (m) and ``rotation_error`` (rad) of
the model at the corrected readings against the desired pose, and ``status``:
``reached``, or why the row was not (``blocked by the limit of joint ...``, ``at a
singularity ...``, ``not reached ...``).  One row per input row, in order.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poecal.calibration.measurements import require_model
from poecal.io.atomic import atomic_write_text
from poecal.io.csv_columns import classify, from_si
from poecal.io.csv_table import csv_text, read_table
from poecal.io.csv_values import joint_matrix, positions, rotations
from poecal.kinematics.ik import IKResult
from poecal.kinematics.model import RobotModel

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
        ``"deg"``, ``"mm"`` or None (SI) per joint column.
    source : str
    rows : ndarray of int
        1-based line numbers of the rows.
    """

    q: np.ndarray
    poses: np.ndarray | None
    joint_columns: tuple[str, ...]
    joint_units: tuple[str | None, ...]
    source: str
    rows: np.ndarray


def load_targets(path: str | os.PathLike, model: RobotModel) -> Targets:
    """Read a TARGETS file (format in the module docstring) for ``model``."""
    require_model(model)
    t = read_table(path)
    cols = classify(t, model, mode="targets")
    t.load(cols.text_columns)
    q = joint_matrix(t, model, cols)
    poses = None
    if cols.pos is not None:
        poses = np.tile(np.eye(4), (len(q), 1, 1))
        poses[:, :3, :3] = rotations(t, cols)
        poses[:, :3, 3] = positions(t, cols)
    return Targets(q=q, poses=poses, joint_columns=tuple(t.header[c] for c in cols.joints),
                   joint_units=tuple(cols.joint_unit), source=t.source, rows=np.array(t.lines))


def compensation_csv(targets: Targets, result: IKResult) -> str:
    """CSV text of the compensated readings (format in the module docstring)."""
    q = np.column_stack([from_si(result.q[:, k], u) for k, u in enumerate(targets.joint_units)])
    return csv_text(list(targets.joint_columns) + ["position_error", "rotation_error", "status"],
                    ([*q[i], result.position_error[i], result.rotation_error[i],
                      result.reasons[i] or "reached"] for i in range(len(q))))


def dump_compensation(targets: Targets, result: IKResult, path: str | os.PathLike, *,
                      inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write :func:`compensation_csv` to ``path`` atomically."""
    return atomic_write_text(path, compensation_csv(targets, result), inputs=inputs)
