"""``poecal join`` end to end: simulate -> tracker export + joint log -> join -> calibrate.

The tracker export and the joint log are written from a ``poecal simulate`` file the
way the instruments would: the tracker's rows shuffled, each reading a few ms off its
configuration's log time, the joint log with extra rows of the robot in motion.
Calibrating the joined file must give what calibrating the simulated file gives.
"""

from __future__ import annotations

import csv
import hashlib
import json
import re
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest

import poecal

MODEL = "builtin:ur5"
UR5 = poecal.robots.load("ur5")
T0, STEP = 50.0, 4.0
START = datetime(2024, 5, 1, 9, 30, tzinfo=timezone.utc)


@pytest.fixture(scope="module")
def sim(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("join")
    from poecal.cli.main import main

    assert main(["simulate", MODEL, "-o", str(d / "data.csv"), "--poses", "20", "--seed", "2",
                 "-q"]) == 0
    return d


def _config(meas) -> np.ndarray:
    keys: dict = {}
    return np.array([keys.setdefault(tuple(r), len(keys)) for r in meas.q])


def _write(path: Path, header, rows) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows([[repr(float(x)) if isinstance(x, (float, np.floating)) else x for x in r]
                     for r in rows])
    return path


def export(folder: Path, data: Path, *, mm=False, iso=False, seq=False, seed=0):
    """tracker.csv and joints.csv of the measurement file ``data``."""
    meas = poecal.load_measurements(data, UR5)
    rng = np.random.default_rng(seed)
    c = _config(meas)
    t = T0 + STEP * c - 0.02 + 0.02 * meas.marker + rng.uniform(-0.01, 0.01, len(c))

    def stamp(x):
        return (START + timedelta(seconds=float(x))).isoformat() if iso else float(x)

    unit, scale = (" (mm)", 1e3) if mm else ("", 1.0)
    head = ["Point Name"] + [f"{a}{unit}" for a in "XYZ"] + ["sigma_position", "Time"]
    rows = [[UR5.marker_names[k], *(p * scale), s, stamp(ti)]
            for k, p, s, ti in zip(meas.marker, meas.positions, meas.sigma_position, t)]
    if seq:
        head[-1], rows = "seq", [r[:-1] + [ci + 1] for r, ci in zip(rows, c)]
    _write(folder / "tracker.csv", head, [rows[i] for i in rng.permutation(len(rows))])
    q = meas.q[np.unique(c, return_index=True)[1]]
    jrows = []
    for k, qk in enumerate(q):
        qk = np.rad2deg(qk) if mm else qk
        if seq:
            jrows.append([*qk, k + 1])
            continue
        jrows += [[*qk, stamp(T0 + STEP * k)], [*(qk + 0.5), stamp(T0 + STEP * k + 1.0)],
                  [*(qk + 1.0), stamp(T0 + STEP * k + 2.0)]]
    jhead = [f"{n} [deg]" if mm else n for n in UR5.joint_names] + ["seq" if seq else "stamp"]
    _write(folder / "joints.csv", jhead, [jrows[i] for i in rng.permutation(len(jrows))])
    return folder / "tracker.csv", folder / "joints.csv"


def calibrated(cli, folder: Path, data: Path, name: str):
    r = cli("calibrate", MODEL, data, "-o", folder / f"{name}.yaml", "--json",
            folder / f"{name}.json", "-q")
    assert r.code == 0, r.err
    return (poecal.io.load_model(folder / f"{name}.yaml"),
            json.loads((folder / f"{name}.json").read_text()))


def test_join_then_calibrate_equals_calibrating_the_original(cli, sim, tmp_path):
    tracker, joints = export(tmp_path, sim / "data.csv")
    r = cli("join", MODEL, tracker, joints, "-o", tmp_path / "joined.csv", "--by", "time")
    assert r.code == 0, r.err
    assert r.err == ""
    gap = r.out.split("largest time gap ")[1].split(" ms")[0]
    assert 20 < float(gap) <= 30  # the markers read 20 ms +- 10 ms before/after the log
    assert r.out.startswith("joined 60 tracker readings with 20 joint-log rows by time")
    assert r.out.strip().endswith(f"wrote {tmp_path / 'joined.csv'}")
    # metres and radians, written with repr, in time order: the very same file
    assert (tmp_path / "joined.csv").read_text() == (sim / "data.csv").read_text()
    a, sa = calibrated(cli, tmp_path, sim / "data.csv", "original")
    b, sb = calibrated(cli, tmp_path, tmp_path / "joined.csv", "joined")
    assert sb["after"] == sa["after"] and sb["before"] == sa["before"]
    q = poecal.random_configurations(UR5, 20, np.random.default_rng(1))
    np.testing.assert_array_equal(poecal.marker_positions(b, q), poecal.marker_positions(a, q))
    assert sa["after"]["position_rms"] < 0.1 * sa["before"]["position_rms"]


def test_join_of_mm_degree_and_iso_exports(cli, sim, tmp_path):
    tracker, joints = export(tmp_path, sim / "data.csv", mm=True, iso=True, seed=4)
    assert "+00:00" in tracker.read_text() and "X (mm)" in tracker.read_text()
    r = cli("join", MODEL, tracker, joints, "-o", tmp_path / "joined.csv", "--by", "time",
            "--tolerance-s", "0.04", "-q")
    assert r.code == 0 and r.out == "" and r.err == "", r.err
    orig = poecal.load_measurements(sim / "data.csv", UR5)
    got = poecal.load_measurements(tmp_path / "joined.csv", UR5)
    np.testing.assert_allclose(got.q, orig.q, rtol=0, atol=1e-14)
    np.testing.assert_allclose(got.positions, orig.positions, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(got.marker, orig.marker)
    np.testing.assert_array_equal(got.sigma_position, orig.sigma_position)
    a, sa = calibrated(cli, tmp_path, sim / "data.csv", "original")
    b, sb = calibrated(cli, tmp_path, tmp_path / "joined.csv", "joined")
    assert sb["after"]["position_rms"] == pytest.approx(sa["after"]["position_rms"], rel=1e-9)
    q = poecal.random_configurations(UR5, 20, np.random.default_rng(1))
    np.testing.assert_allclose(poecal.marker_positions(b, q), poecal.marker_positions(a, q),
                               rtol=0, atol=1e-10)


def test_join_by_sequence_numbers(cli, sim, tmp_path):
    tracker, joints = export(tmp_path, sim / "data.csv", seq=True)
    r = cli("join", MODEL, tracker, joints, "-o", tmp_path / "joined.csv", "--by", "order")
    assert r.code == 0, r.err
    assert "with 20 joint-log rows by sequence; wrote" in r.out
    got = poecal.load_measurements(tmp_path / "joined.csv", UR5)
    orig = poecal.load_measurements(sim / "data.csv", UR5)
    np.testing.assert_array_equal(got.q, orig.q)  # sequence order = configuration order
    key = np.lexsort((got.marker, _config(got)))
    np.testing.assert_array_equal(got.positions[key], orig.positions)


def test_drop_unmatched_warns_and_writes(cli, sim, tmp_path):
    tracker, joints = export(tmp_path, sim / "data.csv")
    rows = list(csv.reader(tracker.read_text().splitlines()))
    for r in rows[5:8]:
        r[-1] = repr(float(r[-1]) + 0.5)
    _write(tracker, rows[0], rows[1:])
    r = cli("join", MODEL, tracker, joints, "-o", tmp_path / "joined.csv", "--by", "time",
            "--drop-unmatched")
    assert r.code == 0, r.err
    assert r.err_lines == [f"poecal: warning: {tracker}: left out 3 tracker rows without a match "
                           "(lines 6, 7, 8)"]
    assert len(poecal.load_measurements(tmp_path / "joined.csv", UR5)) == 57


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def _late(tracker, joints):
    rows = list(csv.reader(tracker.read_text().splitlines()))
    for r in rows[3:10]:
        r[-1] = repr(float(r[-1]) + 0.3)
    _write(tracker, rows[0], rows[1:])


def _ambiguous(tracker, joints):
    rows = list(csv.reader(joints.read_text().splitlines()))
    first = min(rows[1:], key=lambda r: float(r[-1]))  # configuration 0, at T0
    rows.append([repr(float(x) + 0.1) for x in first[:-1]] + [repr(T0 + 0.2)])
    _write(joints, rows[0], rows[1:])
    rows = list(csv.reader(tracker.read_text().splitlines()))
    rows[4][-1] = repr(T0 + 0.1)
    _write(tracker, rows[0], rows[1:])


def _no_time(tracker, joints):
    rows = list(csv.reader(joints.read_text().splitlines()))
    _write(joints, rows[0][:-1], [r[:-1] for r in rows[1:]])


def _mixed_units(tracker, joints):
    tracker.write_text(tracker.read_text().replace("Y,", "Y [mm],", 1))


def _missing_joint(tracker, joints):
    rows = list(csv.reader(joints.read_text().splitlines()))
    _write(joints, rows[0][:2] + rows[0][3:], [r[:2] + r[3:] for r in rows[1:]])


BAD = {
    "unmatched rows": (_late, "tracker", r"7 of 60 tracker rows match no row of the joint log "
                       r".*joints.csv within 0.05 s: line 4 \(nearest 0\.\d+ s away\), line 5 "
                       r"\(nearest .*, line 8 .* and 2 more; widen the time tolerance"),
    "ambiguous match": (_ambiguous, "tracker", r"line 5: ambiguous match: the reading is as near "
                        r"in time \(0.1 s\) to line \d+ as to line 62 of the joint log"),
    "missing time column": (_no_time, "joints", r"line 1: no time stamp column"),
    "mixed units": (_mixed_units, "tracker", r"line 1: x, y, z must use the same unit"),
    "joint log missing a joint": (_missing_joint, "joints",
                                  r"line 1: missing joint column\(s\) elbow: the model"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line(cli, sim, tmp_path, case):
    edit, which, problem = BAD[case]
    tracker, joints = export(tmp_path, sim / "data.csv")
    edit(tracker, joints)
    before = _digest(tmp_path)
    r = cli("join", MODEL, tracker, joints, "-o", tmp_path / "joined.csv", "--by", "time",
            "--tolerance-s", "0.1" if case == "ambiguous match" else "0.05")
    assert r.code == 2
    assert len(r.err_lines) == 1, r.err
    path = tracker if which == "tracker" else joints
    assert r.err_lines[0].startswith(f"poecal: error: {path}: "), r.err
    assert re.search(problem, r.err_lines[0]), r.err
    assert r.out == ""
    assert _digest(tmp_path) == before  # inputs unchanged, no output, no temp file


def test_refuses_to_overwrite_an_input(cli, sim, tmp_path):
    tracker, joints = export(tmp_path, sim / "data.csv")
    before = _digest(tmp_path)
    for target in (tracker, joints):
        r = cli("join", MODEL, tracker, joints, "-o", target, "--by", "time")
        assert r.code == 2 and len(r.err_lines) == 1
        assert "refusing to overwrite the input file" in r.err
    r = cli("join", MODEL, tracker, joints, "-o", tmp_path / "j.csv", "--by", "time",
            "--tolerance-s", "0")
    assert r.code == 2 and r.err_lines == ["poecal: error: --tolerance-s: must be a positive "
                                           "number, got 0.0"]
    assert _digest(tmp_path) == before


def test_usage(cli):
    r = cli("join", "--help")
    assert r.code == 0
    assert "usage: poecal join [-h] [-q]" in r.out
    assert "MODEL TRACKER.csv JOINTS.csv" in r.out and "--drop-unmatched" in r.out
    r = cli("join", MODEL, "a.csv", "b.csv", "-o", "c.csv")  # --by is required
    assert r.code == 2 and "--by" in r.err
