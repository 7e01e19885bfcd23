"""The poecal command line end to end: demo, simulate -> calibrate -> validate, convert, fk."""

from __future__ import annotations

import csv
import json
import resource

import numpy as np
import pytest

import poecal
from poecal import io as pio
from poecal.cli.main import COMMANDS, build_parser


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """A simulated tracker data set of the UR5 and a held-out set, via the CLI."""
    d = tmp_path_factory.mktemp("sim")
    from poecal.cli.demo import demo_robot
    from poecal.cli.main import main

    pio.dump_model(demo_robot("ur5"), d / "ur5.yaml")  # 3 markers, 1.9 m from the tracker
    assert main(["simulate", str(d / "ur5.yaml"), "-o", str(d / "data.csv"), "--poses", "40",
                 "--seed", "3", "--truth", str(d / "true.yaml"), "-q"]) == 0
    # held-out data: the same true robot (no further perturbation) at other configurations
    assert main(["simulate", str(d / "true.yaml"), "-o", str(d / "held.csv"), "--poses", "25",
                 "--perturb-mm", "0", "--perturb-deg", "0", "--seed", "4", "-q"]) == 0
    return d


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def test_version_and_help(cli):
    r = cli("--version")
    assert r.code == 0 and r.out.strip() == f"poecal {poecal.__version__}"
    r = cli("--help")
    assert r.code == 0
    for mod in COMMANDS:
        name = mod.__name__.rsplit(".", 1)[-1]
        assert name in r.out
        h = cli(name, "--help")
        assert h.code == 0 and "--quiet" in h.out and "usage: poecal " + name in h.out


def test_every_command_has_help_text():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) == {"demo", "simulate", "calibrate", "validate", "analyze",
                                "compensate", "convert", "fk", "join", "plan", "check",
                                "detect"}
    for p in sub.choices.values():
        assert p.description


def test_usage_error_exits_2(cli):
    r = cli("calibrate", "builtin:ur5")
    assert r.code == 2 and r.err_lines == [  # one line, not argparse's usage block
        "poecal: error: calibrate: the following arguments are required: DATA, -o/--output "
        "(see 'poecal calibrate --help')"]


def test_demo_headline_and_outputs(tmp_path, cli_process):
    # CPU time of the whole process (interpreter start included): wall-clock time is
    # not a fair measure when the test suite runs in parallel.
    cpu0 = _children_cpu()
    r = cli_process("demo", "-o", tmp_path / "out", "--seed", "1")
    assert r.code == 0, r.err
    assert _children_cpu() - cpu0 < 10.0
    line = next(ln for ln in r.out.splitlines() if ln.startswith("held-out position error:"))
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    before, after = s["holdout"]["before"]["position_rms"], s["holdout"]["after"]["position_rms"]
    assert before > 5e-3 and after < 1e-4
    assert line == (f"held-out position error: {before * 1e3:.3g} mm RMS -> "
                    f"{after * 1e3:.3g} mm RMS")
    files = {p.name for p in (tmp_path / "out").iterdir()}
    assert files == {"nominal.yaml", "true-hidden.yaml", "measurements.csv", "holdout.csv",
                     "calibrated.yaml", "summary.json", "report.html"}
    # The written files are consistent: the calibrated model on the held-out CSV.
    m = pio.load_model(tmp_path / "out" / "calibrated.yaml")
    held = pio.load_measurements(tmp_path / "out" / "holdout.csv", m)
    assert poecal.validate(m, held).position_rms == pytest.approx(after, rel=1e-6)
    assert r.err == ""  # no progress bar when stderr is not a terminal


def test_demo_quiet_prints_nothing(cli, tmp_path):
    r = cli("demo", "-o", tmp_path, "--quiet", "--poses", "40",
                "--holdout-poses", "10")
    assert r.code == 0 and r.out == "" and r.err == ""


def test_simulate_calibrate_validate_round_trip(cli, sim, tmp_path):
    out = tmp_path / "cal.yaml"
    r = cli("calibrate", sim / "ur5.yaml", sim / "data.csv", "-o", out,
                "--json", tmp_path / "s.json", "--report", tmp_path / "r.html")
    assert r.code == 0, r.err
    assert "nominal" in r.out and "calibrated" in r.out
    s = json.loads((tmp_path / "s.json").read_text())
    for k in ("poses", "parameters", "identifiable", "iterations", "converged"):
        assert k in s
    for k in ("position_rms", "position_max", "rotation_rms"):
        assert k in s["before"] and k in s["after"]
    assert s["converged"] and s["identifiable"] == s["parameters"]
    assert s["before"]["position_rms"] > 1e-3 > 1e-4 > s["after"]["position_rms"]
    # validate the calibrated model on the calibration data: same number as the fit
    r = cli("validate", out, sim / "data.csv", "--json", tmp_path / "v.json")
    assert r.code == 0, r.err
    v = json.loads((tmp_path / "v.json").read_text())
    assert v["errors"]["position_rms"] == pytest.approx(s["after"]["position_rms"], rel=1e-9)
    # and the calibrated model is close to the hidden truth on fresh data
    true = pio.load_model(sim / "true.yaml")
    cal = pio.load_model(out)
    q = poecal.random_configurations(true, 30, np.random.default_rng(9))
    d = poecal.marker_positions(cal, q, frame="world") - poecal.marker_positions(true, q,
                                                                                 frame="world")
    assert np.sqrt(np.mean(np.sum(d**2, -1))) < 5e-5


