"""Exports for controllers and drivers, each read back by an independent reader.

- DH tables (standard, modified, Hayati): read by poecal's DH reader, checked against
  the model; Hayati keeps nearly parallel axes small where DH blows up.
- Controller offsets: exact when the real errors are offsets, base and tool; the file's
  numbers applied to the nominal model give the restricted model.
- UR kinematics: read through a URDF built the way ur_description's ur_macro.xacro
  builds one from the file (written here from that macro's structure), in poecal and
  in pinocchio.
"""

from __future__ import annotations

import importlib
import warnings

import numpy as np
import pytest
import yaml

import poecal
from poecal.calibration.simulate import Perturbation, perturb_model
from poecal.exports import UR_KEYS, controller_offsets, ur_kinematics

pin = importlib.import_module("pinocchio")


def _fk_gap(a, b, q, frame="world"):
    Ta, Tb = poecal.forward_kinematics(a, q, frame=frame), poecal.forward_kinematics(b, q,
                                                                                  frame=frame)
    return float(np.abs(Ta - Tb).max())


@pytest.fixture(scope="module")
def calibrated_ur10():
    """A UR10 with errors everywhere, as a calibration returns it (registered in a tracker
    frame 2 m away)."""
    nominal = poecal.robots.load("ur10")
    return nominal, perturb_model(nominal, np.random.default_rng(5),
                                  Perturbation(position_m=1e-3, angle_rad=np.deg2rad(0.1),
                                               offset_rad=np.deg2rad(0.1), base_m=2.0,
                                               base_rad=0.5))


@pytest.mark.parametrize("name, convention", [("dh", "standard"), ("mdh", "modified"),
                                              ("hayati", "standard")])
def test_dh_exports_read_back_exactly(tmp_path, calibrated_ur10, name, convention):
    _, cal = calibrated_ur10
    if name != "hayati":  # beyond the reach: refused by default, nothing written
        with pytest.raises(poecal.OutputError, match="--to hayati"):
            poecal.dump_any_model(cal, tmp_path / f"t.{name}.yaml")
        assert not (tmp_path / f"t.{name}.yaml").exists()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        w = poecal.dump_any_model(cal, tmp_path / f"t.{name}.yaml",
                                  allow_beyond_reach=name != "hayati")
    table = poecal.load_dh(tmp_path / f"t.{name}.yaml")
    assert table.convention == convention and w.format == name
    q = np.random.default_rng(0).uniform(-3, 3, size=(100, 6))
    np.testing.assert_allclose(poecal.io.dh_forward_kinematics(table, q),
                               poecal.forward_kinematics(cal, q, frame="world"), atol=1e-11)
    assert w.position_deviation_m < 1e-9 and w.rotation_deviation_rad < 1e-9
    biggest = max(max(abs(r.d), abs(r.a)) for r in table.rows)
    blown = [c for c in caught if issubclass(c.category, poecal.io.ExportWarning)]
    if name == "hayati":  # the UR10's parallel axes 2-3-4: small numbers, no warning
        assert biggest < 3.0 and not blown  # 2 m of base offset, < 1 m of arm
        assert sum(r.beta is not None for r in table.rows) == 2
    else:  # nearly parallel axes make DH's d blow up: named in the warning
        assert biggest > 5.0 and blown and "shoulder_lift" in str(blown[0].message)


def test_controller_offsets_are_exact_for_offset_errors_and_honest_otherwise(calibrated_ur10):
    nominal, cal = calibrated_ur10
    rng = np.random.default_rng(2)
    # a robot whose only errors are joint offsets, base and tool: absorbed exactly
    only = nominal.with_offsets(rng.normal(size=6) * 1e-3).replace(
        base=poecal.se3.exp(rng.normal(size=6) * 1e-2),
        home=nominal.home @ poecal.se3.exp(rng.normal(size=6) * 1e-3))
    ex = controller_offsets(only, nominal, n=300)
    assert ex.accuracy["offsets"]["position_max_mm"] < 1e-6
    assert ex.accuracy["kept_percent"] > 99.99999
    q = poecal.random_configurations(nominal, 50, rng)
    assert _fk_gap(ex.model, only, q) < 1e-9  # (joint 1 and 6 offsets trade with base/tool)
    # general errors: only part of the correction survives, and the file says how much
    ex = controller_offsets(cal, nominal, n=500)
    a = ex.accuracy
    assert 0 < a["offsets"]["position_rms_mm"] < a["nominal"]["position_rms_mm"]
    assert 0 < a["kept_percent"] < 100
    # the numbers, applied to the nominal model as a controller would, are the fit
    applied = nominal.with_offsets(nominal.offsets + ex.offsets).replace(
        base=ex.base, home=nominal.home @ ex.tool)
    assert _fk_gap(applied, ex.model, q) < 1e-12


