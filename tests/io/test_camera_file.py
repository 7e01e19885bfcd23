"""Camera files: what cv2.FileStorage writes (YAML, XML, JSON), ROS camera_info YAML as
camera_calibration writes it, poecal's own ROS output read back, and every bad file's
one-line message naming the file and the field."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yaml

from poecal.errors import DataError, OutputError
from poecal.io import dump_camera, load_camera
from poecal.io.source import Source
from poecal.kinematics.camera import Camera

K = np.array([[1187.3241530972, 0.0, 643.2189734411], [0.0, 1191.6023784418, 361.8462893311],
              [0.0, 0.0, 1.0]])
D5 = np.array([[-0.2812345678901234, 0.0712345, 0.00121, -0.00083, -0.0094]])
D8 = np.array([2.134, 0.912, 0.00051, -0.00032, 0.0211, 2.457, 1.513, 0.153])
D12 = np.concatenate([D8, [0.0012, -0.0004, 0.0009, -0.0003]])
D4 = np.array([-0.0132, 0.0451, -0.0429, 0.0083])


def storage(cv2, path, entries: dict) -> None:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, value in entries.items():
        fs.write(key, value)
    fs.release()


def assert_camera(cam: Camera, K, D, model: str, size=(1280, 720)) -> None:
    np.testing.assert_allclose(cam.matrix, K, rtol=1e-15, atol=0)
    np.testing.assert_allclose(cam.distortion, np.ravel(D), rtol=1e-15, atol=0)
    assert cam.distortion_model == model
    assert (cam.width, cam.height) == (size if size else (None, None))


@pytest.mark.parametrize("ext", ["yaml", "xml", "json"])
@pytest.mark.parametrize("keys", [("camera_matrix", "distortion_coefficients"),
                                  ("cameraMatrix", "distCoeffs"), ("K", "D")])
def test_opencv_filestorage_files(tmp_path, ext, keys):
    cv2 = pytest.importorskip("cv2")
    path = tmp_path / f"calib.{ext}"
    # what OpenCV's calibration sample saves beside the intrinsics is ignored
    storage(cv2, path, {"calibration_time": "Mon Dec 22 09:00:00 2025", "nr_of_frames": 25,
                        "image_width": 1280, "image_height": 720, keys[0]: K, keys[1]: D5,
                        "avg_reprojection_error": 0.21,
                        "extrinsic_parameters": np.zeros((25, 6))})
    cam = load_camera(path)
    assert_camera(cam, K, D5, "plumb_bob")
    # and it projects as OpenCV does with what OpenCV wrote
    p = np.array([[0.1, -0.2, 1.3], [-0.3, 0.25, 0.9], [0.0, 0.0, 2.0]]).T
    ref, _ = cv2.projectPoints(p.T.copy(), np.zeros(3), np.zeros(3), K, D5)
    np.testing.assert_allclose(cam.project(p), ref.reshape(-1, 2).T, rtol=0, atol=1e-9)


@pytest.mark.parametrize("ext", ["yaml", "xml"])
@pytest.mark.parametrize("D, model, entries", [
    (D8, "rational_polynomial", {}),
    (D12, "rational_polynomial", {}),
    (D4, "plumb_bob", {}),  # 4 coefficients without a model: k1 k2 p1 p2
    (D4, "equidistant", {"distortion_model": "fisheye"}),
    (D4, "equidistant", {"distortion_model": "equidistant"}),
    (np.zeros((1, 0)), "plumb_bob", {}),
])
def test_opencv_models_and_counts(tmp_path, ext, D, model, entries):
    cv2 = pytest.importorskip("cv2")
    path = tmp_path / f"calib.{ext}"
    storage(cv2, path, {"camera_matrix": K, "distortion_coefficients": D.reshape(1, -1),
                        "width": 1280, "height": 720, "camera_name": "left cam", **entries})
    cam = load_camera(path)
    assert_camera(cam, K, D, model)
    assert cam.name == "left cam"  # XML quotes text with spaces: read without the quotes


def test_opencv4_header_and_column_coefficients(tmp_path):
    cv2 = pytest.importorskip("cv2")
    path = tmp_path / "calib.yml"
    storage(cv2, path, {"camera_matrix": K, "distortion_coefficients": D5.reshape(5, 1)})
    lines = path.read_text().splitlines()
    assert lines[0].startswith("%YAML")
    path.write_text("\n".join(["%YAML:1.0", *lines[1:]]) + "\n")  # as OpenCV 3 and 4 write
    assert_camera(load_camera(path), K, D5, "plumb_bob", size=None)


ROS = """\
image_width: 1280
image_height: 720
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [ 1187.32415,    0.     ,  643.21897,
            0.     , 1191.60238,  361.84629,
            0.     ,    0.     ,    1.     ]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.281234, 0.071234, 0.001210, -0.000830, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [ 1.,  0.,  0.,
          0.,  1.,  0.,
          0.,  0.,  1.]
