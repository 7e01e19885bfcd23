"""Hostile robot-model inputs: YAML/JSON model files, URDF, DH tables, built-ins, model options.

Each must give one line naming the file and the joint, line or field (exit 2 on the
command line), or be read as the format spec (:mod:`poecal.io.model_file`) says:
never a traceback, a hang, a silently wrong model or a file in the wrong format.
"""

from __future__ import annotations

import importlib.metadata
import json
import sys
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

import poecal
from poecal import io as pio
from poecal.errors import ModelError, OutputError


def _robots() -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or ():
        if f.as_posix().endswith("ur_description/urdf/ur5_robot.urdf"):
            return Path(dist.locate_file(f)).resolve().parents[2]
    pytest.fail("example-robot-data (a test dependency) has no URDF files")


PANDA = "panda_description/urdf/panda.urdf"  # fingers: three leaves
UR5 = "ur_description/urdf/ur5_robot.urdf"   # root 'world', leaves ee_link, base, tool0

MODEL = """poecal: 1
joints:
  - {name: j1, type: revolute, axis: [0, 0, 1]}
  - {name: j2, type: revolute, axis: [0, 1, 0], point: [0, 0, 0.3]}
tool: {position: [0.4, 0, 0.3]}
markers:
  smr1: [0, 0, 0.05]
  smr2: [0.05, 0, 0.05]
"""


def _write(tmp_path, text: str, name: str = "robot.yaml") -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8"))
    return p


def _err(path_or_call, *args, **kw) -> ModelError:
    with pytest.raises(ModelError) as e:
        if callable(path_or_call):
            path_or_call(*args, **kw)
        else:
            poecal.load_any_model(path_or_call, *args, **kw)
    assert "\n" not in str(e.value)
    return e.value


def _urdf(*joints: str, links=("a", "b", "c")) -> str:
    ls = "\n".join(f'  <link name="{n}"/>' for n in links)
    return '<robot name="t">\n' + ls + "\n" + "\n".join(joints) + "\n</robot>\n"


def _joint(name, parent, child, jtype="revolute", extra=""):
    return (f'  <joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/><axis xyz="0 0 1"/>{extra}</joint>')


# -- 1. URDF loops -----------------------------------------------------------------------
def test_urdf_loop_is_one_line_not_a_hang(tmp_path, cli_process):
    p = _write(tmp_path, _urdf(_joint("j1", "a", "b"), _joint("j2", "b", "a"), links=("a", "b")),
               "loop.urdf")
    e = _err(p)
    assert e.source == str(p) and "'j1' -> 'j2' form a loop" in e.message
    assert e.where.startswith("line 4: joint ")
    for cmd in (["convert", p, tmp_path / "out.yaml"],
                ["convert", p, tmp_path / "out.yaml", "--tip-link", "b"]):
        r = cli_process(*cmd, timeout=60)
        assert r.code == 2 and len(r.err_lines) == 1 and "form a loop" in r.err, r.err
    assert not (tmp_path / "out.yaml").exists()


def test_urdf_joint_whose_parent_is_its_child_and_two_parents(tmp_path):
    e = _err(pio.load_urdf, _urdf(_joint("j1", "a", "b"), _joint("self", "b", "b")))
    assert e.where == "line 6: joint 'self'" and "parent and child are the same link 'b'" \
        in e.message
    e = _err(pio.load_urdf, _urdf(_joint("j1", "a", "c"), _joint("j2", "b", "c")))
    assert e.where == "line 6: joint 'j2'" and "link 'c' has two parent joints" in e.message
    # a loop below a root: a -> b, b -> c -> b (c has one parent each way round)
    e = _err(pio.load_urdf, _urdf(_joint("j1", "b", "c"), _joint("j2", "c", "b")))
    assert "form a loop" in e.message


