"""URDF import against pinocchio, export round trips, and the error cases."""

from __future__ import annotations

import importlib
import importlib.metadata

import numpy as np
import pytest

import poecal
from poecal.errors import ModelError
from poecal.io import dump_urdf, load_urdf, model_to_urdf_string, urdf_links

pin = importlib.import_module("pinocchio")  # a declared test dependency: fail if missing


def _pin_q(pm, model, q):
    """pinocchio configuration for poecal readings q (continuous joints use cos, sin)."""
    out = pin.neutral(pm)
    for j, v in zip(model.joints, q):
        jm = pm.joints[pm.getJointId(j.name)]
        if jm.nq == 2:
            out[jm.idx_q:jm.idx_q + 2] = [np.cos(v), np.sin(v)]
        else:
            out[jm.idx_q] = v
    return out


def _random_q(model, rng, n):
    lo = np.array([(j.limits or (-np.pi, np.pi))[0] for j in model.joints])
    hi = np.array([(j.limits or (-np.pi, np.pi))[1] for j in model.joints])
    return rng.uniform(lo, hi, (n, model.n_joints))


def _pin_error(pm, model, base, tip, qs):
    d = pm.createData()
    fb, ft = pm.getFrameId(base), pm.getFrameId(tip)
    assert fb < pm.nframes and ft < pm.nframes
    T = poecal.forward_kinematics(model, qs)
    err = 0.0
    for q, Tq in zip(qs, T):
        pin.framesForwardKinematics(pm, d, _pin_q(pm, model, q))
        T_pin = np.linalg.inv(d.oMf[fb].homogeneous) @ d.oMf[ft].homogeneous
        err = max(err, float(np.abs(T_pin - Tq).max()))
    return err


CHAINS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0", 6),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp", 7),
    "kinova (continuous joints)": ("kinova_description/robots/kinova.urdf",
                                   "j2s6s200_link_base", "j2s6s200_end_effector", 6),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "world", "link_eef", 7),
    "z1": ("z1_description/urdf/z1.urdf", "link00", "link06", 6),
}


@pytest.mark.parametrize("name", sorted(CHAINS))
def test_matches_pinocchio(erd_robots, name):
    rel, base, tip, n = CHAINS[name]
    path = erd_robots / rel
    model = load_urdf(path, base, tip)
    assert model.n_joints == n
    pm = pin.buildModelFromUrdf(str(path))
    for j in model.joints:  # names and limits come from the URDF
        jid = pm.getJointId(j.name)
        assert jid < pm.njoints
        if j.limits is not None:
            iq = pm.joints[jid].idx_q
            assert j.limits == pytest.approx((pm.lowerPositionLimit[iq],
                                              pm.upperPositionLimit[iq]), abs=1e-12)
    err = _pin_error(pm, model, base, tip, _random_q(model, np.random.default_rng(0), 50))
    print(f"{name}: max |T_poecal - T_pinocchio| = {err:.2e}")
    assert err < 1e-10


def test_kinova_continuous_joints_have_no_limits(erd_robots):
    m = load_urdf(erd_robots / CHAINS["kinova (continuous joints)"][0],
                  "j2s6s200_link_base", "j2s6s200_end_effector")
    assert [j.limits is None for j in m.joints] == [True, False, False, True, False, True]


@pytest.mark.parametrize("name", ["ur5", "panda", "xarm7"])
def test_urdf_poe_urdf_poe_round_trip(erd_robots, name):
    rel, base, tip, _ = CHAINS[name]
    m1 = load_urdf(erd_robots / rel, base, tip)
    text = model_to_urdf_string(m1)
    m2 = load_urdf(text, "base_link", "tool0")
    assert m2.joint_names == m1.joint_names
    assert [j.limits for j in m2.joints] == [j.limits for j in m1.joints]
    qs = _random_q(m1, np.random.default_rng(1), 100)
    assert np.abs(poecal.forward_kinematics(m2, qs) - poecal.forward_kinematics(m1, qs)).max() \
        < 1e-12
    # the exported text loads in pinocchio with the same FK
    err = _pin_error(pin.buildModelFromXML(text), m1, "base_link", "tool0", qs[:50])
    assert err < 1e-12


@pytest.mark.parametrize("name", ["puma560", "scara", "irb120", "ur10", "elbow3r"])
def test_export_builtins_with_offsets_loads_in_pinocchio(tmp_path, name):
    m = poecal.robots.load(name)
    m = m.with_offsets(np.linspace(0.01, 0.05, m.n_joints))  # offsets must be folded in
    path = dump_urdf(m, tmp_path / f"{name}.urdf")
    qs = _random_q(m, np.random.default_rng(2), 50)
    err = _pin_error(pin.buildModelFromUrdf(str(path)), m, "base_link", "tool0", qs)
    assert err < 1e-12
    back = load_urdf(path, "base_link", "tool0")
    assert np.abs(poecal.forward_kinematics(back, qs) - poecal.forward_kinematics(m, qs)).max() \
        < 1e-12


def test_export_markers_and_base():
    m = poecal.robots.load("puma560")
    base = np.eye(4)
    base[:3, 3] = [1.0, 2.0, 0.5]
    m = m.replace(base=base)
    text = model_to_urdf_string(m)
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.5, -0.6])
    for k, name in enumerate(m.marker_names):
        mk = load_urdf(text, "base_link", name)
        np.testing.assert_allclose(poecal.forward_kinematics(mk, q)[:3, 3],
                                   poecal.marker_positions(m, q)[k], rtol=0, atol=1e-14)
    w = load_urdf(text, "world", "tool0")
    np.testing.assert_allclose(poecal.forward_kinematics(w, q),
                               poecal.forward_kinematics(m, q, frame="world"), rtol=0, atol=1e-14)


