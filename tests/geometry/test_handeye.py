"""Hand-eye and robot-world/hand-eye frames: the truth of exact simulated setups, and
OpenCV's calibrateHandEye / calibrateRobotWorldHandEye on noisy ones.

Our solvers are OpenCV's estimators (the same equations, least squares and projections
onto SO(3)), so on the same noisy poses the two agree to round-off amplified by the
conditioning of the systems; we allow 1e-9 (rad, m) for that, five orders above the
1e-15 they reach here and five below the 1e-4 effect of the noise.
"""

from __future__ import annotations

import numpy as np
import pytest

from poecal.errors import DataError
from poecal.geometry.handeye import (
    METHODS,
    eye_in_hand_frames,
    eye_to_hand_frames,
    hand_eye_park_martin,
    robot_world_li,
    robot_world_shah,
)
from poecal.geometry.pnp import faces_camera, solve_pnp
from poecal.lie import se3, so3

TOL = 1e-9


def random_poses(rng, n=None, rot=1.0, pos=0.5) -> np.ndarray:
    shape = () if n is None else (n,)
    return se3.from_rotation_translation(so3.exp(rng.normal(scale=rot, size=shape + (3,))),
                                         rng.normal(scale=pos, size=shape + (3,)))


def perturbed(rng, T, rot, pos) -> np.ndarray:
    """``T`` with a random rotation of ``rot`` rad and translation of ``pos`` m per axis."""
    R = so3.exp(rng.normal(scale=rot, size=T.shape[:-2] + (3,))) @ T[..., :3, :3]
    return se3.from_rotation_translation(R, T[..., :3, 3] + rng.normal(scale=pos,
                                                                       size=R.shape[:-1]))


def assert_pose(T, T_ref, tol):
    dp, dr = se3.distance(T, T_ref)
    assert dr <= tol and dp <= tol, f"rotation {dr:.3g} rad, position {dp:.3g} m"
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-14)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


def eye_in_hand(rng, k=12):
    """Flange poses, the target poses they give, the camera in the flange, the target in
    the base."""
    T_flange_cam, T_base_target = random_poses(rng), random_poses(rng, pos=1.0)
    F = random_poses(rng, k)
    C = se3.inverse(F @ T_flange_cam) @ T_base_target
    return F, C, T_flange_cam, T_base_target


def eye_to_hand(rng, k=12):
    T_flange_target, T_cam_base = random_poses(rng), random_poses(rng, pos=1.0)
    F = random_poses(rng, k)
    return F, T_cam_base @ F @ T_flange_target, T_flange_target, T_cam_base


def cv2_lists(T) -> tuple[list, list]:
    return list(T[:, :3, :3]), list(T[:, :3, 3:])  # 3x3 rotations, 3x1 translations


def pose(R, t) -> np.ndarray:
    return se3.from_rotation_translation(R, np.ravel(t))


# --- exact data: every solver recovers the truth -------------------------------------

def test_park_martin_solves_ax_xb():
    rng = np.random.default_rng(0)
    X = random_poses(rng)
    A = random_poses(rng, 8)
    assert_pose(hand_eye_park_martin(A, se3.inverse(X) @ A @ X), X, TOL)
    # two motions about different axes are enough (the third axis: their cross product)
    assert_pose(hand_eye_park_martin(A[:2], se3.inverse(X) @ A[:2] @ X), X, TOL)


@pytest.mark.parametrize("solver", [robot_world_shah, robot_world_li])
def test_robot_world_solvers_solve_ax_zb(solver):
    rng = np.random.default_rng(1)
    X, Z = random_poses(rng), random_poses(rng)
    B = random_poses(rng, 8)
    A = Z @ B @ se3.inverse(X)
    X_est, Z_est = solver(A, B)
    assert_pose(X_est, X, TOL)
    assert_pose(Z_est, Z, TOL)
    X_est, Z_est = solver(A[:3], B[:3])  # the fewest poses
    assert_pose(X_est, X, TOL)
    assert_pose(Z_est, Z, TOL)


@pytest.mark.parametrize("method", METHODS)
def test_eye_in_hand_frames_recover_the_truth(method):
    rng = np.random.default_rng(2)
    F, C, T_flange_cam, T_base_target = eye_in_hand(rng)
    X, T_target_base = eye_in_hand_frames(F, C, method=method)
    assert_pose(X, T_flange_cam, TOL)
    assert_pose(T_target_base, se3.inverse(T_base_target), TOL)


@pytest.mark.parametrize("method", METHODS)
def test_eye_to_hand_frames_recover_the_truth(method):
    rng = np.random.default_rng(3)
    F, C, T_flange_target, T_cam_base = eye_to_hand(rng)
    Y, W = eye_to_hand_frames(F, C, method=method)
    assert_pose(Y, T_flange_target, TOL)
    assert_pose(W, T_cam_base, TOL)