projection_matrix:
  rows: 3
  cols: 4
  data: [ 1150.1,    0.     ,  640.1,    0.     ,
            0.     , 1160.2,  360.2,    0.     ,
            0.     ,    0.     ,    1.     ,    0.     ]
"""


def test_ros_camera_info(tmp_path):
    path = tmp_path / "ost.yaml"
    path.write_text(ROS)
    cam = load_camera(path)
    assert_camera(cam, [[1187.32415, 0, 643.21897], [0, 1191.60238, 361.84629], [0, 0, 1]],
                  [-0.281234, 0.071234, 0.001210, -0.000830, 0.0], "plumb_bob")
    assert cam.name == "narrow_stereo"
    # the same bytes through a Source (a pipe read once) give the same camera
    again = load_camera(Source("ost.yaml", ROS.encode()))
    np.testing.assert_array_equal(again.intrinsics, cam.intrinsics)


def test_older_ros_files(tmp_path):
    # camera_calibration_parsers before distortion_model: plumb_bob by the count; a
    # name YAML would read as a number is the text written
    text = ROS.replace("distortion_model: plumb_bob\n", "").replace(
        "camera_name: narrow_stereo", "camera_name: 0012  # the serial number")
    path = tmp_path / "old.yml"
    path.write_text(text)
    cam = load_camera(path)
    assert cam.distortion_model == "plumb_bob" and cam.name == "0012"
    path.write_text(ROS.replace("distortion_model: plumb_bob",
                                "distortion_model: rational_polynomial").replace(
        "cols: 5\n  data: [-0.281234, 0.071234, 0.001210, -0.000830, 0.000000]",
        "cols: 8\n  data: [2.134, 0.912, 0.00051, -0.00032, 0.0211, 2.457, 1.513, 0.153]"))
    np.testing.assert_allclose(load_camera(path).distortion, D8, rtol=1e-15)


@pytest.mark.parametrize("model, D, name, size", [
    ("plumb_bob", D5, "wrist_camera", (1280, 720)),
    ("plumb_bob", D5[0, :4], None, None),
    ("plumb_bob", (), "89e3", (640, 480)),
    ("rational_polynomial", D8, "a: b # c\nd", (1920, 1080)),
    ("rational_polynomial", D12, "", (1920, 1080)),
    ("equidistant", D4, "caméra", (848, 800)),
    ("equidistant", (), None, (848, 800)),
])
def test_dump_load_round_trip(tmp_path, model, D, name, size):
    rng = np.random.default_rng(3)
    w, h = size if size else (None, None)
    cam = Camera(*(rng.uniform(600, 1400, 2)), *(rng.uniform(300, 700, 2)), model,
                 np.asarray(D) * (1 + 1e-3 * rng.standard_normal(np.size(D))), w, h, name)
    path = tmp_path / "cam.yaml"
    assert dump_camera(cam, path) == path.resolve()
    back = load_camera(path)
    np.testing.assert_allclose(back.intrinsics, cam.intrinsics, rtol=1e-16, atol=0)
    assert (back.distortion_model, back.width, back.height, back.name) == (model, w, h, name)
    # what camera_calibration writes, with the matrices it writes
    doc = yaml.safe_load(path.read_text())
    expected = ["camera_matrix", "distortion_model", "distortion_coefficients",
                "rectification_matrix", "projection_matrix"]
    expected = (["image_width", "image_height"] if w else []) + (
        ["camera_name"] if name is not None else []) + expected
    assert list(doc) == expected
    assert doc["rectification_matrix"] == {"rows": 3, "cols": 3,
                                           "data": np.eye(3).ravel().tolist()}
    P = np.array(doc["projection_matrix"]["data"]).reshape(3, 4)
    np.testing.assert_allclose(P, np.hstack([cam.matrix, np.zeros((3, 1))]), rtol=1e-16)
    assert doc["distortion_coefficients"]["cols"] == np.size(D)


def test_dump_refuses_its_input_and_the_wrong_order(tmp_path):
    path = tmp_path / "ost.yaml"
    path.write_text(ROS)
    cam = load_camera(path)
    with pytest.raises(OutputError):
        dump_camera(cam, path, inputs=[path])
    assert path.read_text() == ROS
    with pytest.raises(TypeError, match="expected a Camera first, got PosixPath"):
        dump_camera(path, cam)
    with pytest.raises(TypeError, match="expected a Camera first, got str"):
        dump_camera("ost.yaml", tmp_path / "x.yaml")


def ros(**changes) -> str:
    """The ROS file with some top-level entries replaced (``None``: removed)."""
    doc = yaml.safe_load(ROS)
    for k, v in changes.items():
        if v is None:
            doc.pop(k)
        else:
            doc[k] = v
    return yaml.safe_dump(doc, sort_keys=False)


def mat(rows, cols, data):
    return {"rows": rows, "cols": cols, "data": data}


KDATA = [1000.0, 0.0, 640.0, 0.0, 1000.0, 360.0, 0.0, 0.0, 1.0]
BAD = {
    "empty": ("  \n", "file is empty"),
    "list": ("- 1\n- 2\n", "expected a mapping of keys to values, got a list of 2 items"),
    "invalid yaml": ("camera_matrix: [\n", "line 2: invalid YAML"),
    "duplicate": (ROS + "camera_name: again\n",
                  r"line 27: invalid YAML: duplicate key 'camera_name' \(also line 3"),
    "no K": (ros(camera_matrix=None), "camera_matrix: missing required key 'camera_matrix'"),
    "no D": (ros(distortion_coefficients=None),
             "distortion_coefficients: missing required key 'distortion_coefficients'"),
    "8 numbers": (ros(camera_matrix=mat(3, 3, KDATA[:8])),
                  r"camera_matrix: expected 3x3 \(9 numbers\), got 8$"),
    "1x9": (ros(camera_matrix=mat(1, 9, KDATA)),
            r"camera_matrix: expected 3x3 \(9 numbers\), got 1x9$"),
    "text": (ros(camera_matrix=mat(3, 3, KDATA[:4] + ["abc"] + KDATA[5:])),
             r"camera_matrix\.data\[4\]: expected a number, got the string 'abc'"),
    "quoted": (ros(camera_matrix=mat(3, 3, ["1000"] + KDATA[1:])),
               r"camera_matrix\.data\[0\]: .*remove the quotes"),
    "skew": (ros(camera_matrix=mat(3, 3, [1000, 0.5] + KDATA[2:])),
             r"camera_matrix: a skew K\[0\]\[1\] = 0.5 is not supported"),
    "K10": (ros(camera_matrix=mat(3, 3, KDATA[:3] + [2.0] + KDATA[4:])),
            r"camera_matrix: K\[1\]\[0\] must be 0, got 2"),
    "last row": (ros(camera_matrix=mat(3, 3, KDATA[:6] + [0, 0, 2])),
                 "camera_matrix: the last row must be 0, 0, 1, got 0, 0, 2"),
    "fx": (ros(camera_matrix=mat(3, 3, [-800.0] + KDATA[1:])),
           "camera_matrix: fx must be a positive number, got -800"),
    "rows": (ros(camera_matrix={"rows": 3, "colls": 3, "data": KDATA}),
             r"camera_matrix\.colls: unknown key 'colls' \(did you mean 'cols'\?\)"),
    "not a matrix": (ros(camera_matrix=KDATA),
                     "camera_matrix: expected a matrix: rows, cols and data"),
    "model": (ros(distortion_model="kannala_brandt"),
              "distortion_model: unknown distortion model 'kannala_brandt'"),
    "model count": (ros(distortion_coefficients=mat(1, 8, [0.1] * 8)),
                    r"distortion_coefficients: plumb_bob takes 4 or 5 distortion "
                    r"coefficients \(k1 k2 p1 p2 k3\) or none, got 8"),
    "count": (ros(distortion_model=None, distortion_coefficients=mat(1, 6, [0.0] * 6)),
              r"distortion_coefficients: expected 4, 5 \(plumb_bob\), 8 or 12"),
    "tilted": (ros(distortion_model=None, distortion_coefficients=mat(1, 14, [0.0] * 14)),
               "distortion_coefficients: 14 distortion coefficients .* not supported"),
    "rows x cols": (ros(distortion_coefficients=mat(1, 5, [0.0] * 4)),
                    r"distortion_coefficients\.data: rows x cols is 1x5 = 5 numbers, but "
                    "data has 4"),
    "2x3": (ros(distortion_model=None, distortion_coefficients=mat(2, 2, [0.0] * 4)),
            "distortion_coefficients: expected a row or a column of coefficients, got 2x2"),
    "misspelt": (ros(distortion_coefficients=None,
                     distortion_coefficents=mat(1, 5, [0.0] * 5)),
                 r"distortion_coefficents: unknown key 'distortion_coefficents' \(did you "
                 r"mean 'distortion_coefficients'\?\)"),
    "two keys": (ros(K=mat(3, 3, KDATA)), "K: give one of camera_matrix and K, not both"),
    "no height": (ros(image_height=None),
                  "image_height: image_width is given: give both the width and the height"),
    "width": (ros(image_width=640.5), "image_width: expected a positive whole number of "
                                      "pixels, got 640.5"),
    "height": (ros(image_height=-480), "image_height: expected a positive whole number"),
    "name": (ros(camera_name=["a", "b"]), r"camera_name: expected text, got \['a', 'b'\]"),
    "tag on a list": ("camera_matrix: !!opencv-matrix [1, 2]\n",
                      "line 1: invalid YAML: !!opencv-matrix must tag a mapping"),
    "not utf-8": (b"camera_name: cam\xe9ra\n", "line 1: not valid UTF-8 text"),
    "xml": ("<opencv_storage><K>", "line 1: invalid XML"),
    "xml root": ("<robot/>", "not an OpenCV FileStorage file: the root element is <robot>"),
    "xml twice": ('<opencv_storage><width>3</width><width>4</width></opencv_storage>',
                  "width: <width> is given twice"),
    "xml number": ('<opencv_storage><camera_matrix type_id="opencv-matrix"><rows>3</rows>'
                   '<cols>3</cols><dt>d</dt><data>1000. 0. 640. 0. 1000. 36o. 0. 0. 1.</data>'
                   '</camera_matrix></opencv_storage>',
                   r"camera_matrix\.data\[5\]: expected a number, got '36o\.'"),
    "json": ('{"camera_matrix": {"type_id": "opencv-matrix", "rows": 3}, "camera_matrix": 1}',
             "line 1: duplicate key 'camera_matrix'"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_files_name_the_file_and_the_field(tmp_path, case):
    text, message = BAD[case]
    path = tmp_path / "cam.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(DataError) as e:
        load_camera(path)
    assert "\n" not in str(e.value)
    assert str(e.value).startswith(f"{path}: ")
    assert e.value.source == str(path)
    assert re.search(message, str(e.value)), str(e.value)


def test_missing_file_and_wrong_argument(tmp_path):
    with pytest.raises(DataError, match="nothing.yaml: file not found"):
        load_camera(tmp_path / "nothing.yaml")
    with pytest.raises(TypeError, match="path: expected a file name"):
        load_camera(None)


def test_other_yaml_readers_still_refuse_opencv_tags():
    # the opencv reading is asked for by the camera reader only (io/_parse.py)
    from poecal.errors import ModelError
    from poecal.io._parse import OpencvMatrix, parse_yaml

    text = "%YAML:1.0\n---\nK: !!opencv-matrix {rows: 1, cols: 1, dt: d, data: [2.]}\n"
    with pytest.raises(ModelError, match="invalid YAML"):
        parse_yaml(text, "x.yaml")
    with pytest.raises(ModelError, match="could not determine a constructor"):
        parse_yaml(text[len("%YAML:1.0\n"):], "x.yaml")
    doc = parse_yaml(text, "x.yaml", opencv=True)
    assert isinstance(doc["K"], OpencvMatrix) and doc["K"] == {"rows": 1, "cols": 1, "dt": "d",
                                                               "data": [2.0]}
