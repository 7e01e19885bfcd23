"""Gravity torques of the loads (the compliance's tau) against pinocchio and against the
potential energy.

* pinocchio: for URDFs of example-robot-data, ``computeGeneralizedGravity`` of the
  whole URDF (joints off the chain, e.g. the Panda's fingers, held at 0) equals
  ``-tau`` of the model :func:`poecal.io.load_urdf` builds with the links' inertials
  as loads (pinocchio returns the torque that holds the arm against gravity, poecal
  the torque gravity exerts).
* energy: ``tau = -dV/dq`` with ``V(q) = -sum_l m_l g . c_l(q)``, the centres of mass
  ``c_l(q)`` from poecal's forward kinematics of each load's sub-chain.  ``V`` is
  ``a sin q_i + b cos q_i + c`` in each revolute ``q_i``, so its derivative is exact
  from two evaluations, ``(V(q_i + pi/2) - V(q_i - pi/2)) / 2``: no finite-difference
  step, no truncation error.
"""

from __future__ import annotations

import importlib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from poecal import robots
from poecal.io import load_urdf
from poecal.kinematics import Joint, RobotModel, forward_kinematics
from poecal.kinematics.data import chain_state
from poecal.kinematics.joint_errors import STANDARD_GRAVITY, JointErrors, Load
from poecal.kinematics.joints import gravity_torques, torques_at
from poecal.lie import se3

pin = importlib.import_module("pinocchio")  # a declared test dependency: fail if missing

CHAINS = {  # URDF, base link, tip link
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "panda (fingers at 0)": ("panda_description/urdf/panda.urdf", "panda_link0",
                             "panda_hand_tcp"),
    "kinova (continuous joints)": ("kinova_description/robots/kinova.urdf",
                                   "j2s6s200_link_base", "j2s6s200_end_effector"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "world", "link_eef"),
    "z1": ("z1_description/urdf/z1.urdf", "link00", "link06"),
}


def _erd(rel: str) -> Path:
    try:
        files = metadata.files("example-robot-data") or []
    except metadata.PackageNotFoundError:
        pytest.fail("example-robot-data (a test dependency) is not installed")
    path = next((f.locate() for f in files if str(f).endswith(rel)), None)
    if path is None:
        pytest.fail(f"{rel} not in example-robot-data")
    return Path(path)


def _pin_q(pm, model, q):
    """pinocchio configuration: the chain's readings, every other joint at its neutral 0."""
    out = pin.neutral(pm)
    for j, v in zip(model.joints, q):
        jm = pm.joints[pm.getJointId(j.name)]
        if jm.nq == 2:  # continuous: (cos, sin)
            out[jm.idx_q:jm.idx_q + 2] = [np.cos(v), np.sin(v)]
        else:
            out[jm.idx_q] = v
    return out


def _configurations(model: RobotModel, n: int, seed: int) -> np.ndarray:
    lo = np.array([(j.limits or (-np.pi, np.pi))[0] for j in model.joints])
    hi = np.array([(j.limits or (-np.pi, np.pi))[1] for j in model.joints])
    return np.random.default_rng(seed).uniform(lo, hi, (n, model.n_joints))


@pytest.mark.parametrize("name", sorted(CHAINS))
def test_gravity_torques_match_pinocchio(name):
    rel, base, tip = CHAINS[name]
    path = _erd(rel)
    model = load_urdf(path, base, tip)
    je = model.joint_errors
    assert je is not None and je.load_source == "urdf" and je.loads
    pm = pin.buildModelFromUrdf(str(path))
    pm.gravity.linear = np.array([0.0, 0.0, -STANDARD_GRAVITY])
    pd = pm.createData()
    # pinocchio's gravity is in the URDF's root frame, poecal's in base_link's
    pin.framesForwardKinematics(pm, pd, pin.neutral(pm))
    R = pd.oMf[pm.getFrameId(base)].rotation
    model = model.replace(joint_errors=je.replace(gravity=R.T @ pm.gravity.linear))
    q = _configurations(model, 8, seed=3)
    tau = torques_at(model, q)  # (n, N)
    iv = [pm.joints[pm.getJointId(j.name)].idx_v for j in model.joints]
    err, scale = 0.0, 0.0
    for k in range(len(q)):
        g = pin.computeGeneralizedGravity(pm, pd, _pin_q(pm, model, q[k]))
        err = max(err, float(np.abs(-tau[:, k] - g[iv]).max()))
        scale = max(scale, float(np.abs(g[iv]).max()))
    print(f"{name}: max |tau_poecal + g_pinocchio| = {err:.2e} N m "
          f"(largest torque {scale:.3g} N m, relative {err / scale:.1e})")
    assert scale > 1.0
    assert err <= 1e-9 * scale


