"""The calibrated URDF is the original URDF with only the chain's joint origins changed.

Checked on real URDFs (example-robot-data) against pinocchio: the written file loads
in pinocchio with the calibrated FK at every link of the chain, every other element
and attribute is as it was, and links off the chain keep their placement.
"""

from __future__ import annotations

import importlib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import poecal
from poecal.calibration.simulate import Perturbation, perturb_model
from poecal.io.urdf_writer import calibrated_urdf, dropin_problem

pin = importlib.import_module("pinocchio")

CHAINS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp"),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_link_base",
               "j2s6s200_end_effector"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "world", "link_eef"),
}
ERRORS = Perturbation(position_m=2e-3, angle_rad=0.01, offset_rad=0.01, marker_m=1e-3)


def _pin_q(pm, model, q):
    out = pin.neutral(pm)
    for j, v in zip(model.joints, q):
        jm = pm.joints[pm.getJointId(j.name)]
        out[jm.idx_q:jm.idx_q + jm.nq] = [np.cos(v), np.sin(v)] if jm.nq == 2 else [v]
    return out


def _link_poses(pm, model, q, links):
    """``{link: base_link^-1 link}`` from pinocchio at poecal readings ``q``."""
    d = pm.createData()
    pin.framesForwardKinematics(pm, d, _pin_q(pm, model, q))
    base = np.linalg.inv(d.oMf[pm.getFrameId(model.urdf.base_link)].homogeneous)
    return {lk: base @ d.oMf[pm.getFrameId(lk)].homogeneous for lk in links}


def _chain_links(path: Path, base: str, tip: str) -> list[str]:
    root = ET.parse(path).getroot()
    parent = {j.find("child").get("link"): j.find("parent").get("link")
              for j in root.findall("joint")}
    out = [tip]
    while out[-1] != base:
        out.append(parent[out[-1]])
    return out[::-1]


def _diff(a: ET.Element, b: ET.Element, path: tuple, out: list[tuple]) -> None:
    """Every difference between two element trees: ``(path of (tag, name), what)``."""
    if a.tag != b.tag:
        out.append((path, f"tag {a.tag} != {b.tag}"))
        return
    for k in set(a.attrib) | set(b.attrib):
        if a.get(k) != b.get(k):
            out.append((path, f"@{k}"))
    if (a.text or "").strip() != (b.text or "").strip():
        out.append((path, "text"))
    if len(a) != len(b):
        out.append((path, f"{len(a)} != {len(b)} children"))
        return
    for x, y in zip(a, b):
        _diff(x, y, path + ((x.tag, x.get("name")),), out)


@pytest.fixture(scope="module", params=sorted(CHAINS))
def written(request, erd_robots, tmp_path_factory):
    rel, base, tip = CHAINS[request.param]
    src = erd_robots / rel
    nominal = poecal.load_urdf(src, base, tip)
    cal = perturb_model(nominal, np.random.default_rng(4), ERRORS)
    out = tmp_path_factory.mktemp(request.param) / "calibrated.urdf"
    poecal.dump_urdf(cal, out, note="test")
    return request.param, src, out, nominal, cal


def test_only_the_chain_origins_change(written):
    name, src, out, nominal, cal = written
    diffs: list[tuple] = []
    written_root = ET.parse(out).getroot()
    # one element is added, first in <robot>: the chain the file remembers
    chain = written_root[0]
    assert chain.tag == "poecal_chain" and len(written_root.findall("poecal_chain")) == 1
    assert chain.attrib == {"base_link": cal.urdf.base_link, "tip_link": cal.urdf.tip_link}
    assert [m.get("link") for m in chain] == list(cal.urdf.marker_links)
    written_root.remove(chain)
    _diff(ET.parse(src).getroot(), written_root, (), diffs)
    tip_joint = [j for j in ET.parse(src).getroot().findall("joint")
                 if j.find("child").get("link") == cal.urdf.tip_link][0].get("name")
    allowed = set(cal.joint_names) | {tip_joint}
    assert diffs  # the calibration moved something
    for path, what in diffs:  # each one: <robot><joint NAME><origin> xyz or rpy
        assert [t for t, _ in path] == ["joint", "origin"] and what in ("@xyz", "@rpy"), \
            (path, what)
        assert path[0][1] in allowed, (path, what)
    text, original = out.read_text(), src.read_text()
    assert text.count("<!--") == original.count("<!--") + 1  # comments kept, one added
    assert "poecal" in text.split("<robot")[0] and "test" in text.split("<robot")[0]


