"""Compliance, transmission error and errors in variables: columns, recovery, selection.

Columns are checked against central finite differences through each block's
own retraction; the chain with joint errors against an independent evaluation
(geometric FK at the corrected angles); recovery on simulated robots where the
effect is the true cause, with its reported standard errors; the whitening of
errors in variables against the dense formula it stands for.
"""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration import Compliance, Harmonics, JointAxes, ToolFrame, residuals
from poecal.calibration.identification.nongeometric import (
    compliance_joints,
    torque_spans,
    with_payload,
    with_unit_load,
    wrist_centre,
)
from poecal.calibration.identification.residuals import Sigmas, residual_blocks
from poecal.calibration.selection import select_terms
from poecal.calibration.simulate import (
    Perturbation,
    TrackerNoise,
    perturb_model,
    random_configurations,
    simulate_measurements,
)
from poecal.kinematics.data import chain_state
from poecal.kinematics.joint_errors import JointErrors, Load
from poecal.kinematics.joints import gravity_torques, torques_at
from poecal.lie import se3


def _with_errors(model, compliance=None, harmonics=None):
    model = with_unit_load(model)
    je = model.joint_errors
    n = model.n_joints
    c = np.zeros(n) if compliance is None else np.asarray(compliance, float)
    H = np.zeros((n, 4)) if harmonics is None else np.asarray(harmonics, float)
    return model.replace(joint_errors=je.replace(compliance=c, harmonics=H))


def _puma_errors():
    c = np.zeros(6)
    c[1], c[2] = 4e-5, 6e-5
    H = np.zeros((6, 4))
    H[0] = [30e-6, -20e-6, 8e-6, 5e-6]
    H[3, :2] = [40e-6, 10e-6]
    return c, H


def test_chain_with_joint_errors_equals_geometric_fk_at_corrected_angles():
    model = poecal.robots.load("puma560")
    c, H = _puma_errors()
    m = _with_errors(model, c, H)
    q = random_configurations(model, 20, np.random.default_rng(0))
    geo = m.replace(joint_errors=None)
    # independent: torques from the base-frame link poses of the geometric model
    P = poecal.kinematics.link_poses(geo, q)  # (N, n, 4, 4) of E_1..E_k
    ld = m.joint_errors.loads[0]
    g = m.joint_errors.gravity
    tau = np.empty((20, 6))
    for i in range(6):
        prev = np.broadcast_to(np.eye(4), (20, 4, 4)) if i == 0 else P[:, i - 1]
        xi = (se3.adjoint(prev) @ model.screws[i])  # (N, 6)
        cpos = P[:, ld.joint, :3, :3] @ ld.point + P[:, ld.joint, :3, 3]
        F = ld.mass_kg * g
        tau[:, i] = np.einsum("ni,ni->n", xi[:, :3], np.cross(cpos, F)) + xi[:, 3:] @ F
    s, co = np.sin(q), np.cos(q)
    delta = c * tau + H[:, 0] * s + H[:, 1] * co + H[:, 2] * np.sin(2 * q) + H[:, 3] * np.cos(2 * q)
    expected = poecal.forward_kinematics(geo, q + delta)
    np.testing.assert_allclose(poecal.forward_kinematics(m, q), expected, atol=1e-14)
    np.testing.assert_allclose(poecal.forward_kinematics_body(m, q), expected, atol=1e-12)
    st = chain_state(m, q)
    np.testing.assert_allclose(st.torques.T, tau, rtol=1e-12, atol=1e-12)
    # the unit load sits at the PUMA's wrist centre: the wrist joints carry no torque
    np.testing.assert_allclose(tau[:, 3:], 0.0, atol=1e-12)
    assert np.abs(tau[:, 1]).max() > 1.0


