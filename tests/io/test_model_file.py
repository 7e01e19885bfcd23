"""poecal YAML/JSON model files: schema, units, lossless round trip, one error per problem."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

import poecal
from poecal.errors import ModelError
from poecal.io import dump_model, load_model, model_from_dict, model_to_dict

EXAMPLE = """\
poecal: 1
name: ABB IRB 120 (nominal)
units: {length: m, angle: rad}
joints:
  - {name: j1, type: revolute,  axis: [0, 0, 1], point: [0, 0, 0], offset: 0.0,
     limits: [-2.87, 2.87]}
  - {name: j2, type: prismatic, axis: [0, 1, 0]}
  - {name: j3, type: helical,   axis: [0, 0, 1], point: [0, 0, 0.3], pitch: 0.01}
  - {name: j4, type: revolute,  axis: [0, 1, 0], point: [0.3, 0, 0.6], offset: 0.25}
  - {name: j5, type: revolute,  screw: [1, 0, 0, 0, 0.6, -0.1]}
tool:
  position: [0.3, 0, 0.6]
  quaternion: [0, 0, 0, 1]
markers:
  smr1: [0.0, 0.01, 0.05]
  smr2: {position: [0.02, 0.0, 0.05], fixed: true}
base: {position: [1.0, 2.0, 0.5], quaternion: [0, 0, 0.7071067811865476, 0.7071067811865476]}
"""

# The same robot in millimetres and degrees (pitch stays length per radian: mm/rad).
EXAMPLE_MM_DEG = """\
poecal: 1
name: ABB IRB 120 (nominal)
units: {length: mm, angle: deg}
joints:
  - {name: j1, type: revolute,  axis: [0, 0, 1], point: [0, 0, 0], offset: 0.0,
     limits: [-164.43888720254628, 164.43888720254628]}
  - {name: j2, type: prismatic, axis: [0, 1, 0]}
  - {name: j3, type: helical,   axis: [0, 0, 1], point: [0, 0, 300], pitch: 10}
  - {name: j4, type: revolute,  axis: [0, 1, 0], point: [300, 0, 600], offset: 14.32394487827058}
  - {name: j5, type: revolute,  screw: [1, 0, 0, 0, 600, -100]}
tool:
  position: [300, 0, 600]
  rpy: [0, 0, 0]
markers:
  smr1: [0.0, 10, 50]
  smr2: {position: [20, 0.0, 50], fixed: true}
