"""Inverse kinematics and compensation: solutions checked by forward kinematics, failures named."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.kinematics.ik import compensate, inverse_kinematics
from poecal.lie import se3, so3


def _pose_errors(model, q, T, frame="world"):
    F = poecal.forward_kinematics(model, q, frame=frame)
    dp = np.linalg.norm(F[:, :3, 3] - T[:, :3, 3], axis=1)
    dr = np.linalg.norm(so3.log(F[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2)), axis=1)
    return dp, dr


def _rph():
    from poecal.kinematics.model import Joint, RobotModel

    joints = (Joint.revolute("r1", [0, 0, 1], [0.1, 0.0, 0.0]),
              Joint.prismatic("p2", [0, 0.6, 0.8], limits=(-0.3, 0.3)),
              Joint.helical("h3", [1, 0, 0], [0.0, 0.2, 0.3], pitch=0.02),
              Joint.revolute("r4", [0, 1, 0], [0.4, 0.0, 0.3]))
    return RobotModel(joints, se3.exp(np.array([0.3, -0.2, 0.5, 0.5, 0.1, 0.3])),
                      base=se3.exp(np.array([0.2, 0.1, -0.3, 1.0, -0.5, 0.2])))


@pytest.mark.parametrize("name", ["ur10", "panda", "scara", "puma560", "rph"])
def test_targets_from_fk_are_reached_from_nearby_seeds(name):
    model = _rph() if name == "rph" else poecal.robots.load(name)
    rng = np.random.default_rng(1)
    q0 = poecal.random_configurations(model, 300, rng, margin=0.1)
    T = poecal.forward_kinematics(model, q0, frame="world")
    seed = q0 + rng.normal(size=q0.shape) * 0.01
    r = inverse_kinematics(model, T, seed, tolerance_m=1e-7, tolerance_rad=1e-7)
    assert r.reached.all(), [r.reasons[i] for i in r.unreached[:3]]
    dp, dr = _pose_errors(model, r.q, T)  # checked by FK, not by the solver's own numbers
    assert dp.max() <= 1e-7 and dr.max() <= 1e-7
    np.testing.assert_allclose(dp, r.position_error, atol=1e-12)
    if model.n_joints <= 6:
        # the seed's branch: the configuration the target came from (other branches are
        # radians away; near a singularity the joints are only known to ~tolerance / s_min)
        assert np.abs(r.q - q0).max() < 1e-2


def test_base_and_world_frames():
    model = _rph()
    q0 = poecal.random_configurations(model, 20, np.random.default_rng(2))
    Tb = poecal.forward_kinematics(model, q0, frame="base")
    r = inverse_kinematics(model, Tb, q0 + 0.01, frame="base")
    assert r.reached.all()
    dp, _ = _pose_errors(model, r.q, Tb, frame="base")
    assert dp.max() <= 1e-6


def test_an_unreachable_target_is_reported_never_solved():
    model = poecal.robots.load("ur5")
    q0 = np.array([[0.3, -1.2, 1.4, -0.5, 1.3, 0.2]] * 2)
    T = poecal.forward_kinematics(model, q0, frame="world")
    T[0, :3, 3] += [3.0, 0.0, 0.0]  # 3 m beyond the reach of a UR5
    r = inverse_kinematics(model, T, q0)
    assert list(r.reached) == [False, True]
    assert r.position_error[0] > 1.0
    assert "out of reach" in r.reasons[0] or "singularity" in r.reasons[0], r.reasons[0]
    assert r.reasons[1] == ""


def test_a_joint_limit_blocks_and_is_named():
    model = poecal.robots.load("panda")
    lo, hi = model.joints[3].limits
    q0 = np.array([[0.1, 0.3, -0.2, hi + 0.2, 0.4, 1.5, 0.3]])  # joint 4 past its limit
    T = poecal.forward_kinematics(model, q0, frame="world")
    seed = q0.copy()
    seed[0, 3] = hi - 0.05
    r = inverse_kinematics(model, T, seed)
    assert not r.reached[0]
    assert model.joints[3].name in r.reasons[0] and "limit" in r.reasons[0], r.reasons[0]
    assert lo <= r.q[0, 3] <= hi
    # without the limits the same target is reached
    assert inverse_kinematics(model, T, seed, respect_limits=False).reached[0]


def test_compensation_drives_the_true_robot_onto_the_nominal_poses():
    """Calibrate on simulated pose data; compensate a program planned on the nominal model."""
    nominal = poecal.robots.load("ur10")
    rng = np.random.default_rng(0)
    sim = poecal.simulate_calibration(
        nominal, 60, rng, kind="pose",
        perturbation=poecal.Perturbation(position_m=2e-3, angle_rad=np.deg2rad(0.2),
                                         offset_rad=np.deg2rad(0.2)))
    cal = poecal.calibrate(nominal, sim.measurements).model
    q = poecal.random_configurations(nominal, 400, rng, margin=0.1)
    # a robot program keeps away from singular configurations
    J = poecal.jacobian_space(nominal, q)
    q = q[np.linalg.svd(J, compute_uv=False)[:, -1] > 0.05]
    want = poecal.forward_kinematics(nominal, q, frame="world")
    before, _ = _pose_errors(sim.true, q, want)
    res = compensate(cal, q, nominal=nominal)
    after, rot_after = _pose_errors(sim.true, res.q, want)
    # the calibration's own accuracy: the calibrated tool against the true one
    gap, _ = _pose_errors(cal, q, poecal.forward_kinematics(sim.true, q, frame="world"))
    truth = np.sqrt(np.mean(gap**2))
    ok = res.reached
    assert ok.mean() > 0.98
    assert np.sqrt(np.mean(before**2)) > 3e-3  # millimetres without compensation
    rms = np.sqrt(np.mean(after[ok] ** 2))
    assert rms < 2 * truth and rms < 50e-6, (rms, truth)  # micrometres with it
    assert np.sqrt(np.mean(rot_after[ok] ** 2)) < 1e-4
    assert all(res.reasons[i] for i in res.unreached)
    # and the calibrated model itself reaches every reached target to the tolerance
    dp, dr = _pose_errors(cal, res.q[ok], want[ok])
    assert dp.max() <= 1e-6 and dr.max() <= 1e-6


def test_compensation_needs_targets_or_the_nominal_model():
    model = poecal.robots.load("ur5")
    with pytest.raises(poecal.ModelError, match="desired poses"):
        compensate(model, np.zeros((1, 6)))
    T = poecal.forward_kinematics(model, np.zeros((1, 6)), frame="world")
    assert compensate(model, np.zeros((1, 6)), targets=T).reached.all()
    with pytest.raises(poecal.DataError, match="shape"):
        inverse_kinematics(model, T[0], np.zeros((1, 6)))


def test_compensate_warns_when_the_models_place_the_robot_base_apart():
    """The base-gap check is the library's: on the result, in the command's words."""
    model = poecal.robots.load("ur5")
    q = np.zeros((2, 6)) + 0.3
    moved = model.replace(base=se3.from_rotation_translation(np.eye(3), [0.05, 0.0, 0.0]))
    res = compensate(model, q, nominal=moved)
    assert res.warnings == ("NOMINAL and MODEL place the robot base 0.05 m apart in the "
                            "measurement frame; --frame base takes their robot base frames "
                            "as one",)
    assert compensate(model, q, nominal=moved, frame="base").warnings == ()
    assert compensate(model, q, nominal=model).warnings == ()
    T = poecal.forward_kinematics(moved, q, frame="world")
    assert compensate(model, q, targets=T).warnings == ()  # poses given: nothing to compare


def test_prismatic_says_which_joints_slide():
    scara = poecal.robots.load("scara")
    assert scara.prismatic.dtype == bool
    assert scara.prismatic.tolist() == [t == "prismatic" for t in scara.joint_types]
    assert scara.prismatic.tolist() == [False, False, True, False]
