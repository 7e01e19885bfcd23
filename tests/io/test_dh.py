"""DH / modified-DH tables: POE conversion equals direct DH products; the DH file format."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

import poecal
from poecal.errors import ModelError
from poecal.io import DHRow, DHTable, dh_forward_kinematics, dh_to_model, dump_dh, load_dh
from poecal.lie import so3

PI = np.pi


def _builtin_table(name: str) -> DHTable:
    ref = resources.files("poecal.robots").joinpath("data", f"{name}.yaml")
    with resources.as_file(ref) as p:
        return load_dh(p)


def _pose(R, p):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _stanford() -> DHTable:
    """Stanford arm (standard DH, Corke's mdl_stanford), prismatic joint 3, with base/tool."""
    return DHTable(
        rows=(DHRow(0, -PI / 2, 0.412), DHRow(0, PI / 2, 0.154),
              DHRow(0, 0, 0.0, -PI / 2, type="prismatic", limits=(0.3048, 1.27)),
              DHRow(0, -PI / 2, 0), DHRow(0, PI / 2, 0), DHRow(0, 0, 0.263)),
        convention="standard",
        base=_pose(so3.from_rpy_radians([0.1, -0.2, 0.3]), [0.5, -0.25, 0.1]),
        tool=_pose(so3.from_rpy_radians([0.3, 0.2, -0.1]), [0.01, 0.02, 0.15]),
        name="Stanford arm")


def _modified_prismatic() -> DHTable:
    """A made-up modified-DH table with two prismatic rows, nonzero a/alpha/theta everywhere."""
    return DHTable.from_arrays(
        a=[0.1, 0.2, 0.05, 0.3, 0.0], alpha=[0.3, -1.2, PI / 2, 0.7, -PI / 2],
        d=[0.2, 0.1, -0.15, 0.05, 0.12], theta_offset=[0.4, -0.3, 1.0, 0.0, 2.0],
        types=["revolute", "prismatic", "revolute", "prismatic", "revolute"],
        convention="modified",
        base=_pose(so3.from_rpy_radians([-0.4, 0.1, 1.3]), [0.0, 0.3, 0.2]),
        tool=_pose(so3.from_rpy_radians([0.0, PI / 2, 0.0]), [0.0, 0.0, 0.107]))


TABLES = {
    "puma560 (standard)": lambda: _builtin_table("puma560"),
    "ur10 (modified)": lambda: _builtin_table("ur10"),
    "panda (modified)": lambda: _builtin_table("panda"),
    "stanford (standard, prismatic)": _stanford,
    "made-up (modified, prismatic)": _modified_prismatic,
}


@pytest.mark.parametrize("name", sorted(TABLES))
def test_poe_fk_equals_direct_dh_fk(name):
    table = TABLES[name]()
    model = dh_to_model(table)
    rng = np.random.default_rng(1)
    q = rng.uniform(-PI, PI, (100, table.n_joints))
    for i, row in enumerate(table.rows):
        if row.type == "prismatic":
            q[:, i] = rng.uniform(-0.5, 0.5, 100)
    T_dh = dh_forward_kinematics(table, q)
    T_poe = poecal.forward_kinematics(model, q)
    assert np.abs(T_poe - T_dh).max() < 1e-12
    # body form too, and single configurations
    assert np.abs(poecal.forward_kinematics_body(model, q) - T_dh).max() < 1e-12
    assert np.abs(poecal.forward_kinematics(model, q[7]) - T_dh[7]).max() < 1e-12
    assert model.joint_types == tuple(r.type for r in table.rows)
    assert np.all(model.offsets == 0)


def test_puma_zero_pose_by_hand():
    # Rx(90) Tx(0.4318) Tz(0.15005) Tx(0.0203) Rx(-90) Tz(0.4318) Rx(90) Rx(-90):
    # rotations cancel; position (0.4318 + 0.0203, -0.15005, 0.4318) as in Corke's book.
    T = poecal.forward_kinematics(poecal.robots.load("puma560"), np.zeros(6))
    np.testing.assert_allclose(T, _pose(np.eye(3), [0.4521, -0.15005, 0.4318]),
                               rtol=0, atol=1e-15)


def test_prismatic_row_moves_along_its_z_axis():
    t = DHTable.from_arrays(a=[0.0], alpha=[0.0], d=[0.25], theta_offset=[0.3],
                            types=["prismatic"], convention="standard")
    m = t.to_model()
    assert m.joint_types == ("prismatic",)
    np.testing.assert_array_equal(m.screws[0], [0, 0, 0, 0, 0, 1])
    T = poecal.forward_kinematics(m, [0.1])
    np.testing.assert_allclose(T[:3, 3], [0, 0, 0.35], rtol=0, atol=1e-15)
    np.testing.assert_allclose(T[:3, :3], so3.exp([0, 0, 0.3]), rtol=0, atol=1e-15)


def test_pybotics_ur10_vectors_reproduced(shared_dir):
    data = np.loadtxt(shared_dir / "data/vectors/pybotics-ur10-mdh-joints-poses.csv",
                      delimiter=",", comments="#")
    assert data.shape == (20, 22)
    q = np.deg2rad(data[:, :6])
    T_ref = data[:, 6:].reshape(-1, 4, 4)
    T_ref[:, :3, 3] /= 1000.0  # mm -> m
    T = poecal.forward_kinematics(poecal.robots.load("ur10"), q)
    pos_err = np.linalg.norm(T[:, :3, 3] - T_ref[:, :3, 3], axis=1).max()
    rot_err = np.abs(T[:, :3, :3] - T_ref[:, :3, :3]).max()
    print(f"pybotics UR10: max position error {pos_err:.3g} m, rotation {rot_err:.3g}")
    assert pos_err < 1e-9
    assert rot_err < 1e-9


def test_builtin_dh_robots_equal_their_tables():
    for name in ("puma560", "ur10", "panda"):
        t = _builtin_table(name)
        m = poecal.robots.load(name)
        q = np.random.default_rng(2).uniform(-2, 2, (10, t.n_joints))
        assert np.abs(poecal.forward_kinematics(m, q) - dh_forward_kinematics(t, q)).max() < 1e-12
        assert m.joint_names == t.joint_names


def test_ur10_units_are_metres():
    t = _builtin_table("ur10")
    assert [r.a for r in t.rows] == [0.0, 0.0, 0.6127, 0.5716, 0.0, 0.0]
    assert [r.d for r in t.rows] == pytest.approx([0.118, 0, 0, 0.1639, 0.1157, 0.0922], abs=1e-16)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_dh_file_round_trip(tmp_path, suffix):
    for t in (_stanford(), _modified_prismatic(), _builtin_table("puma560")):
        back = load_dh(dump_dh(t, tmp_path / f"t{suffix}"))
        assert back.rows == t.rows
        assert back.convention == t.convention and back.name == t.name
        np.testing.assert_array_equal(back.base, t.base)
        np.testing.assert_array_equal(back.tool, t.tool)
        # through load_any_model as well
        m = poecal.load_any_model(tmp_path / f"t{suffix}")
        q = np.random.default_rng(3).uniform(-1, 1, (5, t.n_joints))
        assert np.abs(poecal.forward_kinematics(m, q) - dh_forward_kinematics(t, q)).max() < 1e-12


def test_dh_file_mm_deg(tmp_path):
    text = """dh: 1
name: test
convention: modified
units: {length: mm, angle: deg}
rows:
  - {name: j1, a: 0, alpha: 0, d: 333, limits: [-166, 166]}
  - {name: j2, a: 0, alpha: -90, d: 0, theta_offset: 90}
  - {name: slide, type: prismatic, a: 100, alpha: 0, d: 50, theta_offset: 45, limits: [0, 200]}
tool: {position: [0, 0, 107], rpy: [0, 0, -45]}
"""
    p = tmp_path / "t.yaml"
    p.write_text(text)
    t = load_dh(p)
    assert t.rows[0] == DHRow(0.0, 0.0, 0.333, 0.0, "revolute", "j1",
                              (np.deg2rad(-166.0), np.deg2rad(166.0)))
    assert t.rows[1].alpha == np.deg2rad(-90.0) and t.rows[1].theta_offset == np.deg2rad(90.0)
    assert t.rows[2].type == "prismatic" and t.rows[2].limits == (0.0, 0.2)
    assert t.rows[2].a == 0.1 and t.rows[2].d == 0.05
    np.testing.assert_allclose(t.tool[:3, 3], [0, 0, 0.107], rtol=0, atol=1e-17)
    back = load_dh(dump_dh(t, tmp_path / "mm.yaml", units={"length": "mm", "angle": "deg"}))
    for r1, r2 in zip(back.rows, t.rows):
        np.testing.assert_allclose([r1.a, r1.alpha, r1.d, r1.theta_offset],
                                   [r2.a, r2.alpha, r2.d, r2.theta_offset], rtol=0, atol=1e-15)


@pytest.mark.parametrize("text, field, problem", [
    ("dh: 1\nconvention: craig\nrows: [{a: 0, alpha: 0, d: 0}]\n", "convention",
     "unknown convention"),
    ("dh: 1\nconvention: standard\nrows: [{a: 0, alpha: 0}]\n", "rows[0].d", "missing"),
    ("dh: 1\nconvention: standard\nrows: [{a: 0, alpha: 0, d: 0, theta: 1}]\n",
     "rows[0].theta", "unknown key"),
    ("dh: 1\nconvention: standard\nrows: [{a: 0, alpha: .inf, d: 0}]\n", "rows[0].alpha",
     "finite"),
    ("dh: 1\nconvention: standard\nrows: [{a: 0, alpha: 0, d: 0, type: helical}]\n",
     "rows[0].type", "unknown row type"),
    ("dh: 1\nconvention: standard\nrows: []\n", "rows", "non-empty"),
])
def test_malformed_dh_file(tmp_path, text, field, problem):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ModelError) as e:
        load_dh(p)
    assert str(p) in str(e.value) and field in str(e.value) and problem in str(e.value)


