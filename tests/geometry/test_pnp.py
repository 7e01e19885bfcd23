"""solve_pnp against the truth of simulated views and against OpenCV's solvePnP.

OpenCV gets the same views as pixels of a camera with ``fx = fy = 800``: its
reprojection error in pixels is 800 times ours in normalized units, so both minimize
the same cost and must reach the same pose.
"""

from __future__ import annotations

import numpy as np
import pytest

from poecal.errors import DataError
from poecal.geometry.pnp import faces_camera, solve_pnp
from poecal.lie import se3, so3

F_PX = 800.0
K_CAM = np.array([[F_PX, 0.0, 320.0], [0.0, F_PX, 240.0], [0.0, 0.0, 1.0]])


def board(cols=9, rows=7, square=0.03) -> np.ndarray:
    """OpenCV's checkerboard corners ``(c s, r s, 0)``, row by row, ``(3, N)``."""
    r, c = np.mgrid[0:rows, 0:cols]
    return np.stack([c.ravel() * square, r.ravel() * square, np.zeros(r.size)])


def cloud(rng, n=20) -> np.ndarray:
    return rng.uniform(-0.15, 0.15, size=(3, n))


def view(rng, obj, distance=0.6, tilt=0.5, back=False) -> np.ndarray:
    """A camera ``distance`` ahead of the points' centre, tilted up to ``tilt`` rad; the
    board's +z away from the camera (OpenCV's convention), or towards it if ``back``."""
    R = so3.exp(rng.uniform(-tilt, tilt, 3))
    if back:
        R = R @ so3.exp([np.pi, 0.0, 0.0])
    t = np.array([0.0, 0.0, distance]) + rng.normal(scale=0.03, size=3) - R @ obj.mean(1)
    return se3.from_rotation_translation(R, t)


def project(T, obj) -> np.ndarray:
    p = T[:3, :3] @ obj + T[:3, 3:]
    return p[:2] / p[2]


def cv2_pose(cv2, obj, x, refine=False) -> np.ndarray:
    px = (F_PX * x + K_CAM[:2, 2:]).T.copy()
    ok, rvec, tvec = cv2.solvePnP(obj.T.copy(), px, K_CAM, None, flags=cv2.SOLVEPNP_ITERATIVE)
    assert ok
    if refine:  # OpenCV's own LM run to convergence: solvePnP stops after 20 iterations
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-15)
        rvec, tvec = cv2.solvePnPRefineLM(obj.T.copy(), px, K_CAM, None, rvec, tvec,
                                          criteria=criteria)
    return se3.from_rotation_translation(cv2.Rodrigues(rvec)[0], tvec.ravel())


def pose_jacobian(T, obj, h=1e-6) -> np.ndarray:
    """``d project / d (dw, dt)`` for ``R <- exp([dw]) R``, ``t <- t + dt``, ``(2N, 6)``,
    by central differences."""
    cols = []
    for k in range(6):
        d = np.zeros(6)
        d[k] = h
        plus, minus = (se3.from_rotation_translation(so3.exp(s * d[:3]) @ T[:3, :3],
                                                     T[:3, 3] + s * d[3:]) for s in (1, -1))
        cols.append(((project(plus, obj) - project(minus, obj)) / (2 * h)).ravel())
    return np.stack(cols, axis=1)


def cost(T, obj, x) -> float:
    r = project(T, obj) - x
    return float(np.sum(r * r))


def assert_pose(T, T_ref, rot, pos):
    dp, dr = se3.distance(T, T_ref)
    assert dr <= rot and dp <= pos, f"rotation {dr:.3g} rad, position {dp:.3g} m"


@pytest.mark.parametrize("kind", ["board", "board_back", "tilted_plane", "cloud"])
def test_exact_views_recover_the_truth_and_match_opencv(kind):
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(["board", "board_back", "tilted_plane", "cloud"].index(kind))
    for _ in range(10):
        obj = cloud(rng) if kind == "cloud" else board()
        if kind == "tilted_plane":  # a plane that is not z = 0 of the target frame
            obj = so3.exp(rng.normal(size=3)) @ obj + rng.normal(scale=0.1, size=(3, 1))
        T_true = view(rng, obj, back=kind == "board_back")
        x = project(T_true, obj)
        T, rms = solve_pnp(obj, x)
        assert_pose(T, T_true, 1e-9, 1e-9)
        assert rms < 1e-12
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-14)
        assert_pose(cv2_pose(cv2, obj, x), T_true, 1e-6, 1e-6)


