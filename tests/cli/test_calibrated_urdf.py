"""From the command line: a calibrated URDF keeps the input's names, and the YAML remembers it."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

import poecal

LINKS = ("--base-link", "base_link", "--tip-link", "tool0", "--marker-links", "smr1,smr2,smr3")


def test_calibrate_convert_and_use_the_calibrated_urdf(cli, tmp_path):
    assert cli("convert", "builtin:ur10", tmp_path / "ur10.urdf", "-q").code == 0
    assert cli("simulate", "builtin:ur10", "-o", tmp_path / "d.csv", "--poses", "40", "--seed",
               "2", "-q").code == 0
    r = cli("calibrate", tmp_path / "ur10.urdf", tmp_path / "d.csv", "-o", tmp_path / "cal.urdf",
            *LINKS)
    assert r.code == 0, r.err
    a, b = ET.parse(tmp_path / "ur10.urdf").getroot(), ET.parse(tmp_path / "cal.urdf").getroot()
    assert [e.get("name") for e in a.iter("link")] == [e.get("name") for e in b.iter("link")]
    assert [e.get("name") for e in a.iter("joint")] == [e.get("name") for e in b.iter("joint")]
    assert "calibrated on" in (tmp_path / "cal.urdf").read_text().split("<robot")[0]
    # our own output is an input like any other (the names are the input's)
    (tmp_path / "j.csv").write_text("q1,q2,q3,q4,q5,q6\n0.1,0.2,0.3,0.4,0.5,0.6\n")
    r = cli("fk", tmp_path / "cal.urdf", tmp_path / "j.csv", "--kind", "position", *LINKS)
    assert r.code == 0 and r.out.count("smr") == 3, r.err
    # a YAML of the calibration remembers its URDF and converts to the same drop-in file
    assert cli("calibrate", tmp_path / "ur10.urdf", tmp_path / "d.csv", "-o",
               tmp_path / "cal.yaml", *LINKS, "-q").code == 0
    assert "urdf:" in (tmp_path / "cal.yaml").read_text()
    assert cli("convert", tmp_path / "cal.yaml", tmp_path / "again.urdf", "-q").code == 0
    m1 = poecal.load_urdf(tmp_path / "cal.urdf", "base_link", "tool0")
    m2 = poecal.load_urdf(tmp_path / "again.urdf", "base_link", "tool0")
    q = poecal.random_configurations(m1, 10, np.random.default_rng(0))
    np.testing.assert_allclose(poecal.forward_kinematics(m1, q), poecal.forward_kinematics(m2, q),
                               atol=1e-12)


def test_a_urdf_output_that_cannot_carry_the_tool_is_refused_before_the_fit(cli, tmp_path):
    poecal.dump_urdf(poecal.robots.load("ur5"), tmp_path / "r.urdf")
    assert cli("simulate", "builtin:ur5", "-o", tmp_path / "d.csv", "--poses", "30",
               "--kind", "pose", "-q").code == 0
    r = cli("calibrate", tmp_path / "r.urdf", tmp_path / "d.csv", "-o", tmp_path / "c.urdf",
            "--base-link", "base_link", "--tip-link", "wrist_3_link")
    assert r.code == 2 and "no fixed joint" in r.err and "--tip-link" in r.err, r.err
    assert not (tmp_path / "c.urdf").exists()
