"""``analyze`` and ``calibrate`` skip the via rows (``measure`` 0) and say how many."""

from __future__ import annotations

import numpy as np

import poecal


def _flag(path, zero_rows):
    lines = path.read_text().splitlines()
    out = [lines[0] + ",measure"] + [f"{ln},{0 if i in zero_rows else 1}"
                                     for i, ln in enumerate(lines[1:])]
    path.write_text("\n".join(out) + "\n")


def test_analyze_a_plan_with_vias(cli, tmp_path):
    plan = tmp_path / "plan.csv"
    assert cli("plan", "builtin:puma560", "-n", "10", "-o", plan, "--pool", "200").code == 0
    lines = plan.read_text().splitlines()
    assert lines[0].endswith(",measure") and all(ln.endswith(",1") for ln in lines[1:])
    plan.write_text("\n".join([lines[0]] + [ln[:-1] + ("0" if i in (1, 4) else "1")
                                            for i, ln in enumerate(lines[1:])]) + "\n")
    r = cli("analyze", "builtin:puma560", plan)
    assert r.code == 0, r.err
    assert f"poecal: warning: {plan}: skipped 2 via rows (measure 0: lines 3, 6); 8 rows read" \
        in r.err
    assert "read as a plan of 8 configurations" in r.out


def test_calibrate_skips_vias(cli, tmp_path):
    puma = poecal.robots.load("puma560")
    rng = np.random.default_rng(4)
    meas = poecal.simulate_measurements(puma, poecal.random_configurations(puma, 30, rng), rng,
                                        kind="position")
    data = poecal.io.dump_measurements(meas, puma, tmp_path / "m.csv")
    _flag(data, {0, 1, 2})
    r = cli("calibrate", "builtin:puma560", data, "-o", tmp_path / "cal.yaml")
    assert r.code == 0, r.err
    assert f"{data}: skipped 3 via rows (measure 0: lines 2, 3, 4); {len(meas) - 3} rows read" \
        in r.err


def test_bad_measure_cell_is_one_line_error(cli, tmp_path):
    plan = tmp_path / "plan.csv"
    plan.write_text("q1,q2,q3,q4,q5,q6,measure\n0,0,0,0,0,0,1\n0.1,0,0,0,0,0,x\n")
    r = cli("analyze", "builtin:puma560", plan)
    assert r.code == 2 and len(r.err_lines) == 1
    assert r.err.startswith(f"poecal: error: {plan}: line 3: column 'measure': 'x' is not 0 or 1")
