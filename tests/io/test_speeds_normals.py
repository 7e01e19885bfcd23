"""Joint speed limits (``max_speed``) and marker normals: URDF, model YAML, DH, built-ins."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.io import dump_model, load_model, load_urdf, model_to_urdf_string
from poecal.io.dh import load_dh
from poecal.kinematics.model import Joint, Marker, RobotModel
from poecal.robots import load as load_robot

URDF = """<robot name="r">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="{v1}"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.3"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.5" effort="10" {v2}/></joint>
  <joint name="j3" type="fixed"><parent link="l2"/><child link="tip"/>
    <origin xyz="0.1 0 0"/></joint>
</robot>"""


def _model(speeds=(2.5, 0.25), normal=(0, 0, 2.0)) -> RobotModel:
    return RobotModel((Joint.revolute("j1", [0, 0, 1], limits=(-3, 3), max_speed=speeds[0]),
                       Joint.prismatic("j2", [1, 0, 0], limits=(0, 0.5), max_speed=speeds[1])),
                      np.eye(4), markers=(Marker("smr1", [0, 0, 0.05], normal=normal),
                                          Marker("smr2", [0.02, 0, 0.05])))


def test_urdf_velocity_is_max_speed_zero_or_missing_unknown():
    m = load_urdf(URDF.format(v1="2.16", v2='velocity="0.7"'), "base", "tip")
    np.testing.assert_array_equal(m.max_speeds, [2.16, 0.7])
    m = load_urdf(URDF.format(v1="0", v2=""), "base", "tip")
    assert [j.max_speed for j in m.joints] == [None, None]
    with pytest.raises(poecal.ModelError, match="velocity"):
        load_urdf(URDF.format(v1="-1", v2=""), "base", "tip")


def test_urdf_round_trip_of_max_speed():
    text = model_to_urdf_string(_model())
    assert 'velocity="2.5"' in text and 'velocity="0.25"' in text
    back = load_urdf(text)
    np.testing.assert_array_equal(back.max_speeds, [2.5, 0.25])
    # unknown speeds stay placeholders ("0") and read back unknown
    back = load_urdf(model_to_urdf_string(_model(speeds=(None, None))))
    assert np.isnan(back.max_speeds).all()
    # a continuous joint with a speed keeps it
    cont = RobotModel((Joint.revolute("j1", [0, 0, 1], max_speed=3.0),), np.eye(4))
    assert load_urdf(model_to_urdf_string(cont)).joints[0].max_speed == 3.0


def test_yaml_round_trip_of_max_speed_and_normal(tmp_path):
    path = dump_model(_model(), tmp_path / "m.yaml")
    text = path.read_text()
    assert "max_speed: 2.5" in text and "normal:" in text
    back = load_model(path)
    np.testing.assert_array_equal(back.max_speeds, [2.5, 0.25])
    np.testing.assert_array_equal(back.marker("smr1").normal, [0, 0, 1])
    assert back.marker("smr2").normal is None
    # deg/mm files: deg/s and mm/s
    path = dump_model(_model(), tmp_path / "mm.yaml", units={"length": "mm", "angle": "deg"})
    assert f"max_speed: {float(np.rad2deg(2.5))!r}" in path.read_text()
    assert "max_speed: 250.0" in path.read_text()
    np.testing.assert_allclose(load_model(path).max_speeds, [2.5, 0.25], rtol=1e-15)


def _yaml(tmp_path, joint_extra="", marker="{position: [0, 0, 0.05]}"):
    p = tmp_path / "bad.yaml"
    p.write_text("poecal: 1\njoints:\n  - {name: j1, type: revolute, axis: [0, 0, 1]"
                 f"{joint_extra}}}\ntool: {{position: [0, 0, 0.1]}}\n"
                 f"markers:\n  smr1: {marker}\n")
    return p


@pytest.mark.parametrize("extra, match", [
    (", max_speed: 0", "joints\\[0\\].max_speed: must be positive"),
    (", max_speed: -2", "joints\\[0\\].max_speed: must be positive"),
    (", max_speed: .inf", "joints\\[0\\].max_speed"),
    (", max_speed: fast", "joints\\[0\\].max_speed"),
])
def test_yaml_bad_max_speed(tmp_path, extra, match):
    with pytest.raises(poecal.ModelError, match=match) as e:
        load_model(_yaml(tmp_path, extra))
    assert "bad.yaml" in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("marker, match", [
    ("{position: [0, 0, 0.05], normal: [0, 0, 0]}", "markers.smr1.normal: the normal has zero"),
    ("{position: [0, 0, 0.05], normal: [0, 1]}", "markers.smr1.normal: expected a list of 3"),
    ("{position: [0, 0, 0.05], normal: [0, .nan, 1]}", "markers.smr1.normal\\[1\\]"),
])
def test_yaml_bad_normal(tmp_path, marker, match):
    with pytest.raises(poecal.ModelError, match=match):
        load_model(_yaml(tmp_path, marker=marker))


def test_marker_normal_is_normalized_and_checked():
    assert np.allclose(Marker("m", [0, 0, 0], normal=[3, 0, 4]).normal, [0.6, 0, 0.8])
    with pytest.raises(poecal.ModelError, match="zero length"):
        Marker("m", [0, 0, 0], normal=[0, 0, 0])
    with pytest.raises(poecal.ModelError, match="max_speed"):
        Joint.revolute("a", [0, 0, 1], max_speed=np.nan)


def test_replace_and_calibration_edits_keep_speeds_and_normals():
    m = _model()
    for m2 in (m.replace(name="x"), m.with_offsets([0.1, 0.01]), m.with_offsets_folded(),
               m.with_screws(m.screws), m.with_markers({"smr1": [0, 0, 0.06]})):
        np.testing.assert_array_equal(m2.max_speeds, [2.5, 0.25])
        np.testing.assert_array_equal(m2.marker("smr1").normal, [0, 0, 1])


def test_dh_max_speed_and_builtin_ur10(tmp_path):
    ur10 = load_robot("ur10")
    np.testing.assert_array_equal(ur10.max_speeds, [2.16, 2.16, 3.15, 3.2, 3.2, 3.2])
    p = tmp_path / "t.yaml"
    p.write_text("dh: 1\nconvention: standard\nunits: {length: m, angle: deg}\nrows:\n"
                 "  - {a: 0.1, alpha: 0, d: 0, max_speed: 180}\n"
                 "  - {a: 0, alpha: 0, d: 0, type: prismatic}\n")
    m = poecal.load_any_model(p)
    np.testing.assert_allclose(m.max_speeds, [np.pi, np.nan])
    p.write_text("dh: 1\nconvention: standard\nrows:\n  - {a: 0.1, alpha: 0, d: 0, max_speed: 0}\n")
    with pytest.raises(poecal.ModelError, match="rows\\[0\\].max_speed: must be positive"):
        load_dh(p)


def test_dh_export_and_file_keep_max_speed(tmp_path):
    from poecal.io import dump_dh, model_to_dh

    ur10 = load_robot("ur10")
    out = model_to_dh(ur10)
    table = out[0] if isinstance(out, tuple) else out
    assert [r.max_speed for r in table.rows] == [2.16, 2.16, 3.15, 3.2, 3.2, 3.2]
    path = tmp_path / "u.yaml"
    dump_dh(table, path, units={"length": "mm", "angle": "deg"})
    assert f"max_speed: {float(np.rad2deg(2.16))!r}" in path.read_text()  # deg/s
    np.testing.assert_allclose(poecal.load_any_model(path).max_speeds, ur10.max_speeds,
                               rtol=1e-15)
