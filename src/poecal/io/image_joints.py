"""The joint readings of each image: a joint file matched to the images of ``poecal detect``.

A joint file as :func:`poecal.io.load_joints` reads (the model's joint names or ``q1..qn``,
units in the names, ``#`` comments, a ``measure`` column whose ``0`` rows are left out);
without a model the joint columns must be ``q1..qn`` (in rad, or ``_deg``; ``_mm`` or
``_m`` make a joint prismatic).  Each image gets a row:

* with an ``image`` column (also ``image_name``, ``file``, ``file_name``, ``filename``):
  the row whose cell is the image's file name (a folder in the cell is ignored), else the
  one whose cell, without its extension, is the image's name without its extension
  (``img_001`` or ``img_001.jpg`` for ``img_001.png``).  A row may go with no image (it
  was not given); an image without a row, a name on two rows, or two images on one row
  is an error naming them;
* without one: row ``i`` is the ``i``-th image in the order given, and the counts must
  be equal.

Every problem is a one-line :class:`~poecal.errors.DataError` naming the joint file (and
its line) or the image.  The images are named as the pixel file names them
(:func:`poecal.io.detection.image_label`: the file name).
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import PurePath

import numpy as np

from poecal.errors import DataError
from poecal.io.csv_columns import classify, normalize_name, split_unit
from poecal.io.csv_measure import skip_vias
from poecal.io.csv_table import Table, check_widths, csv_text, read_table
from poecal.io.csv_values import joint_matrix
from poecal.io.detection import image_labels
from poecal.io.source import Source
from poecal.kinematics.checks import require_model
from poecal.kinematics.model import Joint, RobotModel

__all__ = ["ImageJoints", "load_image_joints", "IMAGE_COLUMNS"]

#: The names of a joint file's image column (normalized: lower case, ``_``).
IMAGE_COLUMNS = ("image", "image_name", "file", "file_name", "filename")
_Q = re.compile(r"q([1-9][0-9]*)")


@dataclass(frozen=True, eq=False)
class ImageJoints:
    """Each image's joint readings (module docstring).

    Attributes
    ----------
    joint_names : tuple of str
        The model's joint names (``q1..qn`` without a model).
    q : ndarray, shape (I, n)
        The readings of each image, in the order of the images; rad (m for prismatic).
    lines : tuple of int
        The joint file's line of each image's row.
    matched_by : {"image column", "order"}
    source : str
        The joint file.
    """

    joint_names: tuple[str, ...]
    q: np.ndarray
    lines: tuple[int, ...]
    matched_by: str
    source: str


def load_image_joints(path: str | os.PathLike, images: Sequence[str | os.PathLike],
                      model: RobotModel | None = None) -> ImageJoints:
    """The joint readings of each of ``images`` from the joint file ``path`` (module
    docstring), for ``model`` (None: ``q1..qn`` columns).

    Raises
    ------
    DataError
        One line naming the file (and line) or the image and the problem.
    """
    if model is not None:
        require_model(model)
    labels = image_labels(images)
    t = read_table(path)
    col = _image_column(t)
    cells: dict[int, str] = {}
    if col is not None:
        check_widths(t)
        cells = {line: row[col] for line, row in zip(t.lines, t.rows)}
        t = _without(t, col)
    model = _stand_in(t) if model is None else model
    cols = classify(t, model, mode="joints")
    t.load(cols.text_columns)
    skip_vias(t, cols.measure)
    q = joint_matrix(t, model, cols, limits=True)
    lines = list(t.lines)
    if col is None:
        if len(lines) != len(labels):
            raise DataError(f"has {len(lines)} rows of joint readings and {len(labels)} images "
                            "were given: without an image column the i-th row is the i-th "
                            "image's; give as many, or add an image column naming each row's "
                            "image", source=t.source)
        rows = list(range(len(labels)))
    else:
        rows = _match(labels, [cells[k] for k in lines], lines, t.source)
    q = q[rows]
    q.setflags(write=False)
    return ImageJoints(tuple(model.joint_names), q, tuple(lines[r] for r in rows),
                       "order" if col is None else "image column", t.source)


def _image_column(t: Table) -> int | None:
    found = [c for c, h in enumerate(t.header) if normalize_name(h) in IMAGE_COLUMNS]
    where = f"line {t.header_line}"
    if len(found) > 1:
        a, b = (t.header[c] for c in found[:2])
        raise DataError(f"columns {a!r} and {b!r} are both the image column; keep one",
                        source=t.source, where=where)
    if found and split_unit(t.header[found[0]])[1] is not None:
        raise DataError(f"column {t.header[found[0]]!r}: the image column has no unit; name it "
                        "image", source=t.source, where=where)
    return found[0] if found else None


def _without(t: Table, col: int) -> Table:
    """``t`` without column ``col``, each row on its own line as before (so that every
    message names the file's own lines)."""
    lines = [""] * max(t.header_line, *t.lines)
    header = t.header[:col] + t.header[col + 1:]
    lines[t.header_line - 1] = csv_text(header, ())[:-1]
    for line, row in zip(t.lines, t.rows):
        cells = row[:col] + row[col + 1:]
        if not any(cells) or cells[0].startswith("#"):  # would read as a blank or comment
            raise DataError(f"column {header[0]!r}: {cells[0]!r} is not a number",
                            source=t.source, where=f"line {line}")
        lines[line - 1] = csv_text(cells, ())[:-1]
    return read_table(Source(t.source, ("\n".join(lines) + "\n").encode()))


def _stand_in(t: Table) -> RobotModel:
    """Without a model: joints ``q1..qn`` from the header (prismatic where the unit is a
    length), for the joint reader."""
    units: dict[int, str | None] = {}
    for h in t.header:
        key = normalize_name(h)
        m = _Q.fullmatch(key)
        if key == "measure":
            continue
        if m is None:
            raise DataError(f"column {h!r}: without a robot model the joint columns are "
                            "q1..qn; give the model whose joints the file names",
                            source=t.source, where=f"line {t.header_line}")
        units[int(m.group(1))] = split_unit(h)[1]
    k = next(k for k in range(1, len(units) + 2) if k not in units)
    if not units or k <= max(units):
        raise DataError(f"no joint column q{k}: the joint columns are q1..qn",
                        source=t.source, where=f"line {t.header_line}")
    joints = tuple(Joint(f"q{k}", "prismatic", (0, 0, 0, 0, 0, 1)) if units[k] in ("m", "mm")
                   else Joint(f"q{k}", "revolute", (0, 0, 1, 0, 0, 0)) for k in sorted(units))
    return RobotModel(joints, np.eye(4), name=f"q1..q{len(joints)}")


def _match(labels: list[str], cells: list[str], lines: list[int], source: str) -> list[int]:
    """The row of each image: by file name, else by the name without its extension."""
    by_name: dict[str, int] = {}
    by_stem: dict[str, list[int]] = {}
    for r, cell in enumerate(cells):
        if not cell:
            raise DataError("empty image cell: name the image taken at this row", source=source,
                            where=f"line {lines[r]}")
        name = re.split(r"[\\/]", cell)[-1]
        if name in by_name:
            raise DataError(f"the image {name!r} is named again (also line "
                            f"{lines[by_name[name]]})", source=source, where=f"line {lines[r]}")
        by_name[name] = r
        by_stem.setdefault(PurePath(name).stem, []).append(r)
    rows: list[int] = []
    taken: dict[int, str] = {}
    for label in labels:
        r = by_name.get(label)
        if r is None:
            stem = PurePath(label).stem
            hits = by_stem.get(stem, [])
            if len(hits) > 1:
                raise DataError(f"the image {label!r} matches lines {lines[hits[0]]} and "
                                f"{lines[hits[1]]} by its name without extension {stem!r}: "
                                "write its file name in full", source=source)
            if not hits:
                raise DataError(f"no row for the image {label!r} in the image column (by file "
                                "name, or by name without extension)", source=source)
            r = hits[0]
        if r in taken:
            raise DataError(f"the images {taken[r]!r} and {label!r} both match this row",
                            source=source, where=f"line {lines[r]}")
        taken[r] = label
        rows.append(r)
    return rows
