"""``poecal plan`` end to end, and ``poecal analyze`` on the joints-only plan it writes."""

from __future__ import annotations

import json
import typing

import numpy as np
import pytest

import poecal
from poecal import io as pio
from poecal.calibration.planning import joint_bounds
from poecal.calibration.schema import PlanDict

FAST = ("--pool", "200")


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """One plan of the built-in PUMA 560 (3 markers), its CSV and JSON."""
    from poecal.cli.main import main

    d = tmp_path_factory.mktemp("plan")
    assert main(["plan", "builtin:puma560", "-n", "9", "-o", str(d / "plan.csv"), *FAST,
                 "--json", str(d / "plan.json"), "--seed", "2", "-q"]) == 0
    return d


def test_plan_writes_the_configurations_and_its_figures(cli, planned, tmp_path):
    puma = poecal.robots.load("puma560")
    q = pio.load_joints(planned / "plan.csv", puma)
    header = (planned / "plan.csv").read_text().splitlines()[0]
    assert header == ",".join(puma.joint_names) + ",measure"  # issue 20: the measure column
    s = json.loads((planned / "plan.json").read_text())
    assert set(typing.get_type_hints(PlanDict)) <= set(s)
    assert set(s) - set(typing.get_type_hints(PlanDict)) == {"parameter_set", "inputs",
                                                            "options"}
    assert q.shape == (9, 6) and np.array_equal(q, np.array(s["q"]))
    lo, hi = joint_bounds(puma, 0.05)
    assert np.all((q >= lo) & (q <= hi))
    assert s["kind"] == "position" and s["markers"] == ["smr1", "smr2", "smr3"]
    assert s["rank"] == s["expected_rank"] == s["parameters"] == 33
    assert s["criterion"] == "I" and s["value"] == pytest.approx(s["position_std_rms"] ** 2)
    assert s["position_std_rms"] < s["random_position_std_rms"]
    assert s["random_equivalent"] > 9 and s["candidates"] == 200
    # the same run again prints the figures of the JSON
    r = cli("plan", "builtin:puma560", "-n", "9", "-o", tmp_path / "again.csv", *FAST,
            "--seed", "2")
    assert r.code == 0 and r.err == ""
    assert (tmp_path / "again.csv").read_text() == (planned / "plan.csv").read_text()
    assert (f"{s['position_std_rms'] * 1e6:.3g} µm planned, "
            f"{s['random_position_std_rms'] * 1e6:.3g} µm for 9 random ones") in r.out
    assert f"random configurations for the same predicted accuracy: {s['random_equivalent']}" \
        in r.out


def test_analyze_reads_the_plan_as_configurations_to_measure(cli, planned, tmp_path):
    r = cli("analyze", "builtin:puma560", planned / "plan.csv")
    assert r.code == 0, r.err
    assert "joints only, read as a plan of 9 configurations measuring smr1, smr2, smr3" in r.out
    assert "27 measurements (81 equations)" in r.out
    assert "rank 33 (expected 33 with generic data)" in r.out
    r = cli("analyze", "builtin:puma560", planned / "plan.csv", "--markers", "smr2",
            "--json", "-")
    d = json.loads(r.out)
    assert d["joints_only"] and d["measurements"] == 9 and d["equations"] == 27
    assert d["parameters"] == 27  # 4 per axis and one marker's 3 coordinates
    r = cli("analyze", "builtin:puma560", planned / "plan.csv", "--kind", "pose", "--json", "-")
    d = json.loads(r.out)
    assert d["equations"] == 54 and d["rank"] == d["expected_rank"] == 30


def test_analyze_keeps_measurement_files_as_they_are(cli, tmp_path):
    data = tmp_path / "data.csv"
    assert cli("simulate", "builtin:puma560", "-o", data, "--poses", "8", "-q").code == 0
    r = cli("analyze", "builtin:puma560", data, "--json", "-")
    assert r.code == 0 and not json.loads(r.out)["joints_only"]
    r = cli("analyze", "builtin:puma560", data, "--markers", "smr1")
    assert r.code == 2 and len(r.err_lines) == 1 and "--kind and --markers go with" in r.err
    bad = tmp_path / "bad.csv"
    bad.write_text("j1,j2,j3,j4,j5,j6,x\n" + "0," * 6 + "1\n")
    r = cli("analyze", "builtin:puma560", bad)
    assert r.code == 2 and "missing position column(s) y, z" in r.err


