"""Hostile numeric command-line options: negative, zero, NaN, infinity, ``1_0``, huge.

Each is a one-line usage error naming the command and the option
(``poecal: error: COMMAND: --option: problem (see 'poecal COMMAND --help')``, exit
status 2) before any work: never an internal error (exit 1), never an
output left behind, never a run that allocates hundreds of GiB.
"""

from __future__ import annotations

import argparse

import pytest

from poecal.cli import arguments


def _usage_error(r, command: str, option: str, problem: str) -> None:
    assert r.code == 2, r.err
    assert "Traceback" not in r.err and "internal error" not in r.err
    assert r.err_lines == [f"poecal: error: {command}: {option}: {problem} "
                           f"(see 'poecal {command} --help')"]


@pytest.mark.parametrize("argv, option, problem", [
    (("--seed", "-1"), "--seed", "must be at least 0, got -1"),  # before: exit 1
    (("--poses", "0"), "--poses", "must be at least 1, got 0"),  # before: exit 1
    (("--holdout-poses", "0"), "--holdout-poses", "must be at least 1, got 0"),
    (("--holdout-poses", "-5"), "--holdout-poses", "must be at least 1, got -5"),
    (("--poses", "1_0"), "--poses", "expected a whole number, got '1_0'"),
    (("--poses", "٣"), "--poses", "expected a whole number, got '٣'"),
])
def test_demo_counts_and_seed(cli, tmp_path, argv, option, problem):
    out = tmp_path / "demo"
    _usage_error(cli("demo", "-o", out, *argv), "demo", option, problem)
    assert not out.exists()


def test_demo_refuses_a_size_beyond_the_memory_before_making_its_folder(cli, tmp_path):
    out = tmp_path / "demo"
    r = cli("demo", "-o", out, "--poses", "100000000")
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    assert r.err_lines[0].startswith("poecal: error: --poses: 300,000,120 measurement rows "
                                     "would need about 615 GiB of memory, more than the ")
    assert not out.exists()


@pytest.mark.parametrize("argv, option, problem", [
    (("--seed", "-1"), "--seed", "must be at least 0, got -1"),  # before: exit 1
    (("--poses", "0"), "--poses", "must be at least 1, got 0"),
    (("--stations", "0"), "--stations", "must be at least 1, got 0"),
    (("--stations", "5000"), "--stations", "must be at most 1000, got 5000"),
    (("--noise-um", "nan"), "--noise-um", "expected a finite decimal number, got 'nan'"),
    (("--noise-um=-1",), "--noise-um", "must be at least 0 and at most 1e+06, got -1"),
    (("--noise-urad", "inf"), "--noise-urad", "expected a finite decimal number, got 'inf'"),
    (("--noise-um-per-m", "1e999"), "--noise-um-per-m",
     "expected a finite decimal number, got '1e999'"),
    (("--perturb-mm", "1e300"), "--perturb-mm", "must be at least 0 and at most 1000, got 1e300"),
    (("--perturb-deg", "-0.1"), "--perturb-deg", "must be at least 0 and at most 180, got -0.1"),
    (("--poses", "1" * 40), "--poses", "11111111111111111111... is too large"),
])
def test_simulate_numeric_options(cli, tmp_path, argv, option, problem):
    out = tmp_path / "data.csv"
    _usage_error(cli("simulate", "builtin:puma560", "-o", out, *argv), "simulate", option,
                 problem)
    assert not out.exists()


def test_simulate_refuses_a_request_beyond_the_memory(cli, tmp_path):
    out = tmp_path / "data.csv"
    r = cli("simulate", "builtin:puma560", "-o", out, "--poses", "100000000")
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    assert r.err_lines[0].startswith("poecal: error: --poses: 300,000,000 measurement rows "
                                     "would need about 615 GiB of memory, more than the ")
    r = cli("simulate", "builtin:puma560", "-o", out, "--poses", "100000000", "--kind", "pose")
    assert r.code == 2 and "--poses: 100,000,000 measurement rows would need about 205 GiB" \
        in r.err
    assert not out.exists()


def test_memory_check_counts_rows_as_simulated(monkeypatch):
    import poecal
    from poecal.errors import DataError

    robot = poecal.robots.load("puma560")  # three markers
    monkeypatch.setattr(arguments, "available_memory", lambda: 10 * 3 * 2200)
    arguments.memory_check(10, robot, "--poses")  # 30 rows fit exactly
    arguments.memory_check(30, robot, "--poses", kind="pose")
    arguments.memory_check(30, robot, "--poses", markers=["smr1"])
    with pytest.raises(DataError, match="^--poses: 33 measurement rows would need"):
        arguments.memory_check(11, robot, "--poses")
    monkeypatch.setattr(arguments, "available_memory", lambda: None)  # unknown: no check
    arguments.memory_check(10 ** 12, robot, "--poses")


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    from poecal.cli.main import main

    path = tmp_path_factory.mktemp("args") / "data.csv"
    assert main(["simulate", "builtin:puma560", "-o", str(path), "--poses", "20", "-q"]) == 0
    return path


