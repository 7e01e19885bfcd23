"""The target file (poecal.io.target_file) and its points, against OpenCV.

The oracle for the board kinds is OpenCV itself: a board rendered through a pinhole
camera at a known pose, found by ``cv2.findChessboardCorners`` or the ChArUco detector,
must show each id at ``cv2.projectPoints`` of that id's point; a ChArUco board's points
are its ``getChessboardCorners()``.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import poecal.io
from poecal.errors import DataError
from poecal.geometry import Target
from poecal.geometry.target import checkerboard
from poecal.io import load_target, target_from_dict

cv2 = pytest.importorskip("cv2")

K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
SIZE = (640, 480)
PPM = 4000.0  # texture pixels per metre
MARGIN = 0.02  # white border around a board's texture, m


def write(folder, text: str, name: str = "target.yaml"):
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def rotation(rvec) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(rvec, float))[0]


def view(R: np.ndarray, centre, distance: float = 0.5) -> np.ndarray:
    """The board's translation in the camera frame that puts board point ``centre`` on
    the optical axis, ``distance`` m away."""
    return np.array([0.0, 0.0, distance]) - R @ np.asarray(centre, float)


def render(texture: np.ndarray, origin: float, R: np.ndarray, t: np.ndarray,
           ss: int = 4) -> np.ndarray:
    """``texture`` (pixel (i, j) at board point ``((j - origin) / PPM, (i - origin) /
    PPM)``) seen by the camera at pose ``R, t`` (board -> camera): warped onto an image
    ``ss`` times finer, then averaged down (INTER_AREA: each pixel the mean of its
    ``ss x ss`` samples)."""
    A = np.array([[1 / PPM, 0, -origin / PPM], [0, 1 / PPM, -origin / PPM], [0, 0, 1]])
    S = np.array([[ss, 0, (ss - 1) / 2], [0, ss, (ss - 1) / 2], [0, 0, 1]])
    H = S @ K @ np.column_stack([R[:, 0], R[:, 1], t]) @ A
    big = cv2.warpPerspective(texture, H, (SIZE[0] * ss, SIZE[1] * ss), flags=cv2.INTER_LINEAR,
                              borderValue=230)
    return cv2.resize(big, SIZE, interpolation=cv2.INTER_AREA)


def checker_texture(cols: int, rows: int, square: float) -> tuple[np.ndarray, float]:
    """A checkerboard of ``cols x rows`` inner corners, inner corner 0 at the board origin,
    its corner squares dark (OpenCV's pattern); and the texture's origin pixel."""
    pad = MARGIN + square
    w, h = (int(round((n * square + 2 * pad) * PPM)) for n in (cols - 1, rows - 1))
    y, x = np.mgrid[0:h, 0:w]
    bx, by = (x + 0.5) / PPM - pad, (y + 0.5) / PPM - pad
    i, j = np.floor(bx / square).astype(int) + 1, np.floor(by / square).astype(int) + 1
    dark = (i >= 0) & (i <= cols) & (j >= 0) & (j <= rows) & ((i + j) % 2 == 0)
    return np.where(dark, 30, 230).astype(np.uint8), pad * PPM - 0.5


def project(R: np.ndarray, t: np.ndarray, points: np.ndarray) -> np.ndarray:
    uv, _ = cv2.projectPoints(points, cv2.Rodrigues(R)[0], t, K, None)
    return uv.reshape(-1, 2)


# -- the kinds ---------------------------------------------------------------------------
def test_checkerboard_points_are_opencvs_object_points(tmp_path):
    t = load_target(write(tmp_path, "checkerboard: {cols: 9, rows: 6, square: 0.025}\n"))
    assert isinstance(t, Target) and t.kind == "checkerboard" and (t.cols, t.rows) == (9, 6)
    assert t.ids == tuple(str(k) for k in range(54))
    # the object points of OpenCV's calibration tutorial: np.mgrid over (cols, rows)
    objp = np.zeros((54, 3))
    objp[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * 0.025
    np.testing.assert_allclose(t.points, objp, atol=1e-15)
    assert not t.points.flags.writeable
    np.testing.assert_array_equal(t.lookup(["0", "53", np.int32(7), "54", "x"]),
                                  [0, 53, 7, -1, -1])
    with pytest.raises(TypeError):
        t.lookup([1.0])  # not an id: no silent rounding
    with pytest.raises(TypeError, match="write \\['12'\\]"):
        t.lookup("12")


@pytest.mark.parametrize("turn_deg", [0, 60, 120, 180, 240, 300])
def test_checkerboard_ids_are_the_order_opencv_finds_the_corners_in(turn_deg):
    # 9 x 6 inner corners (10 x 7 squares): one even, one odd count, so OpenCV tells the
    # board's ends apart by colour and numbers corner 0 the same at any in-plane turn.
    t = checkerboard(9, 6, 0.025)
    texture, origin = checker_texture(9, 6, 0.025)
    R = rotation([0.15, -0.1, 0.0]) @ rotation([0.0, 0.0, np.deg2rad(turn_deg)])
    tr = view(R, t.points.mean(axis=0))
    ok, corners = cv2.findChessboardCorners(render(texture, origin, R, tr), (9, 6))
    assert ok
    found = corners.reshape(-1, 2)
    np.testing.assert_allclose(found, project(R, tr, t.points), atol=0.6)  # unrefined


def test_a_symmetric_checkerboard_warns_because_opencv_numbers_it_from_either_end(
        tmp_path):
    # The reason for the warning, shown with OpenCV: a 9 x 7 board turned half a turn is
    # found with its corners in reverse order, so corner 0 would be two physical corners.
    t = checkerboard(9, 7, 0.025)
    assert t.symmetric
    texture, origin = checker_texture(9, 7, 0.025)
    R = rotation([0.15, -0.1, 0.0]) @ rotation([0.0, 0.0, np.pi])
    tr = view(R, t.points.mean(axis=0))
    ok, corners = cv2.findChessboardCorners(render(texture, origin, R, tr), (9, 7))
    assert ok
    np.testing.assert_allclose(corners.reshape(-1, 2)[::-1], project(R, tr, t.points), atol=0.6)
    with pytest.warns(poecal.io.TargetWarning) as got:
        back = load_target(write(tmp_path, "checkerboard: {cols: 9, rows: 7, square: 0.025}\n"))
    assert str(got[0].message).startswith(f"{tmp_path / 'target.yaml'}: checkerboard: a 9 x 7 "
                                          "checkerboard (both odd) looks the same turned half "
                                          "a turn")
    np.testing.assert_allclose(back.points, t.points, rtol=0, atol=1e-15)


def test_charuco_points_and_ids_are_opencvs(tmp_path):
    t = load_target(write(tmp_path, """\
        charuco: {cols: 7, rows: 5, square: 0.04, marker: 0.03, dictionary: dict_5x5_100}
        """))
    assert t.kind == "charuco" and t.dictionary == "DICT_5X5_100" and not t.legacy
    board = cv2.aruco.CharucoBoard((7, 5), 0.04, 0.03,
                                   cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100))
    np.testing.assert_allclose(t.points, board.getChessboardCorners(), atol=1e-7)  # float32
    assert t.ids == tuple(str(k) for k in range(24))
    # the detector's ids name the corners at the projections of these points
    image = board.generateImage((int(0.28 * PPM), int(0.2 * PPM)), marginSize=0, borderBits=1)
    pad = int(MARGIN * PPM)
    texture = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    R = rotation([0.2, -0.15, 2.4])
    tr = view(R, [0.14, 0.1, 0.0], 0.42)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(
        render(texture, pad - 0.5, R, tr))
    assert ids is not None and len(ids) == 24
    index = t.lookup(ids.ravel())
    np.testing.assert_allclose(corners.reshape(-1, 2), project(R, tr, t.points[index]),
                               atol=0.8)


def test_charuco_legacy_and_unit(tmp_path):
    t = load_target(write(tmp_path, """\
        charuco: {cols: 6, rows: 4, square: 40, marker: 30, dictionary: DICT_4X4_50,
                  legacy: true}
        unit: mm
        """))
    assert t.legacy and t.square == pytest.approx(0.04) and t.marker == pytest.approx(0.03)
    assert len(t) == 15


def test_points_target(tmp_path):
    t = load_target(write(tmp_path, """\
        unit: mm
        points:
          A: [0, 0, 0]
          1: [200, 0, 0]
          corner c: [200, 150, 0]
          D: [0, 150, 10]
        """))
    assert t.kind == "points" and t.ids == ("A", "1", "corner c", "D") and not t.is_board
    np.testing.assert_allclose(t.points[2], [0.2, 0.15, 0.0])
    np.testing.assert_array_equal(t.lookup([1, "D", "E"]), [1, 3, -1])


# -- bad files: one line naming the file and the field -------------------------------------
BAD = [
    ("checkerboard: {cols: 9, rows: 6}", "checkerboard.square: missing required key 'square'"),
    ("checkerboard: {cols: 9, rows: 6, square: 0.02, size: 1}",
     "checkerboard.size: unknown key 'size'"),
    ("checkerboard: {cols: 9, rows: 6, square: 0}",
     "checkerboard.square: must be a positive length, got 0"),
    ("checkerboard: {cols: 9, rows: 6, square: -0.03}",
     "checkerboard.square: must be a positive length"),
    ("checkerboard: {cols: 2, rows: 5, square: 0.02}",
     "checkerboard.cols: must be at least 3 inner corners, got 2"),
    ("checkerboard: {cols: 9.0, rows: 6, square: 0.02}",
     "checkerboard.cols: expected a whole number of inner corners, got 9.0"),
    ("checkerboard: {cols: 9, rows: 6, square: '0.02'}",
     "checkerboard.square: expected a number, got the string '0.02' (a number in quotes"),
    ("checkerboard: {cols: 9, rows: 6, square: 2e6}",
     "checkerboard.square: 2e+06 m is beyond 1e+06 m"),
    ("charuco: {cols: 7, rows: 5, square: 0.04, marker: 0.04, dictionary: DICT_5X5_100}",
     "charuco.marker: the marker (0.04) must be smaller than the square (0.04)"),
    ("charuco: {cols: 7, rows: 5, square: 0.04, marker: 0.03, dictionary: DICT_5X5_99}",
     "charuco.dictionary: unknown ArUco dictionary 'DICT_5X5_99'; OpenCV's are DICT_4X4_50"),
    ("charuco: {cols: 12, rows: 9, square: 0.04, marker: 0.03, dictionary: DICT_4X4_50}",
     "charuco.dictionary: a 12 x 9 board has 54 markers, the dictionary DICT_4X4_50 only 50"),
    ("charuco: {cols: 1, rows: 5, square: 0.04, marker: 0.03, dictionary: DICT_4X4_50}",
     "charuco.cols: must be at least 3 squares, got 1"),
    ("charuco: {cols: 7, rows: 5, square: 0.04, marker: 0.03, dictionary: DICT_4X4_50, "
     "legacy: 1}", "charuco.legacy: expected true or false, got 1"),
    ("charuco: {cols: 7, rows: 5, square: 0.04, dictionary: DICT_4X4_50}",
     "charuco.marker: missing required key 'marker'"),
    ("points: {a: [0, 0, 0], 1: [1, 0, 0], '1': [0, 1, 0], d: [1, 1, 0]}",
     "points.1: point id '1' is given twice"),
    ("points: {a: [0, 0, 0], a: [1, 0, 0], c: [0, 1, 0], d: [1, 1, 0]}",
     "line 1: invalid YAML: duplicate key 'a'"),
    ("points: {a: [0, 0, .nan], b: [1, 0, 0], c: [0, 1, 0], d: [1, 1, 0]}",
     "points.a[2]: must be finite, got nan"),
    ("points: {a: [0, 0, 0], b: [2e6, 0, 0], c: [0, 1, 0], d: [1, 1, 0]}",
     "points.b[0]: 2e+06 m is beyond 1e+06 m: no target is that big"),
    ("points: {a: [0, 0, 0], b: [1, 0, 0], c: [0, 1, 0]}",
     "points: a target of points needs at least 4 points, got 3"),
    ("points: {a: [0, 0, 0], b: [1, 0, 0], c: [2, 0, 0], d: [3, 0, 0]}",
     "points: the points are all on one line"),
    ("points: {a: [0, 0], b: [1, 0, 0], c: [0, 1, 0], d: [1, 1, 0]}",
     "points.a: expected a list of 3 numbers, got a list of 2 items"),
    ("points: {' a': [0, 0, 0], b: [1, 0, 0], c: [0, 1, 0], d: [1, 1, 0]}",
     "point id ' a' is empty, has spaces at its ends"),
    ("points: {true: [0, 0, 0], b: [1, 0, 0], c: [0, 1, 0], d: [1, 1, 0]}",
     "points.True: a point id is text or a whole number, got True"),
    ("checkerboard: {cols: 9, rows: 6, square: 0.02}\npoints: {}",
     "give one target: checkerboard, charuco or points (got checkerboard and points)"),
    ("unit: mm", "give one target: checkerboard, charuco or points (got none)"),
    ("checkerbord: {cols: 9, rows: 6, square: 0.02}",
     "checkerbord: unknown key 'checkerbord' (did you mean 'checkerboard'?)"),
    ("checkerboard: {cols: 9, rows: 6, square: 20}\nunit: inch",
     "unit: unknown length unit 'inch'; use one of m, mm"),
    ("- 1\n- 2", "expected a mapping of keys to values, got a list of 2 items"),
]


@pytest.mark.parametrize(("text", "message"), BAD, ids=[m[:40] for _, m in BAD])
def test_bad_target_files_are_one_line_errors(tmp_path, text, message):
    path = write(tmp_path, text + "\n")
    with pytest.raises(DataError) as e:
        load_target(path)
    text = str(e.value)
    assert "\n" not in text and text.startswith(f"{path}: "), text
    assert message in text, text


def test_a_missing_file_and_a_parsed_document(tmp_path):
    with pytest.raises(DataError, match="target.yaml: file not found"):
        load_target(tmp_path / "target.yaml")
    t = target_from_dict({"checkerboard": {"cols": 4, "rows": 3, "square": 0.1}})
    assert t.source == "<target>" and len(t) == 12