# -- 2. missing attributes, bad numbers --------------------------------------------------
@pytest.mark.parametrize("text, where, problem", [
    (_urdf(links=("a", "")), "line 3: link", 'a <link> needs a name="..." attribute'),
    ('<robot name="t"><link/></robot>', "line 1: link", "needs a name"),
    (_urdf('  <joint type="revolute"><parent link="a"/><child link="b"/></joint>'),
     "line 5: joint", 'a <joint> needs a name="..." attribute'),
    (_urdf('  <joint name="j"><parent link="a"/><child link="b"/></joint>'),
     "line 5: joint 'j'", 'needs a type="..." attribute'),
    (_urdf('  <joint name="j" type="ball"><parent link="a"/><child link="b"/></joint>'),
     "line 5: joint 'j'", "unknown type 'ball'"),
    (_urdf('  <joint name="j" type="fixed"><child link="b"/></joint>'),
     "line 5: joint 'j'", "<parent> is missing"),
    (_urdf('  <joint name="j" type="fixed"><parent link="a"/></joint>'),
     "line 5: joint 'j'", "<child> is missing"),
    (_urdf(_joint("j", "a", "bb")), "line 5: joint 'j'",
     "the child link 'bb' is not a <link> of the file; did you mean b"),
    (_urdf(_joint("j", "a", "b", extra='<origin xyz="0 0 x"/>')),
     "line 5: joint 'j' origin xyz", "expected 3 numbers, got '0 0 x'"),
    (_urdf(_joint("j", "a", "b", extra='<origin rpy="0 nan 0"/>')),
     "line 5: joint 'j' origin rpy", "expected 3 finite numbers, got '0 nan 0'"),
    (_urdf(_joint("j", "a", "b", extra='<origin xyz="0 0 inf"/>')),
     "line 5: joint 'j' origin xyz", "finite"),
    (_urdf(_joint("j", "a", "b", extra='<origin xyz="0 0 1e308"/>')),
     "line 5: joint 'j' origin xyz", "'0 0 1e308' is too large to be a physical value"),
    (_urdf(_joint("j", "a", "b").replace('xyz="0 0 1"', 'xyz="0 NaN 1"')),
     "line 5: joint 'j' axis", "finite"),
    (_urdf(_joint("j", "a", "b", extra='<limit lower="-1" upper="nan"/>')),
     "line 5: joint 'j' limit upper", "finite"),
])
def test_urdf_malformed_elements_are_one_line(text, where, problem):
    e = _err(pio.load_urdf, text)
    assert e.source == "<urdf string>" and e.where == where and problem in e.message, str(e)


def test_urdf_huge_limits_mean_unlimited():
    # URDFs write +-1e16 for "no limit" (example-robot-data's iris): read as no limits
    m = pio.load_urdf(_urdf(_joint("j", "a", "b", extra='<limit lower="-1e16" upper="1e16"/>'),
                            links=("a", "b")))
    assert m.joints[0].limits is None


# -- 3. huge numbers, deep nesting -------------------------------------------------------
def test_integer_of_hundreds_of_digits_names_the_field(tmp_path):
    p = _write(tmp_path, MODEL.replace("[0.4, 0, 0.3]", "[0.4, 0, " + "9" * 400 + "]"))
    e = _err(p)
    assert e.where == "tool.position[2]"
    assert e.message.startswith("an integer of 400 digits is too large to be a physical value")


@pytest.mark.parametrize("name", ["robot.yaml", "robot.json"])
def test_integer_beyond_pythons_digit_limit(tmp_path, name):
    doc = "9" * 5000
    text = (MODEL.replace("[0.4, 0, 0.3]", f"[0.4, 0, {doc}]") if name.endswith("yaml")
            else json.dumps({"poecal": 1})[:-1] + ', "x": ' + doc + "}")
    e = _err(_write(tmp_path, text, name))
    assert "too long to read" in e.message
    if name.endswith("yaml"):
        assert e.where == "line 5" and "an integer of 5000 digits" in e.message


@pytest.mark.parametrize("name, text", [
    ("deep.yaml", "poecal: " + "[" * 5000 + "]" * 5000),
    ("deep.json", '{"poecal": ' + "[" * 100000 + "]" * 100000 + "}"),
])
def test_nesting_thousands_deep(tmp_path, name, text):
    e = _err(_write(tmp_path, text, name))
    assert e.source.endswith(name) and "nested too deeply" in e.message


