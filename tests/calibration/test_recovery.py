"""Calibration recovers perturbed robots; noisy fits match their covariance.

Noise-free: a robot with ~5 mm / ~1 deg errors on every axis and the tool (and a
base frame metres away for the tracker) is recovered to <= 1e-9 m and 1e-9 rad on
held-out configurations in <= 15 iterations, from full poses and from 3 markers.
"""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration.simulate import (
    Perturbation,
    TrackerNoise,
    perturb_model,
    random_configurations,
    simulate_measurements,
)
from poecal.kinematics.model import Joint, Marker, RobotModel
from poecal.lie import se3

MARKERS = (Marker("smr1", [0.06, 0.0, 0.03]), Marker("smr2", [0.0, 0.07, 0.04]),
           Marker("smr3", [-0.05, -0.04, 0.06]))


def _seven_dof() -> RobotModel:
    """A 7-DOF arm (iiwa-like geometry) built from screws, independent of the built-ins."""
    z, y = [0, 0, 1], [0, 1, 0]
    joints = (
        Joint.revolute("a1", z, [0, 0, 0]),
        Joint.revolute("a2", y, [0, 0, 0.34]),
        Joint.revolute("a3", z, [0, 0, 0]),
        Joint.revolute("a4", [0, -1, 0], [0, 0, 0.74]),
        Joint.revolute("a5", z, [0, 0, 0]),
        Joint.revolute("a6", y, [0, 0, 1.14]),
        Joint.revolute("a7", z, [0, 0, 0]),
    )
    home = np.eye(4)
    home[2, 3] = 1.266
    return RobotModel(joints, home, name="7dof", markers=MARKERS)


def _robot(name: str) -> RobotModel:
    if name == "7dof":
        return _seven_dof()
    m = poecal.robots.load(name)
    return m if m.markers else m.replace(markers=MARKERS)


ROBOTS = ["puma560", "ur5", "7dof", "scara"]


def _errors(model, true, q):
    T = poecal.forward_kinematics(model, q, frame="world")
    Tt = poecal.forward_kinematics(true, q, frame="world")
    dp = np.linalg.norm(T[:, :3, 3] - Tt[:, :3, 3], axis=1)
    dr = np.linalg.norm(poecal.so3.log(T[:, :3, :3] @ np.swapaxes(Tt[:, :3, :3], 1, 2)), axis=1)
    return dp.max(), dr.max()


@pytest.mark.parametrize("name", ROBOTS)
def test_noise_free_full_pose_recovery(name):
    nominal = _robot(name)
    rng = np.random.default_rng(20)
    true = perturb_model(nominal, rng, Perturbation(base_m=1.5, base_rad=0.8))
    q = random_configurations(nominal, 60, rng)
    meas = simulate_measurements(true, q, rng, noise=None)
    res = poecal.calibrate(nominal, meas)
    qh = random_configurations(nominal, 200, rng)
    before = _errors(nominal.replace(base=true.base), true, qh)
    dp, dr = _errors(res.model, true, qh)
    assert before[0] > 1e-3  # the errors were real
    assert dp <= 1e-9 and dr <= 1e-9, (dp, dr)
    assert res.iterations <= 15 and res.converged
    r, p = sum(j.type != "prismatic" for j in nominal.joints), sum(
        j.type == "prismatic" for j in nominal.joints)
    assert res.identifiability.rank == res.identifiability.expected_rank == 4 * r + 2 * p + 6


@pytest.mark.parametrize("name", ROBOTS)
def test_noise_free_three_marker_recovery(name):
    nominal = _robot(name)
    rng = np.random.default_rng(21)
    true = perturb_model(nominal, rng, Perturbation(base_m=2.0, base_rad=1.0))
    q = random_configurations(nominal, 60, rng)
    meas = simulate_measurements(true, q, rng, kind="position", noise=None)
    res = poecal.calibrate(nominal, meas)
    assert res.registered  # the tracker frame is far from the robot base
    qh = random_configurations(nominal, 200, rng)
    x = poecal.marker_positions(res.model, qh, frame="world")
    xt = poecal.marker_positions(true, qh, frame="world")
    err = np.linalg.norm(x - xt, axis=-1).max()
    assert err <= 1e-9, err
    assert res.iterations <= 15 and res.converged
    ident = res.identifiability
    assert ident.rank == ident.expected_rank == ident.n_parameters


@pytest.mark.parametrize("method", ["ils", "lm"])
def test_paper_parameterization_and_lm_also_recover(method):
    nominal = poecal.robots.load("ur5")
    rng = np.random.default_rng(4)
    true = perturb_model(nominal, rng)
    q = random_configurations(nominal, 50, rng)
    meas = simulate_measurements(true, q, rng, noise=None)
    for parameters in ("full", "paper"):
        res = poecal.calibrate(nominal, meas, parameters=parameters, method=method)
        qh = random_configurations(nominal, 100, rng)
        dp, dr = _errors(res.model, true, qh)
        assert dp <= 1e-9 and dr <= 1e-9, (parameters, dp, dr)
        for j in res.model.joints:  # revolute joints stayed revolute
            assert abs(np.linalg.norm(j.screw[:3]) - 1) < 1e-12 and abs(j.pitch) < 1e-12


