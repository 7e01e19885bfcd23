"""TargetInView: the camera sees the target (issue 21), on a UR10 camera rig.

Configurations are made by hand: a camera pose chosen so that a corner lands half a
pixel inside or outside the image's margin (a pinhole camera: ``u = cx + fx X / Z``),
a board seen at half a degree under or over the angle limit, the target centre 5 mm
inside or outside the distance range; the robot is put there by inverse kinematics.
OpenCV's ``projectPoints`` is the oracle of the pixels and of the folded lens.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import poecal
from poecal.calibration.planning import Constraint, Constraints, JointLimits, TargetInView
from poecal.calibration.planning.camera import aimed_configurations, view_points
from poecal.errors import DataError
from poecal.geometry.target import checkerboard, point_target
from poecal.kinematics.camera import Camera
from poecal.kinematics.sampling import random_configurations
from poecal.lie import se3

PINHOLE = Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob", (), 1280, 1024)
LENS = Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob", (-0.1, 0.05, 0.001, -0.0005, 0.0),
              1280, 1024)
BOARD = checkerboard(9, 6, 0.03)  # 0.24 x 0.15 m, 54 corners
CENTRE = BOARD.points.mean(axis=0)
W, H, M = 1280, 1024, 20.0  # image and the default margin


@pytest.fixture(scope="module")
def ur10():
    return poecal.robots.load("ur10")


@pytest.fixture(scope="module", params=["eye-in-hand", "eye-to-hand"])
def rig(request, ur10):
    return request.param, poecal.camera_rig(ur10, PINHOLE, BOARD, setup=request.param)


def camera_pose(R: np.ndarray, position: np.ndarray) -> np.ndarray:
    """``T_target_cam``: the camera's rotation (columns x, y, z in the target frame) and
    optical centre."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, position
    return T


