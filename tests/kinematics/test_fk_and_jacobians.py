"""Forward kinematics and Jacobians (eq 10-12) against Modern Robotics, finite
differences and each other; the model's validation messages."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from poecal import robots
from poecal.errors import DataError, ModelError
from poecal.kinematics import (
    Joint,
    RobotModel,
    forward_kinematics,
    forward_kinematics_body,
    jacobian_body,
    jacobian_space,
    joint_exponentials,
    link_poses,
    marker_positions,
    space_jacobian_and_pose,
)
from poecal.lie import se3

mr = importlib.import_module("modern_robotics")  # a declared test dependency: fail if missing

BATCH_SHAPES = [(), (1,), (3, 1, 2)]


def mixed_chain() -> RobotModel:
    """Revolute, prismatic, helical and revolute joints, with offsets and markers."""
    joints = (
        Joint.revolute("r1", [0, 0, 1], [0.1, 0.0, 0.0], offset=0.2),
        Joint.prismatic("p2", [1, 1, 0], normalize=True, offset=-0.05),
        Joint.helical("h3", [1, 0, 0], [0.0, 0.3, 0.2], pitch=0.05),
        Joint.revolute("r4", [0, 1, 0], [0.5, 0.0, 0.1], offset=-0.4),
    )
    home = se3.exp([0.3, -0.2, 0.9, 0.7, 0.1, 0.4])
    return RobotModel(joints, home, name="mixed", base=se3.exp([0.1, 0.2, -0.3, 1, 2, 3]))


def all_models() -> dict[str, RobotModel]:
    out = {name: robots.load(name) for name in robots.names()}
    out["mixed"] = mixed_chain()
    out["single"] = RobotModel((Joint.helical("h", [0, 0.6, 0.8], [0.1, 0.2, 0.3], pitch=0.02),),
                               se3.exp([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), name="single")
    return out


MODELS = all_models()
model_param = pytest.mark.parametrize("model", list(MODELS.values()), ids=list(MODELS))


def configs(model: RobotModel, shape=(), seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, shape + (model.n_joints,))


def flat(a, core):
    return a.reshape((-1,) + a.shape[a.ndim - core:])


def hat4(S):
    X = np.zeros((4, 4))
    X[:3, :3] = [[0, -S[2], S[1]], [S[2], 0, -S[0]], [-S[1], S[0], 0]]
    X[:3, 3] = S[3:]
    return X


def body_screws_by_conjugation(model):
    """``B_i = vee(M^-1 [S_i] M)``, with numpy's inverse and no poecal adjoint."""
    M = model.home
    out = []
    for S in model.screws:
        X = np.linalg.inv(M) @ hat4(S) @ M
        out.append([X[2, 1], X[0, 2], X[1, 0], X[0, 3], X[1, 3], X[2, 3]])
    return np.array(out)


# -- FK ---------------------------------------------------------------------------------
@model_param
@pytest.mark.parametrize("shape", BATCH_SHAPES, ids=str)
def test_space_form_equals_body_form_and_mr(model, shape):
    q = configs(model, shape)
    T = forward_kinematics(model, q)
    assert T.shape == shape + (4, 4)
    np.testing.assert_allclose(forward_kinematics_body(model, q), T, rtol=0, atol=1e-12)
    t = flat(q + model.offsets, 1)
    ref = np.stack([mr.FKinSpace(model.home, model.screws.T, tk) for tk in t])
    np.testing.assert_allclose(flat(T, 2), ref, rtol=0, atol=1e-12)
    refb = np.stack([mr.FKinBody(model.home, body_screws_by_conjugation(model).T, tk)
                     for tk in t])
    np.testing.assert_allclose(flat(T, 2), refb, rtol=0, atol=1e-12)


@model_param
def test_world_frame_and_markers(model):
    q = configs(model, (5,))
    T = forward_kinematics(model, q)
    np.testing.assert_allclose(forward_kinematics(model, q, frame="world"), model.base @ T,
                               rtol=0, atol=1e-15)
    pts = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.3]])
    got = marker_positions(model, q, pts)
    assert got.shape == (5, 2, 3)
    ref = np.einsum("nij,kj->nki", T, np.c_[pts, np.ones(2)])[..., :3]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)