def test_offsets_only_calibration_recovers_pure_offset_errors():
    nominal = poecal.robots.load("ur5")
    rng = np.random.default_rng(9)
    true = nominal.with_offsets(rng.normal(size=6) * 0.01)
    q = random_configurations(nominal, 30, rng)
    meas = simulate_measurements(true, q, rng, noise=None)
    res = poecal.calibrate(nominal, meas, parameters="offsets", register=False)
    np.testing.assert_allclose(res.model.offsets, true.offsets, atol=1e-12)
    assert res.identifiability.n_parameters == 6


def test_offsets_base_tool_finds_redundancy_with_base():
    """Joint 1's offset is a base rotation about axis 1: reported, and it does not drift."""
    nominal = poecal.robots.load("ur5")
    rng = np.random.default_rng(10)
    true = nominal.with_offsets(rng.normal(size=6) * 0.01).replace(
        base=se3.exp([0, 0, 0.02, 0.01, -0.02, 0.03]),
        home=nominal.home @ se3.exp([0.01, 0, 0, 0.002, 0, 0]))
    q = random_configurations(nominal, 40, rng)
    meas = simulate_measurements(true, q, rng, noise=None)
    res = poecal.calibrate(nominal, meas, parameters="offsets+base+tool", register=False)
    ident = res.identifiability
    assert ident.rank < ident.n_parameters
    text = " | ".join(ident.describe())
    assert "shoulder_pan: zero offset" in text and "base: rotation about z" in text
    # The data are still fitted exactly, and the redundant pair did not drift apart.
    assert res.after.position_max < 1e-9
    N = res.identifiability.unidentifiable
    assert N.any()


def test_robust_loss_flags_and_discounts_outliers():
    nominal = poecal.robots.load("ur5").replace(markers=MARKERS)
    rng = np.random.default_rng(12)
    true = perturb_model(nominal, rng)
    q = random_configurations(nominal, 80, rng)
    meas = simulate_measurements(true, q, rng, noise=TrackerNoise())
    bad = np.array([5, 17, 40])
    poses = meas.poses.copy()
    poses[bad, :3, 3] += 0.004  # 4 mm blunders
    meas_bad = poecal.Measurements.from_poses(meas.q, poses, sigma_position=meas.sigma_position,
                                              sigma_rotation=meas.sigma_rotation)
    qh = random_configurations(nominal, 100, rng)
    plain = poecal.calibrate(nominal, meas_bad)
    robust = poecal.calibrate(nominal, meas_bad, loss="huber", method="lm")
    assert set(bad) <= set(robust.outliers.tolist())
    e_plain = _errors(plain.model, true, qh)[0]
    e_robust = _errors(robust.model, true, qh)[0]
    assert e_robust < 0.5 * e_plain
    assert np.all(robust.measurement_weights[bad] < 0.1)


def test_noisy_monte_carlo_matches_covariance_prediction():
    """Held-out RMS position error within 10% of the covariance prediction, 50 trials."""
    nominal = poecal.robots.load("ur5")
    rng = np.random.default_rng(2024)
    err2, pred2 = [], []
    for _ in range(50):
        true = perturb_model(nominal, rng)
        q = random_configurations(nominal, 40, rng)
        meas = simulate_measurements(true, q, rng, noise=TrackerNoise())
        res = poecal.calibrate(nominal, meas, register=False)
        qh = random_configurations(nominal, 100, rng)
        T = poecal.forward_kinematics(res.model, qh, frame="world")
        Tt = poecal.forward_kinematics(true, qh, frame="world")
        err2.append(np.mean(np.sum((T[:, :3, 3] - Tt[:, :3, 3]) ** 2, axis=1)))
        pred2.append(np.mean(res.predicted_accuracy(qh) ** 2))
    ratio = np.sqrt(np.mean(err2) / np.mean(pred2))
    assert 0.9 <= ratio <= 1.1, ratio


def test_three_marker_monte_carlo_matches_covariance_prediction():
    nominal = poecal.robots.load("puma560")
    rng = np.random.default_rng(77)
    err2, pred2 = [], []
    for _ in range(30):
        true = perturb_model(nominal, rng)
        q = random_configurations(nominal, 40, rng)
        meas = simulate_measurements(true, q, rng, kind="position", noise=TrackerNoise())
        res = poecal.calibrate(nominal, meas, register=False)
        qh = random_configurations(nominal, 50, rng)
        x = poecal.marker_positions(res.model, qh, frame="world")[:, 0]
        xt = poecal.marker_positions(true, qh, frame="world")[:, 0]
        err2.append(np.mean(np.sum((x - xt) ** 2, axis=1)))
        pred2.append(np.mean(res.predicted_accuracy(qh, marker=0) ** 2))
    ratio = np.sqrt(np.mean(err2) / np.mean(pred2))
    assert 0.9 <= ratio <= 1.1, ratio


def test_after_statistics_equal_an_independent_validation():
    nominal = poecal.robots.load("ur5").replace(markers=MARKERS)
    rng = np.random.default_rng(31)
    true = perturb_model(nominal, rng)
    for kind in ("pose", "position"):
        meas = simulate_measurements(true, random_configurations(nominal, 40, rng), rng,
                                     kind=kind, noise=TrackerNoise())
        res = poecal.calibrate(nominal, meas)
        ref = poecal.validate(res.model, meas)
        for key, val in ref.as_dict().items():
            if isinstance(val, str):  # quantity: "length"
                assert getattr(res.after, key) == val, key
            elif val is not None:
                assert getattr(res.after, key) == pytest.approx(val, rel=1e-9, abs=1e-15), key