def test_joint_errors_move_the_tool_by_a_realistic_amount():
    model = poecal.robots.load("puma560")
    c, H = _puma_errors()
    m = _with_errors(model, c)
    q = random_configurations(model, 200, np.random.default_rng(1), margin=0.05)
    d = poecal.forward_kinematics(m, q)[:, :3, 3] - poecal.forward_kinematics(model, q)[:, :3, 3]
    dev = np.linalg.norm(d, axis=1)
    assert 0.1e-3 < dev.max() < 0.6e-3  # 0.1-0.3 mm class deflection, as on real arms


def test_offsets_folded_keep_fk_with_compliance():
    model = poecal.robots.load("ur5")
    rng = np.random.default_rng(2)
    m = _with_errors(model.with_offsets(rng.normal(size=6) * 0.2), rng.normal(size=6) * 1e-4,
                     rng.normal(size=(6, 4)) * 1e-4)
    m = with_payload(m, 3.0, [0.0, 0.05, 0.1])
    q = rng.uniform(-2, 2, size=(10, 6))
    folded = m.with_offsets_folded()
    assert np.all(folded.offsets == 0)
    np.testing.assert_allclose(poecal.forward_kinematics(folded, q),
                               poecal.forward_kinematics(m, q), atol=1e-13)


def test_wrist_centre_and_default_compliant_joints():
    puma = poecal.robots.load("puma560")
    c = wrist_centre(puma)
    for j in puma.joints[3:]:
        assert np.linalg.norm(np.cross(c - j.point, j.axis)) < 1e-12
    q = random_configurations(puma, 50, np.random.default_rng(3))
    loaded = with_unit_load(puma)
    # vertical first axis: gravity never turns it; the wrist carries a load on its axes
    assert compliance_joints(loaded, q) == (1, 2)
    span = torque_spans(loaded, q)
    assert span[0] < 1e-12 and span[1] > 1.0
    # mounted on a wall (gravity along base x), joint 1 feels gravity too
    wall = loaded.replace(joint_errors=loaded.joint_errors.replace(gravity=[-9.81, 0, 0]))
    assert 0 in compliance_joints(wall, q)


def test_payload_replaces_the_unit_load_and_converts_tool_coordinates():
    ur5 = poecal.robots.load("ur5")
    m = with_payload(with_unit_load(ur5), 2.0, [0.0, 0.0, 0.1])
    (ld,) = m.joint_errors.loads
    assert m.joint_errors.load_source == "user" and ld.mass_kg == 2.0
    np.testing.assert_allclose(ld.point, ur5.home[:3, :3] @ [0, 0, 0.1] + ur5.home[:3, 3])
    # a payload rides with the tool: its torque about every joint equals that of
    # the force at the moving point
    q = np.array([[0.3, -1.0, 1.2, 0.4, 0.5, -0.3]])
    T = poecal.forward_kinematics(ur5, q)[0]
    x = T[:3, :3] @ [0, 0, 0.1] + T[:3, 3]
    Js = poecal.jacobian_space(ur5, q)[0]
    F = 2.0 * np.array([0, 0, -9.80665])
    expected = Js.T @ np.concatenate([np.cross(x, F), F])  # tau = J^T W
    np.testing.assert_allclose(torques_at(m, q)[:, 0], expected, rtol=1e-12, atol=1e-12)


def _rph():
    from poecal.kinematics.model import Joint, Marker, RobotModel

    joints = (
        Joint.revolute("r1", [0, 0.6, 0.8], [0.1, 0.0, 0.0]),
        Joint.prismatic("p2", [0, 0.6, 0.8]),
        Joint.helical("h3", [1, 0, 0], [0.0, 0.2, 0.3], pitch=0.02),
        Joint.revolute("r4", [0, 1, 0], [0.4, 0.0, 0.3]),
    )
    home = se3.exp(np.array([0.3, -0.2, 0.5, 0.5, 0.1, 0.3]))
    base = se3.exp(np.array([0.2, 0.1, -0.3, 1.0, -0.5, 0.2]))
    return RobotModel(joints, home, name="rph", base=base,
                      markers=(Marker("a", [0.05, 0.0, 0.02]), Marker("b", [0.0, 0.06, 0.03])))


