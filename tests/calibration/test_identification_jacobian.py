"""The identification Jacobian against central finite differences.

Two Jacobians are checked: the paper's ``A`` of eq 21-24 over the raw 7n+6
parameters (perturbing ``P' = P + p`` exactly as eq 25 does, with ``M = exp(Gamma)``),
and the solver's residual Jacobian for every parameter block, perturbing each
block through its own retraction.
"""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration import (
    BaseFrame,
    JointAxes,
    JointOffsets,
    Markers,
    RawScrews,
    ToolFrame,
    identification_jacobian,
    residuals,
)
from poecal.calibration.simulate import (
    Perturbation,
    perturb_model,
    random_configurations,
    simulate_measurements,
)
from poecal.kinematics.model import Joint, Marker, RobotModel
from poecal.lie import se3


def _rrp_helical() -> RobotModel:
    """A chain with revolute, prismatic and helical joints, markers and a base."""
    joints = (
        Joint.revolute("r1", [0, 0, 1], [0.1, 0.0, 0.0]),
        Joint.prismatic("p2", [0, 0.6, 0.8]),
        Joint.helical("h3", [1, 0, 0], [0.0, 0.2, 0.3], pitch=0.02),
        Joint.revolute("r4", [0, 1, 0], [0.4, 0.0, 0.3]),
    )
    home = se3.exp(np.array([0.3, -0.2, 0.5, 0.5, 0.1, 0.3]))
    markers = (Marker("a", [0.05, 0.0, 0.02]), Marker("b", [0.0, 0.06, 0.03]),
               Marker("c", [-0.04, -0.03, 0.05]))
    base = se3.exp(np.array([0.2, 0.1, -0.3, 1.0, -0.5, 0.2]))
    return RobotModel(joints, home, name="rph", markers=markers, base=base)


def _paper_forward(model: RobotModel, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """FK with the raw parameters of eq 18 moved by ``p`` (no constraints re-imposed)."""
    n = model.n_joints
    t = q + model.offsets + p[:n]
    S = model.screws + p[n : 7 * n].reshape(n, 6)
    gamma = se3.log(model.home) + p[7 * n :]
    T = np.eye(4)
    for i in range(n):
        T = T @ se3.exp(S[i] * t[i])
    return T @ se3.exp(gamma)


@pytest.mark.parametrize("name", ["ur5", "elbow3r", "rph"])
def test_paper_identification_jacobian_matches_finite_differences(name):
    model = _rrp_helical() if name == "rph" else poecal.robots.load(name)
    rng = np.random.default_rng(3)
    n = model.n_joints
    for q in rng.uniform(-2.5, 2.5, size=(4, n)):
        A = identification_jacobian(model, q)
        assert A.shape == (6, 7 * n + 6)
        T0 = _paper_forward(model, q, np.zeros(7 * n + 6))
        h = 1e-6
        fd = np.empty_like(A)
        for k in range(7 * n + 6):
            e = np.zeros(7 * n + 6)
            e[k] = h
            yp = se3.log(_paper_forward(model, q, e) @ se3.inverse(T0))
            ym = se3.log(_paper_forward(model, q, -e) @ se3.inverse(T0))
            fd[:, k] = (yp - ym) / (2 * h)
        scale = np.abs(A).max()
        np.testing.assert_allclose(A, fd, rtol=0, atol=1e-7 * scale)


def test_identification_jacobian_is_batched_and_starts_with_space_jacobian():
    model = poecal.robots.load("ur5")
    q = np.random.default_rng(0).uniform(-2, 2, size=(2, 3, 6))
    A = identification_jacobian(model, q)
    assert A.shape == (2, 3, 6, 48)
    # eq 21: r_k are the columns of the space Jacobian (eq 12)
    np.testing.assert_allclose(A[..., :6], poecal.jacobian_space(model, q), atol=1e-14)
    np.testing.assert_allclose(A[1, 2], identification_jacobian(model, q[1, 2]), atol=1e-14)


def _blocks(model, meas):
    # RawScrews is checked against eq 22 below: its retraction re-imposes the
    # joint constraints, so finite differences through it differ from dA.
    blocks = [JointOffsets.build(model), JointAxes.build(model), BaseFrame.build(model)]
    if meas.kind == "pose":
        blocks.append(ToolFrame.build(model))
    else:
        blocks += [Markers.build(model), ToolFrame.build(model)]
    return tuple(blocks)


@pytest.mark.parametrize("kind", ["pose", "position"])
@pytest.mark.parametrize("name", ["rph", "ur5"])
def test_residual_jacobian_matches_finite_differences_for_every_block(kind, name, block_fd):
    rng = np.random.default_rng(11)
    if name == "rph":
        model = _rrp_helical()
    else:
        model = poecal.robots.load("ur5").replace(markers=_rrp_helical().markers)
    true = perturb_model(model, rng, Perturbation(base_m=0.01, base_rad=0.01))
    q = random_configurations(model, 7, rng)
    meas = simulate_measurements(true, q, rng, kind=kind)
    blocks = _blocks(model, meas)
    res = residuals(model, meas, blocks)
    J = res.J
    assert J.shape == (len(meas) * (6 if kind == "pose" else 3), sum(b.size for b in blocks))
    columns = block_fd(model, meas, blocks, 1e-7)
    assert len(columns) == J.shape[1]
    for col, (label, fd) in enumerate(columns):
        scale = max(np.abs(J[:, col]).max(), 1.0)
        np.testing.assert_allclose(J[:, col], fd, rtol=0, atol=2e-6 * scale, err_msg=label)


def test_axis_retraction_keeps_joint_types_exactly():
    model = _rrp_helical()
    blk = JointAxes.build(model)
    rng = np.random.default_rng(5)
    moved = blk.apply(model, rng.normal(size=blk.size) * 0.3)
    for j0, j1 in zip(model.joints, moved.joints):
        assert j1.type == j0.type
        if j1.type == "prismatic":
            np.testing.assert_allclose(j1.screw[:3], 0.0, atol=0)
            assert abs(np.linalg.norm(j1.screw[3:]) - 1) < 1e-14
        else:
            assert abs(np.linalg.norm(j1.screw[:3]) - 1) < 1e-14
            assert abs(j1.pitch - j0.pitch) < 1e-14
    # and the axes did move
    assert np.abs(moved.screws - model.screws).max() > 1e-2


def test_raw_screw_update_is_projected_back_to_the_constraints():
    model = poecal.robots.load("ur5")
    blk = RawScrews.build(model)
    moved = blk.apply(model, np.random.default_rng(2).normal(size=blk.size) * 0.05)
    w, v = moved.screws[:, :3], moved.screws[:, 3:]
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.sum(w * v, axis=1), 0.0, atol=1e-14)