def test_from_board_images_through_solve_pnp():
    # the chain the calibration runs: a 9x7 board's corners seen by a camera on the
    # flange, one solve_pnp per view, then the frames
    rng = np.random.default_rng(12)
    r, c = np.mgrid[0:7, 0:9]
    board = np.stack([c.ravel() * 0.03, r.ravel() * 0.03, np.zeros(r.size)])
    T_flange_cam = pose(so3.exp([0.0, 0.0, 0.3]), [0.05, 0.0, 0.08])
    T_base_target = pose(so3.exp([np.pi, 0.0, 0.0]), [0.6, -0.1, 0.0])  # face up, z down
    F = []
    for _ in range(8):  # the camera ~0.5 m above the board's centre, looking down, tilted
        R_cam = T_base_target[:3, :3] @ so3.exp(rng.uniform(-0.4, 0.4, 3))
        centre = T_base_target[:3, :3] @ [0.12, 0.09, 0.0] + T_base_target[:3, 3]
        distance = rng.uniform(0.4, 0.6)
        T_base_cam = pose(R_cam, centre - R_cam @ [0.0, 0.0, distance])
        F.append(T_base_cam @ se3.inverse(T_flange_cam))
    F = np.stack(F)
    C = []
    for T in se3.inverse(F @ T_flange_cam) @ T_base_target:
        p = T[:3, :3] @ board + T[:3, 3:]
        C.append(solve_pnp(board, p[:2] / p[2])[0])
    assert faces_camera(np.stack(C)).all()
    for method in METHODS:
        X, T_target_base = eye_in_hand_frames(F, np.stack(C), method=method)
        assert_pose(X, T_flange_cam, TOL)
        assert_pose(T_target_base, se3.inverse(T_base_target), TOL)


def test_noisy_frames_stay_near_the_truth():
    # 1 mrad and 1 mm of noise on the target poses, a tenth of it on the robot's:
    # the frames come out within a few times that (12 views average, lever arms ~1 m)
    rng = np.random.default_rng(4)
    F, C, T_flange_cam, T_base_target = eye_in_hand(rng)
    Fn, Cn = perturbed(rng, F, 1e-4, 1e-4), perturbed(rng, C, 1e-3, 1e-3)
    for method in METHODS:
        X, T_target_base = eye_in_hand_frames(Fn, Cn, method=method)
        dp, dr = se3.distance(X, T_flange_cam)
        assert dr < 2e-3 and dp < 1e-2, (method, dr, dp)
        dp, dr = se3.distance(T_target_base, se3.inverse(T_base_target))
        assert dr < 2e-3 and dp < 1e-2, (method, dr, dp)


# --- OpenCV's conventions and estimators --------------------------------------------

def noisy_eye_in_hand(rng):
    F, C, _, _ = eye_in_hand(rng, 15)
    return perturbed(rng, F, 1e-4, 1e-4), perturbed(rng, C, 1e-3, 1e-3)


def test_park_matches_opencv_calibrate_hand_eye():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(5)
    for _ in range(5):
        F, C = noisy_eye_in_hand(rng)
        # calibrateHandEye(gripper2base = T_base_flange, target2cam = T_cam_target)
        R, t = cv2.calibrateHandEye(*cv2_lists(F), *cv2_lists(C),
                                    method=cv2.CALIB_HAND_EYE_PARK)
        X, _ = eye_in_hand_frames(F, C, method="park")
        assert_pose(X, pose(R, t), TOL)  # cam2gripper = T_flange_cam


def test_park_martin_on_opencvs_motions_matches_opencv():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(6)
    F, C = noisy_eye_in_hand(rng)
    i, j = np.triu_indices(len(F), 1)  # OpenCV's motions: every pair of views i < j
    A = se3.inverse(F[j]) @ F[i]
    B = C[j] @ se3.inverse(C[i])
    R, t = cv2.calibrateHandEye(*cv2_lists(F), *cv2_lists(C), method=cv2.CALIB_HAND_EYE_PARK)
    assert_pose(hand_eye_park_martin(A, B), pose(R, t), TOL)


