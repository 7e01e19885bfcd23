"""The single-configuration path (poecal.kinematics.single) against the batched path and peers."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from poecal import robots
from poecal.errors import DataError
from poecal.kinematics import (
    JointErrors,
    RobotModel,
    forward_kinematics,
    jacobian_body,
    jacobian_space,
    marker_positions,
    space_jacobian_and_pose,
)
from poecal.kinematics.single import compiled_chain
from poecal.lie import se3

mr = importlib.import_module("modern_robotics")  # a declared test dependency: fail if missing



def _pinocchio_ur5():
    """pinocchio's UR5 (example-robot-data) and the same chain as a RobotModel, read off
    pinocchio's joint placements at q = 0 (as test_fk_and_jacobians does)."""
    from importlib import metadata

    from poecal.kinematics import Joint

    pin = importlib.import_module("pinocchio")  # a declared test dependency: fail if missing
    files = metadata.files("example-robot-data") or []
    path = next(f.locate() for f in files if str(f).endswith("ur_description/urdf/ur5_robot.urdf"))
    pm = pin.buildModelFromUrdf(str(path))
    pd = pm.createData()
    fid = pm.getFrameId("tool0")
    pin.forwardKinematics(pm, pd, pin.neutral(pm))
    pin.updateFramePlacements(pm, pd)
    local = {"RX": [1, 0, 0], "RY": [0, 1, 0], "RZ": [0, 0, 1]}
    joints = tuple(
        Joint.revolute(pm.names[i], pd.oMi[i].rotation
                       @ local[pm.joints[i].shortname().removeprefix("JointModel")],
                       pd.oMi[i].translation, normalize=True) for i in range(1, pm.njoints))
    return pin, pm, pd, fid, RobotModel(joints, pd.oMf[fid].homogeneous, name="ur5 pinocchio")


def _models() -> dict[str, RobotModel]:
    from poecal.kinematics import Joint

    out = {name: robots.load(name) for name in robots.names()}
    joints = (
        Joint.revolute("r1", [0, 0, 1], [0.1, 0.0, 0.0], offset=0.2),
        Joint.prismatic("p2", [1, 1, 0], normalize=True, offset=-0.05),
        Joint.helical("h3", [1, 0, 0], [0.0, 0.3, 0.2], pitch=0.05),
        Joint.revolute("r4", [0, 1, 0], [0.5, 0.0, 0.1], offset=-0.4),
    )
    out["mixed"] = RobotModel(joints, se3.exp([0.3, -0.2, 0.9, 0.7, 0.1, 0.4]), name="mixed",
                              base=se3.exp([0.1, 0.2, -0.3, 1, 2, 3]))
    # an axis a hair off unit length (accepted by the model): |omega| != 1 exactly
    w = np.array([0.0, 0.6, 0.8]) * (1 + 4e-7)
    out["near_unit"] = RobotModel((Joint("h", "helical", np.r_[w, 0.1, 0.2, 0.3]),),
                                  se3.exp([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), name="near_unit")
    return out


MODELS = _models()
model_param = pytest.mark.parametrize("model", list(MODELS.values()), ids=list(MODELS))


def _configs(model, k=40, seed=3):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (k, model.n_joints))


@model_param
def test_single_configuration_equals_the_batched_path(model):
    q = _configs(model)
    assert compiled_chain(model) is not None
    T = forward_kinematics(model, q)
    Tw = forward_kinematics(model, q, frame="world")
    J, T2 = space_jacobian_and_pose(model, q)
    Jb = jacobian_body(model, q)
    X = marker_positions(model, q, np.array([[0.01, -0.02, 0.03]]))
    for k in range(len(q)):
        np.testing.assert_allclose(forward_kinematics(model, q[k]), T[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(forward_kinematics(model, q[k], frame="world"), Tw[k],
                                   rtol=0, atol=1e-12)
        Jk, Tk = space_jacobian_and_pose(model, q[k])
        np.testing.assert_allclose(Jk, J[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(Tk, T2[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacobian_space(model, q[k]), J[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacobian_body(model, q[k]), Jb[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(marker_positions(model, q[k], [[0.01, -0.02, 0.03]]), X[k],
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["ur5", "puma560", "panda"])
def test_public_single_calls_take_the_lean_path_and_match_modern_robotics(name):
    model = robots.load(name)
    chain = compiled_chain(model)
    S, M = model.screws.T.copy(), np.array(model.home)
    for q in _configs(model, 10, seed=11):
        T = forward_kinematics(model, q)
        J, _ = space_jacobian_and_pose(model, q)
        # bit-identical to the compiled chain: the public call is the lean path
        assert np.array_equal(T, chain.pose(q))
        assert np.array_equal(J, chain.jacobian_and_pose(q)[0])
        assert T.shape == (4, 4) and J.shape == (6, model.n_joints)
        np.testing.assert_allclose(T, mr.FKinSpace(M, S, q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, mr.JacobianSpace(S, q), rtol=0, atol=1e-12)
    # a list is a configuration too
    np.testing.assert_allclose(forward_kinematics(model, list(q)), T, rtol=0, atol=0)


def test_single_configuration_matches_pinocchio():
    pin, pm, pd, fid, model = _pinocchio_ur5()
    for q in _configs(model, 8, seed=5):
        pin.forwardKinematics(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        np.testing.assert_allclose(forward_kinematics(model, q), pd.oMf[fid].homogeneous,
                                   rtol=0, atol=1e-12)
        pin.computeJointJacobians(pm, pd, q)
        Jp = pin.getJointJacobian(pm, pd, pm.njoints - 1, pin.ReferenceFrame.WORLD)
        np.testing.assert_allclose(jacobian_space(model, q), np.vstack([Jp[3:], Jp[:3]]),
                                   rtol=0, atol=1e-12)


def test_models_with_joint_errors_keep_the_batched_path():
    model = robots.load("puma560")
    je = JointErrors.zeros(model.n_joints).replace(
        harmonics=np.full((model.n_joints, 4), 1e-3))
    bent = model.replace(joint_errors=je)
    assert compiled_chain(bent) is None
    q = _configs(model, 3)
    for k in range(3):
        np.testing.assert_allclose(forward_kinematics(bent, q[k]),
                                   forward_kinematics(bent, q[k:k + 1])[0], rtol=0, atol=1e-15)
    # the joint errors act: not the geometric model's pose
    assert np.abs(forward_kinematics(bent, q[0]) - forward_kinematics(model, q[0])).max() > 1e-6


def test_single_configuration_bad_input_and_nan():
    model = robots.load("ur5")
    with pytest.raises(DataError, match="expected 6 joint values"):
        forward_kinematics(model, [0.0] * 5)
    with pytest.raises(DataError, match="must be numbers"):
        jacobian_space(model, ["a"] * 6)
    q = np.zeros(6)
    q[2] = np.nan
    assert np.isnan(forward_kinematics(model, q)).any()
    assert np.isnan(jacobian_space(model, q)).any()
    # results are the caller's: writable, not a view of the cached constants
    T = forward_kinematics(model, np.zeros(6))
    T[0, 0] = 5.0
    assert forward_kinematics(model, np.zeros(6))[0, 0] != 5.0
    chain = compiled_chain(model)
    assert not chain.K.flags.writeable and not chain.tree_bare.flags.writeable
