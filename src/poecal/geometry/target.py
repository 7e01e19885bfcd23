"""Calibration targets: the points a camera sees, in the target's own frame.

A :class:`Target` is a set of named points (``ids``, text) with their positions
(``points``, metres) in the target frame, and, for a printed board, what the detection
(:mod:`poecal.io.detection`, OpenCV) needs to find it: the board's size, its squares and
markers.  Three kinds, each in OpenCV's own frame, so that the points here are the object
points OpenCV would use for the same board:

``checkerboard`` (:func:`checkerboard`)
    ``cols`` x ``rows`` *inner* corners, spaced ``square`` metres: the pattern
    ``cv2.findChessboardCorners(image, (cols, rows))`` finds.  Point ``k`` (id ``"k"``)
    is the ``k``-th corner that function returns: row-major from the first corner,
    ``k = r * cols + c``, at ``(c * square, r * square, 0)``.  The frame: origin at the
    first corner, x along the first row (towards corner 1), y from row to row (towards
    corner ``cols``), z = x × y, into the board (away from a camera that sees x to the
    right and y down).  OpenCV tells the two ends of the board apart by the colours of
    the squares only when one of ``cols``, ``rows`` is even and the other odd (9 x 6):
    a board with both even or both odd (8 x 6, 9 x 7) looks the same turned half a turn,
    and its corners come numbered from either end (see :attr:`Target.symmetric`).
``charuco`` (:func:`charuco`)
    OpenCV's ``cv2.aruco.CharucoBoard((cols, rows), square, marker, dictionary)``:
    ``cols`` x ``rows`` *squares* (not inner corners), ArUco markers of side ``marker``
    in the white squares.  Point ``k`` is ChArUco corner id ``k`` (the ids
    ``CharucoDetector.detectBoard`` returns), the inner corner ``c = k % (cols - 1)``,
    ``r = k // (cols - 1)`` at ``((c + 1) * square, (r + 1) * square, 0)``: the
    board's ``getChessboardCorners()``.  The frame: origin at the board's outer corner
    next to square (0, 0) (the top-left corner of ``CharucoBoard.generateImage``), x
    along the ``cols`` squares, y along the ``rows``, z = x × y into the board.  The
    markers identify every corner, so a partly seen board is still numbered right.
    ``legacy``: the marker layout of OpenCV before 4.6 (and of calib.io's boards), which
    differs for an even number of rows (``CharucoBoard.setLegacyPattern``).
``points`` (:func:`point_target`)
    Any points with names of the user's (a fixture, reflectors), in the user's frame.

Nothing here imports OpenCV; ``tests/io/test_target_file.py`` checks the points and
their order against it.
"""

from __future__ import annotations

import operator
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics.checks import require_array, require_count, require_number

__all__ = ["Target", "KINDS", "DICTIONARIES", "checkerboard", "charuco", "point_target",
           "dictionary_name"]

KINDS = ("checkerboard", "charuco", "points")

#: OpenCV's predefined ArUco dictionaries (``cv2.aruco.DICT_...``) and how many markers
#: each has: a ChArUco board needs one marker per white square.
DICTIONARIES: dict[str, int] = {
    **{f"DICT_{b}X{b}_{n}": n for b in (4, 5, 6, 7) for n in (50, 100, 250, 1000)},
    "DICT_ARUCO_ORIGINAL": 1024,
    "DICT_APRILTAG_16h5": 30,
    "DICT_APRILTAG_25h9": 35,
    "DICT_APRILTAG_36h10": 2320,
    "DICT_APRILTAG_36h11": 587,
    "DICT_ARUCO_MIP_36h12": 250,
}
_BY_UPPER = {k.upper(): k for k in DICTIONARIES}


def dictionary_name(name: str) -> str | None:
    """OpenCV's spelling of the ArUco dictionary ``name`` (any case: ``dict_5x5_100`` is
    ``DICT_5X5_100``), or None if OpenCV has no such predefined dictionary."""
    return _BY_UPPER.get(name.upper()) if isinstance(name, str) else None


