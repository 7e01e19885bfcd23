"""Built-in robots: all load, have limits and markers, match published numbers."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.errors import ModelError
from poecal.lie import so3

ARMS = ["puma560", "ur10", "panda", "irb120", "ur5"]


def test_names_and_aliases():
    assert set(poecal.robots.names()) >= {"elbow3r", "ur5", "puma560", "ur10", "irb120",
                                          "panda", "scara"}
    a, b = poecal.robots.load("fr3"), poecal.robots.load("Panda")
    np.testing.assert_array_equal(a.screws, b.screws)
    with pytest.raises(ModelError, match="unknown built-in robot 'kuka'.*puma560"):
        poecal.robots.load("kuka")


@pytest.mark.parametrize("name", poecal.robots.names())
def test_every_builtin_has_limits_and_three_usable_markers(name):
    m = poecal.robots.load(name)
    assert m.marker_names == ("smr1", "smr2", "smr3")
    P = m.marker_positions
    dist = np.linalg.norm(P, axis=1)
    assert np.all((dist >= 0.05) & (dist <= 0.1))
    # not collinear: the triangle has a real area
    assert np.linalg.norm(np.cross(P[1] - P[0], P[2] - P[0])) > 1e-3
    if name != "elbow3r":
        assert all(j.limits is not None for j in m.joints)


@pytest.mark.parametrize("name, n, types", [
    ("puma560", 6, "RRRRRR"), ("ur10", 6, "RRRRRR"), ("panda", 7, "RRRRRRR"),
    ("irb120", 6, "RRRRRR"), ("scara", 4, "RRPR"), ("elbow3r", 3, "RRR"), ("ur5", 6, "RRRRRR"),
])
def test_joint_counts_and_types(name, n, types):
    m = poecal.robots.load(name)
    assert m.n_joints == n
    assert "".join("P" if t == "prismatic" else "R" for t in m.joint_types) == types


def test_irb120_datasheet_geometry():
    m = poecal.robots.load("irb120")
    T = poecal.forward_kinematics(m, np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.374, 0, 0.630], rtol=0, atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [1, 0, 0], rtol=0, atol=1e-15)  # tool z out of flange
    # J2 at 290 mm: turning it by 90 deg swings the 270+70 mm arm and 374 mm forearm down
    T = poecal.forward_kinematics(m, [0, np.pi / 2, 0, 0, 0, 0])
    np.testing.assert_allclose(T[:3, 3], [0.340, 0, 0.290 - 0.374], rtol=0, atol=1e-15)
    assert m.joints[2].limits == pytest.approx((np.deg2rad(-110), np.deg2rad(70)), abs=1e-15)


def test_scara_prismatic_moves_tool_down():
    m = poecal.robots.load("scara")
    T0 = poecal.forward_kinematics(m, [0, 0, 0, 0])
    T1 = poecal.forward_kinematics(m, [0.3, -0.4, 0.12, 0.7])
    np.testing.assert_allclose(T0[:3, 3], [0.4, 0, 0], rtol=0, atol=1e-15)
    assert T1[2, 3] == pytest.approx(-0.12, abs=1e-15)
    # planar reach: |p_xy| from the two arm lengths and the elbow angle
    r = np.hypot(*T1[:2, 3])
    assert r == pytest.approx(np.sqrt(0.175**2 + 0.225**2 + 2 * 0.175 * 0.225 * np.cos(-0.4)),
                              abs=1e-15)
    assert m.joints[2].limits == (0.0, 0.15)


def test_panda_reproduces_franka_controller(shared_dir):
    data = np.loadtxt(shared_dir / "data/franka-camera/controller_tcp.csv", delimiter=",",
                      skiprows=1)
    assert data.shape == (114, 14)
    m = poecal.robots.load("panda")
    T = poecal.forward_kinematics(m, data[:, :7])
    err = np.linalg.norm(T[:, :3, 3] - data[:, 7:10], axis=1)
    print(f"Franka controller TCP vs built-in panda: max {err.max() * 1e3:.4f} mm, "
          f"median {np.median(err) * 1e3:.4f} mm")
    assert err.max() < 1e-4
    assert np.median(err) < 2e-5
    # The controller's frame is the flange turned +45 deg about its z axis (Franka hand).
    R_meas = so3.from_quaternion_xyzw(data[:, 10:14])
    R_pred = T[:, :3, :3] @ so3.exp([0, 0, np.pi / 4])
    ang = np.linalg.norm(so3.log(np.swapaxes(R_pred, -1, -2) @ R_meas), axis=-1)
    print(f"  orientation (after Rz(45 deg)): max {ang.max():.2e} rad")
    assert ang.max() < 3e-4  # measured 9.9e-5 rad


@pytest.mark.parametrize("name", ARMS)
def test_builtins_survive_model_file_round_trip(tmp_path, name):
    m = poecal.robots.load(name)
    back = poecal.io.load_model(poecal.io.dump_model(m, tmp_path / "m.yaml"))
    q = np.random.default_rng(0).uniform(-1, 1, (20, m.n_joints))
    assert np.abs(poecal.forward_kinematics(back, q) - poecal.forward_kinematics(m, q)).max() \
        < 1e-15
