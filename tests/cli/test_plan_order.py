"""``poecal plan --start`` and ``--joint-speed-deg-s``: the plan in the order to drive it."""

from __future__ import annotations

import json

import numpy as np
import pytest

import poecal
from poecal import io as pio
from poecal.calibration.planning.order import path_time

FAST = ("--pool", "200")


def test_ur10_plan_is_written_in_drive_order_with_its_move_time(cli, tmp_path):
    out, js = tmp_path / "plan.csv", tmp_path / "plan.json"
    r = cli("plan", "builtin:ur10", "-n", "10", "-o", out, "--json", js, *FAST, "--degrees",
            "--start=0,-90,0,-90,0,0")
    assert r.code == 0, r.err
    s = json.loads(js.read_text())
    ur10 = poecal.robots.load("ur10")
    q = pio.load_joints(out, ur10)
    start = np.deg2rad([0, -90, 0, -90, 0, 0])
    np.testing.assert_allclose(s["start"], start)
    v = ur10.max_speeds
    # the move time is the route's: the planned rows and any via (issue 20: measure 0 rows,
    # which load_joints skips) in the file's order
    route = np.array(s["route"]["q"])
    measured = np.array(s["route"]["measure"])
    np.testing.assert_allclose(route[measured], q, rtol=1e-12, atol=1e-12)
    assert s["move_time"] == pytest.approx(path_time(route, v, start), rel=1e-9)
    assert s["move_time"] <= s["unordered_move_time"]
    line = next(ln for ln in r.out.splitlines() if ln.startswith("move time:"))
    assert line == (f"move time: {s['move_time']:.1f} s in the order written from --start "
                    f"({s['unordered_move_time']:.1f} s in the order chosen)")


def test_joint_speeds_option_deg_s(cli, tmp_path):
    js = tmp_path / "p.json"
    r = cli("plan", "builtin:puma560", "-n", "8", "-o", tmp_path / "p.csv", "--json", js,
            *FAST, "--joint-speed-deg-s", "90,90,90,180,180,180")
    assert r.code == 0, r.err
    s = json.loads(js.read_text())
    q = np.array(s["q"])
    v = np.deg2rad([90, 90, 90, 180, 180, 180])
    assert s["move_time"] == pytest.approx(path_time(q, v), rel=1e-9)
    assert s["start"] is None


def test_without_speeds_the_output_says_the_move_time_is_unknown(cli, tmp_path):
    r = cli("plan", "builtin:puma560", "-n", "8", "-o", tmp_path / "p.csv", *FAST)
    assert r.code == 0
    assert "move time: unknown (the model has no joint speed limits; give " \
           "--joint-speed-deg-s" in r.out


@pytest.mark.parametrize("args, option, message", [
    (("--start", "0,0,0"), "--start", "expected 6 comma-separated numbers"),
    (("--start", "0,0,x,0,0,0"), "--start", "'x' is not a number"),
    (("--joint-speed-deg-s", "1,2"), "--joint-speed-deg-s", "expected 1 or 6"),
    (("--joint-speed-deg-s", "0"), "--joint-speed-deg-s", "must be positive"),
    (("--start", "0,0,0,0,0,0"), "--joint-speed-deg-s", "no speed limit for joints j1"),
])
def test_bad_motion_options_exit_2_naming_the_option(cli, tmp_path, args, option, message):
    out = tmp_path / "plan.csv"
    r = cli("plan", "builtin:puma560", "-n", "8", "-o", out, *FAST, *args)
    assert r.code == 2
    assert len(r.err_lines) == 1 and r.err.startswith(f"poecal: error: {option}: ")
    assert message in r.err and not out.exists()
