"""Hostile use of the non-geometric terms, ``--select`` and the exports (issue 18, §3, §5, §8).

A load too light to bend any joint, joint sigmas of 1e300, compliances that come out
negative, too few readings for the offsets fit, DH tables beyond the robot's reach: each is
refused (naming the option or the file) or flagged with its likely cause, never a silently
wrong answer; and ``--select`` reports the same starting model as ``calibrate``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import poecal
from poecal.calibration.nongeometric import with_unit_load
from poecal.calibration.simulate import random_configurations, simulate_measurements
from poecal.lie import se3, so3

#: Two code paths compute the same "before" figures (FK of the same start): they agree
#: to rounding, far inside this.
SAME = 1e-9


def _bent_puma(base_shift: bool = True) -> poecal.RobotModel:
    """A PUMA 560 whose joints 2 and 3 bend under the unit wrist load, measured from a
    tracker frame 1.2 m and 0.3 rad away from the robot base (so calibrate registers)."""
    true = with_unit_load(poecal.robots.load("puma560"))
    c = np.zeros(6)
    c[1], c[2] = 4e-5, 6e-5
    true = true.replace(joint_errors=true.joint_errors.replace(compliance=c))
    if base_shift:
        B = se3.from_rotation_translation(so3.exp(np.array([0.0, 0.0, 0.3])),
                                          np.array([1.0, 0.5, 0.2]))
        true = true.replace(base=B @ true.base)
    return true


@pytest.fixture(scope="module")
def bent_data():
    rng = np.random.default_rng(7)
    true = _bent_puma()
    nominal = poecal.robots.load("puma560")
    meas = simulate_measurements(true, random_configurations(nominal, 60, rng), rng)
    hold = simulate_measurements(true, random_configurations(nominal, 25, rng), rng)
    return nominal, meas, hold


# §3: the "before" figures of --select and calibrate are the same quantity --------------

def test_select_and_calibrate_report_the_same_before_figures(bent_data):
    nominal, meas, hold = bent_data
    sel = poecal.select_terms(nominal, meas, holdout=hold)
    assert sel.terms == ("compliance",)  # the extension path, not the geometric result
    res = sel.result
    for ref in (poecal.calibrate(nominal, meas, holdout=hold),
                poecal.calibrate(nominal, meas, holdout=hold, terms="compliance")):
        assert ref.registered and res.registered
        assert res.before.position_rms == pytest.approx(ref.before.position_rms, rel=SAME)
        assert res.data.unregistered_stats.position_rms == pytest.approx(
            ref.data.unregistered_stats.position_rms, rel=SAME)
        # held-out: the registered start, as the row label says (was: the unregistered
        # nominal, 1.1 m off, under "held-out nominal (base registered)")
        assert res.holdout.before_stats.position_rms == pytest.approx(
            ref.holdout.before_stats.position_rms, rel=SAME)
        assert res.holdout.unregistered_stats.position_rms == pytest.approx(
            ref.holdout.unregistered_stats.position_rms, rel=SAME)
    assert res.holdout.before_stats.position_rms < 0.05  # registered: cm, not the 1 m shift
    assert res.holdout.unregistered_stats.position_rms > 0.5


# §5: --sigma-joint-urad is range-checked at parse ---------------------------------------

@pytest.fixture(scope="module")
def puma_csv(tmp_path_factory):
    d = tmp_path_factory.mktemp("puma")
    from poecal.cli.main import main
    assert main(["simulate", "builtin:puma560", "-o", str(d / "data.csv"), "--poses", "40",
                 "--kind", "pose", "-q", "--seed", "1"]) == 0
    return d / "data.csv"


@pytest.mark.parametrize("value, got", [("1e300", "1e+300"), ("1e-300", "1e-300"),
                                        ("0,0,0,2e6,0,0", "2e+06")])
def test_sigma_joint_out_of_range_is_refused_naming_the_option(cli, tmp_path, puma_csv,
                                                               value, got):
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.yaml",
            "--sigma-joint-urad", value)
    assert r.code == 2, r.err
    assert r.err_lines == ["poecal: error: --sigma-joint-urad: must be 0 (exact readings) or "
                           f"from 0.001 to 1e+06 µrad (µm for prismatic joints), got {got}"]
    assert not (tmp_path / "c.yaml").exists()


def test_sigma_joint_zero_and_the_range_ends_are_taken(cli, tmp_path, puma_csv):
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.yaml", "-q",
            "--sigma-joint-urad", "0,1e-3,1e6,5,5,5", "--json", tmp_path / "s.json")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["options"]["sigma_joint"] == pytest.approx([0, 1e-9, 1.0, 5e-6, 5e-6, 5e-6],
                                                        rel=1e-12)