@model_param
def test_body_screws_are_adjoint_of_home_inverse(model):
    B = body_screws_by_conjugation(model)
    np.testing.assert_allclose(model.body_screws, B, rtol=0, atol=1e-14)
    np.testing.assert_allclose(model.screws, B @ se3.adjoint(model.home).T, rtol=0, atol=1e-14)


@model_param
def test_folding_offsets_keeps_fk(model):
    rng = np.random.default_rng(3)
    m = model.with_offsets(rng.uniform(-0.5, 0.5, model.n_joints))
    folded = m.with_offsets_folded()
    np.testing.assert_array_equal(folded.offsets, 0.0)
    assert folded.joint_types == m.joint_types
    q = configs(m, (20,))
    T = forward_kinematics(m, q)
    np.testing.assert_allclose(forward_kinematics(folded, q), T, rtol=0, atol=1e-12)
    bare = model.with_offsets(np.zeros(model.n_joints))
    np.testing.assert_allclose(forward_kinematics(bare, q + m.offsets), T, rtol=0, atol=1e-12)


# -- the building blocks other modules call -------------------------------------------------
@model_param
@pytest.mark.parametrize("shape", BATCH_SHAPES, ids=str)
def test_joint_exponentials_and_prefixes(model, shape):
    q = configs(model, shape)
    E = joint_exponentials(model, q)
    assert E.shape == shape + (model.n_joints, 4, 4)
    ref = se3.exp(model.screws * (q + model.offsets)[..., None])
    np.testing.assert_allclose(E, ref, rtol=0, atol=1e-14)
    P = link_poses(model, q)
    assert P.shape == shape + (model.n_joints, 4, 4)
    acc = np.broadcast_to(np.eye(4), shape + (4, 4))
    for i in range(model.n_joints):
        acc = acc @ ref[..., i, :, :]
        np.testing.assert_allclose(P[..., i, :, :], acc, rtol=0, atol=1e-14)


