"""Joint errors in files: the model file's ``joint_errors:`` section (units, lossless round
trip, one error per problem), URDF ``<inertial>`` data as loads, and the warning of
the formats that cannot carry compliance or transmission errors (URDF, DH)."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import yaml

import poecal
from poecal.errors import ModelError
from poecal.io import (
    ExportWarning,
    dump_model,
    dump_urdf,
    load_model,
    load_urdf,
    model_from_dict,
    model_to_dh,
    model_to_dict,
    model_to_urdf_string,
)
from poecal.kinematics.joint_errors import STANDARD_GRAVITY, JointErrors, Load

EXAMPLE = """\
poecal: 1
joints:
  - {name: j1, type: revolute,  axis: [0, 0, 1], offset: 0.1}
  - {name: j2, type: prismatic, axis: [0, 1, 0]}
  - {name: j3, type: helical,   axis: [1, 0, 0], point: [0, 0, 0.3], pitch: 0.01}
tool: {position: [0.3, 0, 0.6]}
joint_errors:
  loads:
    - {name: arm, mass: 2.5, joint: j2, point: [0.1, 0, 0.4]}
    - {name: payload, mass: 1.0, joint: j3, point: [0.3, 0, 0.6]}
  joints:
    j1: {compliance: 4.0e-5, harmonics: [1.0e-4, -2.0e-5, 0.0, 3.0e-6]}
    j2: {compliance: 2.0e-6}
    j3: {harmonics: [5.0e-4, 0.0]}
"""

# The same in millimetres and degrees: points and the prismatic compliance (mm/N) are
# lengths, the revolute/helical compliance (deg/(N m)) and harmonics (deg) angles.
EXAMPLE_MM_DEG = f"""\
poecal: 1
units: {{length: mm, angle: deg}}
joints:
  - {{name: j1, type: revolute,  axis: [0, 0, 1], offset: {float(np.rad2deg(0.1))!r}}}
  - {{name: j2, type: prismatic, axis: [0, 1, 0]}}
  - {{name: j3, type: helical,   axis: [1, 0, 0], point: [0, 0, 300], pitch: 10}}
tool: {{position: [300, 0, 600]}}
joint_errors:
  gravity: [0, 0, -9.80665]
  load_source: user
  loads:
    - {{name: arm, mass: 2.5, joint: j2, point: [100, 0, 400]}}
    - {{name: payload, mass: 1.0, joint: j3, point: [300, 0, 600]}}
  joints:
    j1: {{compliance: {float(np.rad2deg(4e-5))!r},
          harmonics: [{float(np.rad2deg(1e-4))!r}, {float(np.rad2deg(-2e-5))!r}, 0.0,
                      {float(np.rad2deg(3e-6))!r}]}}
    j2: {{compliance: 2.0e-3}}
    j3: {{harmonics: [{float(np.rad2deg(5e-4))!r}, 0.0]}}