@pytest.mark.parametrize("argv, problem", [
    (("--max-iterations", "-3"), "must be at least 1, got -3"),  # before: accepted
    (("--max-iterations", "0"), "must be at least 1, got 0"),
    (("--max-iterations", "1e9"), "expected a whole number, got '1e9'"),
    (("--max-iterations", "99999"), "must be at most 10000, got 99999"),
])
def test_max_iterations(cli, tmp_path, data, argv, problem):
    r = cli("calibrate", "builtin:puma560", data, "-o", tmp_path / "cal.yaml", *argv)
    _usage_error(r, "calibrate", "--max-iterations", problem)
    assert not (tmp_path / "cal.yaml").exists()


@pytest.mark.parametrize("argv, option, problem", [  # before: 1_2 read as 12, ٣ as 3
    (("-n", "1_2"), "-n/--configurations", "expected a whole number, got '1_2'"),
    (("-n", "12", "--seed", "٣"), "--seed", "expected a whole number, got '٣'"),
    (("-n", "12", "--limits-margin", "nan"), "--limits-margin",
     "expected a finite decimal number, got 'nan'"),
    (("-n", "12", "--min-distance-deg", "1_0"), "--min-distance-deg",
     "expected a finite decimal number, got '1_0'"),
])
def test_plan_numbers_are_plain_decimals(cli, tmp_path, argv, option, problem):
    out = tmp_path / "plan.csv"
    _usage_error(cli("plan", "builtin:puma560", "-o", out, "--pool", "200", *argv),
                 "plan", option, problem)
    assert not out.exists()


@pytest.mark.parametrize("text, problem", [
    ("٣,0,0", "'٣' is not a number"), ("1_0,0,0", "'1_0' is not a number"),
    ("nan,0,0", "'nan' is not a finite number"), ("1e999,0,0", "'1e999' is not a finite number"),
])
def test_comma_separated_numbers_are_plain_decimals(cli, tmp_path, text, problem):
    r = cli("plan", "builtin:puma560", "-n", "12", "-o", tmp_path / "p.csv", "--pool", "200",
            "--tracker", text)
    assert r.code == 2 and r.err_lines == [f"poecal: error: --tracker: {problem}"]


@pytest.mark.parametrize("argv, command, option", [
    (("compensate", "builtin:ur10", "t.csv", "-o", "c.csv", "--tolerance-um", "1_0"),
     "compensate", "--tolerance-um"),
    (("join", "builtin:ur10", "a.csv", "b.csv", "-o", "j.csv", "--tolerance-s", "٠.1"),
     "join", "--tolerance-s"),
])
def test_other_numeric_options_are_plain_decimals(cli, tmp_path, argv, command, option):
    r = cli(*argv)
    _usage_error(r, command, option, f"expected a finite decimal number, got {argv[-1]!r}")


@pytest.mark.parametrize("pool, problem", [
    ("100000000000", "must be at most 200000, got 100000000000"),  # before: MemoryError, exit 1
    ("0", "must be at least 1, got 0"),
    ("2e3", "expected a whole number, got '2e3'"),
])
def test_plan_pool(cli, tmp_path, pool, problem):
    out = tmp_path / "plan.csv"
    r = cli("plan", "builtin:puma560", "-n", 12, "-o", out, "--pool", pool)
    _usage_error(r, "plan", "--pool", problem)
    assert not out.exists()


@pytest.mark.parametrize("command", ["calibrate", "analyze", "plan"])
@pytest.mark.parametrize("argv, option, problem", [
    (("--sigma-position-um", "nan"), "--sigma-position-um",
     "expected a finite decimal number, got 'nan'"),
    (("--sigma-position-um", "0"), "--sigma-position-um",
     "must be at least 0.001 and at most 1e+12, got 0"),
    (("--sigma-position-um", "1e-6"), "--sigma-position-um",  # a picometre: accepted before
     "must be at least 0.001 and at most 1e+12, got 1e-6"),
    (("--sigma-rotation-urad", "1e300"), "--sigma-rotation-urad",
     "must be at least 0.001 and at most 1e+12, got 1e300"),
    (("--sigma-rotation-urad=-inf",), "--sigma-rotation-urad",
     "expected a finite decimal number, got '-inf'"),
])
def test_sigma_options(cli, tmp_path, data, command, argv, option, problem):
    out = tmp_path / "out.csv"
    takes = {"calibrate": (data, "-o", out), "analyze": (data,), "plan": ("-n", 5, "-o", out)}
    r = cli(command, "builtin:puma560", *takes[command], *argv)
    _usage_error(r, command, option, problem)
    assert not out.exists()


@pytest.mark.parametrize("text, value", [("7", 7), ("+7", 7), (" 12 ", 12), ("0", 0)])
def test_integer_parser_accepts_plain_decimals(text, value):
    assert arguments.nonnegative_int(text) == value


@pytest.mark.parametrize("text, value", [("1.5", 1.5), ("-2e-3", -0.002), (".5", 0.5),
                                         ("3.", 3.0), ("1E3", 1000.0)])
def test_number_parser_accepts_plain_decimals(text, value):
    assert arguments.number()(text) == value