def test_helical_export_refused():
    m = poecal.RobotModel((poecal.Joint.helical("h", [0, 0, 1], pitch=0.01),), np.eye(4))
    with pytest.raises(ModelError, match="joint 'h'.*helical"):
        model_to_urdf_string(m)


def test_dump_urdf_refuses_its_input(tmp_path, erd_robots):
    src = tmp_path / "in.urdf"
    src.write_text((erd_robots / CHAINS["ur5"][0]).read_text())
    m = load_urdf(src, "base_link", "tool0")
    with pytest.raises(poecal.OutputError):
        dump_urdf(m, src, inputs=[src])


# -- small hand-written URDFs ------------------------------------------------------------
def _urdf(*joints: str, links=("a", "b", "c")) -> str:
    ls = "".join(f'<link name="{n}"/>' for n in links)
    return f'<robot name="t">{ls}{"".join(joints)}</robot>'


def _joint(name, parent, child, jtype="revolute", extra=""):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/>{extra}</joint>')


def test_axis_is_normalized_and_origin_applied():
    text = _urdf(_joint("j1", "a", "b", extra='<origin xyz="0 0 1" rpy="0 0 1.5707963267948966"/>'
                        '<axis xyz="2 0 0"/><limit lower="-1" upper="1"/>'),
                 _joint("j2", "b", "c", "prismatic", '<origin xyz="0.5 0 0"/>'
                        '<axis xyz="0 0 0.5"/><limit lower="0" upper="0.3"/>'))
    m = load_urdf(text)  # single chain: base and tip found automatically
    # rpy yaw 90 deg turns the local x axis into base y; the joint sits at (0, 0, 1)
    np.testing.assert_allclose(m.screws[0], [0, 1, 0, -1, 0, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(m.screws[1], [0, 0, 0, 0, 0, 1], rtol=0, atol=1e-15)
    assert m.joints[0].limits == (-1.0, 1.0) and m.joints[1].limits == (0.0, 0.3)
    np.testing.assert_allclose(m.home[:3, 3], [0, 0.5, 1], rtol=0, atol=1e-15)
    assert m.name == "t"
    assert urdf_links(text) == ["a", "b", "c"]


def test_mimic_joint_refused(erd_robots):
    with pytest.raises(ModelError, match="panda_finger_joint2.*mimic"):
        load_urdf(erd_robots / CHAINS["panda"][0], "panda_link0", "panda_rightfinger")


@pytest.mark.parametrize("jtype", ["floating", "planar"])
def test_floating_and_planar_refused(jtype):
    text = _urdf(_joint("free", "a", "b", jtype), _joint("j2", "b", "c"))
    with pytest.raises(ModelError, match=f"joint 'free': {jtype} joints are not supported"):
        load_urdf(text, "a", "c")


def test_no_path_names_both_links_and_lists_links(erd_robots):
    path = erd_robots / CHAINS["panda"][0]
    with pytest.raises(ModelError) as e:
        load_urdf(path, "panda_leftfinger", "panda_rightfinger")
    msg = str(e.value)
    assert str(path) in msg and "'panda_leftfinger'" in msg and "'panda_rightfinger'" in msg
    assert "available links: panda_link0" in msg
    with pytest.raises(ModelError, match="no tip link named 'flange'; available links: a, b, c"):
        load_urdf(_urdf(_joint("j1", "a", "b"), _joint("j2", "b", "c")), "a", "flange")
    with pytest.raises(ModelError, match="no chain of joints from 'c' to 'a'"):
        load_urdf(_urdf(_joint("j1", "a", "b"), _joint("j2", "b", "c")), "c", "a")


def test_tree_without_base_tip_asks_for_them(erd_robots):
    with pytest.raises(ModelError, match="not a single chain.*--tip-link NAME.*--base-link NAME"
                       ) as e:
        load_urdf(erd_robots / CHAINS["panda"][0])
    assert "(base_link=, tip_link=)" not in str(e.value)


def test_bad_xml_and_bad_numbers(tmp_path):
    p = tmp_path / "bad.urdf"
    p.write_text("<robot><link name='a'></robot>")
    with pytest.raises(ModelError, match="bad.urdf: line 1: invalid XML"):
        load_urdf(p)
    text = _urdf(_joint("j1", "a", "b", extra='<origin xyz="0 0 x"/>'), links=("a", "b"))
    with pytest.raises(ModelError, match="joint 'j1' origin xyz: expected 3 numbers"):
        load_urdf(text)
    with pytest.raises(ModelError, match="missing.urdf: file not found"):
        load_urdf(tmp_path / "missing.urdf")


def test_only_one_end_given_picks_the_other_from_the_tree():
    import poecal
    from poecal.io.urdf import load_urdf, model_to_urdf_string

    m = poecal.robots.load("ur10")
    text = model_to_urdf_string(m)  # markers become fixed child links: not a single chain
    full = load_urdf(text, "base_link", "tool0")
    only_tip = load_urdf(text, tip_link="tool0")
    q = np.random.default_rng(1).uniform(-2, 2, size=(10, 6))
    np.testing.assert_allclose(poecal.forward_kinematics(only_tip, q),
                               poecal.forward_kinematics(full, q), atol=1e-12)
    with pytest.raises(poecal.ModelError, match="several leaf links"):
        load_urdf(text, base_link="base_link")