@pytest.mark.parametrize("method", ["shah", "li"])
def test_robot_world_matches_opencv(method):
    cv2 = pytest.importorskip("cv2")
    flag = {"shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
            "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}[method]
    solver = {"shah": robot_world_shah, "li": robot_world_li}[method]
    rng = np.random.default_rng(7)
    for _ in range(5):
        F, C = noisy_eye_in_hand(rng)
        B = se3.inverse(F)
        # world2cam = T_cam_target (the target is OpenCV's "world"), base2gripper = F^-1;
        # out: base2world = T_target_base, gripper2cam = T_cam_flange
        R_bw, t_bw, R_gc, t_gc = cv2.calibrateRobotWorldHandEye(*cv2_lists(C), *cv2_lists(B),
                                                                method=flag)
        X, Z = solver(C, B)
        assert_pose(X, pose(R_bw, t_bw), TOL)
        assert_pose(Z, pose(R_gc, t_gc), TOL)
        T_flange_cam, T_target_base = eye_in_hand_frames(F, C, method=method)
        assert_pose(T_flange_cam, se3.inverse(pose(R_gc, t_gc)), TOL)
        assert_pose(T_target_base, pose(R_bw, t_bw), TOL)


@pytest.mark.parametrize("method", ["shah", "li"])
def test_eye_to_hand_matches_opencv_robot_world(method):
    cv2 = pytest.importorskip("cv2")
    flag = {"shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
            "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}[method]
    rng = np.random.default_rng(8)
    F, C, _, _ = eye_to_hand(rng, 15)
    F, C = perturbed(rng, F, 1e-4, 1e-4), perturbed(rng, C, 1e-3, 1e-3)
    # the camera fixed: the flange poses go where OpenCV's base2gripper goes; then
    # base2world = T_target_flange, gripper2cam = T_cam_base
    R_x, t_x, R_z, t_z = cv2.calibrateRobotWorldHandEye(*cv2_lists(C), *cv2_lists(F),
                                                        method=flag)
    T_flange_target, T_cam_base = eye_to_hand_frames(F, C, method=method)
    assert_pose(T_flange_target, se3.inverse(pose(R_x, t_x)), TOL)
    assert_pose(T_cam_base, pose(R_z, t_z), TOL)


def test_eye_to_hand_agrees_with_opencvs_eye_to_hand_recipe():
    # OpenCV's documented eye-to-hand use of calibrateHandEye: base2gripper passed for
    # gripper2base gives cam2base.  A different unknown from ours (T_base_cam, not
    # T_flange_target), so on exact data only.
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(9)
    F, C, _, T_cam_base = eye_to_hand(rng)
    R, t = cv2.calibrateHandEye(*cv2_lists(se3.inverse(F)), *cv2_lists(C),
                                method=cv2.CALIB_HAND_EYE_PARK)
    assert_pose(pose(R, t), se3.inverse(T_cam_base), 1e-8)
    _, W = eye_to_hand_frames(F, C, method="park")
    assert_pose(se3.inverse(W), pose(R, t), 1e-8)


# --- refusals ------------------------------------------------------------------------

@pytest.mark.parametrize("method", METHODS)
def test_motions_about_one_axis_are_refused(method):
    rng = np.random.default_rng(10)
    X, Y = random_poses(rng), random_poses(rng)
    about_z = se3.from_rotation_translation(
        so3.exp(np.outer(rng.normal(size=6), [0.0, 0.0, 1.0])), rng.normal(size=(6, 3)))
    translations = se3.from_rotation_translation(np.eye(3), rng.normal(size=(6, 3)))
    for F in (about_z, translations):
        C = se3.inverse(F @ X) @ Y
        with pytest.raises(DataError, match="rotate about parallel axes only, or not at all"):
            eye_in_hand_frames(F, C, method=method)
    with pytest.raises(DataError, match="parallel axes"):
        hand_eye_park_martin(about_z, se3.inverse(X) @ about_z @ X)


def test_li_refuses_a_camera_aimed_at_one_point_from_one_distance():
    # t_A = R_A u - w for all views (the target point -u always at -w in the camera)
    # leaves the scale of Li's linear system free; Shah's and Park's are unaffected
    rng = np.random.default_rng(13)
    T_flange_cam, T_base_target = random_poses(rng), random_poses(rng)
    R = so3.exp(rng.normal(size=(6, 3)))
    C = se3.from_rotation_translation(R, [0.0, 0.0, 0.5] - R @ [0.1, 0.1, 0.0])
    F = T_base_target @ se3.inverse(C) @ se3.inverse(T_flange_cam)
    with pytest.raises(DataError, match="Li's linear system.*aimed at one point.*'shah'"):
        eye_in_hand_frames(F, C, method="li")
    for method in ("shah", "park"):
        X, _ = eye_in_hand_frames(F, C, method=method)
        assert_pose(X, T_flange_cam, TOL)


def test_bad_arguments_are_refused():
    rng = np.random.default_rng(11)
    F, C, _, _ = eye_in_hand(rng, 4)
    with pytest.raises(DataError, match=r"T_cam_target: 4 poses in T_base_flange but 3"):
        eye_in_hand_frames(F, C[:3])
    with pytest.raises(DataError, match="T_base_flange: need at least 3 poses, got 2"):
        eye_to_hand_frames(F[:2], C[:2])
    with pytest.raises(DataError, match=r"T_base_flange: expected an \(m, 4, 4\) array"):
        eye_in_hand_frames(F[0], C)
    scaled = F.copy()
    scaled[2, :3, :3] *= 2.0
    with pytest.raises(DataError, match=r"T_base_flange\[2\]: the rotation block is not"):
        eye_in_hand_frames(scaled, C)
    with pytest.raises(DataError, match="method: expected one of 'shah', 'li', 'park'"):
        eye_in_hand_frames(F, C, method="tsai")
    with pytest.raises(TypeError, match="T_cam_target"):
        eye_in_hand_frames(F, "views.csv")
    with pytest.raises(DataError, match="B: need at least 2 poses, got 1"):
        hand_eye_park_martin(F[:2], C[:1])
    with pytest.raises(DataError, match="A: need at least 3 poses"):
        robot_world_shah(F[:2], C[:2])
    nan = C.copy()
    nan[1, 0, 3] = np.nan
    with pytest.raises(DataError, match=r"B row 1"):
        robot_world_li(F, nan)