@pytest.mark.parametrize("kind", ["board", "cloud"])
def test_noisy_views_reach_opencvs_minimum(kind):
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(10 + (kind == "cloud"))
    sigma = 0.5 / F_PX  # half a pixel per coordinate
    for _ in range(10):
        obj = board() if kind == "board" else cloud(rng, 30)
        T_true = view(rng, obj)
        x = project(T_true, obj) + rng.normal(scale=sigma, size=(2, obj.shape[1]))
        T, rms = solve_pnp(obj, x)
        # the same cost, minimized: never above OpenCV's, and the same pose to well below
        # the noise's 1e-4 rad: 20 LM iterations leave OpenCV's solvePnP ~1e-6 short,
        # its converged LM ~1e-8
        assert cost(T, obj, x) <= cost(cv2_pose(cv2, obj, x), obj, x) * (1 + 1e-12)
        assert_pose(T, cv2_pose(cv2, obj, x), 2e-5, 2e-6)
        assert_pose(T, cv2_pose(cv2, obj, x, refine=True), 2e-7, 2e-8)
        # near the truth, as far as the noise allows: the error's Mahalanobis distance
        # (covariance sigma^2 (J^T J)^-1, J by central differences) below chi2(6)'s
        # 99.99 % point, 27.9 (a near-frontal board's tilt is fixed by perspective
        # alone, to ~3e-3 rad here)
        J = pose_jacobian(T_true, obj)
        e = np.concatenate([so3.log(T[:3, :3] @ T_true[:3, :3].T), T[:3, 3] - T_true[:3, 3]])
        assert e @ (J.T @ J) @ e / sigma**2 < 27.9
        # the RMS is OpenCV's reprojection of our pose, and about sqrt(2) sigma
        proj, _ = cv2.projectPoints(obj.T.copy(), cv2.Rodrigues(T[:3, :3])[0], T[:3, 3],
                                    np.eye(3), None)
        ref = np.sqrt(np.sum((proj[:, 0].T - x) ** 2) / obj.shape[1])
        np.testing.assert_allclose(rms, ref, rtol=1e-9)
        dof = 1 - 6 / (2 * obj.shape[1])
        assert 0.7 < rms / (sigma * np.sqrt(2 * dof)) < 1.3


def test_few_noisy_points_far_away_never_a_worse_minimum_than_opencv():
    # 6 points of a 0.3 m cloud 1-2 m away with 1 px noise: the DLT starts with points
    # behind the camera in 3 of these 100 views, and the refinement must still find the
    # minimum
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(3)
    for _ in range(100):
        obj = cloud(rng, 6)
        T_true = view(rng, obj, distance=rng.uniform(1.0, 2.0), tilt=1.0)
        x = project(T_true, obj) + rng.normal(scale=1 / F_PX, size=(2, obj.shape[1]))
        T, _ = solve_pnp(obj, x)
        T_cv = cv2_pose(cv2, obj, x, refine=True)
        if ((T_cv[:3, :3] @ obj + T_cv[:3, 3:])[2] > 0).all():
            assert cost(T, obj, x) <= cost(T_cv, obj, x) * (1 + 1e-9)


def test_faces_camera_and_the_mirrored_board():
    rng = np.random.default_rng(3)
    obj = board()
    front = view(rng, obj)
    back = view(rng, obj, back=True)
    assert faces_camera(front) and not faces_camera(back)
    np.testing.assert_array_equal(faces_camera(np.stack([front, back])), [True, False])
    assert not faces_camera(front, normal=(0, 0, 1))
    # the corners in mirrored order (right to left): a board seen from behind
    mirrored = obj * np.array([[-1.0], [1.0], [1.0]])
    T, rms = solve_pnp(mirrored, project(front, obj))
    assert rms < 1e-12 and not faces_camera(T)
    # a plane through a point off the origin
    shifted = obj + np.array([[0.0], [0.0], [0.2]])
    T, _ = solve_pnp(shifted, project(front, obj))
    assert faces_camera(T, point=(0, 0, 0.2))
    with pytest.raises(TypeError, match="T_cam_target"):
        faces_camera("pose.yaml")
    with pytest.raises(DataError, match=r"T_cam_target: expected \(\.\.\., 4, 4\) poses"):
        faces_camera(np.eye(3))


def test_degenerate_inputs_are_refused():
    rng = np.random.default_rng(4)
    obj = board()
    T = view(rng, obj)
    x = project(T, obj)
    with pytest.raises(DataError, match="at least 4 points, got 3"):
        solve_pnp(obj[:, :3], x[:, :3])
    c = cloud(rng, 5)
    with pytest.raises(DataError, match="not on one plane need at least 6 .*got 5"):
        solve_pnp(c, project(view(rng, c), c))
    line = np.stack([np.linspace(0, 0.2, 8), np.zeros(8), np.zeros(8)])
    with pytest.raises(DataError, match="on one line"):
        solve_pnp(line, project(T, line))
    three_on_a_line = np.array([[0, 0.1, 0.2, 0], [0, 0, 0, 0.1], [0, 0, 0, 0]])
    with pytest.raises(DataError, match="do not fix a homography"):
        solve_pnp(three_on_a_line, project(T, three_on_a_line))
    with pytest.raises(DataError, match="coincide"):
        solve_pnp(np.ones((3, 5)), x[:, :5])
    edge_on = np.stack([x[0], np.full(x.shape[1], 0.1)])
    with pytest.raises(DataError, match="image points lie on one line"):
        solve_pnp(obj, edge_on)
    with pytest.raises(DataError, match="63 target points but 62 image points"):
        solve_pnp(obj, x[:, :-1])
    with pytest.raises(DataError, match=r"normalized: expected an \(2, m\) array"):
        solve_pnp(obj, x.T)
    with pytest.raises(TypeError, match="object_points"):
        solve_pnp("board.csv", x)


def test_points_behind_the_camera_are_refused():
    rng = np.random.default_rng(5)
    for obj in (board(), cloud(rng, 12)):
        # the camera inside the target's extent, half the points behind it
        R = so3.exp([0.0, 1.2, 0.0])
        T = se3.from_rotation_translation(R, [0.0, 0.0, 0.05] - R @ obj.mean(1))
        p = T[:3, :3] @ obj + T[:3, 3:]
        assert (p[2] < 0).any() and (p[2] > 0).any()
        with pytest.raises(DataError, match=r"behind the camera \(point \d+ at z = -"):
            solve_pnp(obj, p[:2] / p[2])
