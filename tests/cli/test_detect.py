"""``poecal detect`` end to end: rendered images of a board -> the pixel file.

Boards are rendered through a pinhole camera at known poses (OpenCV's own warp of a
fine texture, averaged down to the image: each pixel the mean of 4 x 4 samples), so the
true pixel of every corner is ``cv2.projectPoints`` of its point.  The pixel file, read
back with Python's csv module, must hold every corner within a tenth of a pixel of it,
with the joint readings of its image.
"""

from __future__ import annotations

import csv
import sys
import textwrap

import numpy as np
import pytest

import poecal

cv2 = pytest.importorskip("cv2")

K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
SIZE = (640, 480)
PPM = 4000.0  # texture pixels per metre
MARGIN = 0.02  # white border around a board's texture, m
CAMERA = """\
image_width: {w}
image_height: {h}
camera_name: test
camera_matrix: {{rows: 3, cols: 3, data: [600, 0, 319.5, 0, 600, 239.5, 0, 0, 1]}}
distortion_model: plumb_bob
distortion_coefficients: {{rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}}
"""
CHECKER = "checkerboard: {cols: 9, rows: 6, square: 0.025}\n"
CHARUCO = "charuco: {cols: 7, rows: 5, square: 0.04, marker: 0.03, dictionary: DICT_5X5_100}\n"
TOLERANCE_PX = 0.1


def render(texture: np.ndarray, origin: float, R: np.ndarray, t: np.ndarray,
           ss: int = 4) -> np.ndarray:
    """``texture`` (pixel (i, j) at board point ``((j - origin) / PPM, (i - origin) /
    PPM)``) seen at pose ``R, t`` (board -> camera), ``ss x ss`` samples a pixel."""
    A = np.array([[1 / PPM, 0, -origin / PPM], [0, 1 / PPM, -origin / PPM], [0, 0, 1]])
    S = np.array([[ss, 0, (ss - 1) / 2], [0, ss, (ss - 1) / 2], [0, 0, 1]])
    H = S @ K @ np.column_stack([R[:, 0], R[:, 1], t]) @ A
    big = cv2.warpPerspective(texture, H, (SIZE[0] * ss, SIZE[1] * ss), flags=cv2.INTER_LINEAR,
                              borderValue=230)
    return cv2.resize(big, SIZE, interpolation=cv2.INTER_AREA)


def checker_texture(cols: int, rows: int, square: float) -> tuple[np.ndarray, float]:
    """OpenCV's checkerboard pattern (inner corner 0 at the board origin) and the
    texture's origin pixel."""
    pad = MARGIN + square
    w, h = (int(round((n * square + 2 * pad) * PPM)) for n in (cols - 1, rows - 1))
    y, x = np.mgrid[0:h, 0:w]
    bx, by = (x + 0.5) / PPM - pad, (y + 0.5) / PPM - pad
    i, j = np.floor(bx / square).astype(int) + 1, np.floor(by / square).astype(int) + 1
    dark = (i >= 0) & (i <= cols) & (j >= 0) & (j <= rows) & ((i + j) % 2 == 0)
    return np.where(dark, 30, 230).astype(np.uint8), pad * PPM - 0.5


def charuco_texture() -> tuple[np.ndarray, float]:
    board = cv2.aruco.CharucoBoard((7, 5), 0.04, 0.03,
                                   cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100))
    image = board.generateImage((int(0.28 * PPM), int(0.2 * PPM)), marginSize=0, borderBits=1)
    image = (30 + image.astype(float) * (200 / 255)).astype(np.uint8)
    pad = int(MARGIN * PPM)
    return cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=230), pad - 0.5


