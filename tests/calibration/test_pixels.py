"""Calibration from image points: the pixel rows against OpenCV, their Jacobian against
finite differences, and fits from the flange (no guess of the camera or target frames)
that land on the hidden truth."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration.identification.parameters import JointAxes
from poecal.calibration.identification.residuals import residuals
from poecal.calibration.identification.spec import ParameterSpec
from poecal.geometry.target import checkerboard

CAMERA = poecal.Camera(1000.0, 990.0, 640.0, 512.0, "plumb_bob",
                       (-0.1, 0.05, 0.001, -0.0005, 0.01), 1280, 1024)
TARGET = checkerboard(9, 6, 0.03)
NOISE = 0.3


@pytest.fixture(scope="module", params=poecal.SETUPS)
def sim(request):
    return poecal.simulate_camera_calibration(
        poecal.robots.load("ur10"), CAMERA, TARGET, 24, np.random.default_rng(7),
        setup=request.param, noise_px=NOISE, n_holdout=8)


def _cv2_pixels(sim, meas):
    """The true model's pixels of ``meas``' rows by cv2.projectPoints, view by view."""
    cv2 = pytest.importorskip("cv2")
    T = poecal.forward_kinematics(sim.true, meas.q, frame="world")
    out = np.empty((len(meas), 2))
    for i in range(len(meas)):  # per row: an independent evaluation of each
        T_cam_target = np.linalg.inv(T[i]) if meas.setup == "eye-in-hand" else T[i]
        rvec, _ = cv2.Rodrigues(T_cam_target[:3, :3])
        uv, _ = cv2.projectPoints(meas.target_points[i][None], rvec, T_cam_target[:3, 3],
                                  CAMERA.matrix, CAMERA.distortion)
        out[i] = uv.reshape(2)
    return out


def test_the_rows_are_opencvs_projection_through_the_chain(sim):
    meas = sim.measurements.subset(np.arange(0, len(sim.measurements), 7))
    expected = _cv2_pixels(sim, meas)
    r = residuals(sim.true, meas, sigmas=None, jacobian=False).r.reshape(-1, 2)
    np.testing.assert_allclose(r + meas.pixels, expected, rtol=0, atol=1e-8)
    # the noise the simulation added, as the residual sees it
    assert 0.2 < np.std(r) < 0.4


@pytest.mark.parametrize("spec", [
    ParameterSpec(), ParameterSpec(axes=False, tool=False, offsets=True),
    ParameterSpec(axes=False, tool=False, base=True),
    ParameterSpec(axes=False, tool=False, intrinsics=True)], ids=["axes+tool", "offsets",
                                                                 "base", "intrinsics"])
def test_the_jacobian_is_the_derivative(sim, spec):
    model = sim.true
    meas = sim.measurements.subset(np.arange(0, len(sim.measurements), 11))
    blocks = spec.build(model, meas, reference=model)
    J = residuals(model, meas, blocks).J
    h = 1e-6
    cols = []
    for b in blocks:
        for k in range(b.size):
            d = np.zeros(b.size)
            d[k] = h
            r = [residuals(b.apply(model, s * d), meas, jacobian=False).r for s in (1, -1)]
            cols.append((r[0] - r[1]) / (2 * h))
    Jn = np.stack(cols, axis=1)
    np.testing.assert_allclose(J, Jn, rtol=0, atol=1e-5 * np.abs(Jn).max())


def test_a_fit_from_the_flange_lands_on_the_truth(sim):
    # the nominal model's tool frame is the flange and its base the identity: the start
    # is the per-view PnP and the hand-eye solution on the nominal kinematics
    res = poecal.calibrate(sim.nominal, sim.measurements, holdout=sim.holdout,
                           sigmas=poecal.Sigmas(pixel=NOISE))
    assert res.converged and res.registered
    assert res.identifiability.rank == res.identifiability.expected_rank
    floor = NOISE * np.sqrt(2)  # the RMS of a 2-d error of NOISE per axis
    assert res.after.quantity == "pixel"
    assert res.before.position_rms > 10 * floor
    assert 0.85 * floor < res.after.position_rms < 1.1 * floor
    assert res.holdout.after_stats.position_rms < 1.2 * floor
    q = sim.holdout.q
    T_fit = poecal.forward_kinematics(res.model, q, frame="world")
    T_true = poecal.forward_kinematics(sim.true, q, frame="world")
    assert np.sqrt(np.mean(np.sum((T_fit[:, :3, 3] - T_true[:, :3, 3]) ** 2, 1))) < 1e-3


def test_frames_alone_are_a_hand_eye_calibration():
    # kinematics exact: the two frames alone fit the images to the noise
    nominal = poecal.robots.load("ur10")
    sim = poecal.simulate_camera_calibration(
        nominal, CAMERA, TARGET, 12, np.random.default_rng(3), noise_px=NOISE,
        perturbation=poecal.Perturbation(position_m=0, angle_rad=0, offset_rad=0,
                                         marker_m=0))
    res = poecal.calibrate(sim.nominal, sim.measurements, parameters="frames",
                           sigmas=poecal.Sigmas(pixel=NOISE))
    assert res.identifiability.rank == 12 and [b.name for b in res.blocks] == [
        "tool frame", "base frame"]
    np.testing.assert_allclose(res.model.screws, nominal.screws, rtol=0, atol=1e-15)
    X_fit = np.linalg.inv(nominal.home) @ res.model.home
    X_true = np.linalg.inv(nominal.home) @ sim.true.home
    assert np.linalg.norm(X_fit[:3, 3] - X_true[:3, 3]) < 5e-4
    assert np.linalg.norm(res.model.base[:3, 3] - sim.true.base[:3, 3]) < 5e-4
    assert res.after.position_rms < 1.1 * NOISE * np.sqrt(2)


def test_refined_intrinsics_find_the_true_focal_length(sim):
    wrong = CAMERA.with_intrinsics(CAMERA.intrinsics * np.r_[1.01, 1.01, np.ones(7)])
    model = sim.nominal.replace(camera=wrong)
    res = poecal.calibrate(model, sim.measurements, intrinsics=True,
                           sigmas=poecal.Sigmas(pixel=NOISE))
    assert [b.name for b in res.blocks][-1] == "camera intrinsics"
    assert res.identifiability.rank == res.identifiability.expected_rank
    cam = res.model.camera
    assert abs(cam.fx - CAMERA.fx) < 0.2 * abs(wrong.fx - CAMERA.fx)
    assert abs(cam.fy - CAMERA.fy) < 0.2 * abs(wrong.fy - CAMERA.fy)


def test_the_intrinsics_are_kept_without_refinement(sim):
    res = poecal.calibrate(sim.nominal, sim.measurements, sigmas=poecal.Sigmas(pixel=NOISE))
    assert res.model.camera is sim.nominal.camera
    assert "camera intrinsics" not in [b.name for b in res.blocks]
    assert isinstance(res.blocks[0], JointAxes)
