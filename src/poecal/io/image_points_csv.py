"""The pixel file: where a camera saw each target point, with the robot's joint readings.

What ``poecal detect`` writes and the image-point reader of
:mod:`poecal.io.measurements_csv` reads (a measurement file of image points).

Format
------
UTF-8 text, ``,`` between cells, ``\\n`` line ends; a header row, then one row per
detected point::

    <joint 1>,...,<joint n>,image,point,u,v[,sigma_pixel]
    0.1,-1.2,...,img_001.png,0,312.48213,240.1177

* the joint columns, named after the model's joints (or ``q1..qn``), in the model's
  order: the readings at which the image was taken, in rad (m for a prismatic joint),
  each written with ``repr`` (the shortest text that reads back as the same double);
  every row of one image has the same readings;
* ``image``: the image's label, its file name (``img_001.png``; no folder);
* ``point``: the target point's id (:mod:`poecal.geometry.target`: ``"0"``, ``"1"``, ...
  for a board's corners, the user's names for a target of points);
* ``u``, ``v``: the pixel where the point was seen, written with ``repr``; OpenCV's
  convention: ``(0, 0)`` is the centre of the top-left pixel, ``u`` to the right
  (columns), ``v`` down (rows);
* ``sigma_pixel`` (when given): the standard deviation of ``u`` and of ``v``, pixels.

A label (an image name, a point id, a joint name) with a ``,`` or a ``"`` is quoted
(``"a,b.png"``; ``""`` is a quote inside), as :mod:`poecal.io.csv_table` reads it.  A
label that could not be read back as written is refused (a
:class:`~poecal.errors.DataError` naming it): empty, with spaces at its ends (cells are
read stripped) or with a control character (a row must end on its line).  Rows are in
the order given (``poecal detect``: image by image, each image's points in id order).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from poecal.data.measurements import MIN_SIGMA
from poecal.errors import DataError
from poecal.io.atomic import atomic_write_text
from poecal.io.csv_columns import normalize_name
from poecal.io.csv_table import csv_text
from poecal.kinematics.checks import require_array, require_names, require_path, type_error
from poecal.kinematics.values import MAX_COORDINATE

__all__ = ["write_image_points", "image_points_csv", "PIXEL_COLUMNS", "check_label"]

#: The columns after the joints, in order (``sigma_pixel`` only when given).
PIXEL_COLUMNS = ("image", "point", "u", "v", "sigma_pixel")


def write_image_points(path: str | os.PathLike, joint_names: Sequence[str], q: ArrayLike,
                       image: Sequence[str], point: Sequence[str], uv: ArrayLike, *,
                       sigma_pixel: ArrayLike | float | None = None,
                       inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write the pixel file (module docstring) atomically; returns the path written.

    Parameters
    ----------
    path : str or os.PathLike
        The file (never one of ``inputs``).
    joint_names : sequence of str, length n
        The joint columns' names.
    q : array_like, shape (M, n)
        Each row's joint readings, rad (m for prismatic joints).
    image, point : sequence of str, length M
        Each row's image label and target point id.
    uv : array_like, shape (M, 2)
        Each row's pixel ``(u, v)`` (OpenCV's convention, module docstring).
    sigma_pixel : float or array_like of shape (M,), optional
        The pixels' standard deviation (positive, px): one for all rows or one per row.

    Raises
    ------
    DataError
        A shape that does not match, a value that is not finite, a label that would not
        read back.
    """
    require_path(path)
    text = image_points_csv(joint_names, q, image, point, uv, sigma_pixel=sigma_pixel)
    return atomic_write_text(path, text, inputs=inputs)


def image_points_csv(joint_names: Sequence[str], q: ArrayLike, image: Sequence[str],
                     point: Sequence[str], uv: ArrayLike, *,
                     sigma_pixel: ArrayLike | float | None = None) -> str:
    """The text of :func:`write_image_points` (same arguments, without the path)."""
    names = _names(joint_names)
    q = require_array(q, "q", (None, len(names)), what="joint readings (rad or m)")
    m = len(q)
    images = _labels(image, m, "image")
    points = _labels(point, m, "point")
    uv = require_array(uv, "uv", (m, 2), what="pixels")
    header = [*names, *PIXEL_COLUMNS[:4]]
    cols: list[list] = [*(q.T.tolist()), images, points, uv[:, 0].tolist(), uv[:, 1].tolist()]
    if sigma_pixel is not None:
        header.append(PIXEL_COLUMNS[4])
        cols.append(_sigmas(sigma_pixel, m).tolist())
    return csv_text(header, zip(*cols, strict=True))


def _names(joint_names: object) -> list[str]:
    names = require_names(joint_names, "joint_names")
    if not names:
        raise DataError("expected the joint columns' names, got none", where="joint_names")
    taken = {normalize_name(c) for c in PIXEL_COLUMNS}
    for k, name in enumerate(names):
        check_label(name, f"joint_names[{k}]")
        if normalize_name(name) in taken:
            raise DataError(f"a joint named {name!r} would read as the pixel file's column "
                            f"{normalize_name(name)!r}", where=f"joint_names[{k}]")
        if name in names[:k]:
            raise DataError(f"joint name {name!r} is given twice", where=f"joint_names[{k}]")
    return names


def _labels(labels: object, m: int, arg: str) -> list[str]:
    if isinstance(labels, (str, bytes)) or not isinstance(labels, (Sequence, np.ndarray)):
        raise type_error(labels, arg, "a sequence of labels (str), one per row")
    out = list(labels)
    if len(out) != m:
        raise DataError(f"expected {m} labels (one per row of q), got {len(out)}", where=arg)
    for i, s in enumerate(out):
        if not isinstance(s, str):
            raise type_error(s, f"{arg}[{i}]", "a label (str)")
    for s in dict.fromkeys(out):  # each distinct label checked once
        check_label(s, arg)
    return out


def check_label(s: str, where: str) -> None:
    """Refuse (DataError at ``where``) a label the file would not read back as written."""
    if not s or s != s.strip() or not s.isprintable():
        raise DataError(f"the label {s!r} would not read back as written (empty, spaces at "
                        "its ends, or a control character)", where=where)


def _sigmas(sigma: object, m: int) -> np.ndarray:
    a = np.asarray(require_array(np.broadcast_to(_real(sigma), (m,)) if np.ndim(sigma) == 0
                                 else sigma, "sigma_pixel", (m,), what="pixels"))
    bad = np.flatnonzero(~((a >= MIN_SIGMA) & (a <= MAX_COORDINATE)))  # as Measurements
    if bad.size:
        raise DataError(f"entry {bad[0]} is {a[bad[0]]:g}: a sigma is from {MIN_SIGMA:g} to "
                        f"{MAX_COORDINATE:g} px", where="sigma_pixel")
    return a


def _real(x: object) -> float:
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer,
                                                              np.floating)):
        raise type_error(x, "sigma_pixel", "a number or one per row")
    return float(x)