base: {position: [1000, 2000, 500], rpy: [0, 0, 90]}
"""


def _write(tmp_path, text, name="robot.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_example_loads_with_hand_computed_screws(tmp_path):
    m = load_model(_write(tmp_path, EXAMPLE))
    assert m.name == "ABB IRB 120 (nominal)"
    assert m.joint_names == ("j1", "j2", "j3", "j4", "j5")
    assert m.joint_types == ("revolute", "prismatic", "helical", "revolute", "revolute")
    # revolute z through origin; prismatic along y; helical: -w x p = 0, + h w = (0, 0, 0.01);
    # revolute y through (0.3, 0, 0.6): -y x (0.3, 0, 0.6) = -(0.6, 0, -0.3).
    expected = [
        [0, 0, 1, 0, 0, 0],
        [0, 0, 0, 0, 1, 0],
        [0, 0, 1, 0, 0, 0.01],
        [0, 1, 0, -0.6, 0, 0.3],
        [1, 0, 0, 0, 0.6, -0.1],
    ]
    np.testing.assert_array_equal(m.screws, expected)
    np.testing.assert_array_equal(m.offsets, [0, 0, 0, 0.25, 0])
    assert m.joints[0].limits == (-2.87, 2.87)
    assert m.joints[1].limits is None
    np.testing.assert_array_equal(m.home, [[1, 0, 0, 0.3], [0, 1, 0, 0], [0, 0, 1, 0.6],
                                           [0, 0, 0, 1]])
    assert m.marker_names == ("smr1", "smr2")
    np.testing.assert_array_equal(m.marker("smr1").position, [0.0, 0.01, 0.05])
    assert m.marker("smr2").fixed and not m.marker("smr1").fixed
    np.testing.assert_allclose(m.base, [[0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 0.5],
                                        [0, 0, 0, 1]], rtol=0, atol=1e-15)
    # prismatic j2 by 0.2 m moves the tool along y; j4's offset turns the tool about y.
    T = poecal.forward_kinematics(m, [0, 0.2, 0, -0.25, 0])
    np.testing.assert_allclose(T[:3, 3], [0.3, 0.2, 0.6], rtol=0, atol=1e-15)


def test_mm_deg_variant_equals_si(tmp_path):
    si = load_model(_write(tmp_path, EXAMPLE))
    mm = load_model(_write(tmp_path, EXAMPLE_MM_DEG, "mm.yaml"))
    np.testing.assert_allclose(mm.screws, si.screws, rtol=0, atol=1e-15)
    np.testing.assert_allclose(mm.offsets, si.offsets, rtol=0, atol=1e-15)
    np.testing.assert_allclose(mm.joints[0].limits, si.joints[0].limits, rtol=0, atol=1e-14)
    np.testing.assert_allclose(mm.home, si.home, rtol=0, atol=1e-15)
    np.testing.assert_allclose(mm.base, si.base, rtol=0, atol=1e-15)
    np.testing.assert_allclose(mm.marker_positions, si.marker_positions, rtol=0, atol=1e-15)
    q = np.random.default_rng(0).uniform(-1, 1, (20, 5))
    np.testing.assert_allclose(poecal.forward_kinematics(mm, q, frame="world"),
                               poecal.forward_kinematics(si, q, frame="world"), rtol=0, atol=1e-12)


def test_mm_prismatic_offset_and_limits_are_lengths(tmp_path):
    text = """poecal: 1
units: {length: mm, angle: deg}
joints:
  - {name: slide, type: prismatic, axis: [0, 0, 1], offset: 5, limits: [0, 150]}
  - {name: r, type: revolute, axis: [0, 0, 1], offset: 90, limits: [-90, 90]}