@pytest.mark.parametrize("kind", ["pose", "position"])
def test_compliance_and_harmonic_columns_match_finite_differences(kind, block_fd):
    rng = np.random.default_rng(11)
    model = _rph()
    loads = (Load("l2", 3.0, [0.3, 0.1, 0.2], 1), Load("l4", 1.5, [0.5, -0.1, 0.4], 3))
    je = JointErrors(rng.normal(size=4) * 1e-3, rng.normal(size=(4, 4)) * 1e-3, loads)
    model = model.replace(joint_errors=je)
    q = random_configurations(model, 7, rng)
    meas = simulate_measurements(perturb_model(model, rng), q, rng, kind=kind)
    blocks = (Compliance.build(model, (0, 1, 2, 3)), Harmonics.build(model, (0, 2, 3), 2))
    J = residuals(model, meas, blocks).J
    for col, (label, fd) in enumerate(block_fd(model, meas, blocks, 1e-6)):
        scale = max(np.abs(J[:, col]).max(), 1.0)
        np.testing.assert_allclose(J[:, col], fd, rtol=0, atol=1e-6 * scale, err_msg=label)
        assert np.abs(fd).max() > 1.0  # every column does move the residuals


def test_block_values_and_apply_round_trip():
    model = _with_errors(poecal.robots.load("puma560"))
    comp = Compliance.build(model, (1, 2))
    harm = Harmonics.build(model, (0, 1, 2, 3, 4, 5), 2)
    moved = harm.apply(comp.apply(model, np.array([1e-5, 2e-5])), np.arange(24) * 1e-6)
    np.testing.assert_array_equal(comp.values(moved), [1e-5, 2e-5])
    np.testing.assert_allclose(harm.values(moved), np.arange(24) * 1e-6)
    assert moved.joint_errors.harmonics[2, 3] == pytest.approx(11e-6)
    assert comp.units == ("rad/(N m)",) * 2 and "unit load" in comp.labels[0]


@pytest.fixture(scope="module")
def puma_case():
    """PUMA 560 whose true joints bend and whose gears have transmission error."""
    rng = np.random.default_rng(1)
    nom = poecal.robots.load("puma560")
    true_geo = perturb_model(nom, rng, Perturbation(position_m=1e-3, angle_rad=1e-3,
                                                   offset_rad=1e-3))
    c, H = _puma_errors()
    q = random_configurations(nom, 300, rng, 0.05)
    qh = random_configurations(nom, 300, rng, 0.05)
    return nom, true_geo, c, H, q, qh, rng


def test_injected_compliance_and_harmonics_are_recovered_within_their_standard_errors(puma_case):
    nom, true_geo, c, H, q, qh, rng = puma_case
    H1 = H.copy()
    H1[:, 2:] = 0.0
    true = _with_errors(true_geo, c, H1)
    meas = simulate_measurements(true, q, rng)
    hold = simulate_measurements(true, qh, rng)
    res = poecal.calibrate(nom, meas, terms=("compliance", "harmonics1"), holdout=hold)
    values = np.concatenate([b.values(res.model) for b in res.blocks])
    se = res.standard_errors
    truth = {}
    for i in (1, 2):
        truth[f"joint j{i + 1}: compliance"] = c[i]
    for i in range(6):
        truth[f"joint j{i + 1}: transmission error sin q"] = H1[i, 0]
        truth[f"joint j{i + 1}: transmission error cos q"] = H1[i, 1]
    z = []
    for lab, v, s in zip(res.labels, values, se):
        for key, t in truth.items():
            if lab.startswith(key + " "):
                z.append((v - t) / s)
    assert len(z) == len(truth)
    z = np.array(z)
    assert np.all(np.abs(z) < 4.0), z
    assert 0.4 < np.sqrt(np.mean(z**2)) < 2.0  # honest standard errors
    # the held-out error returns to the noise floor: the true model does as well
    floor = poecal.validate(true, hold).position_rms
    geo = poecal.calibrate(nom, meas, holdout=hold)
    assert geo.holdout.after_stats.position_rms > 2.5 * floor
    assert res.holdout.after_stats.position_rms < 1.1 * floor