@pytest.mark.parametrize("old, new, where", [
    ("[0.4, 0, 0.3]", "[0.4, 0, 1e308]", "tool.position[2]"),
    ("point: [0, 0, 0.3]", "point: [0, 0, -1.0e+300]", "joints[1].point[2]"),
    ("smr2: [0.05, 0, 0.05]", "smr2: [0.05, 0, 1.0e+12]", "markers.smr2[2]"),
])
def test_absurd_finite_magnitudes_are_refused_at_load(tmp_path, old, new, where):
    e = _err(_write(tmp_path, MODEL.replace(old, new)))
    assert e.where == where and "too large to be a physical value" in e.message


def test_absurd_joint_limits_and_dh_lengths(tmp_path):
    text = MODEL.replace("axis: [0, 0, 1]}", "axis: [0, 0, 1], limits: [-1.0e+7, 1.0e+7]}")
    e = _err(_write(tmp_path, text))
    assert e.where == "joints[0].limits" and "leave the limits out" in e.message
    dh = "dh: 1\nconvention: standard\nrows:\n  - {a: 1.0e+300, alpha: 0, d: 0}\n"
    e = _err(_write(tmp_path, dh, "t.yaml"))
    assert e.where == "rows[0].a" and "too large" in e.message


# -- 4. duplicate keys -------------------------------------------------------------------
@pytest.mark.parametrize("old, new, line, key", [
    ("  smr2: [0.05, 0, 0.05]\n", "  smr2: [0.05, 0, 0.05]\n  smr1: [1, 1, 1]\n", 9, "smr1"),
    ("tool: {position: [0.4, 0, 0.3]}\n", "tool: {position: [0.4, 0, 0.3]}\ntool: {position: "
     "[0, 0, 0]}\n", 6, "tool"),
    ("{name: j1, type: revolute,", "{name: j1, type: revolute, type: prismatic,", 3, "type"),
])
def test_duplicate_yaml_key_names_key_and_line(tmp_path, old, new, line, key):
    text = MODEL.replace(old, new)
    assert text != MODEL
    e = _err(_write(tmp_path, text))
    assert e.where == f"line {line}" and f"duplicate key {key!r}" in e.message


def test_duplicate_json_key(tmp_path):
    text = ('{"poecal": 1,\n "joints": [{"name": "j1", "type": "revolute", "axis": [0, 0, 1]}],'
            '\n "tool": {"position": [0, 0, 1]},\n "markers": {"smr1": [0, 0, 0],\n'
            '   "smr1": [1, 1, 1]}}\n')
    e = _err(_write(tmp_path, text, "robot.json"))
    assert e.where == "line 5" and "duplicate key 'smr1'" in e.message
    # YAML merge keys are overrides, not duplicates
    merged = MODEL + "base: &b {position: [0, 0, 0]}\n"
    assert poecal.load_any_model(_write(tmp_path, merged)).n_joints == 2


# -- 5. BOM, floats without a dot --------------------------------------------------------
def test_json_with_bom_is_read(tmp_path):
    doc = pio.model_to_dict(poecal.robots.load("ur5"))
    p = tmp_path / "bom.json"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps(doc).encode())
    assert poecal.load_any_model(p).n_joints == 6
    assert poecal.load_any_model(_write(tmp_path, "\ufeff" + MODEL)).n_joints == 2


def test_yaml_floats_without_a_dot(tmp_path):
    text = MODEL.replace("[0.4, 0, 0.3]", "[89e-3, +1e-3, 1E-1]").replace(
        "smr1: [0, 0, 0.05]", "smr1: [1.0e-2, 5e-2, -2e-2]")
    m = poecal.load_any_model(_write(tmp_path, text))
    assert m.home[:3, 3].tolist() == [0.089, 0.001, 0.1]
    assert m.marker("smr1").position.tolist() == [0.01, 0.05, -0.02]
    e = _err(_write(tmp_path, MODEL.replace("[0.4, 0, 0.3]", "[0.4, .nan, 0.3]")))
    assert e.where == "tool.position[1]" and "must be finite" in e.message
    e = _err(_write(tmp_path, MODEL.replace("[0.4, 0, 0.3]", "[0.4, '0.5', 0.3]")))
    assert e.where == "tool.position[1]" and "remove the quotes" in e.message