tool: {position: [0, 0, 0]}
"""
    m = load_model(_write(tmp_path, text))
    assert m.joints[0].offset == 0.005 and m.joints[0].limits == (0.0, 0.15)
    assert m.joints[1].offset == pytest.approx(np.pi / 2, abs=1e-15)
    assert m.joints[1].limits == pytest.approx((-np.pi / 2, np.pi / 2), abs=1e-15)
    assert m.name == "robot"  # file stem when the name is omitted


def _calibrated_looking(model, seed=0):
    """A model with screws that are not 'nice' numbers (forces the screw form)."""
    rng = np.random.default_rng(seed)
    S = model.screws + rng.normal(scale=1e-3, size=model.screws.shape)
    for i, j in enumerate(model.joints):
        if j.type == "prismatic":
            S[i, :3] = 0
            S[i, 3:] /= np.linalg.norm(S[i, 3:])
        else:
            S[i, :3] /= np.linalg.norm(S[i, :3])
            S[i, 3:] -= S[i, :3] * (S[i, :3] @ S[i, 3:])
    return model.with_screws(S).with_offsets(rng.normal(scale=1e-2, size=model.n_joints))


def _assert_same_model(a, b):
    assert a.name == b.name and a.joint_names == b.joint_names
    assert a.joint_types == b.joint_types
    np.testing.assert_array_equal(a.screws, b.screws)  # bit for bit
    np.testing.assert_array_equal(a.offsets, b.offsets)
    assert [j.limits for j in a.joints] == [j.limits for j in b.joints]
    np.testing.assert_array_equal(a.marker_positions, b.marker_positions)
    assert [m.fixed for m in a.markers] == [m.fixed for m in b.markers]
    np.testing.assert_array_equal(a.home[:3, 3], b.home[:3, 3])
    np.testing.assert_array_equal(a.base[:3, 3], b.base[:3, 3])
    # RobotModel re-orthonormalizes rotations on construction (SVD), which moves
    # an already orthonormal matrix by ~1 ulp; the file itself is exact.
    np.testing.assert_allclose(a.home, b.home, rtol=0, atol=4e-16)
    np.testing.assert_allclose(a.base, b.base, rtol=0, atol=4e-16)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
@pytest.mark.parametrize("name", ["puma560", "panda", "scara", "irb120", "ur5"])
def test_round_trip_exact(tmp_path, name, suffix):
    m = poecal.robots.load(name)
    for model in (m, _calibrated_looking(m)):
        path = dump_model(model, tmp_path / f"m{suffix}")
        back = load_model(path)
        _assert_same_model(model, back)
        # the dict written is exactly the dict read
        assert model_to_dict(back)["joints"] == model_to_dict(model)["joints"]
    if suffix == ".json":
        json.loads(path.read_text())  # real JSON


def test_round_trip_keeps_base_and_fixed_markers(tmp_path):
    m = load_model(_write(tmp_path, EXAMPLE))
    back = load_model(dump_model(m, tmp_path / "out.yaml"))
    _assert_same_model(m, back)
    doc = yaml.safe_load((tmp_path / "out.yaml").read_text())
    assert doc["markers"]["smr2"] == {"position": [0.02, 0.0, 0.05], "fixed": True}
    # the point written is the one on the axis nearest the origin: (0, 0, 0) here
    assert doc["joints"][2] == {"name": "j3", "type": "helical", "axis": [0.0, 0.0, 1.0],
                                "pitch": 0.01}
    assert doc["joints"][3]["point"] == [0.3, 0.0, 0.6]


def test_dump_in_mm_deg_reads_back_equal(tmp_path):
    m = _calibrated_looking(poecal.robots.load("puma560"))
    back = load_model(dump_model(m, tmp_path / "mm.yaml", units={"length": "mm", "angle": "deg"}))
    assert yaml.safe_load((tmp_path / "mm.yaml").read_text())["units"] == {"length": "mm",
                                                                          "angle": "deg"}
    np.testing.assert_allclose(back.screws, m.screws, rtol=0, atol=1e-14)
    np.testing.assert_allclose(back.offsets, m.offsets, rtol=0, atol=1e-15)
    np.testing.assert_allclose(back.home, m.home, rtol=0, atol=1e-15)


def test_dump_refuses_to_overwrite_input(tmp_path):
    p = _write(tmp_path, EXAMPLE)
    with pytest.raises(poecal.OutputError):
        dump_model(load_model(p), p, inputs=[p])
    assert p.read_text() == EXAMPLE


def test_dh_file_through_load_any_model_not_load_model(tmp_path):
    text = "dh: 1\nconvention: standard\nrows:\n  - {a: 1.0, alpha: 0, d: 0}\n"
    path = _write(tmp_path, text)
    m = poecal.load_any_model(path)
    np.testing.assert_allclose(poecal.forward_kinematics(m, [np.pi / 2])[:3, 3], [0, 1, 0],
                               rtol=0, atol=1e-15)
    with pytest.raises(ModelError,
                       match=r"robot.yaml: this is a DH table .* poecal.load_any_model"):
        load_model(path)


# -- malformed files: one ModelError naming the file and the field ---------------------
def _break(old, new):
    assert old in EXAMPLE
    return EXAMPLE.replace(old, new, 1)


BAD = {
    "missing field": (_break("{name: j2, type: prismatic, ", "{name: j2, "),
                      "joints[1].type", "missing required key"),
    "missing tool": (EXAMPLE.split("tool:")[0], "tool", "missing required key"),
    "unknown joint type": (_break("type: helical", "type: spherical"),
                           "joints[2].type", "unknown joint type 'spherical'"),
    "non-unit axis": (_break("axis: [0, 1, 0]}", "axis: [0, 1.1, 0]}"),
                      "joints[1].axis", "normalize it"),
    "NaN": (_break("point: [0, 0, 0.3]", "point: [0, 0, .nan]"),
            "joints[2].point[2]", "must be finite"),
    "bad quaternion": (_break("quaternion: [0, 0, 0, 1]", "quaternion: [0, 0, 0.1, 1]"),
                       "tool.quaternion", "norm 1"),
    "unknown key": (_break("offset: 0.0", "offest: 0.0"),
                    "joints[0].offest", "did you mean 'offset'"),
    "unknown top key": (EXAMPLE + "tcp: [0, 0, 0]\n", "tcp", "unknown key"),
    "string number": (_break("pitch: 0.01", "pitch: '0.01'"),
                      "joints[2].pitch", "expected a number"),
    "short vector": (_break("position: [0.3, 0, 0.6]", "position: [0.3, 0]"),
                     "tool.position", "list of 3 numbers"),
    "bad matrix": (_break("quaternion: [0, 0, 0, 1]",
                          "matrix: [[1, 0, 0], [0, 1, 0], [0, 0.5, 1]]"),
                   "tool.matrix", "not orthonormal"),
    "two rotations": (_break("quaternion: [0, 0, 0, 1]",
                             "quaternion: [0, 0, 0, 1]\n  rpy: [0, 0, 0]"),
                      "tool", "not quaternion and rpy"),
    "pitch on revolute": (_break("offset: 0.25}", "offset: 0.25, pitch: 0.1}"),
                          "joints[3].pitch", "use type: helical"),
    "screw and axis": (_break("screw: [1, 0, 0, 0, 0.6, -0.1]",
                              "screw: [1, 0, 0, 0, 0.6, -0.1], axis: [1, 0, 0]"),
                       "joints[4].axis", "either screw or axis"),
    "revolute screw with pitch": (_break("screw: [1, 0, 0, 0, 0.6, -0.1]",
                                         "screw: [1, 0, 0, 0.2, 0.6, -0.1]"),
                                  "joints[4].screw", "helical"),
    "limits reversed": (_break("limits: [-2.87, 2.87]", "limits: [2.87, -2.87]"),
                        "joints[0].limits", "above upper"),
    "duplicate joint name": (_break("name: j2", "name: j1"), "joints[1].name", "duplicate"),
    "bad units": (_break("length: m", "length: inch"), "units.length", "unknown length unit"),
    "wrong version": (_break("poecal: 1", "poecal: 2"), "poecal", "unsupported format version"),
    "joints not a list": (_break("joints:\n", "joints: 3\nx_joints:\n"), "x_joints", "unknown key"),
    "marker not a vector": (_break("smr1: [0.0, 0.01, 0.05]", "smr1: 5"),
                            "markers.smr1", "list of 3 numbers"),
    "yaml syntax": (_break("name: j1,", "name: [j1,"), "line", "invalid YAML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_file_gives_model_error_naming_file_and_field(tmp_path, case):
    text, field, problem = BAD[case]
    p = _write(tmp_path, text)
    with pytest.raises(ModelError) as e:
        load_model(p)
    msg = str(e.value)
    assert str(p) in msg, msg
    assert field in msg, msg
    assert problem in msg, msg
    assert "\n" not in msg


def test_malformed_json_names_file_and_field(tmp_path):
    doc = yaml.safe_load(EXAMPLE)
    doc["joints"][3]["axis"] = [0, 2, 0]
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(ModelError, match=r"m\.json: joints\[3\]\.axis: axis must be a unit"):
        load_model(p)
    p.write_text("{not json")
    with pytest.raises(ModelError, match=r"m\.json: line 1: invalid JSON"):
        load_model(p)


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(ModelError, match="nope.yaml: file not found"):
        load_model(tmp_path / "nope.yaml")
    with pytest.raises(ModelError, match="empty.yaml: file is empty"):
        load_model(_write(tmp_path, "\n", "empty.yaml"))
    with pytest.raises(ModelError, match="list.yaml: expected a mapping"):
        load_model(_write(tmp_path, "- 1\n- 2\n", "list.yaml"))


def test_model_from_dict_source_defaults():
    with pytest.raises(ModelError, match="<model>: joints: expected a non-empty list"):
        model_from_dict({"poecal": 1, "joints": [], "tool": {"position": [0, 0, 0]}})
