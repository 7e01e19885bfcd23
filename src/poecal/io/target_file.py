"""The target file (``TARGET.yaml``): the calibration target a camera sees.

One target per file, one of three kinds (their frames and point ids:
:mod:`poecal.geometry.target`)::

    checkerboard: {cols: 9, rows: 6, square: 0.025}   # inner corners, square side

    charuco: {cols: 7, rows: 5, square: 0.04, marker: 0.03, dictionary: DICT_5X5_100}
    #  cols x rows SQUARES (OpenCV's CharucoBoard size, not inner corners); the ArUco
    #  dictionary by OpenCV's name (any case); optional legacy: true for boards in the
    #  layout of OpenCV before 4.6 and of calib.io (different for an even number of rows)

    points:                       # named points in the target's frame
      A: [0.0, 0.0, 0.0]
      B: [0.2, 0.0, 0.0]
      ...

    unit: mm                      # optional, top level: square, marker and points in mm

Lengths are metres unless ``unit: mm``.  Read strictly (:mod:`poecal.io._schema`: a key
given twice, an unknown or missing key, a number in quotes); every problem is a one-line
:class:`~poecal.errors.DataError` naming the file and the field
(``target.yaml: charuco.marker: ...``):

* ``cols``, ``rows``: whole numbers, at least 3 (a checkerboard's inner corners: OpenCV
  finds no smaller pattern; a ChArUco board's squares: 4 inner corners, not on a line);
* a checkerboard with both ``cols`` and ``rows`` even or both odd warns
  (:class:`~poecal.io.TargetWarning`): it looks the same turned half a turn, and OpenCV
  numbers its corners from either end (the same physical corner gets two ids in images
  taken half a turn apart); keep its orientation within a quarter turn over the images,
  or use one even and one odd count (9 x 6), or ChArUco;
* ``square``, ``marker``: positive, at most 1e6 m, the marker smaller than the square;
* ``dictionary``: one of OpenCV's predefined ArUco dictionaries, with at least as many
  markers as the board has white squares;
* ``points``: at least 4, each a list of 3 finite numbers of at most 1e6 m, not all on
  one line; ids are text (``1`` is ``"1"``), unique, not empty and without spaces at
  their ends (a pixel file's cells are read stripped).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from poecal.data.kinds.pixel import MIN_VIEW_POINTS
from poecal.errors import DataError, ModelError
from poecal.geometry.target import (
    DICTIONARIES,
    KINDS,
    Target,
    charuco,
    checkerboard,
    dictionary_name,
    point_target,
)
from poecal.io._schema import LENGTH_UNITS, Reader, read_document
from poecal.io._warnings import TargetWarning
from poecal.kinematics.values import MAX_COORDINATE

__all__ = ["load_target", "target_from_dict"]

_KEYS = {
    "checkerboard": (("cols", "rows", "square"), ()),
    "charuco": (("cols", "rows", "square", "marker", "dictionary"), ("legacy",)),
}


class _TargetReader(Reader):
    """The schema's checks, failing with DataError (a target is data, not a model)."""

    def __init__(self, source: str, scale: float):
        super().__init__(source)
        self.scale = scale

    def error(self, message: str, where: str | None) -> DataError:
        return DataError(message, source=self.source, where=where)

    def count(self, value: Any, where: str, what: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(f"expected a whole number of {what}, got {_shown(value)}", where)
        if value < 3:
            raise self.error(f"must be at least 3 {what}, got {value}", where)
        if value > 10_000:
            raise self.error(f"{value} {what} is no printed board's", where)
        return value

    def length(self, value: Any, where: str) -> float:
        x = self.number(value, where) * self.scale
        if abs(x) > MAX_COORDINATE:
            raise self.error(f"{x:g} m is beyond {MAX_COORDINATE:g} m: no target is that big",
                             where)
        return x

    def positive(self, value: Any, where: str) -> float:
        x = self.length(value, where)
        if not x > 0.0:
            raise self.error(f"must be a positive length, got {value!r}", where)
        return x


def _shown(value: Any) -> str:
    return f"the string {value!r}" if isinstance(value, str) else repr(value)


def load_target(path: str | os.PathLike) -> Target:
    """The target of a ``TARGET.yaml`` (or ``.json``) file, or of a
    :class:`~poecal.io.Source` (module docstring).

    Raises
    ------
    DataError
        One line naming the file and the field.
    """
    source = os.fspath(path)
    try:
        doc = read_document(path)
    except ModelError as e:
        raise DataError(e.message, source=e.source, where=e.where) from None
    return target_from_dict(doc, source=source)


def target_from_dict(doc: Any, *, source: str = "<target>") -> Target:
    """A target from its parsed document (module docstring); ``source`` names it in
    messages."""
    r = _TargetReader(source, 1.0)
    d = r.mapping(doc, None)
    r.keys(d, None, optional=(*KINDS, "unit"))
    kinds = [k for k in KINDS if k in d]
    if len(kinds) != 1:
        got = " and ".join(kinds) if kinds else "none"
        raise r.error(f"give one target: checkerboard, charuco or points (got {got})", None)
    unit = d.get("unit", "m")
    if unit not in LENGTH_UNITS:
        raise r.error(f"unknown length unit {unit!r}; use one of {', '.join(LENGTH_UNITS)}",
                      "unit")
    r.scale = LENGTH_UNITS[unit]
    kind = kinds[0]
    try:
        if kind == "points":
            return _points(r, d[kind])
        return _board(r, kind, r.mapping(d[kind], kind))
    except DataError as e:
        if e.source is not None:
            raise
        # a check of poecal.geometry.target past the reader's own: name the field
        raise r.error(e.message, f"{kind}.{e.where}" if e.where else kind) from None


def _board(r: _TargetReader, kind: str, d: Mapping[str, Any]) -> Target:
    required, optional = _KEYS[kind]
    r.keys(d, kind, required=required, optional=optional)
    what = "inner corners" if kind == "checkerboard" else "squares"
    cols = r.count(d["cols"], f"{kind}.cols", what)
    rows = r.count(d["rows"], f"{kind}.rows", what)
    square = r.positive(d["square"], f"{kind}.square")
    if kind == "checkerboard":
        if (cols - rows) % 2 == 0:
            parity = "even" if cols % 2 == 0 else "odd"
            warnings.warn(TargetWarning(
                f"{r.source}: checkerboard: a {cols} x {rows} checkerboard (both {parity}) "
                "looks the same turned half a turn: OpenCV numbers its corners from either "
                "end, so keep the board within a quarter turn of one orientation in every "
                "image, or use one even and one odd count of inner corners "
                f"({cols} x {rows + 1}, say) or a ChArUco board"), stacklevel=3)
        return checkerboard(cols, rows, square, source=r.source)
    marker = r.positive(d["marker"], f"{kind}.marker")
    if not marker < square:
        raise r.error(f"the marker ({d['marker']!r}) must be smaller than the square "
                      f"({d['square']!r}) it is printed in", f"{kind}.marker")
    name = dictionary_name(d["dictionary"])
    if name is None:
        raise r.error(f"unknown ArUco dictionary {d['dictionary']!r}; OpenCV's are "
                      f"{', '.join(DICTIONARIES)}", f"{kind}.dictionary")
    legacy = d.get("legacy", False)
    if not isinstance(legacy, bool):
        raise r.error(f"expected true or false, got {_shown(legacy)}", f"{kind}.legacy")
    return charuco(cols, rows, square, marker, name, legacy=legacy, source=r.source)


def _points(r: _TargetReader, spec: Any) -> Target:
    d = r.mapping(spec, "points")
    ids: list[str] = []
    seen: dict[str, Any] = {}
    pts = np.empty((len(d), 3))
    for k, (key, value) in enumerate(d.items()):
        where = f"points.{key}"
        if isinstance(key, bool) or not isinstance(key, (str, int)):
            raise r.error(f"a point id is text or a whole number, got {key!r}; write it in "
                          "quotes", where)
        name = str(key)
        if not name.strip() or name != name.strip() or not name.isprintable():
            raise r.error(f"point id {name!r} is empty, has spaces at its ends or a control "
                          "character, which a pixel file's cells cannot hold as written", where)
        if name in seen:
            raise r.error(f"point id {name!r} is given twice ({seen[name]!r} and {key!r})",
                          where)
        seen[name] = key
        v = r.vector(value, 3, where)
        pts[k] = [r.length(x, f"{where}[{i}]") for i, x in enumerate(v)]
        ids.append(name)
    if len(ids) < MIN_VIEW_POINTS:
        raise r.error(f"a target of points needs at least {MIN_VIEW_POINTS} points, got "
                      f"{len(ids)}: a camera's pose from one view needs {MIN_VIEW_POINTS}",
                      "points")
    spread = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    if not spread[1] > max(1e-9 * spread[0], 1e-12):  # the second axis of their spread
        raise r.error("the points are all on one line: a camera's pose about that line "
                      "cannot be found from them", "points")
    return point_target(ids, pts, source=r.source)
