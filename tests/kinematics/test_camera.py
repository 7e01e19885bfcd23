"""The camera model against OpenCV (the oracle), finite differences and its own inverse.

``cv2.projectPoints`` (rvec = tvec = 0) for plumb_bob and rational_polynomial,
``cv2.fisheye.projectPoints`` for equidistant; the Jacobians against central differences;
``normalize`` against the points it came from and against ``cv2.undistortPoints``.
"""

from __future__ import annotations

import numpy as np
import pytest

from poecal.errors import DataError
from poecal.kinematics.camera import DISTORTION_LABELS, Camera

cv2 = pytest.importorskip("cv2")

# Coefficients of the kind real calibrations give (a 6 mm industrial lens, a wide-angle
# lens with the rational model and thin prism, a 185 degree fisheye).
LENSES = {
    "plumb_bob-0": ("plumb_bob", ()),
    "plumb_bob-4": ("plumb_bob", (-0.2812, 0.0712, 0.00121, -0.00083)),
    "plumb_bob-5": ("plumb_bob", (-0.2812, 0.0712, 0.00121, -0.00083, -0.0094)),
    "rational-8": ("rational_polynomial",
                   (2.134, 0.912, 0.00051, -0.00032, 0.0211, 2.457, 1.513, 0.153)),
    "rational-12": ("rational_polynomial",
                    (2.134, 0.912, 0.00051, -0.00032, 0.0211, 2.457, 1.513, 0.153,
                     0.0012, -0.0004, 0.0009, -0.0003)),
    "equidistant-4": ("equidistant", (-0.0132, 0.0451, -0.0429, 0.0083)),
    "equidistant-0": ("equidistant", ()),
}


def camera(lens: str, **kw) -> Camera:
    model, dist = LENSES[lens]
    return Camera(1187.3, 1191.6, 643.2, 361.8, model, dist, 1280, 720, **kw)


def points(n: int = 400, max_angle_deg: float = 45.0, seed: int = 0) -> np.ndarray:
    """``(3, n)`` points within ``max_angle_deg`` of the optical axis, 0.2 m to 3 m away, and
    the axis itself and points very near it (the fisheye's series branch)."""
    rng = np.random.default_rng(seed)
    angle = np.deg2rad(max_angle_deg) * np.sqrt(rng.uniform(0, 1, n))
    azimuth = rng.uniform(0, 2 * np.pi, n)
    dist = rng.uniform(0.2, 3.0, n)
    p = np.stack([np.sin(angle) * np.cos(azimuth), np.sin(angle) * np.sin(azimuth),
                  np.cos(angle)]) * dist
    p[:, :4] = np.array([[0, 0, 1.0], [1e-9, -2e-9, 0.5], [3e-5, -7e-5, 1.0],
                         [9.99e-5, 0.0, 1.0]]).T
    return p


def opencv_pixels(cam: Camera, p: np.ndarray) -> np.ndarray:
    K = np.array(cam.matrix)
    if cam.distortion_model == "equidistant":
        D = np.array(cam.distortion) if cam.distortion.size else np.zeros(4)
        uv, _ = cv2.fisheye.projectPoints(p.T.reshape(-1, 1, 3).copy(), np.zeros(3),
                                          np.zeros(3), K, D)
    else:
        D = np.array(cam.distortion) if cam.distortion.size else None
        uv, _ = cv2.projectPoints(p.T.copy(), np.zeros(3), np.zeros(3), K, D)
    return uv.reshape(-1, 2).T


@pytest.mark.parametrize("lens", LENSES)
def test_project_matches_opencv(lens):
    cam = camera(lens)
    p = points()
    np.testing.assert_allclose(cam.project(p), opencv_pixels(cam, p), rtol=0, atol=1e-9)


def test_opencv_ignores_a_skew_which_is_why_poecal_has_none():
    # both projections read fx, fy, cx, cy of K and nothing else (cv2.fisheye takes the
    # skew as its own ``alpha`` argument): a file's K[0][1] would be silently dropped
    p = points(20)
    K = np.array([[1187.3, 0.0, 643.2], [0.0, 1191.6, 361.8], [0.0, 0.0, 1.0]])
    skewed = K.copy()
    skewed[0, 1] = 4.0
    D = np.array([-0.2812, 0.0712, 0.00121, -0.00083, -0.0094])
    a, _ = cv2.projectPoints(p.T.copy(), np.zeros(3), np.zeros(3), K, D)
    b, _ = cv2.projectPoints(p.T.copy(), np.zeros(3), np.zeros(3), skewed, D)
    np.testing.assert_array_equal(a, b)
    pts = p.T.reshape(-1, 1, 3).copy()
    a, _ = cv2.fisheye.projectPoints(pts, np.zeros(3), np.zeros(3), K, D[:4])
    b, _ = cv2.fisheye.projectPoints(pts, np.zeros(3), np.zeros(3), skewed, D[:4])
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("lens", LENSES)
def test_one_point_gives_one_pixel(lens):
    cam = camera(lens)
    p = points()
    uv, d_point, d_intr = cam.projection_jacobians(p[:, 7])
    assert uv.shape == (2,) and d_point.shape == (2, 3) and d_intr.shape == (2, cam.intrinsics.size)
    np.testing.assert_allclose(uv, cam.project(p)[:, 7], rtol=0, atol=1e-12)
    np.testing.assert_allclose(cam.normalize(uv), p[:2, 7] / p[2, 7], rtol=0, atol=1e-12)