def test_selection_keeps_compliance_when_it_is_the_cause_and_rejects_it_otherwise(puma_case):
    nom, true_geo, c, _, q, _, rng = puma_case
    bent = simulate_measurements(_with_errors(true_geo, c), q, rng)
    sel = select_terms(nom, bent)
    assert sel.terms == ("compliance",)
    table = {cd.name: cd for cd in sel.candidates}
    assert table["geometric"].cv_position_rms > 3 * table["compliance"].cv_position_rms
    # overfitting shows: more terms, no better held-out error
    assert table["compliance+harmonics2"].score >= table["compliance"].score
    d = sel.as_dict()
    assert d["chosen"] == ["compliance"] and [r["chosen"] for r in d["candidates"]].count(True) == 1
    assert sel.result.model.joint_errors.compliance[1] == pytest.approx(c[1], rel=0.1)

    straight = simulate_measurements(true_geo, q, rng)
    sel = select_terms(nom, straight)
    assert sel.terms == ()
    assert sel.result.model.joint_errors is None


def test_selection_finds_transmission_error(puma_case):
    nom, true_geo, _, H, q, _, rng = puma_case
    H1 = np.zeros((6, 4))
    H1[:, :2] = H[:, :2] * 3
    meas = simulate_measurements(_with_errors(true_geo, harmonics=H1), q, rng)
    sel = select_terms(nom, meas, candidates=((), ("compliance",), ("harmonics1",)))
    assert sel.terms == ("harmonics1",)


def test_one_step_fold_fits_agree_with_refits(puma_case):
    nom, true_geo, c, _, q, _, rng = puma_case
    meas = simulate_measurements(_with_errors(true_geo, c), q[:120], rng)
    a = select_terms(nom, meas, candidates=((), ("compliance",)))
    b = select_terms(nom, meas, candidates=((), ("compliance",)), refit=True)
    # one step from the geometric solution: second order in the extension's change
    # (0.1 mm of tool deflection here), i.e. well below a micrometre per point
    for ca, cb in zip(a.candidates, b.candidates):
        np.testing.assert_allclose(ca.cv_position, cb.cv_position, rtol=0, atol=2e-7)
        assert ca.cv_position_rms == pytest.approx(cb.cv_position_rms, rel=1e-4)
        assert ca.score == pytest.approx(cb.score, rel=1e-3)
    assert a.terms == b.terms == ("compliance",)


def test_folds_group_configurations():
    from poecal.calibration.fit.calibrate import configuration_folds

    q = np.repeat(np.random.default_rng(0).normal(size=(12, 3)), 3, axis=0)
    meas = poecal.Measurements.from_positions(q, np.zeros((36, 3)), np.tile([0, 1, 2], 12))
    fold, config = configuration_folds(meas, 4)
    for cfg in range(12):
        assert len(set(fold[config == cfg])) == 1
    assert np.bincount(fold).tolist() == [9, 9, 9, 9]