def test_text_that_reads_as_a_float_is_quoted_when_written(tmp_path):
    m = poecal.load_any_model(_write(tmp_path, MODEL.replace("name: j2", "name: '2e5'")
                                     .replace("smr1:", "'1e3':")))
    back = pio.load_model(pio.dump_model(m, tmp_path / "back.yaml"))
    assert back.joint_names == ("j1", "2e5") and back.marker_names == ("1e3", "smr2")


# -- 6. allowed keys once ----------------------------------------------------------------
def test_allowed_keys_are_listed_once(tmp_path):
    e = _err(_write(tmp_path, MODEL + "tol: 1\n"))
    assert e.where == "tol"
    assert e.message == ("unknown key 'tol' (did you mean 'tool'?); allowed keys: poecal, "
                         "joints, tool, name, units, markers, base, stations, joint_errors, urdf, "
                         "camera")


# -- 7. reserved joint names, marker names with spaces -----------------------------------
@pytest.mark.parametrize("name", ["x", "QX", "marker", "Point Name", "x_mm", "sigma_position",
                                  "station", "time"])
def test_joint_named_like_a_measurement_column_is_refused(tmp_path, name):
    e = _err(_write(tmp_path, MODEL.replace("name: j2", f"name: {name}")))
    assert e.where == "joints[1].name" and "also a measurement-file column name" in e.message
    assert "rename the joint" in e.message


def test_reserved_joint_names_in_urdf_and_dh(tmp_path):
    e = _err(pio.load_urdf, _urdf(_joint("j1", "a", "b"), _joint("z", "b", "c")))
    assert e.where == "line 6: joint 'z'" and "'z_joint'" in e.message
    dh = "dh: 1\nconvention: standard\nrows:\n  - {a: 0.1, alpha: 0, d: 0}\n" \
         "  - {name: y, a: 0.1, alpha: 0, d: 0}\n"
    e = _err(_write(tmp_path, dh, "t.yaml"))
    assert e.where == "rows[1].name" and "'y' is also a measurement-file column" in e.message


def test_q_names_must_be_their_own_index(tmp_path):
    e = _err(_write(tmp_path, MODEL.replace("name: j1", "name: q2").replace("name: j2",
                                                                              "name: q1")))
    assert e.where == "joints[0].name" and "give 'q2' to joint 2" in e.message
    ok = MODEL.replace("name: j1", "name: q1").replace("name: j2", "name: q2")
    assert poecal.load_any_model(_write(tmp_path, ok)).joint_names == ("q1", "q2")


def test_simulated_file_of_an_accepted_model_reads_back(tmp_path, cli):
    p = _write(tmp_path, MODEL.replace("name: j2", "name: x_joint"))
    assert cli("simulate", p, "-o", tmp_path / "d.csv", "--poses", "5").code == 0
    meas = poecal.load_measurements(tmp_path / "d.csv", poecal.load_any_model(p))
    assert meas.q.shape == (10, 2)


def test_marker_name_with_spaces_is_refused(tmp_path):
    e = _err(_write(tmp_path, MODEL.replace("smr2:", "' smr2':")))
    assert e.where == "markers. smr2" and "name it 'smr2'" in e.message
    e = _err(_write(tmp_path, MODEL.replace("name: j2", "name: 'j2 '")))
    assert e.where == "joints[1].name" and "leading or trailing spaces" in e.message


# -- 8. duplicate names, marker links ----------------------------------------------------
def test_duplicate_joint_names_name_the_file_and_line(tmp_path):
    p = _write(tmp_path, _urdf(_joint("j1", "a", "b"), _joint("j1", "b", "c")), "r.urdf")
    e = _err(p)
    assert e.source == str(p) and e.where == "line 6: joint 'j1'"
    assert e.message == "duplicate joint name 'j1' (also line 5: joint 'j1')"
    e = _err(pio.load_urdf, _urdf(_joint("j1", "a", "b"), links=("a", "b", "a")))
    assert e.where == "line 4: link 'a'" and "duplicate link name" in e.message
    dh = "dh: 1\nconvention: standard\nrows:\n  - {a: 0.1, alpha: 0, d: 0}\n" \
         "  - {name: j1, a: 0.1, alpha: 0, d: 0}\n"
    e = _err(_write(tmp_path, dh, "t.yaml"))
    assert e.source.endswith("t.yaml") and e.where == "rows[1].name"
    assert e.message == "duplicate joint name 'j1' (also rows[0], which is unnamed: j1)"