"""


def _write(tmp_path, text, name="robot.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _assert_same_errors(a: JointErrors, b: JointErrors, atol: float = 0.0) -> None:
    check = (np.testing.assert_array_equal if atol == 0.0 else
             lambda x, y: np.testing.assert_allclose(x, y, rtol=0, atol=atol))
    check(a.compliance, b.compliance)
    check(a.harmonics, b.harmonics)
    check(a.gravity, b.gravity)
    assert a.load_source == b.load_source
    assert [(ld.name, ld.mass_kg, ld.joint) for ld in a.loads] == \
        [(ld.name, ld.mass_kg, ld.joint) for ld in b.loads]
    for la, lb in zip(a.loads, b.loads):
        check(la.point, lb.point)


# -- the model file section -------------------------------------------------------------
def test_example_reads_every_field_in_si(tmp_path):
    je = load_model(_write(tmp_path, EXAMPLE)).joint_errors
    np.testing.assert_array_equal(je.compliance, [4e-5, 2e-6, 0.0])
    np.testing.assert_array_equal(je.harmonics, [[1e-4, -2e-5, 0.0, 3e-6], [0, 0, 0, 0],
                                                 [5e-4, 0, 0, 0]])
    np.testing.assert_array_equal(je.gravity, [0.0, 0.0, -STANDARD_GRAVITY])  # the default
    assert je.load_source == "user"  # the default with loads
    assert [(ld.name, ld.mass_kg, ld.joint) for ld in je.loads] == [("arm", 2.5, 1),
                                                                    ("payload", 1.0, 2)]
    np.testing.assert_array_equal(je.loads[0].point, [0.1, 0.0, 0.4])


def test_mm_deg_variant_equals_si(tmp_path):
    si = load_model(_write(tmp_path, EXAMPLE))
    mm = load_model(_write(tmp_path, EXAMPLE_MM_DEG, "mm.yaml"))
    _assert_same_errors(si.joint_errors, mm.joint_errors, atol=1e-18)
    q = np.random.default_rng(0).uniform(-1, 1, (5, 3))
    np.testing.assert_allclose(poecal.forward_kinematics(mm, q), poecal.forward_kinematics(si, q),
                               rtol=0, atol=1e-15)


def _random_errors(model, rng, *, source="user") -> JointErrors:
    n = model.n_joints
    loads = tuple(Load(f"link {i}", rng.uniform(0.1, 9.0), rng.normal(size=3), i)
                  for i in range(n))
    return JointErrors(rng.normal(scale=1e-4, size=n) * (rng.uniform(size=n) > 0.3),
                       rng.normal(scale=1e-4, size=(n, 4)) * (rng.uniform(size=(n, 4)) > 0.3),
                       loads, rng.normal(size=3), source)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
@pytest.mark.parametrize("name", ["puma560", "scara", "ur5"])
def test_round_trip_exact(tmp_path, name, suffix):
    m = poecal.robots.load(name)
    m = m.replace(joint_errors=_random_errors(m, np.random.default_rng(4), source="unit"))
    back = load_model(dump_model(m, tmp_path / f"m{suffix}"))
    _assert_same_errors(m.joint_errors, back.joint_errors)
    assert model_to_dict(back)["joint_errors"] == model_to_dict(m)["joint_errors"]


def test_dump_in_mm_deg_reads_back_equal(tmp_path):
    m = poecal.robots.load("scara")  # revolute and prismatic joints
    m = m.replace(joint_errors=_random_errors(m, np.random.default_rng(8)))
    path = dump_model(m, tmp_path / "mm.yaml", units={"length": "mm", "angle": "deg"})
    doc = yaml.safe_load(path.read_text())["joint_errors"]
    k = next(i for i, j in enumerate(m.joints) if j.type == "prismatic")
    assert doc["loads"][0]["point"] == pytest.approx(1e3 * m.joint_errors.loads[0].point)
    if m.joint_errors.compliance[k]:
        assert doc["joints"][m.joints[k].name]["compliance"] == \
            pytest.approx(1e3 * m.joint_errors.compliance[k])
    _assert_same_errors(load_model(path).joint_errors, m.joint_errors, atol=1e-15)


def test_what_is_written():
    m = poecal.robots.load("ur5")
    assert "joint_errors" not in model_to_dict(m)  # None: no section
    zero = m.replace(joint_errors=JointErrors.zeros(6))
    assert model_to_dict(zero)["joint_errors"] == {"gravity": [0.0, 0.0, -STANDARD_GRAVITY],
                                                   "load_source": "none"}
    assert model_from_dict(model_to_dict(zero)).joint_errors.is_zero
    # all coefficients zero but loads: the loads are kept
    ld = Load("wrist", 1.5, [0.4, 0.1, 0.6], 4)
    loaded = m.replace(joint_errors=JointErrors.zeros(6, loads=(ld,), load_source="user"))
    doc = model_to_dict(loaded)["joint_errors"]
    assert doc["loads"] == [{"name": "wrist", "mass": 1.5, "joint": m.joints[4].name,
                             "point": [0.4, 0.1, 0.6]}]
    assert "joints" not in doc
    # only the non-zero entries, two harmonics when the second order is zero
    H = np.zeros((6, 4))
    H[1, :2] = [1e-4, -2e-4]
    H[2] = [0, 0, 0, 3e-5]
    c = np.zeros(6)
    c[1] = 5e-5
    doc = model_to_dict(m.replace(joint_errors=JointErrors(c, H)))["joint_errors"]
    n = m.joint_names
    assert doc["joints"] == {n[1]: {"compliance": 5e-5, "harmonics": [1e-4, -2e-4]},
                             n[2]: {"harmonics": [0.0, 0.0, 0.0, 3e-5]}}


def _break(old, new):
    assert old in EXAMPLE
    return EXAMPLE.replace(old, new, 1)


BAD = {
    "unknown section key": (_break("  loads:\n", "  load:\n"), "joint_errors.load",
                            "did you mean 'loads'"),
    "unknown joint": (_break("    j2: {compliance", "    j9: {compliance"),
                      "joint_errors.joints.j9", "no joint named 'j9' in the chain"),
    "unknown entry key": (_break("j2: {compliance:", "j2: {stiffness:"),
                          "joint_errors.joints.j2.stiffness", "unknown key"),
    "load on an unknown joint": (_break("joint: j2,", "joint: j7,"),
                                 "joint_errors.loads[0].joint", "name of a joint of the chain"),
    "load joint as an index": (_break("joint: j2,", "joint: 1,"),
                               "joint_errors.loads[0].joint", "got 1"),
    "negative mass": (_break("mass: 2.5", "mass: -2.5"), "joint_errors.loads[0].mass",
                      "mass must be positive"),
    "missing load key": (_break("mass: 1.0, ", ""), "joint_errors.loads[1].mass",
                         "missing required key"),
    "short point": (_break("point: [0.1, 0, 0.4]", "point: [0.1, 0]"),
                    "joint_errors.loads[0].point", "list of 3 numbers"),
    "loads not a list": (_break(EXAMPLE[EXAMPLE.index("  loads:"):EXAMPLE.index("  joints:")],
                                "  loads: {name: arm}\n"),
                         "joint_errors.loads", "expected a list of loads"),
    "three harmonics": (_break("[5.0e-4, 0.0]", "[5.0e-4, 0.0, 1.0]"),
                        "joint_errors.joints.j3.harmonics", "2 numbers [a1, b1] or 4"),
    "NaN harmonic": (_break("[5.0e-4, 0.0]", "[5.0e-4, .nan]"),
                     "joint_errors.joints.j3.harmonics[1]", "must be finite"),
    "number in quotes": (_break("compliance: 2.0e-6", "compliance: '2.0e-6'"),
                         "joint_errors.joints.j2.compliance", "remove the quotes"),
    "bad load source": (_break("joint_errors:\n", "joint_errors:\n  load_source: cad\n"),
                        "joint_errors.load_source", "one of none, urdf, user, unit"),
    "short gravity": (_break("joint_errors:\n", "joint_errors:\n  gravity: [0, -9.8]\n"),
                      "joint_errors.gravity", "list of 3 numbers"),
    "section not a mapping": (EXAMPLE.split("joint_errors:")[0] + "joint_errors: [1]\n",
                              "joint_errors", "expected a mapping"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_section_gives_model_error_naming_file_and_field(tmp_path, case):
    text, field, problem = BAD[case]
    p = _write(tmp_path, text)
    with pytest.raises(ModelError) as e:
        load_model(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: {field}"), msg
    assert problem in msg, msg
    assert "\n" not in msg


# -- URDF inertials ---------------------------------------------------------------------
def _link(name, mass=None, xyz="0 0 0", rpy="0 0 0"):
    if mass is None:
        return f'<link name="{name}"/>'
    return (f'<link name="{name}"><visual><origin xyz="9 9 9"/></visual><inertial>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass}"/>'
            '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>')


def _joint(name, jtype, parent, child, xyz="0 0 0", rpy="0 0 0", axis="0 0 1"):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')


#: world -> base -> l1 -> l2 -> tool -> hand -> finger (prismatic, off the chain), with
#: a sensor fixed to l1, a link on another branch off the base, links without mass
TREE = "".join([
    '<robot name="tree">',
    _link("world", 9.0), _link("base", 5.0), _link("l1", 2.0, "0.1 0 0", "0.1 0.2 0.3"),
    _link("l1_sensor", 0.5, "0 0 0.01"), _link("l2", 1.5, "0.2 0 0"), _link("tool", 0.0),
    _link("hand", 0.8, "0 0 0.03"), _link("finger", 0.1, "0 0.01 0"),
    _link("side", 3.0), _link("cable"),
    '<link name="bracket"><inertial><origin xyz="1 1 1"/></inertial></link>',
    _joint("world_joint", "fixed", "world", "base", xyz="0 0 0.1"),
    _joint("j1", "revolute", "base", "l1", xyz="0 0 0.2"),
    _joint("sensor_joint", "fixed", "l1", "l1_sensor", xyz="0 0 0.05"),
    _joint("j2", "revolute", "l1", "l2", xyz="0.3 0 0", rpy=f"0 0 {np.pi / 2!r}",
           axis="0 1 0"),
    _joint("tool_joint", "fixed", "l2", "tool", xyz="0.25 0 0"),
    _joint("hand_joint", "fixed", "tool", "hand", xyz="0 0 0.02"),
    _joint("finger_joint", "prismatic", "hand", "finger", xyz="0 0 0.05", axis="0 1 0"),
    _joint("side_joint", "revolute", "base", "side", axis="1 0 0"),
    _joint("cable_joint", "fixed", "l2", "cable"),
    _joint("bracket_joint", "fixed", "l2", "bracket"),
    "</robot>",
])

TREE_LOADS = {  # name: (mass, joint, centre of mass in the base frame at q = 0)
    "l1": (2.0, 0, [0.1, 0.0, 0.2]),
    "l1_sensor": (0.5, 0, [0.0, 0.0, 0.26]),
    "l2": (1.5, 1, [0.3, 0.2, 0.2]),  # l2's x axis is the base's y (rpy yaw pi/2)
    "hand": (0.8, 1, [0.3, 0.25, 0.25]),  # after the tip, fixed
    "finger": (0.1, 1, [0.29, 0.25, 0.27]),  # behind a joint off the chain: at its zero
}


@pytest.mark.parametrize("base", ["base", "world"])
def test_urdf_inertials_become_loads_on_the_last_joint_moving_them(base):
    m = load_urdf(TREE, base, "tool")
    je = m.joint_errors
    assert je.load_source == "urdf" and je.is_zero
    np.testing.assert_array_equal(je.gravity, [0.0, 0.0, -STANDARD_GRAVITY])
    # world, base and side are not moved by j1/j2; tool, cable, bracket have no mass
    assert [ld.name for ld in je.loads] == list(TREE_LOADS)
    shift = np.array([0.0, 0.0, 0.1 if base == "world" else 0.0])
    for ld in je.loads:
        mass, joint, point = TREE_LOADS[ld.name]
        assert (ld.mass_kg, ld.joint) == (mass, joint)
        np.testing.assert_allclose(ld.point, np.array(point) + shift, rtol=0, atol=1e-15)
    assert poecal.forward_kinematics(m, [0.3, -0.2]) == pytest.approx(
        poecal.forward_kinematics(m.replace(joint_errors=None), [0.3, -0.2]), abs=0)


def test_urdf_without_masses_has_no_joint_errors():
    plain = model_to_urdf_string(poecal.robots.load("ur5"))
    assert load_urdf(plain, "base_link", "tool0").joint_errors is None
    # masses only on links the chain does not move (world, base, the side branch)
    light = re.sub(r'<mass value="(?!(9|5|3)\.0")[^"]*"/>', '<mass value="0"/>', TREE)
    assert light.count('<mass value="0"/>') == 6
    assert load_urdf(light, "base", "tool").joint_errors is None
    # links behind a joint off the chain ride on the chain's last joint before them
    m = load_urdf(TREE, "base", "l1")
    assert {ld.name: ld.joint for ld in m.joint_errors.loads} == dict.fromkeys(TREE_LOADS, 0)


def test_urdf_bad_mass_named_only_on_the_links_the_chain_moves():
    with pytest.raises(ModelError, match=r"<urdf string>: link 'l2' inertial mass value: "
                                         r"mass must not be negative"):
        load_urdf(TREE.replace('<mass value="1.5"/>', '<mass value="-1.5"/>'), "base", "tool")
    with pytest.raises(ModelError, match=r"link 'hand' inertial origin xyz: expected 3"):
        load_urdf(TREE.replace('xyz="0 0 0.03"', 'xyz="0 0.03"'), "base", "tool")
    # the side branch is not part of the model: its inertial is not read
    m = load_urdf(TREE.replace('<mass value="3.0"/>', '<mass value="heavy"/>'), "base", "tool")
    assert len(m.joint_errors.loads) == len(TREE_LOADS)


def test_urdf_model_file_round_trip_keeps_the_loads(tmp_path, erd_robots):
    m = load_urdf(erd_robots / "panda_description/urdf/panda.urdf", "panda_link0",
                  "panda_hand_tcp")
    assert [ld.name for ld in m.joint_errors.loads][-3:] == ["panda_hand", "panda_leftfinger",
                                                           "panda_rightfinger"]
    back = load_model(dump_model(m, tmp_path / "panda.yaml"))
    _assert_same_errors(m.joint_errors, back.joint_errors)
    assert back.urdf.base_link == "panda_link0"


# -- formats that cannot carry joint errors ---------------------------------------------
def _compliant(model):
    c = np.zeros(model.n_joints)
    c[1] = 2e-5
    H = np.zeros((model.n_joints, 4))
    H[0, 1] = 1e-4
    H[3, 2] = -1e-4
    je = (model.joint_errors or JointErrors.zeros(model.n_joints)).replace(compliance=c,
                                                                          harmonics=H)
    return model.replace(joint_errors=je)


def _message(model, fmt):
    n = model.joint_names
    return (f"{model.name}: {fmt} cannot carry joint compliance or transmission errors; the "
            f"model's compliance of {n[1]} and transmission-error harmonics of {n[0]}, {n[3]} "
            "are dropped, and the file describes the geometric model only")


def _geometric_fk_equal(a, b):
    q = np.random.default_rng(1).uniform(-1, 1, (6, a.n_joints))
    np.testing.assert_allclose(poecal.forward_kinematics(a, q),
                               poecal.forward_kinematics(b.replace(joint_errors=None), q),
                               rtol=0, atol=1e-12)


def test_plain_urdf_warns_and_drops_the_joint_errors(tmp_path):
    m = _compliant(poecal.robots.load("ur5"))
    with pytest.warns(ExportWarning) as rec:
        path = dump_urdf(m, tmp_path / "ur5.urdf")
    assert [str(w.message) for w in rec] == [_message(m, "a URDF")]
    _geometric_fk_equal(load_urdf(path, "base_link", "tool0"), m)


def test_dropin_urdf_warns_and_keeps_the_inertials(tmp_path, erd_robots):
    m = _compliant(load_urdf(erd_robots / "ur_description/urdf/ur5_robot.urdf", "base_link",
                             "tool0"))
    with pytest.warns(ExportWarning) as rec:
        path = dump_urdf(m, tmp_path / "ur5.urdf")
    assert [str(w.message) for w in rec] == [_message(m, "a URDF")]
    back = load_urdf(path, "base_link", "tool0")
    _geometric_fk_equal(back, m)
    _assert_same_errors(back.joint_errors, JointErrors.zeros(6, loads=m.joint_errors.loads,
                                                             load_source="urdf"))


@pytest.mark.parametrize("convention", ["modified", "standard", "hayati"])
def test_dh_table_warns_and_reproduces_the_geometry(convention):
    m = _compliant(poecal.robots.load("puma560"))
    with pytest.warns(ExportWarning) as rec:
        table = model_to_dh(m, convention=convention)
    assert [str(w.message) for w in rec] == [_message(m, "a DH table")]
    _geometric_fk_equal(table.to_model(), m)


def test_geometric_models_with_loads_write_without_warning(tmp_path, erd_robots):
    m = load_urdf(erd_robots / "ur_description/urdf/ur5_robot.urdf", "base_link", "tool0")
    assert m.joint_errors.loads and m.is_geometric
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dump_urdf(m, tmp_path / "dropin.urdf")
        model_to_urdf_string(m)
        model_to_dh(m)