def test_calibrate_with_holdout_and_options(cli, sim, tmp_path):
    r = cli("calibrate", sim / "ur5.yaml", sim / "data.csv", "-o",
                tmp_path / "cal.json", "--holdout", sim / "held.csv", "--method", "lm",
                "--loss", "huber", "--sigma-position-um", "20", "--no-register",
                "--json", tmp_path / "s.json")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["options"]["method"] == "lm" and s["options"]["loss"] == "huber"
    assert s["options"]["sigma_position_m"] == pytest.approx(20e-6)
    assert s["registered"] is False
    assert "holdout" in s and "held-out calibrated" in r.out
    assert pio.load_model(tmp_path / "cal.json").n_joints == 6


@pytest.mark.parametrize("subset", ["offsets", "offsets+tool", "offsets+base+tool", "paper"])
def test_calibrate_parameter_sets(cli, sim, tmp_path, subset):
    r = cli("calibrate", sim / "ur5.yaml", sim / "data.csv", "-o",
                tmp_path / "c.yaml", "--parameters", subset, "--json", tmp_path / "s.json",
                "--allow-deficient")
    assert r.code == 0, r.err
    assert json.loads((tmp_path / "s.json").read_text())["options"]["parameters"] == subset


def test_analyze_text_and_json(cli, sim, tmp_path):
    r = cli("analyze", sim / "ur5.yaml", sim / "data.csv")
    assert r.code == 0, r.err
    assert "rank 33 (expected 33" in r.out and "O1" in r.out and "predicted accuracy" in r.out
    r = cli("analyze", sim / "ur5.yaml", sim / "data.csv", "--json", "-",
                "--parameters", "paper")
    d = json.loads(r.out)
    assert d["parameters"] > d["rank"] == d["expected_rank"]  # the paper's set is redundant
    assert d["unidentifiable_directions"] and d["unidentifiable_parameters"]
    assert set(d["observability"]) == {"O1", "O2", "O3", "O4", "O5"}


def test_convert_round_trips(cli, tmp_path):
    m0 = poecal.robots.load("ur5")
    q = poecal.random_configurations(m0, 10, np.random.default_rng(0))
    T0 = poecal.forward_kinematics(m0, q, frame="world")
    chain = ["builtin:ur5", tmp_path / "a.yaml", tmp_path / "b.json", tmp_path / "c.urdf",
             tmp_path / "d.yaml"]
    for src, dst in zip(chain[:-1], chain[1:]):
        links = (["--base-link", "base_link", "--tip-link", "tool0",
                  "--marker-links", "smr1,smr2,smr3"] if str(src).endswith(".urdf") else [])
        r = cli("convert", src, dst, *links)
        assert r.code == 0, r.err
        m = (pio.load_urdf(dst, "base_link", "tool0") if str(dst).endswith(".urdf")
             else pio.load_model(dst))
        np.testing.assert_allclose(poecal.forward_kinematics(m, q, frame="world"), T0,
                                   atol=1e-9)
    d = pio.load_model(tmp_path / "d.yaml")  # markers survive the URDF (as fixed links)
    np.testing.assert_allclose(poecal.marker_positions(d, q, frame="world"),
                               poecal.marker_positions(m0, q, frame="world"), atol=1e-9)


def test_convert_dh_table(cli, tmp_path):
    table = tmp_path / "arm.dh.yaml"
    table.write_text("dh: 1\nname: two-link\nconvention: standard\nrows:\n"
                     "  - {a: 0.5, alpha: 0, d: 0.1}\n  - {a: 0.4, alpha: 0, d: 0}\n")
    r = cli("convert", table, tmp_path / "arm.yaml")
    assert r.code == 0, r.err
    m = pio.load_model(tmp_path / "arm.yaml")
    dh = pio.load_dh(table)
    q = np.array([[0.3, -0.7], [1.0, 2.0]])
    np.testing.assert_allclose(poecal.forward_kinematics(m, q), pio.dh_forward_kinematics(dh, q),
                               atol=1e-12)