def test_joint_exponential_of_a_near_unit_axis_is_exact():
    """The model accepts |omega| within 1e-6 of 1; its exponential must still be exp."""
    w = np.array([0.0, 0.6, 0.8]) * (1 + 9e-7)
    S = np.r_[w, -np.cross(w, [0.2, 0.1, 0.0]) + 0.03 * w]
    m = RobotModel((Joint("a", "helical", S), Joint("b", "revolute", np.r_[w, 0, 0, 0])),
                   np.eye(4))
    q = np.array([[2.5, -3.0], [0.1, 1e-9]])
    np.testing.assert_allclose(joint_exponentials(m, q), se3.exp(m.screws * q[..., None]),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(forward_kinematics(m, q), forward_kinematics_body(m, q),
                               rtol=0, atol=1e-14)


# -- Jacobians --------------------------------------------------------------------------
@model_param
@pytest.mark.parametrize("shape", BATCH_SHAPES, ids=str)
def test_space_jacobian_and_pose(model, shape):
    q = configs(model, shape, seed=1)
    J, T = space_jacobian_and_pose(model, q)
    assert J.shape == shape + (6, model.n_joints)
    np.testing.assert_allclose(T, forward_kinematics(model, q), rtol=0, atol=1e-15)
    np.testing.assert_allclose(jacobian_space(model, q), J, rtol=0, atol=0)
    t = flat(q + model.offsets, 1)
    ref = np.stack([mr.JacobianSpace(model.screws.T, tk) for tk in t])
    np.testing.assert_allclose(flat(J, 2), ref, rtol=0, atol=1e-12)
    Jb = jacobian_body(model, q)
    assert Jb.shape == J.shape
    refb = np.stack([mr.JacobianBody(body_screws_by_conjugation(model).T, tk) for tk in t])
    np.testing.assert_allclose(flat(Jb, 2), refb, rtol=0, atol=1e-12)


@model_param
def test_jacobians_match_central_differences(model):
    """Column i of J_s is ``log(T(q+h e_i) T(q-h e_i)^-1) / 2h``, of J_b ``log(T^-1 T)``."""
    q = configs(model, (4,), seed=2)
    h = 1e-6
    Js, Jb = jacobian_space(model, q), jacobian_body(model, q)
    for i in range(model.n_joints):
        e = np.zeros(model.n_joints)
        e[i] = h
        Tp, Tm = forward_kinematics(model, q + e), forward_kinematics(model, q - e)
        np.testing.assert_allclose(se3.log(Tp @ np.linalg.inv(Tm)) / (2 * h), Js[..., i],
                                   rtol=0, atol=1e-8)
        np.testing.assert_allclose(se3.log(np.linalg.inv(Tm) @ Tp) / (2 * h), Jb[..., i],
                                   rtol=0, atol=1e-8)


@model_param
def test_fast_paths_equal_the_plain_product(model):
    """FK and J_s equal eq 10 and eq 12 written with se3.exp, matmul and se3.adjoint.

    9,000 configurations span three blocks of the batched implementation.
    """
    q = configs(model, (9000,), seed=5)
    E = se3.exp(model.screws * (q + model.offsets)[..., None])
    P = np.broadcast_to(np.eye(4), (len(q), 4, 4))
    cols = []
    for i in range(model.n_joints):
        cols.append(np.einsum("nij,j->ni", se3.adjoint(P), model.screws[i]))
        P = P @ E[:, i]
    J, T = space_jacobian_and_pose(model, q)
    np.testing.assert_allclose(T, P @ model.home, rtol=0, atol=1e-14)
    np.testing.assert_allclose(forward_kinematics(model, q), P @ model.home, rtol=0, atol=1e-14)
    np.testing.assert_allclose(J, np.stack(cols, axis=-1), rtol=0, atol=1e-14)


def test_large_batch_matches_small_batches():
    """The batched path (chunked for speed) equals per-configuration evaluation."""
    m = robots.load("ur5")
    q = configs(m, (20001,), seed=4)
    T = forward_kinematics(m, q)
    J, T2 = space_jacobian_and_pose(m, q)
    idx = [0, 1, 4095, 4096, 8191, 8192, 16384, 20000]
    for k in idx:
        np.testing.assert_allclose(T[k], forward_kinematics(m, q[k]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(J[k], jacobian_space(m, q[k]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(T2, T, rtol=0, atol=1e-15)  # two code paths: not ==


# -- validation -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Joint.revolute("j1", [0, 0, 2]), r"joint 'j1' axis: axis must be a unit vector"),
        (lambda: Joint("j1", "revolute", [0, 0, 1.1, 0, 0, 0]),
         r"joint 'j1': the axis must be a unit vector, \|omega\| = 1\.1"),
        (lambda: Joint.prismatic("p", [0, 0, 0]), r"joint 'p' axis: axis has zero length"),
        (lambda: Joint("p", "prismatic", [0, 0, 0, 0, 0, 0]),
         r"joint 'p': a prismatic direction must be a unit vector"),
        (lambda: Joint.revolute("j1", [0, 0, 1], [np.nan, 0, 0]),
         r"joint 'j1' point: contains NaN or infinity"),
        (lambda: Joint("j1", "revolute", [0, 0, 1, 0, 0, np.nan]),
         r"joint 'j1' screw: contains NaN or infinity"),
        (lambda: Joint("j1", "revolute", [0, 0, 1, 0, 0, 0.1]),
         r"joint 'j1': a revolute screw must have omega \. v = 0 \(pitch 0\.1\); "
         r"use type 'helical'"),
        (lambda: Joint("j1", "revolute", [0, 0, 1, 0, 0, 0], offset=np.nan),
         r"joint 'j1': offset is NaN"),
        (lambda: Joint("j1", "screw", [0, 0, 1, 0, 0, 0]), r"unknown joint type 'screw'"),
        (lambda: RobotModel((), np.eye(4), name="r"), r"r: a model needs at least one joint"),
        (lambda: RobotModel((Joint.revolute("a", [0, 0, 1]),) * 2, np.eye(4), name="r"),
         r"r: duplicate joint names \['a'\]"),
        (lambda: RobotModel((Joint.revolute("a", [0, 0, 1]),), np.full((4, 4), np.nan),
                            name="r"), r"r: home: contains NaN"),
        (lambda: RobotModel((Joint.revolute("a", [0, 0, 1]),), 2 * np.eye(4), name="r"),
         r"r: home: rotation part is not orthonormal"),
    ],
)
def test_invalid_models_raise_model_error(make, message):
    with pytest.raises(ModelError, match=message):
        make()


def test_wrong_joint_count_raises_data_error():
    m = robots.load("ur5")
    with pytest.raises(DataError, match=r"expected 6 joint values .*got shape \(2, 5\)"):
        forward_kinematics(m, np.zeros((2, 5)))
    with pytest.raises(DataError, match="expected 6 joint values"):
        jacobian_space(m, 0.0)


# -- pinocchio as an oracle ---------------------------------------------------------------
def _pinocchio_chain(urdf: str, n_arm: int, tool: str):
    """pinocchio model/data of an example-robot-data URDF and the same chain as a RobotModel.

    The screws are read off pinocchio's joint placements at q = 0 (axis ``R a``
    through ``p``), the home pose off the tool frame; from there poecal's product
    of exponentials and pinocchio's chain of joint placements are independent.
    """
    pin = importlib.import_module("pinocchio")  # a declared test dependency: fail if missing
    from importlib import metadata

    try:
        files = metadata.files("example-robot-data") or []
    except metadata.PackageNotFoundError:
        pytest.fail("example-robot-data (a test dependency) is not installed")
    path = next((f.locate() for f in files if str(f).endswith(urdf)), None)
    if path is None:
        pytest.fail(f"{urdf} not in example-robot-data")
    full = pin.buildModelFromUrdf(str(path))
    lock = list(range(n_arm + 1, full.njoints))
    pm = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    pd = pm.createData()
    fid = pm.getFrameId(tool)
    pin.forwardKinematics(pm, pd, pin.neutral(pm))
    pin.updateFramePlacements(pm, pd)
    local = {"RX": [1, 0, 0], "RY": [0, 1, 0], "RZ": [0, 0, 1]}
    joints = []
    for i in range(1, pm.njoints):
        kind = pm.joints[i].shortname().removeprefix("JointModel")
        placement = pd.oMi[i]
        joints.append(Joint.revolute(pm.names[i], placement.rotation @ local[kind],
                                     placement.translation, normalize=True))
    model = RobotModel(tuple(joints), pd.oMf[fid].homogeneous, name=urdf)
    return pin, pm, pd, fid, model


@pytest.mark.parametrize(("urdf", "n_arm", "tool"), [
    ("ur_description/urdf/ur5_robot.urdf", 6, "tool0"),
    ("panda_description/urdf/panda.urdf", 7, "panda_hand_tcp"),
])
def test_fk_and_space_jacobian_match_pinocchio(urdf, n_arm, tool):
    pin, pm, pd, fid, model = _pinocchio_chain(urdf, n_arm, tool)
    q = configs(model, (6,), seed=7)
    T = forward_kinematics(model, q)
    J = jacobian_space(model, q)
    for k in range(len(q)):
        pin.forwardKinematics(pm, pd, q[k])
        pin.updateFramePlacements(pm, pd)
        np.testing.assert_allclose(T[k], pd.oMf[fid].homogeneous, rtol=0, atol=1e-12)
        pin.computeJointJacobians(pm, pd, q[k])
        Jp = pin.getJointJacobian(pm, pd, pm.njoints - 1, pin.ReferenceFrame.WORLD)
        # pinocchio orders twists (v, omega); its WORLD Jacobian is the space Jacobian.
        np.testing.assert_allclose(J[k], np.vstack([Jp[3:], Jp[:3]]), rtol=0, atol=1e-12)
