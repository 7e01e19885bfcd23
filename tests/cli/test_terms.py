"""``poecal calibrate --select`` / ``--terms``: the table, the chosen model file and its use.

A simulated PUMA 560 whose joints bend under a wrist load is measured with
``poecal simulate`` (the true model file carries the compliance); ``--select``
must keep compliance, write it to the model file, and every command that reads
the model (``fk``, ``validate``) must use it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import poecal
from poecal.calibration.identification.nongeometric import with_unit_load


@pytest.fixture(scope="module")
def bent(tmp_path_factory):
    d = tmp_path_factory.mktemp("bent")
    nominal = poecal.robots.load("puma560")
    true = with_unit_load(nominal)
    c = np.zeros(6)
    c[1], c[2] = 4e-5, 6e-5
    true = true.replace(joint_errors=true.joint_errors.replace(compliance=c))
    poecal.io.dump_model(true, d / "truth.yaml")
    return d


def test_select_keeps_compliance_and_the_model_file_carries_it(bent, cli, tmp_path):
    d = bent
    r = cli("simulate", d / "truth.yaml", "-o", tmp_path / "data.csv", "--poses", "250",
            "--kind", "pose", "--perturb-mm", "1", "--perturb-deg", "0.05", "--seed", "3",
            "--truth", tmp_path / "true.yaml", "-q")
    assert r.code == 0, r.err
    r = cli("simulate", tmp_path / "true.yaml", "-o", tmp_path / "hold.csv", "--poses", "200",
            "--kind", "pose", "--perturb-mm", "0", "--perturb-deg", "0", "--seed", "4", "-q")
    assert r.code == 0, r.err
    r = cli("calibrate", "builtin:puma560", tmp_path / "data.csv", "-o", tmp_path / "cal.yaml",
            "--select", "--json", tmp_path / "s.json", "--report", tmp_path / "r.html",
            "--holdout", tmp_path / "hold.csv")
    assert r.code == 0, r.err
    lines = r.out.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("terms "))
    rows = {ln.split()[0]: ln for ln in lines[head + 1 : head + 7]}
    assert set(rows) == {"geometric", "compliance", "harmonics1", "harmonics2",
                         "compliance+harmonics1", "compliance+harmonics2"}
    assert rows["compliance"].rstrip().endswith("yes")
    assert "-> compliance" in r.out
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["selection"]["chosen"] == ["compliance"]
    assert s["options"]["terms"] == ["compliance"]
    geo = next(c for c in s["selection"]["candidates"] if c["name"] == "geometric")
    comp = next(c for c in s["selection"]["candidates"] if c["name"] == "compliance")
    assert geo["cv_position_rms"] > 2 * comp["cv_position_rms"]
    labels = [row["parameter"] for row in s["parameter_table"]]
    assert "joint j2: compliance (rad per (N m of the unit load))" in labels
    html = (tmp_path / "r.html").read_text()
    assert "Term selection" in html and 'data-key="selection.candidates.1.cv_position_rms"' in html

    cal = poecal.load_model(tmp_path / "cal.yaml")
    true = poecal.load_model(tmp_path / "true.yaml")
    assert cal.joint_errors.compliance[1] == pytest.approx(true.joint_errors.compliance[1],
                                                           rel=0.1)
    # validate reads the compliance: the full model beats its own geometric part
    hold = poecal.load_measurements(tmp_path / "hold.csv", cal)
    full = poecal.validate(cal, hold).position_rms
    assert full < 0.6 * poecal.validate(cal.replace(joint_errors=None), hold).position_rms
    r = cli("validate", tmp_path / "cal.yaml", tmp_path / "hold.csv")
    assert r.code == 0, r.err
    assert f"{full * 1e3:.3g} mm" in r.out

    # a URDF cannot carry it: the export says what the geometric part alone keeps
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "cal.urdf")
    assert r.code == 0, r.err
    assert "cannot carry joint compliance" in r.err and "mm RMS" in r.err


def test_terms_payload_gravity_and_joint_sigma(bent, cli, tmp_path):
    r = cli("simulate", bent / "truth.yaml", "-o", tmp_path / "data.csv", "--poses", "120",
            "--kind", "pose", "--seed", "5", "-q")
    assert r.code == 0, r.err
    r = cli("calibrate", "builtin:puma560", tmp_path / "data.csv", "-o", tmp_path / "cal.yaml",
            "--terms", "compliance,harmonics1", "--payload", "2@0,0,0.1",
            "--gravity", "0,0,-9.81", "--sigma-joint-urad", "20", "--json", tmp_path / "s.json")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["options"]["terms"] == ["compliance", "harmonics1"]
    assert s["options"]["sigma_joint"] == pytest.approx([20e-6] * 6)
    cal = poecal.load_model(tmp_path / "cal.yaml")
    (ld,) = cal.joint_errors.loads
    assert ld.mass_kg == 2.0 and cal.joint_errors.load_source == "user"
    np.testing.assert_allclose(cal.joint_errors.gravity, [0, 0, -9.81])
    assert np.any(cal.joint_errors.harmonics[:, :2] != 0)
    assert not np.any(cal.joint_errors.harmonics[:, 2:] != 0)


@pytest.mark.parametrize("argv, expect", [
    (("--terms", "stiffness"), "unknown term 'stiffness'"),
    (("--payload", "2"), "--payload: expected KG@X,Y,Z"),
    (("--payload=-1@0,0,0",), "--payload: must be a positive number"),
    (("--payload", "1@0,0"), "--payload: expected 3 comma-separated numbers"),
    (("--payload", "1_0@0,0,0"), "--payload: '1_0' is not a number"),
    (("--gravity", "0,0,nan"), "--gravity: 'nan' is not a finite number"),
    (("--sigma-joint-urad=-3",), "--sigma-joint-urad: must be a non-negative number"),
    (("--sigma-joint-urad", "1,2"), "joint sigmas: expected 1 or 6 values, got 2"),
    (("--select", "--folds", "1"), "--folds: must be at least 2"),
    (("--terms", "compliance", "--payload", "1@1e308,0,0"), "--payload: point"),
    (("--payload", "1e9@0,0,0"), "--payload: mass must be positive and at most 1e6 kg"),
    (("--gravity", "0,0,-1e9"), "--gravity: gravity [0.0, 0.0, -1000000000.0] is stronger"),
])
def test_bad_term_options_fail_cleanly(bent, cli, tmp_path, argv, expect):
    r = cli("simulate", "builtin:puma560", "-o", tmp_path / "data.csv", "--poses", "40",
            "--kind", "pose", "-q")
    assert r.code == 0
    r = cli("calibrate", "builtin:puma560", tmp_path / "data.csv", "-o", tmp_path / "out.yaml",
            *argv)
    assert r.code == 2, r.err
    errors = [ln for ln in r.err.splitlines() if ln.startswith("poecal: error:")]
    assert len(errors) == 1 and expect in errors[0], r.err
    assert "Traceback" not in r.err
    assert not (tmp_path / "out.yaml").exists()
