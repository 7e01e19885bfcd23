"""Real data: a Franka FR3 with an eye-in-hand camera (../shared/data/franka-camera)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import poecal


@pytest.fixture(scope="module")
def example(root):
    spec = importlib.util.spec_from_file_location("franka_camera",
                                                  root / "examples" / "franka_camera.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def data(shared_dir, example):
    model = example.starting_model()
    meas = poecal.load_measurements(shared_dir / "data/franka-camera/camera_in_board.csv", model)
    return model, meas


def test_starting_guess_is_about_a_centimetre_off(data):
    model, meas = data
    stats = poecal.validate(model, meas)
    assert len(meas) == 114
    assert 0.008 < stats.position_rms < 0.016  # README: ~10 mm, max ~14 mm
    assert stats.position_max < 0.02


def test_cross_validated_calibration_lowers_held_out_error(data, example):
    model, meas = data
    cv = poecal.cross_validate(model, meas, k=5, parameters="full", sigmas=example.SIGMAS)
    assert cv.after.n == len(meas)  # every configuration predicted once, held out
    assert cv.after.position_rms < 0.25 * cv.before.position_rms
    assert cv.after.position_rms < 0.003  # camera noise is mm-level: a few mm at best
    assert cv.after.rotation_rms < cv.before.rotation_rms
    quick = poecal.cross_validate(model, meas, k=5, parameters="offsets+tool",
                                  sigmas=example.SIGMAS)
    assert cv.after.position_rms < quick.after.position_rms < cv.before.position_rms


def test_full_calibration_is_identifiable_on_real_data(data, example):
    model, meas = data
    res = poecal.calibrate(model, meas, sigmas=example.SIGMAS)
    ident = res.identifiability
    assert ident.rank == ident.expected_rank == 4 * 7 + 6
    assert res.converged
    # a posteriori sigma close to the assumed mm-level noise: variance factor O(1)
    assert 0.1 < res.variance_factor < 10
    assert np.all(np.isfinite(res.standard_errors))