def test_errors_in_variables_whitening_is_the_eliminated_nuisance_problem():
    """r_w^T r_w = min over joint corrections of |r(q + d)|^2 + |d / sigma_q|^2 (linearized)."""
    rng = np.random.default_rng(4)
    model = poecal.robots.load("ur5")
    true = perturb_model(model, rng)
    q = random_configurations(model, 5, rng)
    sim = simulate_measurements(true, q, rng)
    meas = poecal.Measurements.from_poses(sim.q, sim.poses)  # default sigmas, as below
    sq = np.array([1e-4, 2e-4, 1e-4, 3e-4, 1e-4, 2e-4])
    sig = Sigmas(joint=tuple(sq))
    blocks = (JointAxes.build(model), ToolFrame.build(model))
    r0, J0 = residual_blocks(model, meas, blocks, Sigmas())
    rw, Jw = residual_blocks(model, meas, blocks, sig)
    h = 1e-7
    for n in range(len(meas)):
        # B: derivative of the scaled residual of measurement n w.r.t. its readings
        B = np.empty((6, 6))
        for i in range(6):
            e = np.zeros(6)
            e[i] = h
            mp = poecal.Measurements.from_poses(meas.q[n:n + 1] + e, meas.poses[n:n + 1])
            mm = poecal.Measurements.from_poses(meas.q[n:n + 1] - e, meas.poses[n:n + 1])
            rp = residual_blocks(model, mp, (), Sigmas(), jacobian=False)[0][:, 0]
            rm = residual_blocks(model, mm, (), Sigmas(), jacobian=False)[0][:, 0]
            B[:, i] = (rp - rm) / (2 * h)
        Bs = B * sq
        C = np.eye(6) + Bs @ Bs.T
        # the nuisance problem, solved directly: min_d |r + B d|^2 + |d / sq|^2
        A = np.vstack([Bs, np.eye(6)])
        b = np.concatenate([r0[:, n], np.zeros(6)])
        d = np.linalg.lstsq(A, -b, rcond=None)[0]
        direct = float(np.sum((A @ d + b) ** 2))
        assert float(rw[:, n] @ rw[:, n]) == pytest.approx(direct, rel=1e-6)
        assert float(rw[:, n] @ rw[:, n]) == pytest.approx(r0[:, n] @ np.linalg.solve(C, r0[:, n]),
                                                           rel=1e-6)
        # the Jacobian is whitened by the same factor
        G = Jw[:, :, n].T @ Jw[:, :, n]
        np.testing.assert_allclose(G, J0[:, :, n].T @ np.linalg.solve(C, J0[:, :, n]),
                                   rtol=1e-6, atol=1e-6 * np.abs(G).max())


def test_errors_in_variables_gives_honest_confidence_and_better_geometry():
    rng = np.random.default_rng(2)
    nom = poecal.robots.load("puma560")
    true = perturb_model(nom, rng, Perturbation(position_m=1e-3, angle_rad=1e-3,
                                                offset_rad=1e-3))
    sj = 2e-4
    qh = random_configurations(nom, 300, rng, 0.05)
    Th = poecal.forward_kinematics(true, qh, frame="world")[:, :3, 3]
    err, ratio = {"ols": [], "tls": []}, {"ols": [], "tls": []}
    for _ in range(6):
        q = random_configurations(nom, 200, rng, 0.05)
        meas = simulate_measurements(true, q, rng, noise=TrackerNoise(10e-6, 0, 5e-5))
        noisy = poecal.Measurements.from_poses(q + rng.normal(size=q.shape) * sj, meas.poses)
        for name, sig in (("ols", Sigmas()), ("tls", Sigmas(joint=sj))):
            res = poecal.calibrate(nom, noisy, sigmas=sig)
            d = np.linalg.norm(poecal.forward_kinematics(res.model, qh, frame="world")[:, :3, 3]
                               - Th, axis=1)
            err[name].append(np.sqrt(np.mean(d**2)))
            ratio[name].append(np.sqrt(np.mean(d**2 / res.predicted_accuracy(qh) ** 2)))
    assert np.mean(err["tls"]) < 0.75 * np.mean(err["ols"])
    # the reported accuracy is honest with errors in variables, 5x+ optimistic without
    assert 0.6 < np.mean(ratio["tls"]) < 1.6
    assert np.mean(ratio["ols"]) > 5.0


def test_joint_sigma_validation():
    with pytest.raises(poecal.DataError, match="1 or 6"):
        Sigmas(joint=(1e-4, 2e-4)).joint_sigmas(6)
    with pytest.raises(poecal.DataError, match="finite"):
        Sigmas(joint=float("nan"))
    with pytest.raises(poecal.DataError, match="must be numbers"):
        Sigmas(joint="lots")
    with pytest.raises(poecal.DataError, match="one number or one per joint"):
        Sigmas(joint=[[1e-4]])
    np.testing.assert_array_equal(Sigmas(joint=1e-4).joint_sigmas(3), [1e-4] * 3)
    s = Sigmas(joint=np.array([1e-4, 2e-4, 3e-4]))
    assert s.joint == (1e-4, 2e-4, 3e-4) and hash(s) == hash(Sigmas(joint=[1e-4, 2e-4, 3e-4]))