@pytest.mark.parametrize("name", ["puma560", "ur5", "ur10", "panda", "irb120", "scara",
                                  "elbow3r"])
def test_model_to_dh_reproduces_nominal_and_calibrated_models(name, tmp_path):
    import poecal
    from poecal.calibration.simulate import Perturbation, perturb_model
    from poecal.io import dh_forward_kinematics, dump_dh, load_dh, model_to_dh

    nominal = poecal.robots.load(name)
    rng = np.random.default_rng(3)
    # a "calibrated" model: every axis moved, offsets, tool, and a measurement-frame base
    calibrated = perturb_model(nominal, rng, Perturbation(base_m=0.5, base_rad=0.3))
    for model in (nominal, calibrated):
        table = model_to_dh(model)
        assert table.convention == "modified"
        q = rng.uniform(-2.5, 2.5, size=(100, model.n_joints))
        ref = poecal.forward_kinematics(model, q, frame="world")
        np.testing.assert_allclose(dh_forward_kinematics(table, q), ref, rtol=0, atol=1e-12)
        # through a file and back to POE
        dump_dh(table, tmp_path / "t.yaml")
        back = load_dh(tmp_path / "t.yaml").to_model()
        np.testing.assert_allclose(poecal.forward_kinematics(back, q), ref, rtol=0, atol=1e-12)


def test_model_to_dh_refuses_helical_joints():
    import poecal
    from poecal.io import model_to_dh

    m = poecal.RobotModel((poecal.Joint.helical("h", [0, 0, 1], pitch=0.01),), np.eye(4))
    with pytest.raises(poecal.ModelError, match="helical"):
        model_to_dh(m)


def test_model_to_dh_of_a_known_mdh_table_gives_its_geometry_back():
    """The UR10 MDH table (pybotics): same link lengths, twists and offsets up to sign."""
    import poecal
    from poecal.io import model_to_dh

    table = model_to_dh(poecal.robots.load("ur10"))
    a = sorted(abs(r.a) for r in table.rows)
    d = sorted(abs(r.d) for r in table.rows if abs(r.d) > 1e-9)
    np.testing.assert_allclose(a[-2:], [0.5716, 0.6127], atol=1e-12)
    assert all(abs(abs(r.alpha) - np.pi / 2) < 1e-9 or abs(r.alpha) < 1e-9
               or abs(abs(r.alpha) - np.pi) < 1e-9 for r in table.rows)
    assert len(d) >= 2
