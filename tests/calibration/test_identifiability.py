"""Never silently fit what the data cannot see: degenerate data sets."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration.identification.svd import observability_indices, scaled_svd
from poecal.calibration.simulate import (
    Perturbation,
    TrackerNoise,
    perturb_model,
    random_configurations,
    simulate_measurements,
)
from poecal.errors import IdentifiabilityError
from poecal.kinematics.model import Marker
from poecal.lie import se3


def _calibrate(nominal, meas, **kw):
    res = poecal.calibrate(nominal, meas, **kw)
    held = res.identifiability.unidentifiable
    # one held parameter per unidentifiable direction, exactly unchanged
    assert held.sum() == res.identifiability.n_parameters - res.identifiability.rank
    assert np.all(res.change[held] == 0.0)
    assert np.all(res.standard_errors[held] == 0.0)
    return res


def test_single_marker_on_last_axis_reports_last_joint_tilts_and_they_do_not_drift():
    ur5 = poecal.robots.load("ur5")
    rng = np.random.default_rng(1)
    true = perturb_model(ur5.replace(markers=(Marker("m", [0, 0, 0]),)), rng,
                         Perturbation(marker_m=0.0))
    # Put the true marker exactly on the true last axis, 5 cm out along it.
    last = true.joints[-1]
    p_world = last.point + 0.05 * last.axis
    p_tool = se3.inverse(true.home) @ np.append(p_world, 1.0)
    true = true.with_markers({"m": p_tool[:3]})
    nominal_p = se3.inverse(ur5.home) @ np.append(ur5.joints[-1].point + 0.05 * ur5.joints[-1].axis,
                                                 1.0)
    nominal = ur5.replace(markers=(Marker("m", nominal_p[:3]),))
    q = random_configurations(nominal, 80, rng)
    meas = simulate_measurements(true, q, rng, kind="position", noise=None)
    res = _calibrate(nominal, meas, register=False)
    ident = res.identifiability
    assert ident.rank == ident.n_parameters - 2
    # a real robot's marker is never exactly on the axis: generic data would see all
    assert ident.expected_rank == ident.n_parameters and ident.data_deficient
    text = ident.describe()
    assert len(text) == 2
    assert all("wrist_3" in t for t in text), text
    assert any("lies" in h and "wrist_3" in h for h in ident.hints), ident.hints
    # What can be seen is fitted: the marker positions are reproduced.
    qh = random_configurations(nominal, 50, rng)
    err = np.linalg.norm(poecal.marker_positions(res.model, qh) -
                         poecal.marker_positions(true, qh), axis=-1).max()
    assert err < 1e-9


def test_poses_varying_only_joint_1_are_reported_and_nothing_drifts():
    nominal = poecal.robots.load("ur5")
    rng = np.random.default_rng(2)
    true = perturb_model(nominal, rng)
    q = np.tile(np.array([0.0, -0.7, 1.1, -0.4, 0.9, 0.3]), (40, 1))
    q[:, 0] = np.linspace(-2.5, 2.5, 40)
    meas = simulate_measurements(true, q, rng, noise=TrackerNoise())
    res = _calibrate(nominal, meas, register=False)
    ident = res.identifiability
    assert ident.data_deficient
    assert ident.rank < ident.expected_rank == 30
    assert len(ident.null_directions) == ident.n_parameters - ident.rank
    assert ident.unidentifiable.sum() > 0
    # Joints 2..6 never moved, so their axes stay exactly at nominal.
    d_axes = np.abs(res.model.screws[1:] - nominal.screws[1:]).max()
    assert d_axes < 1e-12
    assert ident.observability["O1"] == 0.0
    assert sum("does not move" in h for h in ident.hints) == 5


def test_duplicated_poses_are_rank_deficient_and_reported():
    nominal = poecal.robots.load("ur5")
    rng = np.random.default_rng(3)
    true = perturb_model(nominal, rng)
    q = np.repeat(random_configurations(nominal, 3, rng), 20, axis=0)  # 60 poses, 3 distinct
    meas = simulate_measurements(true, q, rng, noise=TrackerNoise())
    res = _calibrate(nominal, meas, register=False)
    ident = res.identifiability
    assert ident.rank <= 18 < ident.expected_rank
    assert ident.describe()
    assert any("only 3 distinct configurations" in h for h in ident.hints)


def test_too_few_measurements_is_a_clear_error():
    nominal = poecal.robots.load("ur5")
    rng = np.random.default_rng(4)
    q = random_configurations(nominal, 4, rng)
    meas = simulate_measurements(nominal, q, rng)
    with pytest.raises(IdentifiabilityError, match="fewer than the 30 identifiable"):
        poecal.calibrate(nominal, meas)


def test_expected_rank_is_4r_2p_6_for_every_builtin():
    rng = np.random.default_rng(5)
    for name in poecal.robots.names():
        m = poecal.robots.load(name)
        r = sum(j.type != "prismatic" for j in m.joints)
        p = m.n_joints - r
        q = random_configurations(m, 5, rng)
        meas = simulate_measurements(m, q, rng)
        spec = poecal.ParameterSpec.named("full")
        assert poecal.calibration.expected_rank(m, meas, spec) == 4 * r + 2 * p + 6, name
        # the paper's raw 7n+6 set has exactly the same identifiable count
        raw = poecal.ParameterSpec.named("paper")
        blocks = raw.build(m, meas)
        assert sum(b.size for b in blocks) == 7 * m.n_joints + 6


def test_observability_indices_match_their_definitions():
    s = np.array([4.0, 2.0, 1.0, 0.5])
    o = observability_indices(s, 9)
    assert o["O1"] == pytest.approx((4 * 2 * 1 * 0.5) ** 0.25 / 3)
    assert o["O2"] == pytest.approx(0.5 / 4)
    assert o["O3"] == pytest.approx(0.5)
    assert o["O4"] == pytest.approx(0.25 / 4)
    assert o["O5"] == pytest.approx(1 / (0.25 + 0.5 + 1 + 2))


def test_analyze_needs_no_measured_values():
    nominal = poecal.robots.load("ur5")
    rng = np.random.default_rng(6)
    q = random_configurations(nominal, 30, rng)
    meas = poecal.Measurements.from_poses(q, np.broadcast_to(np.eye(4), (30, 4, 4)))
    ident = poecal.analyze(nominal, meas)
    assert ident.rank == ident.expected_rank == 30
    assert ident.hints == ()
    assert np.isfinite(ident.condition_number) and ident.condition_number > 1


def test_gram_factorization_matches_direct_svd():
    """The solvers' J^T J route agrees with LAPACK's SVD of J itself."""
    from poecal.calibration.identification.svd import gram, svd_from_gram

    nominal = poecal.robots.load("puma560")
    rng = np.random.default_rng(8)
    meas = simulate_measurements(perturb_model(nominal, rng),
                                 random_configurations(nominal, 50, rng), rng)
    blocks = poecal.ParameterSpec.named("full").build(nominal, meas)
    res = poecal.calibration.residuals(nominal, meas, blocks)
    direct = scaled_svd(res.J, r=res.r)
    fast = svd_from_gram(gram(res.J, res.r))
    assert fast.rank == direct.rank == 30
    np.testing.assert_allclose(fast.s, direct.s, rtol=1e-9)
    np.testing.assert_allclose(fast.solve(), direct.solve(), rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(fast.covariance(), direct.covariance(), rtol=1e-7, atol=1e-30)
    # and on a rank-deficient problem (joint 1 only) both see the same rank
    q = np.tile(random_configurations(nominal, 1, rng), (30, 1))
    q[:, 0] = np.linspace(-2, 2, 30)
    m1 = simulate_measurements(nominal, q, rng)
    r1 = poecal.calibration.residuals(nominal, m1, blocks)
    assert svd_from_gram(gram(r1.J, r1.r)).rank == scaled_svd(r1.J).rank < 30