def test_unknown_terms_and_missing_loads_are_clear_errors():
    with pytest.raises(poecal.PoecalError, match="unknown term 'stiffness'"):
        poecal.ParameterSpec().with_terms("compliance,stiffness")
    with pytest.raises(poecal.ModelError, match="needs loads"):
        Compliance.build(poecal.robots.load("ur5"), (1,))


def test_gravity_torques_without_loads_are_zero():
    model = poecal.robots.load("ur5")
    st = chain_state(model, np.zeros((3, 6)))
    assert st.torques is None
    np.testing.assert_array_equal(gravity_torques(model, st.prefix, np.array([0, 0, -9.8])), 0)


def test_compensation_uses_the_joint_errors():
    """The corrected readings make the bent robot (model with compliance and gear error)
    reach the nominal poses; its geometric part alone would miss them."""
    nominal = poecal.robots.load("puma560")
    c, H = _puma_errors()
    bent = _with_errors(nominal, c * 3, H * 3)
    rng = np.random.default_rng(6)
    q = random_configurations(nominal, 40, rng, margin=0.15)
    q = q[np.linalg.svd(poecal.jacobian_space(nominal, q), compute_uv=False)[:, -1] > 0.05]
    fix = poecal.compensate(bent, q, nominal=nominal)
    assert fix.reached.all()
    want = poecal.forward_kinematics(nominal, q, frame="world")
    got = poecal.forward_kinematics(bent, fix.q, frame="world")
    pos, rot = se3.distance(got, want)
    assert pos.max() < 1.5e-6 and rot.max() < 1.5e-6
    geo = poecal.compensate(bent.replace(joint_errors=None), q, nominal=nominal)
    miss = se3.distance(poecal.forward_kinematics(bent, geo.q, frame="world"), want)[0]
    assert miss.max() > 1e-4  # the joint errors are worth compensating


@pytest.mark.parametrize("call, expect", [
    (lambda m, d: poecal.calibrate(m, d, terms=5), "terms must be a comma list"),
    (lambda m, d: poecal.calibrate(m, d, terms=("compliance", 3)), "a term name must be text"),
    (lambda m, d: poecal.select_terms(m, d, k="5"), "integer k >= 2"),
    (lambda m, d: poecal.select_terms(m, d, k=True), "integer k >= 2"),
    (lambda m, d: poecal.with_payload(m, "heavy", [0, 0, 0]), "mass must be a number"),
    (lambda m, d: poecal.with_payload(m, 1.0, [0, 0]), "expected shape (3,)"),
    (lambda m, d: poecal.with_payload(m, 1.0, [0, 0, 1e9]), "more than 1000 m"),
    (lambda m, d: m.replace(joint_errors=poecal.JointErrors.zeros(5)), "has 5 joints"),
    (lambda m, d: m.replace(joint_errors="x"), "must be JointErrors"),
    (lambda m, d: poecal.JointErrors(np.zeros(6), np.zeros((6, 3))), "expected shape (6, 4)"),
    (lambda m, d: poecal.JointErrors.zeros(6, gravity=[0, 0, -1e6]), "stronger than"),
    (lambda m, d: poecal.Load("a", 1, [0, 0, 0], 1.5), "joint must be an index"),
])
def test_wrong_python_types_and_absurd_numbers_are_clear_errors(call, expect):
    m = poecal.robots.load("puma560")
    q = random_configurations(m, 20, np.random.default_rng(0))
    meas = simulate_measurements(m, q, np.random.default_rng(1))
    with pytest.raises(poecal.PoecalError) as info:
        call(m, meas)
    assert expect in str(info.value)