@pytest.fixture
def ur10_urdf(tmp_path) -> Path:
    p = tmp_path / "ur10.urdf"
    poecal.dump_any_model(poecal.robots.load("ur10"), p)
    return p


def test_marker_links_name_the_real_cause(ur10_urdf, cli, tmp_path):
    out = tmp_path / "o.yaml"
    r = cli("convert", ur10_urdf, out, "--tip-link", "tool0", "--marker-links", "smr1,smr1")
    assert r.code == 2 and r.err_lines == [
        f"poecal: error: {ur10_urdf}: marker links: link 'smr1' is given twice"]
    r = cli("convert", ur10_urdf, out, "--marker-links", "nope")
    assert r.code == 2 and len(r.err_lines) == 1
    assert "marker links: no link named 'nope'; available links: base_link," in r.err
    r = cli("convert", ur10_urdf, out, "--marker-links", "smr01")
    assert r.code == 2 and "no link named 'smr01'; close names: smr1, smr2, smr3" in r.err
    assert not out.exists()


# -- 9. --to against the output's name ---------------------------------------------------
@pytest.mark.parametrize("name, to, problem", [
    ("x.urdf", "dh", "is YAML or JSON, not a URDF"),
    ("x.dh.yaml", "mdh", "output kind 'mdh' (--to) contradicts the name, which says dh"),
    ("x.hayati.json", "model", "contradicts the name, which says hayati"),
])
def test_to_contradicting_the_name_is_refused_before_work(cli, tmp_path, name, to, problem):
    r = cli("convert", "builtin:ur10", tmp_path / name, "--to", to)
    assert r.code == 2 and len(r.err_lines) == 1 and problem in r.err, r.err
    assert not (tmp_path / name).exists()
    with pytest.raises(OutputError):
        poecal.models.output_format(tmp_path / name, to)
    assert poecal.models.output_format(tmp_path / "x.dh.yaml", "dh") == "dh"


# -- 10. chain detection with extra leaves, xacro ----------------------------------------
def test_tip_link_alone_finds_the_base_in_real_urdfs(cli, tmp_path):
    robots = _robots()
    for urdf, tip, base in ((PANDA, "panda_hand_tcp", "panda_link0"), (UR5, "tool0", "world")):
        m = pio.load_urdf(robots / urdf, tip_link=tip)
        assert m.urdf.base_link == base and m.n_joints in (6, 7)
    panda = robots / PANDA
    r = cli("convert", panda, tmp_path / "p.yaml")
    assert r.code == 2 and len(r.err_lines) == 1
    assert "leaves: panda_hand_tcp, panda_leftfinger, panda_rightfinger" in r.err
    assert "--tip-link NAME" in r.err and "(base_link=, tip_link=)" not in r.err
    r = cli("convert", robots / UR5, tmp_path / "u.yaml", "--base-link", "base_link")
    assert r.code == 2 and "several leaf links below 'base_link' (ee_link, base, tool0)" in r.err
    assert "--tip-link NAME" in r.err and "(tip_link=)" not in r.err
    # the calibrate round trip on the panda with only --tip-link
    assert cli("simulate", panda, "-o", tmp_path / "d.csv", "--poses", "40", "--tip-link",
               "panda_hand_tcp", "--truth", tmp_path / "true.yaml").code == 0
    r = cli("calibrate", panda, tmp_path / "d.csv", "--tip-link", "panda_hand_tcp", "-o",
            tmp_path / "cal.urdf", "--json", tmp_path / "s.json")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["after"]["position_rms"] < 1e-4 < s["before"]["position_rms"]
    back = pio.load_urdf(tmp_path / "cal.urdf", tip_link="panda_hand_tcp")
    assert back.n_joints == 7