def test_fk_matches_forward_kinematics(cli, sim, tmp_path):
    m = pio.load_model(sim / "ur5.yaml")
    q = poecal.random_configurations(m, 7, np.random.default_rng(1))
    with open(tmp_path / "j.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(m.joint_names)
        w.writerows([[repr(float(x)) for x in row] for row in q])
    r = cli("fk", sim / "ur5.yaml", tmp_path / "j.csv", "-o", tmp_path / "p.csv")
    assert r.code == 0, r.err
    rows = list(csv.DictReader(open(tmp_path / "p.csv")))
    T = poecal.forward_kinematics(m, q, frame="world")
    got = np.array([[float(r[k]) for k in "xyz"] for r in rows])
    np.testing.assert_allclose(got, T[:, :3, 3], rtol=0, atol=1e-12)
    quat = np.array([[float(r[k]) for k in ("qx", "qy", "qz", "qw")] for r in rows])
    np.testing.assert_allclose(poecal.so3.from_quaternion_xyzw(quat), T[:, :3, :3], atol=1e-12)
    # to stdout, marker positions
    r = cli("fk", sim / "ur5.yaml", tmp_path / "j.csv", "--kind", "position")
    rows = list(csv.DictReader(r.out.splitlines()))
    P = poecal.marker_positions(m, q, frame="world").reshape(-1, 3)
    np.testing.assert_allclose([[float(r[k]) for k in "xyz"] for r in rows], P, atol=1e-12)


def test_builtin_models_by_name(cli, tmp_path):
    for name in poecal.robots.names():
        r = cli("convert", f"builtin:{name}", tmp_path / f"{name}.yaml", "-q")
        assert r.code == 0, r.err
    r = cli("convert", "builtin:nosuchrobot", tmp_path / "x.yaml")
    assert r.code == 2 and "unknown built-in robot" in r.err


class _TTY:
    """A stderr that says it is a terminal."""

    def __init__(self):
        import io

        self.buf = io.StringIO()

    def isatty(self):
        return True

    def write(self, s):
        return self.buf.write(s)

    def flush(self):
        pass


@pytest.mark.parametrize("quiet", [False, True])
def test_progress_bar_only_on_a_terminal(monkeypatch, sim, tmp_path, quiet):
    import sys

    from poecal.cli.main import main

    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    argv = ["calibrate", str(sim / "ur5.yaml"), str(sim / "data.csv"), "-o",
            str(tmp_path / "c.yaml")] + (["--quiet"] if quiet else [])
    assert main(argv) == 0
    assert ("calibrating" in tty.buf.getvalue()) is not quiet


def test_convert_to_modified_dh_reproduces_a_calibrated_model(tmp_path):
    import numpy as np

    import poecal
    from poecal.cli.main import main

    cal = poecal.calibration.perturb_model(poecal.robots.load("ur10"), np.random.default_rng(1))
    poecal.dump_model(cal, tmp_path / "cal.yaml")
    q = np.random.default_rng(2).uniform(-2, 2, size=(50, 6))
    for name, convention, betas in (("cal.mdh.yaml", "modified", False),
                                    ("cal.dh.yaml", "standard", False),
                                    ("cal.hayati.yaml", "standard", True)):
        # nearly parallel axes put DH's d beyond the reach: written only when allowed
        far = [] if betas else ["--allow-beyond-reach"]
        assert main(["convert", str(tmp_path / "cal.yaml"), str(tmp_path / name), "-q",
                     *far]) == 0
        table = poecal.load_dh(tmp_path / name)
        assert table.convention == convention
        assert any(r.beta is not None for r in table.rows) == betas  # UR10: parallel axes
        np.testing.assert_allclose(poecal.io.dh_forward_kinematics(table, q),
                                   poecal.forward_kinematics(cal, q, frame="world"), atol=1e-12)


def test_convert_exports_print_their_fk_check(cli, tmp_path):
    cal = poecal.calibration.perturb_model(poecal.robots.load("ur10"), np.random.default_rng(1))
    poecal.dump_model(cal, tmp_path / "cal.yaml")
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "c.hayati.yaml")
    assert r.code == 0 and "checked by FK: worst deviation" in r.out and r.err == ""
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "c.dh.yaml")
    assert r.code == 2 and "--to hayati" in r.err  # the DH singularity, named: refused
    assert not (tmp_path / "c.dh.yaml").exists()
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "c.dh.yaml", "--allow-beyond-reach")
    assert r.code == 0 and "--to hayati" in r.err  # written as asked, and warned
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "o.yaml", "--to", "offsets",
            "--nominal", "builtin:ur10")
    assert r.code == 0 and "keep" in r.out and (tmp_path / "o.yaml").exists(), r.err
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "o2.yaml", "--to", "offsets")
    assert r.code == 2 and "--nominal" in r.err and not (tmp_path / "o2.yaml").exists()
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "k.json", "--to", "ur-kinematics")
    assert r.code == 2 and "YAML" in r.err
    r = cli("convert", tmp_path / "cal.yaml", tmp_path / "k.yaml", "--to", "ur-kinematics")
    assert r.code == 0 and "TCP" in r.out