@dataclass(frozen=True, eq=False)
class Target:
    """Named points in a target frame, and the board they are on.

    Attributes
    ----------
    kind : {"checkerboard", "charuco", "points"}
    ids : tuple of str
        The points' names: ``"0"``, ``"1"``, ... on a board (the corner numbers of the
        module docstring), the user's names for ``points``.
    points : ndarray, shape (P, 3)
        Metres, in the target frame (module docstring); read-only.
    cols, rows : int or None
        A board's inner corners (checkerboard) or squares (ChArUco) along x and y.
    square, marker : float or None
        A board's square side and (ChArUco) marker side, metres.
    dictionary : str or None
        A ChArUco board's ArUco dictionary (OpenCV's name, ``"DICT_5X5_100"``).
    legacy : bool
        A ChArUco board in the marker layout of OpenCV before 4.6.
    source : str
        Where the target was read from, for messages (``""``: made in code).
    """

    kind: str
    ids: tuple[str, ...]
    points: np.ndarray
    cols: int | None = None
    rows: int | None = None
    square: float | None = None
    marker: float | None = None
    dictionary: str | None = None
    legacy: bool = False
    source: str = ""
    _index: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise DataError(f"a target is one of {', '.join(KINDS)}, got {self.kind!r}",
                            where="kind")
        if isinstance(self.ids, str) or not all(isinstance(i, str) for i in self.ids):
            raise TypeError("ids: expected a sequence of point names (str)")
        ids = tuple(self.ids)
        pts = require_array(self.points, "points", (len(ids), 3), what="coordinates (m)")
        index: dict[str, int] = {}
        for k, name in enumerate(ids):
            if index.setdefault(name, k) != k:
                raise DataError(f"point id {name!r} is given twice", where="ids")
        pts.setflags(write=False)
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "_index", index)

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def is_board(self) -> bool:
        """Whether this is a printed board the detection can find (not ``points``)."""
        return self.kind != "points"

    @property
    def symmetric(self) -> bool:
        """A checkerboard that looks the same turned half a turn (``cols`` and ``rows``
        both even or both odd), whose corners OpenCV may number from either end."""
        return self.kind == "checkerboard" and (self.cols - self.rows) % 2 == 0

    def lookup(self, ids: Iterable[str | int]) -> np.ndarray:
        """The index into :attr:`points` of each id (an integer, as OpenCV's ChArUco ids
        come, is its decimal text; a float is a TypeError), ``-1`` for an id the target does
        not have.

        Returns
        -------
        ndarray of intp, shape (k,)
        """
        if isinstance(ids, (str, bytes)):
            raise TypeError(f"ids: expected a sequence of point ids, got the string {ids!r};"
                            f" write [{ids!r}]")
        get = self._index.get
        return np.fromiter((get(i if isinstance(i, str) else str(operator.index(i)), -1)
                            for i in ids), dtype=np.intp)


def _board_size(cols: object, rows: object, least: int) -> tuple[int, int]:
    return require_count(cols, "cols", least), require_count(rows, "rows", least)


def checkerboard(cols: int, rows: int, square: float, *, source: str = "") -> Target:
    """A checkerboard of ``cols`` x ``rows`` inner corners (at least 3 each way, OpenCV's
    least), squares of ``square`` metres (module docstring)."""
    cols, rows = _board_size(cols, rows, 3)
    square = _length(square, "square")
    k = np.arange(cols * rows)
    pts = np.column_stack([(k % cols) * square, (k // cols) * square, np.zeros(k.size)])
    return Target("checkerboard", tuple(str(i) for i in k), pts, cols, rows, square,
                  source=source)


def charuco(cols: int, rows: int, square: float, marker: float, dictionary: str, *,
            legacy: bool = False, source: str = "") -> Target:
    """OpenCV's ChArUco board of ``cols`` x ``rows`` squares (at least 3 each way: 4 inner
    corners, not all on a line), ``square`` and ``marker`` sides in metres (the marker
    the smaller), markers of the ArUco ``dictionary`` (module docstring)."""
    cols, rows = _board_size(cols, rows, 3)
    square = _length(square, "square")
    marker = _length(marker, "marker")
    if not marker < square:
        raise DataError(f"the marker ({marker:g} m) must be smaller than the square "
                        f"({square:g} m) it is printed in", where="marker")
    name = dictionary_name(dictionary)
    if name is None:
        raise DataError(f"unknown ArUco dictionary {dictionary!r}; OpenCV's are "
                        f"{', '.join(DICTIONARIES)}", where="dictionary")
    markers = cols * rows // 2
    if markers > DICTIONARIES[name]:
        raise DataError(f"a {cols} x {rows} board has {markers} markers, the dictionary {name} "
                        f"only {DICTIONARIES[name]}: choose a larger one", where="dictionary")
    if not isinstance(legacy, bool):
        raise TypeError(f"legacy: expected True or False, got {legacy!r}")
    k = np.arange((cols - 1) * (rows - 1))
    pts = np.column_stack([(k % (cols - 1) + 1) * square, (k // (cols - 1) + 1) * square,
                           np.zeros(k.size)])
    return Target("charuco", tuple(str(i) for i in k), pts, cols, rows, square, marker, name,
                  legacy, source)


def point_target(ids: Sequence[str], points: ArrayLike, *, source: str = "") -> Target:
    """Points named ``ids`` at ``points`` (``(P, 3)``, metres) in the user's frame."""
    return Target("points", tuple(ids), points, source=source)


def _length(x: object, arg: str) -> float:
    v = require_number(x, arg, 0.0, unit="m")
    if not v > 0.0:
        raise DataError(f"must be a positive length in metres, got {v:g}", where=arg)
    return v