def test_pinocchio_fk_equals_the_calibrated_model_at_every_chain_link(written, erd_robots):
    name, src, out, nominal, cal = written
    pm = pin.buildModelFromUrdf(str(out))
    links = _chain_links(src, cal.urdf.base_link, cal.urdf.tip_link)
    moving = [lk for lk in links if any(lk == c for c in _children(src, cal.joint_names))]
    rng = np.random.default_rng(0)
    qs = poecal.random_configurations(cal, 20, rng)
    home = _link_poses(pm, cal, np.zeros(cal.n_joints) - cal.offsets, links)  # q + o = 0
    for q in qs:
        got = _link_poses(pm, cal, q, links)
        P = poecal.kinematics.link_poses(cal, q)
        for i, lk in enumerate(moving):  # link i moves with exp(S_1 x_1) ... exp(S_i x_i)
            np.testing.assert_allclose(got[lk], P[i] @ home[lk], atol=1e-9, err_msg=lk)
        np.testing.assert_allclose(got[links[-1]], poecal.forward_kinematics(cal, q),
                                   atol=1e-9)


def _children(src: Path, joints) -> list[str]:
    root = ET.parse(src).getroot()
    by = {j.get("name"): j.find("child").get("link") for j in root.findall("joint")}
    return [by[j] for j in joints]


def test_links_off_the_chain_keep_their_placement(written):
    name, src, out, nominal, cal = written
    root = ET.parse(src).getroot()
    parent = {j.find("child").get("link"): j.find("parent").get("link")
              for j in root.findall("joint")}
    chain = set(_chain_links(src, cal.urdf.base_link, cal.urdf.tip_link))
    off = [lk for lk in parent if lk not in chain]
    assert bool(off) == (name != "xarm7"), off  # grippers, fingers, extra base frames
    q = np.zeros(cal.n_joints)

    def relative(path):
        pm = pin.buildModelFromUrdf(str(path))
        P = _link_poses(pm, cal, q, off + [parent[lk] for lk in off])
        return {lk: np.linalg.inv(P[parent[lk]]) @ P[lk] for lk in off}

    a, b = relative(src), relative(out)
    for lk in off:
        np.testing.assert_allclose(b[lk], a[lk], atol=1e-12, err_msg=lk)


def test_markers_and_a_model_file_in_between(tmp_path):
    """URDF with marker links -> calibrated -> YAML (remembers the URDF) -> drop-in URDF."""
    poecal.dump_urdf(poecal.robots.load("ur10"), tmp_path / "ur10.urdf")
    links = ("smr1", "smr2", "smr3")
    nominal = poecal.load_urdf(tmp_path / "ur10.urdf", "base_link", "tool0", marker_links=links)
    cal = perturb_model(nominal, np.random.default_rng(7), ERRORS)
    (tmp_path / "sub").mkdir()
    poecal.dump_model(cal, tmp_path / "sub" / "cal.yaml")
    text = (tmp_path / "sub" / "cal.yaml").read_text()
    assert "file: ../ur10.urdf" in text and "sha256:" in text
    back = poecal.load_any_model(tmp_path / "sub" / "cal.yaml")
    assert back.urdf.marker_links == links and back.urdf.text is None
    poecal.dump_any_model(back, tmp_path / "cal.urdf")
    again = poecal.load_urdf(tmp_path / "cal.urdf", "base_link", "tool0", marker_links=links)
    q = poecal.random_configurations(cal, 10, np.random.default_rng(8))
    np.testing.assert_allclose(poecal.marker_positions(again, q), poecal.marker_positions(cal, q),
                               atol=1e-9)
    # the source must still be the file that was read
    (tmp_path / "ur10.urdf").write_text((tmp_path / "ur10.urdf").read_text() + "\n")
    with pytest.raises(poecal.OutputError, match="has changed"):
        poecal.dump_any_model(back, tmp_path / "again.urdf")


def test_a_tip_on_a_moving_joint_is_refused_with_the_fix(erd_robots, tmp_path):
    src = erd_robots / "z1_description/urdf/z1.urdf"
    nominal = poecal.load_urdf(src, "link00", "link06")
    assert "link06" in dropin_problem(nominal) and "--tip-link" in dropin_problem(nominal)
    cal = perturb_model(nominal, np.random.default_rng(1), ERRORS)
    with pytest.raises(poecal.OutputError, match="no fixed joint"):
        calibrated_urdf(cal, src.read_bytes())
    # a tip below a fixed joint (UR5 tool0) is accepted
    ur5 = poecal.load_urdf(erd_robots / CHAINS["ur5"][0], "base_link", "tool0")
    assert dropin_problem(ur5) is None


def test_model_without_urdf_source_says_its_limits_are_placeholders():
    text = poecal.io.model_to_urdf_string(poecal.robots.load("ur5"))
    assert 'effort="0"' in text and "placeholders" in text