def test_marker_links_alone_determine_the_chain(ur10_urdf, cli, tmp_path):
    full = pio.load_urdf(ur10_urdf, "base_link", "tool0", marker_links=["smr1", "smr2", "smr3"])
    only = pio.load_urdf(ur10_urdf, marker_links="smr1, smr2,smr3")  # the CLI's spelling
    assert (only.urdf.base_link, only.urdf.tip_link) == ("base_link", "tool0")
    assert only.marker_names == ("smr1", "smr2", "smr3")
    q = np.random.default_rng(0).uniform(-2, 2, size=(5, 6))
    np.testing.assert_array_equal(poecal.marker_positions(only, q),
                                  poecal.marker_positions(full, q))
    r = cli("convert", ur10_urdf, tmp_path / "m.yaml", "--marker-links", "smr1,smr2,smr3")
    assert r.code == 0, r.err
    assert poecal.load_model(tmp_path / "m.yaml").marker_names == ("smr1", "smr2", "smr3")
    with pytest.raises(TypeError, match="marker_links must be a sequence of link names"):
        pio.load_urdf(ur10_urdf, marker_links=5)
    with pytest.raises(TypeError, match="tip_link must be a link name"):
        pio.load_urdf(ur10_urdf, tip_link=["tool0"])


def test_xacro_says_how_to_expand_or_expands(tmp_path, monkeypatch):
    p = _write(tmp_path, '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
               '<xacro:macro name="m"/>\n</robot>\n', "r.urdf.xacro")
    monkeypatch.setitem(sys.modules, "xacro", None)  # not installed
    e = _err(p)
    assert "pip install xacro, then xacro r.urdf.xacro > r.urdf " in e.message  # its name
    e = _err(_write(tmp_path, p.read_text(), "renamed.urdf"))
    assert e.message.startswith("this is a xacro file, not a URDF: expand it first: pip "
                                "install xacro, then xacro renamed.urdf > renamed.expanded.urdf")
    text = _urdf(_joint("j1", "a", "b"), _joint("j2", "b", "c"))
    fake = types.SimpleNamespace(process_file=lambda path: types.SimpleNamespace(
        toxml=lambda: text))
    monkeypatch.setitem(sys.modules, "xacro", fake)
    m = poecal.load_any_model(p)
    assert m.joint_names == ("j1", "j2") and m.urdf.path is None


# -- 12. built-ins -----------------------------------------------------------------------
@pytest.mark.parametrize("name", [None, 3, ["ur5"], b"ur5"])
def test_robots_load_wrong_type(name):
    with pytest.raises(TypeError, match="a built-in robot's name must be a str .*got"):
        poecal.robots.load(name)


def test_robots_load_unknown_name():
    with pytest.raises(ModelError, match="unknown built-in robot 'ur6'; available: elbow3r"):
        poecal.robots.load("ur6")


# -- 13. the plain URDF writer names what it drops ---------------------------------------
def test_plain_urdf_writer_warns_about_dropped_loads(tmp_path):
    m = poecal.with_payload(poecal.robots.load("ur10"), 2.5, [0, 0, 0.1])
    with pytest.warns(pio.ExportWarning, match=r"the loads 'payload' \(2.5 kg\) of the model are "
                      "not written"):
        pio.model_to_urdf_string(m)
    g = poecal.with_gravity(m, [0, -9.81, 0])
    with pytest.warns(pio.ExportWarning, match=r"and the gravity 0.0 -9.81 0.0 m/s\^2"):
        poecal.dump_any_model(g, tmp_path / "g.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pio.model_to_urdf_string(poecal.robots.load("ur10"))  # nothing to drop, no warning


def test_dropin_urdf_writer_warns_about_a_payload_not_about_its_links(ur10_urdf, tmp_path):
    m = pio.load_urdf(ur10_urdf, "base_link", "tool0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pio.dump_urdf(m, tmp_path / "same.urdf")
    with pytest.warns(pio.ExportWarning, match=r"the loads 'payload' \(1.5 kg\)"):
        pio.dump_urdf(poecal.with_payload(m, 1.5, [0, 0, 0.05]), tmp_path / "p.urdf")