def _load_heights(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """``V(q) = -sum m g . c(q)`` (J) for readings ``q`` ``(N, n)``, each centre of mass
    ``c`` from the forward kinematics of the load's sub-chain (home = the load's point)."""
    je = model.joint_errors
    V = np.zeros(len(q))
    for ld in je.loads:
        sub = RobotModel(model.joints[:ld.joint + 1], se3.exp(np.r_[0, 0, 0, ld.point]),
                         name="sub-chain")
        c = forward_kinematics(sub, q[:, :ld.joint + 1])[:, :3, 3]
        V -= ld.mass_kg * (c @ je.gravity)
    return V


def _minus_dV(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """``-dV/dq`` ``(n, N)``, exact for revolute joints (module docstring)."""
    out = np.empty((model.n_joints, len(q)))
    for i in range(model.n_joints):
        dq = np.zeros(model.n_joints)
        dq[i] = np.pi / 2
        out[i] = -(_load_heights(model, q + dq) - _load_heights(model, q - dq)) / 2
    return out


def _with_random_loads(model: RobotModel, rng, gravity) -> RobotModel:
    n = model.n_joints
    loads = tuple(Load(f"m{i}", rng.uniform(0.5, 5.0), rng.uniform(-0.5, 0.5, 3), i % n)
                  for i in range(2 * n))
    return model.replace(joint_errors=JointErrors.zeros(model.n_joints, loads=loads,
                                                        gravity=gravity, load_source="user"))


def _revolute_chain_with_offsets(rng) -> RobotModel:
    joints = tuple(Joint.revolute(f"r{i}", rng.normal(size=3), rng.uniform(-0.4, 0.4, 3),
                                  offset=rng.uniform(-1, 1), normalize=True) for i in range(6))
    return RobotModel(joints, se3.exp(rng.normal(size=6)), name="random revolute chain")


@pytest.mark.parametrize("which", ["panda urdf", "ur5 builtin", "random chain with offsets"])
def test_torques_are_minus_the_gradient_of_the_potential_energy(which):
    rng = np.random.default_rng(11)
    gravity = np.array([0.0, 0.0, -STANDARD_GRAVITY])
    if which == "panda urdf":
        rel, base, tip = CHAINS["panda (fingers at 0)"]
        model = load_urdf(_erd(rel), base, tip)
    elif which == "ur5 builtin":
        model = _with_random_loads(robots.load("ur5"), rng, gravity)
    else:  # loads at home t = q + o = 0, a tilted gravity, a measurement-frame base
        gravity = rng.normal(size=3)
        model = _with_random_loads(_revolute_chain_with_offsets(rng), rng, gravity)
        model = model.replace(base=se3.exp(rng.normal(size=6)))
    assert all(j.type == "revolute" for j in model.joints)
    q = rng.uniform(-np.pi, np.pi, (7, model.n_joints))
    expected = _minus_dV(model, q)
    scale = float(np.abs(expected).max())
    assert scale > 1.0
    np.testing.assert_allclose(torques_at(model, q), expected, rtol=0, atol=1e-12 * scale)
    # a chain with a compliance evaluates the same torques on its way
    bent = model.replace(joint_errors=model.joint_errors.replace(
        compliance=np.full(model.n_joints, 1e-6)))
    np.testing.assert_allclose(chain_state(bent, q).torques, expected, rtol=0,
                               atol=1e-12 * scale)


def test_gravity_torques_from_prefixes_equal_the_chain_state():
    """The function the chain evaluation calls, given the prefixes at ``q + o`` itself."""
    rng = np.random.default_rng(5)
    model = _with_random_loads(_revolute_chain_with_offsets(rng), rng,
                               np.array([0.0, 0.0, -STANDARD_GRAVITY]))
    q = rng.uniform(-np.pi, np.pi, (4, model.n_joints))
    prefixes = [np.broadcast_to(np.eye(4)[:3, :, None], (3, 4, len(q)))]
    for k in range(1, model.n_joints + 1):
        sub = RobotModel(model.joints[:k], np.eye(4), name="sub-chain")
        prefixes.append(np.moveaxis(forward_kinematics(sub, q[:, :k])[:, :3], 0, -1))
    tau = gravity_torques(model, tuple(prefixes), model.joint_errors.gravity)
    np.testing.assert_allclose(tau, torques_at(model, q), rtol=0, atol=1e-12)
