"""Pixel files (image points): read with their target, written back, and every bad input
named by file, line and problem."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.geometry.target import checkerboard

TARGET = checkerboard(9, 6, 0.03)
CAMERA = poecal.Camera(1000.0, 1000.0, 640.0, 512.0, width=1280, height=1024)
UR10 = poecal.robots.load("ur10")


@pytest.fixture(scope="module")
def sim():
    return poecal.simulate_camera_calibration(UR10, CAMERA, TARGET, 4,
                                              np.random.default_rng(2))


def _write(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_pixel_file_reads_back_as_written(tmp_path, sim):
    meas = sim.measurements
    path = poecal.dump_measurements(meas, UR10, tmp_path / "px.csv")
    header = path.read_text().splitlines()[0]
    assert header == ",".join([*UR10.joint_names, "image", "point", "u", "v", "sigma_pixel"])
    back = poecal.load_measurements(path, UR10, target=TARGET)
    assert back.kind == "pixel" and back.setup == "eye-in-hand" and back.target is TARGET
    np.testing.assert_array_equal(back.pixels, meas.pixels)  # repr: exact
    np.testing.assert_array_equal(back.q, meas.q)
    np.testing.assert_array_equal(back.target_points, meas.target_points)
    assert back.point_ids.tolist() == meas.point_ids.tolist()
    assert back.view.tolist() == meas.view.tolist()
    np.testing.assert_array_equal(back.sigma_pixel, meas.sigma_pixel)
    eth = poecal.load_measurements(path, UR10, target=TARGET, setup="eye-to-hand")
    assert eth.setup == "eye-to-hand"


def test_views_default_to_one_per_joint_reading(tmp_path, sim):
    meas = sim.measurements
    rows = [",".join([*UR10.joint_names, "point", "u", "v"])]
    rows += [",".join([*map(repr, meas.q[i].tolist()), meas.point_ids[i],
                       *map(repr, meas.pixels[i].tolist())]) for i in range(len(meas))]
    back = poecal.load_measurements(_write(tmp_path / "p.csv", rows), UR10, target=TARGET)
    assert sorted(set(back.view.tolist())) == [f"view {k}" for k in range(1, 5)]
    assert back.view[0] == "view 1"


HEAD = ",".join([*UR10.joint_names, "image", "point", "u", "v"])
Q = ",".join(["0.1"] * 6)


def _view(ids, image="a.png", uv="100,200", q=Q):
    return [f"{q},{image},{i},{uv}" for i in ids]


@pytest.mark.parametrize("rows, where, message", [
    (_view([0, 1, 2, 77]), "line 5",
     "point '77' is not a point of the target (checkerboard, 54 points: ids 0, 1, ..., 53; "
     "1 rows)"),
    (_view([0, 1, 2]), "line 2", "image 'a.png' has 3 point(s); a view needs at least 4"),
    (_view([0, 1, 2, 2]), "line 5", "point '2' appears twice in image 'a.png'"),
    (_view([0, 1]) + _view([2, 3], q=",".join(["0.2"] * 6)), "line 4",
     "image 'a.png' has rows with different joint readings"),
    (_view([0, 1, 2, 3], uv="1e400,2"), "line 2", "column 'u' is 1e400 (NaN or infinity)"),
    (_view([0, 1, 2, 3], uv="nan,2"), "line 2", "column 'u' is nan (NaN or infinity)"),
    (_view([0, 1, 2, 3], uv="1e7,2"), "line 2", "pixel (u) is 1e+07"),
    (_view([0, 1, 2], image="") + _view([3]), "line 2", "empty cell in column 'image'"),
])
def test_bad_pixel_rows_are_named(tmp_path, rows, where, message):
    path = _write(tmp_path / "bad.csv", [HEAD, *rows])
    with pytest.raises(poecal.DataError) as e:
        poecal.load_measurements(path, UR10, target=TARGET)
    assert e.value.source == str(path) and e.value.where == where, str(e.value)
    assert message in e.value.message


def test_a_pixel_file_needs_its_target_and_one_camera(tmp_path):
    path = _write(tmp_path / "p.csv", [HEAD, *_view(range(4))])
    with pytest.raises(poecal.DataError, match="need the target they saw: give --target"):
        poecal.load_measurements(path, UR10)
    two = _write(tmp_path / "two.csv", [HEAD + ",camera"] + [
        r + f",{c}" for r, c in zip(_view(range(4)), "aabb")])
    with pytest.raises(poecal.DataError, match=r"2 cameras \('a', 'b'\): one camera per file"):
        poecal.load_measurements(two, UR10, target=TARGET)
    with pytest.raises(poecal.DataError, match="setup must be one of eye-in-hand, eye-to-hand"):
        poecal.load_measurements(path, UR10, target=TARGET, setup="eye-on-base")
    mixed = _write(tmp_path / "mixed.csv", [HEAD + ",x"] + [r + ",1" for r in _view(range(4))])
    with pytest.raises(poecal.DataError, match="column 'x' does not go with pixel data"):
        poecal.load_measurements(mixed, UR10, target=TARGET)


def test_pixels_outside_the_image_and_a_missing_camera(tmp_path, sim):
    path = _write(tmp_path / "p.csv", [HEAD, *_view(range(3)), *_view([3], uv="1300,10")])
    meas = poecal.load_measurements(path, UR10, target=TARGET)
    with pytest.raises(poecal.DataError) as e:
        poecal.calibrate(UR10.replace(camera=CAMERA), meas)
    assert e.value.where == "line 5" and e.value.message.startswith(
        "pixel (1300, 10) is outside the camera's 1280 x 1024 image (1 of the 4 rows)")
    with pytest.raises(poecal.DataError, match="image points need a camera, and the model"):
        poecal.calibrate(UR10, sim.measurements)


def test_a_board_seen_from_behind_is_refused(sim):
    meas = sim.measurements
    one = meas.subset(np.flatnonzero(meas.view == meas.view[0]))
    # the same corners, their ids mirrored left to right: the board's back faces the camera
    ids = one.point_ids.astype(int)
    mirrored = (ids // 9) * 9 + (8 - ids % 9)
    flipped = poecal.Measurements.from_image_points(
        one.q, one.pixels, TARGET.points[mirrored], mirrored.astype(str), one.view,
        target=TARGET, source="px.csv", rows=one.rows)
    with pytest.raises(poecal.DataError) as e:
        poecal.calibrate(sim.nominal, flipped)
    assert e.value.message.startswith("image 'view 1': the checkerboard is seen from behind")
    assert e.value.where == f"line {one.rows[0]}"