def pose(rvec, centre, distance: float, shift=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """The board's rotation and translation (board -> camera): board point ``centre`` at
    ``distance`` m on the optical axis, moved by ``shift`` (m) across it."""
    R = cv2.Rodrigues(np.asarray(rvec, float))[0]
    return R, np.array([shift[0], shift[1], distance]) - R @ np.asarray(centre, float)


def project(R: np.ndarray, t: np.ndarray, points: np.ndarray) -> np.ndarray:
    uv, _ = cv2.projectPoints(points, cv2.Rodrigues(R)[0], t, K, None)
    return uv.reshape(-1, 2)


def write_csv(path, header, rows):
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows([header, *rows])
    return path


def read_csv(path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as f:
        header, *rows = list(csv.reader(f))
    return header, rows


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """Three views of a 9 x 6 checkerboard, an image without a board, the target and the
    camera files; the true pixels of each view's corners."""
    d = tmp_path_factory.mktemp("detect")
    (d / "target.yaml").write_text(CHECKER)
    (d / "cam.yaml").write_text(CAMERA.format(w=640, h=480))
    points = poecal.io.target_from_dict({"checkerboard": {"cols": 9, "rows": 6,
                                                          "square": 0.025}}).points
    texture, origin = checker_texture(9, 6, 0.025)
    truth = {}
    for name, rvec, dist in [("a.png", (0.2, -0.3, 0.1), 0.45), ("b.png", (-0.35, 0.1, 2.9), 0.5),
                             ("c.png", (0.1, 0.4, -1.3), 0.55)]:
        R, t = pose(rvec, points.mean(axis=0), dist)
        cv2.imwrite(str(d / name), render(texture, origin, R, t))
        truth[name] = project(R, t, points)
    noise = np.random.default_rng(0).normal(180, 20, SIZE[::-1]).clip(0, 255).astype(np.uint8)
    cv2.imwrite(str(d / "empty.png"), noise)
    return d, truth


def test_checkerboard_corners_within_a_tenth_of_a_pixel(scene, cli):
    d, truth = scene
    q = {name: np.round(np.random.default_rng(k).uniform(-3, 3, 6), 6)
         for k, name in enumerate(["a.png", "b.png", "c.png", "empty.png", "unused.png"])}
    # the image column: rows in another order, one by stem only, one row for no image
    rows = [["b.png", *q["b.png"]], ["shots/a.png", *q["a.png"]], ["unused.png", *q["unused.png"]],
            ["empty", *q["empty.png"]], ["c.png", *q["c.png"]]]
    joints = write_csv(d / "joints.csv", ["image", *(f"q{k}" for k in range(1, 7))], rows)
    images = [d / "a.png", d / "empty.png", d / "b.png", d / "c.png"]
    out = d / "pixels.csv"
    r = cli("detect", *images, "--target", d / "target.yaml", "--camera", d / "cam.yaml",
            "--joints", joints, "-o", out)
    assert r.code == 0, r.err
    assert r.err_lines == [f"poecal: warning: {d / 'empty.png'}: the checkerboard was not found; "
                           "the image is left out"]
    assert r.out.splitlines()[-1] == (
        f"found the checkerboard in 3 of 4 images (162 points; joint readings by image column); "
        f"wrote {out}")
    header, cells = read_csv(out)
    assert header == ["q1", "q2", "q3", "q4", "q5", "q6", "image", "point", "u", "v"]
    assert [c[6] for c in cells] == ["a.png"] * 54 + ["b.png"] * 54 + ["c.png"] * 54
    for name in ("a.png", "b.png", "c.png"):
        mine = [c for c in cells if c[6] == name]
        assert [c[7] for c in mine] == [str(k) for k in range(54)]
        np.testing.assert_allclose(np.array([c[:6] for c in mine], float),
                                   np.tile(q[name], (54, 1)), rtol=1e-15)
        uv = np.array([c[8:] for c in mine], float)
        err = np.abs(uv - truth[name])
        assert err.max() < TOLERANCE_PX, (name, err.max())


def test_charuco_partly_seen_board_by_order_with_a_model(tmp_path, cli):
    (tmp_path / "target.yaml").write_text(CHARUCO)
    (tmp_path / "cam.yaml").write_text(CAMERA.format(w=640, h=480))
    points = poecal.io.target_from_dict(
        {"charuco": {"cols": 7, "rows": 5, "square": 0.04, "marker": 0.03,
                     "dictionary": "DICT_5X5_100"}}).points
    texture, origin = charuco_texture()
    centre = [0.14, 0.1, 0.0]
    # a label the pixel file must quote (a comma and quotes), and a board half outside
    views = [('view, "1".png', pose((0.25, -0.2, 2.2), centre, 0.42)),
             ("view2.png", pose((-0.2, 0.15, -0.4), centre, 0.4, shift=(0.17, 0.0)))]
    truth = {}
    for name, (R, t) in views:
        cv2.imwrite(str(tmp_path / name), render(texture, origin, R, t))
        truth[name] = project(R, t, points)
    ur5 = poecal.robots.load("ur5")
    q_deg = np.array([[10, -80, 70, -60, -90, 5], [-20.5, -95, 85, -75, -88, 30]])
    joints = write_csv(tmp_path / "joints.csv", [f"{n}_deg" for n in ur5.joint_names], q_deg)
    out = tmp_path / "pixels.csv"
    r = cli("detect", *(tmp_path / n for n, _ in views), "--target", tmp_path / "target.yaml",
            "--camera", tmp_path / "cam.yaml", "--joints", joints, "-o", out,
            "--model", "builtin:ur5")
    assert r.code == 0, r.err
    header, cells = read_csv(out)
    assert header == [*ur5.joint_names, "image", "point", "u", "v"]
    seen = [c for c in cells if c[6] == "view2.png"]
    assert 4 <= len(seen) < 24
    assert r.out.splitlines()[0] == (f"{tmp_path / 'view2.png'}: partly found: {len(seen)} "
                                     "of 24 points")
    assert len(cells) - len(seen) == 24
    for k, (name, _) in enumerate(views):
        mine = [c for c in cells if c[6] == name]
        ids = [int(c[7]) for c in mine]
        assert ids == sorted(ids)
        np.testing.assert_allclose(np.array([c[:6] for c in mine], float),
                                   np.tile(np.deg2rad(q_deg[k]), (len(mine), 1)), rtol=1e-12)
        err = np.abs(np.array([c[8:] for c in mine], float) - truth[name][ids])
        assert err.max() < TOLERANCE_PX, (name, err.max())
    assert 'view, "1".png' in out.read_text().replace('""', '"')  # quoted, as csv reads it


def _run(cli, d, images, joints, *, camera="cam.yaml", out="pixels.csv"):
    return cli("detect", *(d / i for i in images), "--target", d / "target.yaml", "--camera",
               d / camera, "--joints", joints, "-o", d / out)


def test_a_joint_file_of_other_rows_than_images_is_a_one_line_error(scene, cli):
    d, _ = scene
    joints = write_csv(d / "three.csv", ["q1", "q2"], [[0.1, 0.2]] * 3)
    r = _run(cli, d, ["a.png", "b.png", "c.png", "empty.png"], joints, out="none.csv")
    assert r.code == 2 and r.err_lines == [
        f"poecal: error: {joints}: has 3 rows of joint readings and 4 images were given: without "
        "an image column the i-th row is the i-th image's; give as many, or add an image column "
        "naming each row's image"]
    assert not (d / "none.csv").exists()


@pytest.mark.parametrize(("header", "rows", "problem"), [
    (["image", "q1"], [["a.png", 0.1], ["x.png", 0.2]],
     "{j}: no row for the image 'b.png' in the image column (by file name, or by name without "
     "extension)"),
    (["image", "q1"], [["a.png", 0.1], ["a.png", 0.2], ["b.png", 0.3]],
     "{j}: line 3: the image 'a.png' is named again (also line 2)"),
    (["image", "q1", "q3"], [["a.png", 0.1, 0], ["b.png", 0.2, 0]],
     "{j}: line 1: no joint column q2: the joint columns are q1..qn"),
    (["image", "shoulder", "q2"], [["a.png", 0.1, 0], ["b.png", 0.2, 0]],
     "{j}: line 1: column 'shoulder': without a robot model the joint columns are q1..qn"),
    (["image", "q1"], [["a.png", 0.1], ["b.png", "x"]],
     "{j}: line 3: column 'q1': 'x' is not a number"),
])
def test_bad_joint_files(scene, cli, header, rows, problem):
    d, _ = scene
    joints = write_csv(d / "bad.csv", header, rows)
    r = _run(cli, d, ["a.png", "b.png"], joints, out="none.csv")
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    assert r.err_lines[0].startswith("poecal: error: " + problem.format(j=joints)), r.err
    assert not (d / "none.csv").exists()


def test_other_bad_runs(scene, cli, monkeypatch):
    d, _ = scene
    joints = write_csv(d / "two.csv", ["q1"], [[0.1], [0.2]])
    (d / "big.yaml").write_text(CAMERA.format(w=1280, h=960))
    r = _run(cli, d, ["a.png", "b.png"], joints, camera="big.yaml", out="refused.csv")
    assert r.err_lines == [f"poecal: error: {d / 'a.png'}: the image is 640 x 480 pixels, the "
                           "camera's are 1280 x 960: an image of another camera or resolution"]
    r = _run(cli, d, ["empty.png"], write_csv(d / "one.csv", ["q1"], [[0.1]]),
             out="refused.csv")
    assert r.err_lines == [f"poecal: error: {d / 'target.yaml'}: the checkerboard was found in "
                           "none of the 1 images"]
    (d / "text.png").write_text("not an image")
    r = _run(cli, d, ["a.png", "text.png"], joints, out="refused.csv")
    assert r.err_lines == [f"poecal: error: {d / 'text.png'}: cannot be read as an image (empty, "
                           "damaged, or not a format OpenCV reads: PNG, JPEG, TIFF, BMP, ...)"]
    r = _run(cli, d, ["a.png", "missing.png"], joints, out="refused.csv")
    assert r.err_lines == [f"poecal: error: {d / 'missing.png'}: file not found"]
    r = _run(cli, d, ["a.png", "b.png"], joints, out="a.png")
    assert r.code == 2 and "refusing to overwrite the input file" in r.err_lines[0]
    monkeypatch.setitem(sys.modules, "cv2", None)  # as if OpenCV were not installed
    r = _run(cli, d, ["a.png", "b.png"], joints, out="refused.csv")
    assert r.err_lines == ["poecal: error: poecal detect needs OpenCV: pip install "
                           "'poecal[camera]'"]
    assert not (d / "refused.csv").exists()


def test_a_target_of_points_is_not_for_detection(scene):
    d, _ = scene
    t = poecal.io.target_from_dict({"points": {"a": [0, 0, 0], "b": [1, 0, 0], "c": [0, 1, 0],
                                               "d": [1, 1, 0]}}, source="pts.yaml")
    with pytest.raises(poecal.DataError, match="pts.yaml: a target of points cannot be found"):
        poecal.io.detect_target([d / "a.png"], t)
    with pytest.raises(TypeError, match="image_paths: expected a list of image files"):
        poecal.io.detect_target(d / "a.png", t)


def test_the_writer_refuses_what_would_not_read_back(tmp_path):
    with pytest.raises(poecal.DataError, match="the label ' a.png' would not read back"):
        poecal.io.write_image_points(tmp_path / "p.csv", ["q1"], [[0.0]], [" a.png"], ["0"],
                                     [[1.0, 2.0]])
    path = tmp_path / "p.csv"
    poecal.io.write_image_points(path, ["q1"], [[0.25], [0.25]], ["a.png"] * 2, ["p,1", '"q"'],
                                 [[1.5, 2.5], [3.0, 4.0]], sigma_pixel=0.3)
    assert path.read_text() == textwrap.dedent('''\
        q1,image,point,u,v,sigma_pixel
        0.25,a.png,"p,1",1.5,2.5,0.3
        0.25,a.png,\"""q\""",3.0,4.0,0.3
        ''')