def test_points_behind_the_camera_have_no_pixel():
    cam = camera("plumb_bob-5")
    p = np.array([[0.1, 0.2, -1.0], [0.1, 0.0, 0.0], [0.1, 0.2, 1.0]]).T
    uv, d_point, d_intr = cam.projection_jacobians(p)
    assert np.isnan(uv[:, :2]).all() and np.isfinite(uv[:, 2]).all()
    assert np.isnan(d_point[..., :2]).all() and np.isnan(d_intr[..., :2]).all()
    np.testing.assert_array_equal(cam.in_image(uv), [False, False, True])


@pytest.mark.parametrize("lens", LENSES)
def test_point_jacobian_matches_central_differences(lens):
    cam = camera(lens)
    p = points(120)
    _, d_point, _ = cam.projection_jacobians(p)
    h = 1e-6
    fd = np.stack([(cam.project(p + h * e[:, None]) - cam.project(p - h * e[:, None])) / (2 * h)
                   for e in np.eye(3)], axis=1)
    # relative 1e-6; entries near zero (d v / d X on the axis) against the largest one
    np.testing.assert_allclose(d_point, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize("lens", LENSES)
def test_intrinsic_jacobian_matches_central_differences(lens):
    cam = camera(lens)
    p = points(120)
    _, _, d_intr = cam.projection_jacobians(p)
    v = cam.intrinsics
    assert d_intr.shape == (2, v.size, p.shape[1])
    for j, label in enumerate(cam.intrinsic_labels):
        h = 1e-6 * max(1.0, abs(v[j]))
        e = np.zeros_like(v)
        e[j] = h
        fd = (cam.with_intrinsics(v + e).project(p) - cam.with_intrinsics(v - e).project(p)) \
            / (2 * h)
        np.testing.assert_allclose(d_intr[:, j], fd, rtol=1e-6,
                                   atol=1e-6 * np.abs(fd).max() + 1e-9, err_msg=label)


def test_fisheye_jacobian_is_smooth_across_its_series_branch():
    # (ds/dr)/r comes from a series below r = 1e-4: the two sides agree with differences
    cam = camera("equidistant-4")
    r = np.array([5e-5, 9.9999e-5, 1.00001e-4, 2e-4, 1e-3])
    p = np.stack([r * 0.6, r * 0.8, np.ones_like(r)])
    _, d_point, _ = cam.projection_jacobians(p)
    h = 1e-7
    fd = np.stack([(cam.project(p + h * e[:, None]) - cam.project(p - h * e[:, None])) / (2 * h)
                   for e in np.eye(3)], axis=1)
    np.testing.assert_allclose(d_point, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize("lens", LENSES)
def test_normalize_inverts_project(lens):
    cam = camera(lens)
    p = points()
    np.testing.assert_allclose(cam.normalize(cam.project(p)), p[:2] / p[2], rtol=0, atol=1e-10)


def test_normalize_matches_opencv_over_the_image():
    cam = camera("plumb_bob-5")
    u, v = np.meshgrid(np.linspace(-0.5, 1279.5, 33), np.linspace(-0.5, 719.5, 19))
    uv = np.stack([u.ravel(), v.ravel()])
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-16)
    ref = cv2.undistortPoints(uv.T.reshape(-1, 1, 2).copy(), np.array(cam.matrix),
                              np.array(cam.distortion), None, None, criteria=criteria)
    np.testing.assert_allclose(cam.normalize(uv), ref.reshape(-1, 2).T, rtol=0, atol=1e-10)


def test_normalize_refuses_pixels_beyond_the_fold():
    # r - 0.5 r^3 peaks at r = sqrt(2/3) (0.544): no ray gives a pixel at distorted 0.9
    cam = Camera(600.0, 600.0, 640.0, 360.0, "plumb_bob", (-0.5, 0, 0, 0, 0))
    n = cam.normalize(np.array([[640 + 600 * 0.9, 640 + 600 * 0.3, 640.0],
                                [360.0, 360.0, 360.0]]))
    assert np.isnan(n[:, 0]).all()
    np.testing.assert_allclose(n[:, 1:], [[0.31573804, 0.0], [0.0, 0.0]], atol=1e-8)
    fish = Camera(300.0, 300.0, 640.0, 360.0, "equidistant", ())
    # theta_d = pi/2 + 0.1 is beyond 90 degrees: behind the camera plane
    assert np.isnan(fish.normalize(np.array([640 + 300 * (np.pi / 2 + 0.1), 360.0]))).all()


def test_with_intrinsics_round_trip():
    cam = camera("rational-12", name="wrist")
    v = cam.intrinsics
    assert cam.intrinsic_labels == ("fx", "fy", "cx", "cy") + DISTORTION_LABELS[
        "rational_polynomial"]
    again = cam.with_intrinsics(v)
    np.testing.assert_array_equal(again.intrinsics, v)
    assert (again.distortion_model, again.width, again.height, again.name) == \
        ("rational_polynomial", 1280, 720, "wrist")
    moved = cam.with_intrinsics(v + np.arange(v.size) * 1e-3)
    np.testing.assert_allclose(moved.intrinsics - v, np.arange(v.size) * 1e-3, atol=1e-12)
    assert camera("plumb_bob-4").intrinsic_labels == ("fx", "fy", "cx", "cy", "k1", "k2",
                                                      "p1", "p2")
    with pytest.raises(DataError, match=r"values: expected 16 intrinsics"):
        cam.with_intrinsics(v[:-1])


def test_matrix_and_coefficients_are_read_only():
    cam = camera("plumb_bob-5")
    np.testing.assert_array_equal(cam.matrix, [[1187.3, 0, 643.2], [0, 1191.6, 361.8],
                                               [0, 0, 1]])
    with pytest.raises(ValueError):
        cam.distortion[0] = 1.0
    with pytest.raises(ValueError):
        cam.matrix[0, 0] = 1.0
    # OpenCV's (1, 5) row of coefficients is taken as it comes
    row = Camera(1000.0, 1000.0, 0.0, 0.0, "plumb_bob", np.zeros((1, 5)))
    assert row.distortion.shape == (5,)


def test_in_image_is_the_pixel_area():
    cam = camera("plumb_bob-0")
    uv = np.array([[-0.5, 1279.5, -0.51, 1279.51, 640.0, np.nan],
                   [-0.5, 719.5, 10.0, 10.0, 720.0, 10.0]])
    np.testing.assert_array_equal(cam.in_image(uv), [True, True, False, False, False, False])
    unsized = Camera(1000.0, 1000.0, 640.0, 360.0)
    np.testing.assert_array_equal(unsized.in_image(uv), [True] * 5 + [False])
    assert bool(cam.in_image(np.array([3.0, 4.0])))


@pytest.mark.parametrize("kw, message", [
    ({"fx": -3}, "camera: fx must be a positive number, got -3"),
    ({"fy": 0.0}, "camera: fy must be a positive number, got 0"),
    ({"fx": float("nan")}, "fx must be a positive number, got nan"),
    ({"cx": float("inf")}, "cx must be a finite number, got inf"),
    ({"cy": 3e7}, r"cy must be at most 1e\+06 in size, got 3e\+07"),
    ({"distortion_model": "kannala_brandt"}, "distortion_model must be one of plumb_bob, "
                                             "rational_polynomial, equidistant"),
    ({"distortion": (0.1, 0.2, 0.0)}, r"plumb_bob takes 4 or 5 distortion coefficients "
                                      r"\(k1 k2 p1 p2 k3\) or none, got 3"),
    ({"distortion_model": "rational_polynomial", "distortion": np.zeros(5)},
     "rational_polynomial takes 8 or 12"),
    ({"distortion_model": "rational_polynomial", "distortion": np.zeros(14)},
     "14 distortion coefficients .*tilted-sensor.* not supported"),
    ({"distortion_model": "equidistant", "distortion": np.zeros(5)}, "equidistant takes 4"),
    ({"distortion": (0.1, float("nan"), 0, 0)}, r"distortion\[1\] \(k2\) must be a finite"),
    ({"distortion": ("a", 1, 2, 3)}, "distortion must be numbers"),
    ({"width": 0, "height": 480}, "width must be a positive number of pixels, got 0"),
    ({"width": 640}, "give both width and height"),
])
def test_bad_values_are_data_errors_naming_the_field(kw, message):
    args = {"fx": 1000.0, "fy": 1000.0, "cx": 640.0, "cy": 360.0, **kw}
    with pytest.raises(DataError, match=message):
        Camera(**args)


@pytest.mark.parametrize("kw, message", [
    ({"fx": "1000"}, "fx: expected a number, got str"),
    ({"cy": True}, "cy: expected a number, got bool"),
    ({"distortion_model": 3}, "distortion_model: expected a model name"),
    ({"distortion": "0 0 0 0"}, "distortion: expected a sequence of numbers"),
    ({"width": 640.0, "height": 480}, "width: expected a whole number of pixels"),
    ({"name": 7}, "name: expected a string or None"),
])
def test_wrong_types_are_type_errors(kw, message):
    args = {"fx": 1000.0, "fy": 1000.0, "cx": 640.0, "cy": 360.0, **kw}
    with pytest.raises(TypeError, match=message):
        Camera(**args)


def test_bad_point_arrays():
    cam = camera("plumb_bob-5")
    with pytest.raises(TypeError, match="p_cam: expected a"):
        cam.project("points.csv")
    with pytest.raises(DataError, match=r"p_cam: expected a \(3, N\) array"):
        cam.project(np.zeros((4, 2)))
    with pytest.raises(DataError, match=r"uv: expected a \(2, N\) array"):
        cam.normalize(np.zeros((3, 2)))