def looking(eye: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """A camera pose at ``eye`` whose optical axis passes through ``centre``."""
    z = (centre - eye) / np.linalg.norm(centre - eye)
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    return camera_pose(np.column_stack([x, np.cross(z, x), z]), eye)


def reach(model, setup: str, T_target_cam: np.ndarray) -> np.ndarray:
    """Joint values at which ``model``'s camera is at ``T_target_cam`` (checked)."""
    goal = T_target_cam if setup == "eye-in-hand" else se3.inverse(T_target_cam)
    seeds = random_configurations(model, 96, np.random.default_rng(3), margin=0.05)
    ik = poecal.inverse_kinematics(model, np.repeat(goal[None], len(seeds), axis=0), seeds)
    assert ik.reached.any(), "the hand-made camera pose is out of the robot's reach"
    q = ik.q[int(np.argmax(ik.reached))]
    np.testing.assert_allclose(poecal.forward_kinematics(model, q, frame="world"), goal,
                               atol=1e-6)
    return q


def head_on(cx_m: float, cy_m: float, z_m: float) -> np.ndarray:
    """Looking straight at the board (camera axes = the board's) from ``z_m`` in front of
    the board point ``(cx_m, cy_m)``: corner ``(x, y)`` at ``u = cx + fx (x - cx_m) / z``."""
    return camera_pose(np.eye(3), np.array([cx_m, cy_m, -z_m]))


def verdicts(checks) -> dict:
    return {c.name: (c.passed.tolist(), c.detail.tolist()) for c in checks}


def test_a_corner_half_a_pixel_inside_or_outside_the_margin(rig):
    setup, model = rig
    Z, right, top = 0.5, W - 0.5 - M, M - 0.5  # the last allowed u, the first allowed v
    poses = []
    for d in (0.5, -0.5):  # the right column at u = right - d; the top row at v = top + d
        poses.append(head_on(0.24 - (right - d - PINHOLE.cx) * Z / PINHOLE.fx, CENTRE[1], Z))
        poses.append(head_on(CENTRE[0], (PINHOLE.cy - top - d) * Z / PINHOLE.fy, Z))
    q = np.array([reach(model, setup, T) for T in poses])
    uv, _ = view_points(model, q, BOARD, setup)
    np.testing.assert_allclose(uv[:, :, 0].max(axis=1)[[0, 2]], [right - 0.5, right + 0.5],
                               atol=0.01)
    np.testing.assert_allclose(uv[:, :, 1].min(axis=1)[[1, 3]], [top + 0.5, top - 0.5],
                               atol=0.01)
    image = verdicts(TargetInView(BOARD, setup).check(model, q))["image"]
    assert image == ([True, True, False, False],
                     ["", "", "6 of 54 corners outside the image",  # a column of 6 rows
                      "9 of 54 corners outside the image"])        # a row of 9 columns
    # 48 of 54 in view is enough when 8/9 of the points must be, not when 49 must
    for fraction, ok in ((48 / 54, True), (49 / 54, False)):
        c = TargetInView(BOARD, setup, fraction=fraction).check(model, q[2:3])
        assert c[0].passed.tolist() == [ok]
    # without the margin both are well inside the image
    assert TargetInView(BOARD, setup, margin_px=0.0).check(model, q)[0].passed.all()


def test_the_viewing_angle_half_a_degree_under_or_over_the_limit(rig):
    setup, model = rig
    base = se3.inverse(model.base)[:3, 3] if setup == "eye-in-hand" else None
    az = math.atan2(base[1] - CENTRE[1], base[0] - CENTRE[0]) if base is not None else 0.0
    q = []
    for deg in (59.5, 60.5):  # the camera on the robot's side of the board, 0.5 m away
        t = math.radians(deg)
        eye = CENTRE + 0.5 * np.array([math.sin(t) * math.cos(az), math.sin(t) * math.sin(az),
                                       -math.cos(t)])
        T = looking(eye, CENTRE)
        assert math.degrees(math.acos(T[:3, 2] @ [0.0, 0.0, 1.0])) == pytest.approx(deg)
        q.append(reach(model, setup, T))
    got = verdicts(TargetInView(BOARD, setup).check(model, np.array(q)))
    assert got["image"][0] == [True, True]
    assert got["angle"] == ([True, False], ["", "viewed at 60.5 deg"])
    wider = TargetInView(BOARD, setup, max_angle=math.radians(61)).check(model, np.array(q))
    assert wider[1].passed.all()


def test_the_target_centre_5_mm_inside_or_outside_the_distance_range(rig):
    setup, model = rig
    q = np.array([reach(model, setup, head_on(CENTRE[0], CENTRE[1], z)) for z in (0.595, 0.605)])
    view = TargetInView(BOARD, setup, distance_m=(0.3, 0.6))
    assert view.reasons == ("image", "angle", "distance")
    got = verdicts(view.check(model, q))
    assert got["image"][0] == got["angle"][0] == [True, True]
    assert got["distance"] == ([True, False], ["", "target 0.605 m from the camera"])


def test_a_camera_looking_away_sees_every_corner_behind_it(rig):
    setup, model = rig
    # above the board, looking away from it (turned half a turn about its x axis)
    T = camera_pose(np.diag([1.0, -1.0, -1.0]), CENTRE + [0.0, 0.0, -0.4])
    q = reach(model, setup, T)[None]
    got = verdicts(TargetInView(BOARD, setup).check(model, q))
    assert got["image"] == ([False], ["54 of 54 corners behind the camera"])
    assert got["angle"] == ([False], ["viewed at 180 deg"])


def test_a_point_the_lens_folds_back_into_the_image_is_not_in_view(ur10):
    """k1 = -0.5: at r = X/Z = 1.6 (58 deg off the axis) the radial factor is -0.28, and
    the point lands mirrored at u = cx - 0.448 fx, well inside the image -- for OpenCV too.
    No ray in front of a real lens goes there from it: not in view."""
    cv2 = pytest.importorskip("cv2")
    folding = Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob", (-0.5, 0.0, 0.0, 0.0), 1280, 1024)
    model = poecal.camera_rig(ur10, folding, BOARD)
    c = np.array([0.12, 0.075, 0.0])
    pts = np.vstack([c + [[-0.01, -0.01, 0], [0.01, -0.01, 0], [0.01, 0.01, 0],
                          [-0.01, 0.01, 0]], c + [0.8, 0.0, 0.0]])  # 0.8 m off at 0.5 m
    target = point_target(["a", "b", "c", "d", "far"], pts)
    q = reach(model, "eye-in-hand", head_on(c[0], c[1], 0.5))[None]
    T_cam_target = se3.inverse(poecal.forward_kinematics(model, q[0], frame="world"))
    rvec, _ = cv2.Rodrigues(T_cam_target[:3, :3])
    uv_cv, _ = cv2.projectPoints(pts, rvec, T_cam_target[:3, 3], folding.matrix.copy(),
                                 folding.distortion.copy())
    np.testing.assert_allclose(uv_cv[4, 0], [640.0 - 448.0, 512.0], atol=0.05)
    assert folding.in_image(uv_cv[4, 0])  # a plain projection would count it
    uv, _ = view_points(model, q, target, "eye-in-hand")
    np.testing.assert_allclose(uv[0, :4], uv_cv[:4, 0], atol=1e-6)
    assert np.isnan(uv[0, 4]).all()
    got = verdicts(TargetInView(target).check(model, q))
    assert got == {"image": ([False], ["1 of 5 points outside the image"])}  # no face: no angle
    assert TargetInView(target, fraction=0.8).check(model, q)[0].passed.all()


def test_the_verdicts_on_aimed_configurations_are_opencvs_pixels_inside_the_margin(ur10):
    """A batch of 300 aimed configurations (with a lens): each row's 'image' verdict is
    whether all 54 corners, projected by cv2.projectPoints at the row's pose and in front
    of the camera, lie the margin inside the image."""
    cv2 = pytest.importorskip("cv2")
    model = poecal.camera_rig(ur10, LENS, BOARD)
    view = TargetInView(BOARD)
    q = aimed_configurations(model, view, 300, np.random.default_rng(7), 0.05)
    T = poecal.forward_kinematics(model, q, frame="world")
    expected = []
    for Ti in T:
        Tc = se3.inverse(Ti)  # the board in the camera frame
        front = (BOARD.points @ Tc[:3, :3].T + Tc[:3, 3])[:, 2] > 0
        rvec, _ = cv2.Rodrigues(Tc[:3, :3])
        uv, _ = cv2.projectPoints(BOARD.points, rvec, Tc[:3, 3], LENS.matrix.copy(),
                                  LENS.distortion.copy())
        u, v = uv[:, 0, 0], uv[:, 0, 1]
        inside = (u >= M - 0.5) & (u <= W - 0.5 - M) & (v >= M - 0.5) & (v <= H - 0.5 - M)
        expected.append(bool(np.all(front & inside)))
    image = view.check(model, q)[0]
    assert 0.2 < np.mean(expected) < 0.95  # aimed: most see it, not all
    assert image.passed.tolist() == expected
    for d, ok in zip(image.detail, image.passed):
        assert (d == "") if ok else ("of 54 corners outside the image" in d
                                     or d == "54 of 54 corners behind the camera"), d
    # the same verdicts row by row and as a batch
    for i in (0, 1, 2, 3):
        assert view.check(model, q[i:i + 1])[0].passed[0] == image.passed[i]


def test_it_plugs_into_the_constraints_of_a_plan(ur10):
    model = poecal.camera_rig(ur10, PINHOLE, BOARD)
    view = TargetInView(BOARD)
    assert isinstance(view, Constraint) and view.check_moves(model, None, None) == ()
    q = aimed_configurations(model, view, 200, np.random.default_rng(0), 0.05)
    ok, stages = Constraints((JointLimits(0.05), view)).select(model, q)
    assert [s[0] for s in stages] == ["margin", "image", "angle"]
    assert stages[1][1] == "with every corner of the target 20 px or more inside the image"
    assert stages[2][1] == "with the target viewed within 60 deg of head-on"
    assert 0 < ok.sum() == stages[-1][2]
    assert view.check(model, q[ok])[0].passed.all()
    part = TargetInView(BOARD, fraction=0.5, margin_px=5, max_angle=math.radians(45))
    assert part.descriptions()["image"] == ("with at least 27 of the target's 54 corners 5 px "
                                            "or more inside the image")
    assert TargetInView(BOARD, fraction=0.01).required == 4  # a view's least (PnP)


@pytest.mark.parametrize("kwargs, where", [
    ({"fraction": 0.0}, "fraction"), ({"fraction": 1.5}, "fraction"),
    ({"margin_px": -1.0}, "margin_px"), ({"max_angle": 0.0}, "max_angle"),
    ({"max_angle": 4.0}, "max_angle"), ({"distance_m": (0.6, 0.3)}, "distance_m"),
    ({"distance_m": (0.3,)}, "distance_m"), ({"setup": "eye-on-hand"}, "setup"),
])
def test_bad_limits_name_their_field(kwargs, where):
    with pytest.raises(DataError) as e:
        TargetInView(BOARD, **kwargs)
    assert e.value.where == where


def test_what_it_cannot_judge_is_said(ur10):
    with pytest.raises(TypeError, match="target: expected a Target"):
        TargetInView("board.yaml")
    q = np.zeros((1, 6))
    with pytest.raises(DataError, match="image points need a camera"):
        TargetInView(BOARD).check(ur10, q)
    unsized = Camera(1000.0, 1000.0, 640.0, 512.0)
    with pytest.raises(DataError, match="no image size") as e:
        TargetInView(BOARD).check(poecal.camera_rig(ur10, unsized, BOARD), q)
    assert e.value.where == "camera"
