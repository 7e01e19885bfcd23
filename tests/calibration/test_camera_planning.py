"""Planning for image points (issue 21): plans of views that see the target, and a
calibration on simulated images at the planned configurations that identifies the
parameters.  OpenCV's projectPoints is the oracle of the planned pixels."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration.identification.residuals import residual_blocks
from poecal.calibration.planning import TargetInView, planned_measurements, planned_rows
from poecal.calibration.simulate import perturb_model
from poecal.errors import DataError
from poecal.geometry.target import checkerboard
from poecal.kinematics.camera import Camera
from poecal.lie import se3

CAMERA = Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob", (-0.1, 0.05, 0.001, -0.0005, 0.0),
                1280, 1024)
BOARD = checkerboard(9, 6, 0.03)
SIGMAS = poecal.Sigmas(pixel=0.2)


@pytest.fixture(scope="module", params=["eye-in-hand", "eye-to-hand"])
def planned(request):
    setup = request.param
    rig = poecal.camera_rig(poecal.robots.load("ur10"), CAMERA, BOARD, setup=setup)
    view = TargetInView(BOARD, setup)
    plan = poecal.plan_configurations(rig, 12, view=view, n_candidates=300, sigmas=SIGMAS,
                                      rng=np.random.default_rng(4))
    return setup, rig, view, plan


def opencv_pixels(cv2, rig, q, setup):
    """``(V, 54, 2)``: the board's corners through cv2.projectPoints at each pose."""
    out = []
    for T in poecal.forward_kinematics(rig, q, frame="world"):
        Tc = se3.inverse(T) if setup == "eye-in-hand" else T  # the board in the camera
        rvec, _ = cv2.Rodrigues(Tc[:3, :3])
        uv, _ = cv2.projectPoints(BOARD.points, rvec, Tc[:3, 3], CAMERA.matrix.copy(),
                                  CAMERA.distortion.copy())
        out.append(uv[:, 0])
    return np.array(out)


def test_every_planned_view_sees_the_whole_board(planned):
    cv2 = pytest.importorskip("cv2")
    setup, rig, view, plan = planned
    assert plan.q.shape == (12, 6) and plan.space.kind == "pixel"
    assert [s[0] for s in plan.stages][:4] == ["n_candidates", "margin", "image", "angle"]
    assert plan.stages[0][1] == "aimed at the target"
    assert all(c.passed.all() for c in view.check(rig, plan.q))
    uv = opencv_pixels(cv2, rig, plan.q, setup)
    assert uv[..., 0].min() >= 19.5 and uv[..., 0].max() <= 1259.5
    assert uv[..., 1].min() >= 19.5 and uv[..., 1].max() <= 1003.5
    # the planned measurements are those pixels, 54 rows (108 equations) per view
    meas = planned_measurements(rig, plan.q, target=BOARD, setup=setup)
    assert meas.kind == "pixel" and meas.setup == setup and len(meas) == 12 * 54
    np.testing.assert_allclose(meas.pixels, uv.reshape(-1, 2), atol=1e-6)
    assert meas.point_ids[:3].tolist() == ["0", "1", "2"]
    assert sorted(set(meas.view)) == sorted(f"view {i + 1}" for i in range(12))


def test_the_plan_beats_random_views_and_its_rows_hold_the_views_information(planned):
    setup, rig, view, plan = planned
    sp = plan.space
    assert sp.rank == sp.expected_rank == 30  # UR10, full: 4 per joint and the camera's 6
    assert sp.rows.shape[1:] == (6, 30)  # 108 rows per view folded to a pose's 6
    assert sp.target is BOARD and sp.setup == setup
    assert plan.position_std_rms < plan.random_position_std_rms
    # the information of the plan, from the residual Jacobian of its images directly
    meas, owner = planned_rows(rig, plan.q, target=BOARD, setup=setup)
    assert np.array_equal(owner, np.repeat(np.arange(12), 54))
    A = np.moveaxis(residual_blocks(sp.model, meas, sp.blocks, SIGMAS)[1], -1, 0)
    B = A.reshape(-1, A.shape[-1]) @ sp.basis
    # the plan's joints are the candidates' (or whole turns away: the same pose)
    turns = np.angle(np.exp(1j * (sp.q[None] - plan.q[:, None])))  # (12, C, 6)
    design = np.argmin(np.abs(turns).max(axis=2), axis=1)
    assert np.abs(turns[np.arange(12), design]).max() < 1e-9
    np.testing.assert_allclose(sp.information(design), B.T @ B, rtol=1e-9,
                               atol=1e-9 * np.abs(B.T @ B).max())