def test_offsets_file_schema(tmp_path, calibrated_ur10):
    nominal, cal = calibrated_ur10
    w = poecal.dump_any_model(cal, tmp_path / "c.offsets.yaml", nominal=nominal,
                              configurations=poecal.random_configurations(
                                  nominal, 200, np.random.default_rng(3)))
    doc = yaml.safe_load((tmp_path / "c.offsets.yaml").read_text())
    assert doc["poecal_offsets"] == 1 and [j["name"] for j in doc["joints"]] == list(
        nominal.joint_names)
    for frame in ("base", "tool"):
        assert set(doc[frame]) == {"position_mm", "rpy_deg", "quaternion_xyzw"}
        R = poecal.so3.from_rpy_radians(np.deg2rad(doc[frame]["rpy_deg"]))
        np.testing.assert_allclose(R, poecal.so3.from_quaternion_xyzw(doc[frame]
                                                                      ["quaternion_xyzw"]),
                                   atol=1e-12)
    assert doc["accuracy"]["configurations"] == 200
    assert w.notes and "keep" in w.notes[0]
    with pytest.raises(poecal.OutputError, match="nominal"):
        poecal.dump_any_model(cal, tmp_path / "x.offsets.yaml")


def ur_macro_urdf(kinematics: dict) -> str:
    """A URDF as ur_description's ur_macro.xacro makes one from a kinematics file."""
    joints = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
    links = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
    parent = "base_link_inertia"
    parts = ['<robot name="ur"><link name="base_link"/><link name="base_link_inertia"/>',
             '<joint name="base_link-base_link_inertia" type="fixed"><parent link="base_link"/>'
             '<child link="base_link_inertia"/><origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>'
             '</joint>']
    for key, j, lk in zip(UR_KEYS, joints, links):
        k = kinematics[key]
        parts.append(f'<link name="{lk}_link"/><joint name="{j}_joint" type="revolute">'
                     f'<parent link="{parent}"/><child link="{lk}_link"/>'
                     f'<origin xyz="{k["x"]!r} {k["y"]!r} {k["z"]!r}" '
                     f'rpy="{k["roll"]!r} {k["pitch"]!r} {k["yaw"]!r}"/><axis xyz="0 0 1"/>'
                     '<limit lower="-6.28" upper="6.28" effort="150" velocity="2.1"/></joint>')
        parent = f"{lk}_link"
    parts.append('<link name="flange"/><joint name="wrist_3-flange" type="fixed">'
                 '<parent link="wrist_3_link"/><child link="flange"/>'
                 '<origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/></joint>'
                 '<link name="tool0"/><joint name="flange-tool0" type="fixed">'
                 '<parent link="flange"/><child link="tool0"/>'
                 '<origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/></joint>'
                 '</robot>')
    return "".join(parts)


@pytest.mark.parametrize("source", ["builtin", "urdf"])
def test_ur_kinematics_file_read_the_way_ur_description_reads_it(tmp_path, source):
    nominal = poecal.robots.load("ur10")
    if source == "urdf":  # a model that came from a URDF keeps that URDF's link frames
        poecal.dump_urdf(nominal, tmp_path / "ur10.urdf")
        nominal = poecal.load_urdf(tmp_path / "ur10.urdf", "base_link", "tool0")
    cal = perturb_model(nominal, np.random.default_rng(9),
                        Perturbation(position_m=1e-3, angle_rad=np.deg2rad(0.1),
                                     offset_rad=np.deg2rad(0.1)))
    w = poecal.dump_any_model(cal, tmp_path / "kin.yaml", to="ur-kinematics")
    text = (tmp_path / "kin.yaml").read_text()
    kin = yaml.safe_load(text)["kinematics"]
    assert set(kin) == set(UR_KEYS) | {"hash"} and kin["hash"].startswith("poecal_")
    tcp_line = next(ln for ln in text.splitlines() if "rx ry rz (rad) =" in ln)
    tcp = np.array([float(x) for x in tcp_line.split("=")[1].split()])
    TCP = poecal.se3.from_rotation_translation(poecal.so3.exp(tcp[3:]), tcp[:3])
    urdf = ur_macro_urdf(kin)
    back = poecal.load_urdf(urdf, "base_link", "tool0")
    q = poecal.random_configurations(cal, 40, np.random.default_rng(1))
    T = poecal.forward_kinematics(back, q) @ TCP
    np.testing.assert_allclose(T, poecal.forward_kinematics(cal, q), atol=1e-9)
    assert w.position_deviation_m < 1e-9
    # and pinocchio reads the same chain
    pm = pin.buildModelFromXML(urdf)
    d = pm.createData()
    for qi, Ti in zip(q[:10], T[:10]):
        pin.framesForwardKinematics(pm, d, qi)
        np.testing.assert_allclose(d.oMf[pm.getFrameId("tool0")].homogeneous @ TCP, Ti,
                                   atol=1e-9)
    # the TCP is what the file cannot hold: small, the tool's offset from the last axis
    assert np.linalg.norm(tcp[:3]) < 0.02
    assert ur_kinematics(cal).kinematics == {k: v for k, v in yaml.safe_load(text)[
        "kinematics"].items()}


def test_ur_kinematics_needs_six_revolute_joints():
    with pytest.raises(poecal.ModelError, match="6 revolute"):
        ur_kinematics(poecal.robots.load("panda"))