def test_degrees_pose_data_and_a_candidate_file(cli, planned, tmp_path):
    puma = poecal.robots.load("puma560")
    out = tmp_path / "p.csv"
    r = cli("plan", "builtin:puma560", "-n", "6", "-o", out, "--candidates",
            planned / "plan.csv", "--kind", "pose", "--degrees", "--criterion", "D",
            "--json", tmp_path / "p.json")
    assert r.code == 0, r.err
    assert out.read_text().splitlines()[0] == ",".join(f"{n}_deg" for n in puma.joint_names) \
        + ",measure"  # issue 20: the measure column
    q = pio.load_joints(out, puma)
    cand = {tuple(x) for x in pio.load_joints(planned / "plan.csv", puma)}
    assert all(tuple(x) in cand for x in np.array(json.loads((tmp_path / "p.json")
                                                             .read_text())["q"]))
    assert np.allclose(q, json.loads((tmp_path / "p.json").read_text())["q"], atol=1e-12)
    assert "criterion D:" in r.out and "from 9 candidates" in r.out


def test_tracker_constraints_hold_for_the_plan(cli, tmp_path):
    out = tmp_path / "p.csv"
    r = cli("plan", "builtin:puma560", "-n", "8", "-o", out, *FAST, "--tracker", "2,0,0.5",
            "--range", "1.5,2.5", "--cone=-1,0,0,35", "--limits-margin", "0.1",
            "--min-distance-deg", "20")
    assert r.code == 0, r.err
    assert "candidates: " in r.out and "1.5-2.5 m from the tracker" in r.out
    puma = poecal.robots.load("puma560")
    q = pio.load_joints(out, puma)
    assert np.all((q >= joint_bounds(puma, 0.1)[0]) & (q <= joint_bounds(puma, 0.1)[1]))
    x = poecal.marker_positions(puma, q, frame="world") - np.array([2.0, 0.0, 0.5])
    dist = np.linalg.norm(x, axis=-1)
    assert np.all((dist >= 1.5) & (dist <= 2.5))
    assert np.all(-x[..., 0] / dist >= np.cos(np.deg2rad(35)))
    d = np.rad2deg(np.linalg.norm(q[:, None] - q[None], axis=-1))
    assert d[~np.eye(8, dtype=bool)].min() >= 20


@pytest.mark.parametrize("args, option", [
    (("-n", "3"), "-n"),
    (("-n", "8", "--range", "5,6"), "--range"),
    (("-n", "8", "--range", "2,1"), "--range"),
    (("-n", "8", "--limits-margin", "0.5"), "--limits-margin"),
    (("-n", "8", "--tracker", "1,2"), "--tracker"),
    (("-n", "8", "--tracker", "1,2,x", "--range", "1,2"), "--tracker"),
    (("-n", "8", "--cone", "0,0,0,30"), "--cone"),
    (("-n", "8", "--markers", "smr9"), "--markers"),
    (("-n", "8", "--min-distance-deg", "-1"), "--min-distance-deg"),
    (("-n", "8", "--seed", "-1"), "--seed"),
])
def test_bad_input_exits_2_naming_the_option(cli, tmp_path, args, option):
    out = tmp_path / "plan.csv"
    r = cli("plan", "builtin:puma560", "-o", out, "--json", tmp_path / "p.json", *FAST, *args)
    assert r.code == 2
    assert len(r.err_lines) == 1 and r.err.startswith(f"poecal: error: {option}: ")
    assert not out.exists() and not (tmp_path / "p.json").exists()


def test_range_that_excludes_everything_says_what_survived(cli, tmp_path):
    r = cli("plan", "builtin:puma560", "-n", "8", "-o", tmp_path / "p.csv", *FAST,
            "--range", "5,6")
    assert r.err.strip() == (
        "poecal: error: --range: only 0 candidate configurations are left (2000 drawn, 2000 "
        "within the joint limits less the margin, 0 with every point 5-6 m from the "
        "tracker); 8 are needed")