def test_pose_error_twist_is_the_papers_log_and_first_order_equal_to_residual():
    model = poecal.robots.load("ur5")
    q = np.array([0.3, -0.4, 0.5, 0.1, -0.2, 0.7])
    T = poecal.forward_kinematics(model, q)
    xi = np.array([1e-4, -2e-4, 3e-4, 2e-5, 1e-5, -3e-5])
    Ta = se3.exp(xi) @ T
    y = poecal.calibration.pose_error_twist(Ta, T)
    np.testing.assert_allclose(y, xi, atol=1e-15)
    meas = poecal.Measurements.from_poses(q[None], Ta[None])
    r = residuals(model, meas, (), None, jacobian=False).r
    # residual = (rotation, position) of model minus measured: -(w, v + w x p) to first order
    p = T[:3, 3]
    w, v = np.linalg.norm(xi[:3]), np.linalg.norm(xi[3:])
    second_order = w * (v + w * np.linalg.norm(p))  # bound of the neglected terms
    np.testing.assert_allclose(r[:3], -xi[:3], atol=1e-15)
    np.testing.assert_allclose(r[3:], -(xi[3:] + np.cross(xi[:3], p)), atol=second_order)
    assert np.abs(r[3:] + xi[3:] + np.cross(xi[:3], p)).max() > 1e-3 * second_order


def test_raw_screw_and_offset_columns_are_eq_21_22_in_the_world_frame():
    from poecal.kinematics.data import chain_state

    model = _rrp_helical()
    q = np.random.default_rng(8).uniform(-2, 2, size=(5, model.n_joints))
    st = chain_state(model, q)
    n = model.n_joints
    A = identification_jacobian(model, q)
    Ad_base = se3.adjoint(model.base)
    # block columns are batch-last (6, size, N)
    raw = np.moveaxis(RawScrews.build(model).twist_columns(st), -1, 0)
    off = np.moveaxis(JointOffsets.build(model).twist_columns(st), -1, 0)
    np.testing.assert_allclose(raw, Ad_base @ A[..., n:7 * n], atol=1e-12)
    np.testing.assert_allclose(off, Ad_base @ A[..., :n], atol=1e-12)