@pytest.mark.parametrize("text", ["nan", "NaN", "inf", "-Infinity", "1_0", "0x10", "١", "１",
                                  "", "1e400", "1,5"])
def test_number_parser_refuses_anything_else(text):
    with pytest.raises(argparse.ArgumentTypeError, match="expected a finite decimal number"):
        arguments.number()(text)


def test_number_parser_bounds():
    assert arguments.number(0.0, above=True)("1e-300") == 1e-300
    with pytest.raises(argparse.ArgumentTypeError, match="^must be above 0, got 0$"):
        arguments.number(0.0, above=True)("0")
    with pytest.raises(argparse.ArgumentTypeError, match="^must be at least 0, got -0.5$"):
        arguments.nonnegative_float("-0.5")


def test_an_absurd_value_in_a_data_file_names_the_file_and_line(cli, tmp_path, data):
    lines = data.read_text().splitlines()
    cells = lines[3].split(",")
    cells[7] = "1e308"  # y of line 4
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines[:3] + [",".join(cells)] + lines[4:]) + "\n")
    for argv in (("calibrate", "builtin:puma560", bad, "-o", tmp_path / "cal.yaml"),
                 ("validate", "builtin:puma560", bad), ("analyze", "builtin:puma560", bad)):
        r = cli(*argv)
        assert r.code == 2, r.err  # before: "inf mm" (validate), "collinear" (calibrate)
        errors = [ln for ln in r.err_lines if ln.startswith("poecal: error:")]
        assert errors == [f"poecal: error: {bad}: line 4: position (y) is 1e+308, beyond ±1e+06"]
        assert "RuntimeWarning" not in r.err and "overflow" not in r.err
    assert not (tmp_path / "cal.yaml").exists()


# -- issue 12 red-team round ---------------------------------------------------------------
@pytest.mark.parametrize("gravity, size", [("0,0,0", "0"), ("1e-30,0,0", "1e-30"),
                                           ("0,0,-500", "500")])
def test_compliance_refuses_an_unphysical_gravity(cli, tmp_path, data, gravity, size):
    out = tmp_path / "cal.yaml"
    r = cli("calibrate", "builtin:puma560", data, "-o", out, "--terms", "compliance",
            "--gravity", gravity)
    # before: 0,0,0 fitted no compliance silently; 1e-30 gave a compliance of -2e24
    assert r.code == 2 and not out.exists()
    assert r.err_lines == ["poecal: error: --gravity: compliance terms need a gravity vector of "
                           f"0.1 to 100 m/s^2 (e.g. 0,0,-9.81), got {size} m/s^2"]


def test_gravity_without_compliance_is_left_alone(cli, tmp_path, data):
    r = cli("calibrate", "builtin:puma560", data, "-o", tmp_path / "cal.yaml", "-q",
            "--gravity", "0,0,0")
    assert r.code == 0, r.err


@pytest.mark.parametrize("command", ["simulate", "plan"])
def test_an_absurd_model_is_named_when_its_points_are_out_of_range(cli, tmp_path, command):
    import poecal
    model = poecal.robots.load("ur10")
    big = model.replace(markers=(poecal.Marker("smr1", (9.9e8, 0.0, 0.0)),) + model.markers[1:])
    path = tmp_path / "big.yaml"
    poecal.dump_model(big, path)
    out = tmp_path / "out.csv"
    argv = ("-n", "12") if command == "plan" else ()
    r = cli(command, path, "-o", out, *argv)
    assert r.code == 2 and not out.exists()
    # before: "poecal: error: row 0: position (x) is 4.03204e+07, beyond ±1e+06" (no file)
    assert r.err_lines[-1].startswith(f"poecal: error: {path}: markers.smr1: the model predicts "
                                      "points no measurement can hold (row 0: position (x) is ")
    assert r.err_lines[-1].endswith("its largest value is 9.9e+08 m: a huge or mistyped number?")


@pytest.mark.parametrize("command, argv", [
    ("simulate", ("-o", "out.csv", "--markers", "smr1,smr1")),
    ("plan", ("-o", "out.csv", "-n", "12", "--markers", "smr1,smr2,smr1")),
])
def test_a_repeated_marker_name_is_refused(cli, tmp_path, monkeypatch, command, argv):
    monkeypatch.chdir(tmp_path)
    r = cli(command, "builtin:ur10", *argv)
    assert r.code == 2 and not (tmp_path / "out.csv").exists()  # before: every reading twice
    assert r.err_lines == ["poecal: error: --markers: 'smr1' given twice"]


def test_demo_memory_check_blames_the_option_that_is_too_large(cli, tmp_path):
    out = tmp_path / "demo"
    r = cli("demo", "-o", out, "--holdout-poses", "100000000")
    assert r.code == 2 and not out.exists()
    assert r.err_lines[-1].startswith("poecal: error: --holdout-poses: "), r.err  # was --poses


def test_simulate_one_station_is_the_datas_own_frame(cli, tmp_path):
    out = tmp_path / "one.csv"
    r = cli("simulate", "builtin:puma560", "-o", out, "--poses", "5", "--stations", "1", "-q")
    assert r.code == 0, r.err
    assert "station" not in out.read_text().splitlines()[0].split(",")
