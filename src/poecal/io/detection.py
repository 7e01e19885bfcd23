"""Finding a calibration board in images with OpenCV: each corner's pixel.

What ``poecal detect`` does before it writes the pixel file
(:mod:`poecal.io.image_points_csv`).  OpenCV (``cv2``, the ``camera`` extra) is imported
only inside the functions that need it; without it they raise a one-line
:class:`~poecal.errors.PoecalError` saying how to install it.

Detection (:func:`detect_target`)
---------------------------------
Each image is read once (its bytes, then ``cv2.imdecode`` in grey levels: any format
OpenCV reads, any file name); a file that is missing or is no image is a
:class:`~poecal.errors.DataError` naming it, and so is an image whose size is not the
camera's.  Its label is its file name (no folder), which must be unique among the images.

* **checkerboard**: ``cv2.findChessboardCorners(image, (cols, rows))`` with OpenCV's
  default adaptive threshold and normalization and ``CALIB_CB_FAST_CHECK`` (an image
  without a board is turned down quickly).  The whole pattern is found or nothing: a
  checkerboard whose corners are partly outside the image is not found.
* **charuco**: ``cv2.aruco.CharucoDetector`` on OpenCV's ``CharucoBoard`` (the target's
  size, square, marker, dictionary and legacy layout) with its default parameters: the
  ChArUco corners between two found markers, each named by its id, so a partly seen
  board gives the corners it shows ("partly found: 13 of 24 points").

Then every corner is refined by ``cv2.cornerSubPix`` (termination: 100 iterations or a
step below 0.001 px).  Its search window (``2 w + 1`` pixels square) must hold only the
corner's own two edges: the next corner's edges (a checkerboard, a square away) or a
marker's border (ChArUco: ``(square - marker) / 2`` from the corner along both board
axes) in the window pull the corner off by tenths of a pixel.  So ``w`` is set per corner
from the board's scale there, ``s`` (px per metre: the smaller singular value of the
derivative, at the corner, of the homography from the board to the image, fitted to the
found corners and, for ChArUco, the found markers' corners): ``w = floor(s * clear -
1.5)`` (the gradient at the window's edge takes the pixel beyond it), from 1 to 11, with
``clear`` half a square (checkerboard) or that margin (ChArUco).  OpenCV's
CharucoDetector refines its corners with a window that can reach the markers (0.3-0.7 px
off on rendered images of a tilted board); refined again with this one they are within
about 0.1 px of the truth (``tests/cli/test_detect.py``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from poecal.errors import DataError, PoecalError, printable
from poecal.geometry.target import Target
from poecal.io.source import read_bytes
from poecal.kinematics.checks import require_path, require_type, type_error

__all__ = ["Detection", "detect_target", "image_label", "image_labels", "pixel_rows",
           "NEEDS_OPENCV"]

#: What a run without OpenCV is told.
NEEDS_OPENCV = "poecal detect needs OpenCV: pip install 'poecal[camera]'"
_WINDOW = (1, 11)      # the least and largest half-size w of cornerSubPix's window (px)
_ITERATIONS, _EPS = 100, 1e-3  # cornerSubPix stops after 100 steps or a step < 0.001 px
_Finder = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True, eq=False)
class Detection:
    """The target points found in one image.

    Attributes
    ----------
    image : str
        The image's label: its file name.
    path : str
        The image file as given.
    size : tuple of int
        ``(width, height)``, pixels.
    index : ndarray of intp, shape (k,)
        The points found, as indices into the target's ``points``, increasing.
    ids : tuple of str, length k
        Their ids.
    uv : ndarray, shape (k, 2)
        Their pixels (OpenCV's convention: ``(0, 0)`` the centre of the top-left pixel,
        u right, v down).
    total : int
        How many points the target has.
    """

    image: str
    path: str
    size: tuple[int, int]
    index: np.ndarray
    ids: tuple[str, ...]
    uv: np.ndarray
    total: int

    @property
    def found(self) -> bool:
        """Whether any point of the target was found."""
        return len(self.ids) > 0

    @property
    def note(self) -> str:
        """``""`` (all found), ``"not found"`` or ``"partly found: k of P points"``."""
        k = len(self.ids)
        if k == self.total:
            return ""
        return "not found" if k == 0 else f"partly found: {k} of {self.total} points"


def _opencv():
    try:
        import cv2
    except ImportError:
        raise PoecalError(NEEDS_OPENCV) from None
    return cv2


def image_label(path: str | os.PathLike) -> str:
    """An image's label in the pixel file: its file name, without the folder (a byte that
    is not UTF-8 as ``\\xNN``)."""
    return printable(os.path.basename(os.fspath(path)))


def image_labels(image_paths: Iterable[str | os.PathLike]) -> list[str]:
    """Each image's label (:func:`image_label`), checked: unique among the images, and one
    the pixel file can hold (no spaces at its ends, no control character)."""
    seen: dict[str, str | os.PathLike] = {}
    for p in _paths(image_paths):
        label = image_label(p)
        if not label or label != label.strip() or not label.isprintable():
            raise DataError("the file name has spaces at its ends or a control character, "
                            "which the pixel file cannot hold as the image's label: rename "
                            "the file", source=os.fspath(p))
        if label in seen:
            raise DataError(f"two images have the file name {label!r} ({os.fspath(seen[label])}"
                            " and this one): the pixel file names each image by its file "
                            "name; rename one", source=os.fspath(p))
        seen[label] = p
    return list(seen)


def _paths(image_paths: object) -> list[str | os.PathLike]:
    if isinstance(image_paths, (str, bytes, os.PathLike)):
        raise type_error(image_paths, "image_paths", "a list of image files",
                         f"write [{os.fspath(image_paths)!r}]")
    return [require_path(p, "image_paths") for p in image_paths]  # type: ignore[union-attr]


def detect_target(image_paths: Iterable[str | os.PathLike], target: Target, *,
                  size: tuple[int | None, int | None] | None = None) -> list[Detection]:
    """Find ``target`` (a checkerboard or ChArUco board) in each image (module docstring).

    Parameters
    ----------
    image_paths : iterable of str or os.PathLike
        The image files (or :class:`~poecal.io.Source` objects), each file name once.
    target : Target
        From :func:`poecal.io.load_target`; not a target of ``points``.
    size : tuple (width, height), optional
        The camera's image size in pixels (either may be None, unknown): an image of
        another size is an error.

    Returns
    -------
    list of Detection
        One per image, in order; an image where the board was not found has none of
        its points (``found`` False).
    """
    require_type(target, Target, "target", "a Target", "read one with poecal.io.load_target")
    paths = _paths(image_paths)
    labels = image_labels(paths)
    if not target.is_board:
        raise DataError("a target of points cannot be found in images by poecal (only a "
                        "checkerboard or a ChArUco board): find its pixels another way and "
                        "write them with poecal.io.write_image_points", source=target.source
                        or None)
    width, height = size if size is not None else (None, None)
    cv2 = _opencv()
    find = _checkerboard(cv2, target) if target.kind == "checkerboard" else _charuco(cv2, target)
    out = []
    for path, label in zip(paths, labels):
        gray = _read_image(cv2, path)
        h, w = gray.shape
        if (width is not None and w != width) or (height is not None and h != height):
            raise DataError(f"the image is {w} x {h} pixels, the camera's are {width or '?'} x "
                            f"{height or '?'}: an image of another camera or resolution",
                            source=os.fspath(path))
        index, uv = find(gray)
        index.setflags(write=False)
        uv.setflags(write=False)
        out.append(Detection(label, os.fspath(path), (w, h), index,
                             tuple(target.ids[i] for i in index.tolist()), uv, len(target)))
    return out


def _read_image(cv2, path: str | os.PathLike) -> np.ndarray:
    data = read_bytes(path, DataError, what="an image")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE) if data else None
    if img is None:
        raise DataError("cannot be read as an image (empty, damaged, or not a format OpenCV "
                        "reads: PNG, JPEG, TIFF, BMP, ...)", source=os.fspath(path))
    return img


_NONE = (np.empty(0, np.intp), np.empty((0, 2)))


def _checkerboard(cv2, target: Target) -> _Finder:
    pattern = (target.cols, target.rows)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    xy = target.points[:, :2]
    every = np.arange(len(target))

    def find(gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ok, corners = cv2.findChessboardCorners(gray, pattern, flags=flags)
        if not ok:
            return _NONE[0].copy(), _NONE[1].copy()
        uv = corners.reshape(-1, 2).astype(float)
        return every.copy(), _refine(cv2, gray, uv, xy, xy, uv, target.square / 2)

    return find


def _charuco(cv2, target: Target) -> _Finder:
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, target.dictionary))
    board = cv2.aruco.CharucoBoard((target.cols, target.rows), target.square, target.marker,
                                   dictionary)
    board.setLegacyPattern(target.legacy)
    detector = cv2.aruco.CharucoDetector(board)
    marker_xy = {int(i): np.asarray(p, float).reshape(4, 3)[:, :2]
                 for i, p in zip(np.asarray(board.getIds()).ravel(), board.getObjPoints())}
    clear = (target.square - target.marker) / 2

    def find(gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        corners, ids, marker_corners, marker_ids = detector.detectBoard(gray)
        if ids is None or len(ids) == 0:
            return _NONE[0].copy(), _NONE[1].copy()
        ids = np.asarray(ids).ravel()
        order = np.argsort(ids, kind="stable")
        index = target.lookup(ids[order])
        uv = np.asarray(corners, float).reshape(-1, 2)[order]
        xy = target.points[index, :2]
        mxy = np.concatenate([marker_xy[int(i)] for i in np.asarray(marker_ids).ravel()])
        muv = np.concatenate([np.asarray(c, float).reshape(4, 2) for c in marker_corners])
        return index, _refine(cv2, gray, uv, xy, np.vstack([mxy, xy]), np.vstack([muv, uv]),
                              clear)

    return find


def _refine(cv2, gray: np.ndarray, uv: np.ndarray, xy: np.ndarray, fit_xy: np.ndarray,
            fit_uv: np.ndarray, clear: float) -> np.ndarray:
    """``uv`` (k, 2) refined by cornerSubPix, each corner's window from the board's scale
    at its board point ``xy`` (k, 2) (module docstring); the homography fitted to the
    pairs ``fit_xy`` (board, m) -> ``fit_uv`` (pixels)."""
    H, _ = cv2.findHomography(fit_xy.astype(np.float64), fit_uv.astype(np.float64), 0)
    if H is None:  # degenerate (all on one line): the smallest window
        w = np.full(len(uv), _WINDOW[0])
    else:
        p = H @ np.vstack([xy.T, np.ones(len(xy))])  # (3, k)
        pix = p[:2] / p[2]
        # d(pixel)/d(board xy) of the homography, (k, 2, 2), and its smaller singular value
        J = (H[None, :2, :2] - pix.T[:, :, None] * H[None, 2:3, :2]) / p[2][:, None, None]
        scale = np.linalg.svd(J, compute_uv=False)[:, -1]
        w = np.clip(np.floor(scale * clear - 1.5), *_WINDOW).astype(int)
    out = uv.copy()
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, _ITERATIONS, _EPS)
    for win in np.unique(w).tolist():
        sel = w == win
        pts = uv[sel].astype(np.float32).reshape(-1, 1, 2)
        out[sel] = cv2.cornerSubPix(gray, pts, (win, win), (-1, -1), criteria).reshape(-1, 2)
    return out


def pixel_rows(detections: Sequence[Detection], q: np.ndarray
               ) -> tuple[np.ndarray, list[str], list[str], np.ndarray]:
    """The rows of the pixel file: ``(q, image, point, uv)`` of every point found, image by
    image, with ``q`` ``(len(detections), n)`` each image's joint readings (repeated for
    each of its points)."""
    q = np.asarray(q, float)
    if q.shape[:1] != (len(detections),):
        raise DataError(f"expected a row of joint readings per image ({len(detections)}), "
                        f"got {q.shape[0] if q.ndim else 0}", where="q")
    counts = [len(d.ids) for d in detections]
    image = [d.image for d in detections for _ in d.ids]
    point = [p for d in detections for p in d.ids]
    uv = np.concatenate([d.uv for d in detections]) if detections else np.empty((0, 2))
    return np.repeat(q, counts, axis=0), image, point, uv.reshape(-1, 2)