def test_images_at_the_planned_views_calibrate_the_robot(planned):
    setup, rig, view, plan = planned
    rng = np.random.default_rng(11)
    true = perturb_model(rig, rng)
    meas = poecal.simulate_image_points(true, plan.q, BOARD, rng, setup=setup, noise_px=0.2)
    assert len(meas) > 0.9 * 12 * 54  # the perturbed robot still sees nearly every corner
    result = poecal.calibrate(rig, meas, parameters="full", sigmas=SIGMAS, check_fit=False)
    assert result.converged
    ident = result.identifiability
    assert ident.rank == ident.expected_rank == plan.space.rank
    assert result.after.position_rms < 0.4 < result.before.position_rms  # px
    # the tool frame (camera or board) where the true robot puts it, within the prediction
    q = poecal.random_configurations(rig, 200, rng, margin=0.05)
    err = np.linalg.norm(poecal.forward_kinematics(result.model, q, frame="world")[:, :3, 3]
                         - poecal.forward_kinematics(true, q, frame="world")[:, :3, 3], axis=1)
    nominal = np.linalg.norm(poecal.forward_kinematics(rig, q, frame="world")[:, :3, 3]
                             - poecal.forward_kinematics(true, q, frame="world")[:, :3, 3],
                             axis=1)
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms < 3 * plan.position_std_rms and rms < 0.01 * float(np.sqrt(np.mean(nominal**2)))


def test_a_plan_that_refines_the_intrinsics_too():
    """The camera's 9 intrinsics on top: an image then informs more than a pose (its rows
    fold to more than 6), and the plan still reaches the expected rank."""
    rig = poecal.camera_rig(poecal.robots.load("ur10"), CAMERA, BOARD)
    spec = poecal.ParameterSpec(intrinsics=True)
    plan = poecal.plan_configurations(rig, 12, view=TargetInView(BOARD), parameters=spec,
                                      n_candidates=200, sigmas=SIGMAS)
    assert plan.space.rank == plan.space.expected_rank == 30 + 9
    assert 6 < plan.space.rows.shape[1] <= 2 * 54
    assert plan.position_std_rms < plan.random_position_std_rms


def test_a_plan_for_image_points_needs_its_target():
    rig = poecal.camera_rig(poecal.robots.load("ur10"), CAMERA, BOARD)
    with pytest.raises(DataError, match="image points need the target") as e:
        poecal.plan_configurations(rig, 8, kind="pixel", n_candidates=50)
    assert e.value.where == "kind"
    with pytest.raises(DataError, match="a target goes with image points, not pose data"):
        poecal.plan_configurations(rig, 8, kind="pose", view=TargetInView(BOARD),
                                   n_candidates=50)
    with pytest.raises(TypeError, match="view: expected a TargetInView"):
        poecal.plan_configurations(rig, 8, view=BOARD, n_candidates=50)
    # a configuration that does not see the board is not an image
    with pytest.raises(DataError, match="configuration 1 sees 0 of the target's 54 points") as e:
        planned_measurements(rig, np.zeros((2, 6)), target=BOARD)
    assert e.value.where == "q"
    with pytest.raises(DataError, match="image points need a camera"):
        planned_measurements(rig.replace(camera=None), np.zeros((1, 6)), target=BOARD)
