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
from poecal.calibration.identification.nongeometric import with_unit_load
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


# §5: joint sigmas of the wrong count name the option -----------------------------------

def test_sigma_joint_of_the_wrong_count_names_the_option_and_the_model(cli, tmp_path,
                                                                       puma_csv):
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.yaml",
            "--sigma-joint-urad", "1,2")
    assert r.code == 2, r.err
    assert r.err_lines == ["poecal: error: --sigma-joint-urad: joint sigmas: expected 1 or 6 "
                           "values, got 2 (one value, or one per joint of PUMA 560 (Corke, "
                           "standard DH))"]
    assert not (tmp_path / "c.yaml").exists()


@pytest.mark.parametrize("command", ["calibrate", "analyze"])
@pytest.mark.parametrize("option", ["--sigma-position-um", "--sigma-rotation-urad"])
def test_every_sigma_option_is_range_checked_naming_it(cli, tmp_path, puma_csv, command,
                                                       option):
    out = ["-o", tmp_path / "c.yaml"] if command == "calibrate" else []
    r = cli(command, "builtin:puma560", puma_csv, *out, option, "1e300")
    assert r.code == 2, r.err
    assert r.err_lines == [f"poecal: error: {command}: {option}: must be at least 0.001 and at "
                           f"most 1e+12, got 1e300 (see 'poecal {command} --help')"]


# §3: a load too light to bend a joint is refused, like gravity 1e-30 ---------------------

LIGHT = ("compliance terms need a payload of at least 0.001 kg: a lighter load bends no "
         "joint measurably, so its compliance is not identifiable; got {} kg (give the mass "
         "in kg)")


@pytest.mark.parametrize("mass, shown", [("1e-300", "1e-300"), ("1e-30", "1e-30"),
                                         ("0.0009", "0.0009")])
@pytest.mark.parametrize("terms", [("--terms", "compliance"), ("--select",)])
def test_a_payload_too_light_for_compliance_is_refused(cli, tmp_path, puma_csv, mass, shown,
                                                       terms):
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.yaml", *terms,
            f"--payload={mass}@0,0,0")
    assert r.code == 2, r.err
    assert r.err_lines == ["poecal: error: --payload: " + LIGHT.format(shown)]
    assert not (tmp_path / "c.yaml").exists()


def test_a_gram_payload_is_taken_and_compliance_is_fitted(cli, tmp_path, puma_csv):
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.yaml", "-q",
            "--terms", "compliance", "--payload=1e-3@0,0,0", "--json", tmp_path / "s.json")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "s.json").read_text())
    assert [p["parameter"] for p in s["parameter_table"] if ": compliance" in p["parameter"]] \
        == ["joint j2: compliance (rad per N m)", "joint j3: compliance (rad per N m)"]


def test_a_light_payload_without_compliance_is_left_alone(cli, tmp_path, puma_csv):
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.yaml", "-q",
            "--payload=1e-300@0,0,0")
    assert r.code == 0, r.err


def test_python_refuses_loads_too_light_for_compliance(bent_data):
    nominal, meas, _ = bent_data
    light = poecal.with_payload(nominal, 1e-300, [0, 0, 0])
    expect = ("PUMA 560 (Corke, standard DH): loads: compliance terms need loads of at least "
              "0.001 kg in all (a lighter load bends no joint measurably, so its compliance is "
              "not identifiable), got 1e-300 kg: 'payload' (1e-300 kg); give the load in kg "
              "(--payload KG@X,Y,Z; Python: with_payload(model, kg, point))")
    with pytest.raises(poecal.ModelError) as e:
        poecal.calibrate(light, meas, terms="compliance")
    assert str(e.value) == expect
    with pytest.raises(poecal.ModelError) as e:
        poecal.select_terms(light, meas)
    assert str(e.value) == expect
    poecal.calibrate(light, meas)  # geometric only: the load plays no part


# §3: negative compliances are flagged with their likely cause ---------------------------

@pytest.fixture(scope="module")
def negative_csv(tmp_path_factory):
    """A PUMA whose joint 3 'bends' against its torque (what a gear error in step with
    the load looks like to the compliance term): its compliance fits negative."""
    d = tmp_path_factory.mktemp("negative")
    true = with_unit_load(poecal.robots.load("puma560"))
    c = np.zeros(6)
    c[1], c[2] = 4e-5, -6e-5
    true = true.replace(joint_errors=true.joint_errors.replace(compliance=c))
    rng = np.random.default_rng(7)
    nominal = poecal.robots.load("puma560")
    meas = simulate_measurements(true, random_configurations(nominal, 60, rng), rng)
    poecal.dump_measurements(meas, nominal, d / "neg.csv")
    return d / "neg.csv"


NEGATIVE = ("joint j3's compliance came out negative (-57.9 ± 2.3 µrad/(N m), 25.3 standard "
            "errors below 0), which no joint can be: the term is absorbing an error the model "
            "does not have, most likely gear transmission error or backlash of joint j3 (fit "
            "--terms compliance,harmonics1, or let --select choose), or the loads vary too "
            "little over these data to tell it from the geometry (vary the arm's posture "
            "against gravity, give the real --payload)")


def test_a_negative_compliance_is_flagged_in_output_summary_and_report(cli, tmp_path,
                                                                      negative_csv):
    r = cli("calibrate", "builtin:puma560", negative_csv, "-o", tmp_path / "c.yaml",
            "--terms", "compliance", "--json", tmp_path / "s.json", "--report",
            tmp_path / "r.html")
    assert r.code == 0, r.err
    assert r.err_lines == ["poecal: warning: " + NEGATIVE]
    lines = r.out.splitlines()
    at = lines.index("compliance (per N m of the unit load at the wrist centre: it absorbs "
                     "the real masses):")
    assert lines[at + 1] == "  joint j2: +39.5 ± 1 µrad/(N m)"
    assert lines[at + 2] == ("  joint j3: -57.9 ± 2.3 µrad/(N m)  NEGATIVE: physically "
                             "impossible (see the warning)")
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["warnings"] == [NEGATIVE]
    html = (tmp_path / "r.html").read_text()
    assert "Warning: joint j3&#x27;s compliance came out negative" in html
    assert html.count("(negative: physically impossible, see the warning)") == 1


def test_a_compliance_negative_within_noise_is_marked_not_warned():
    from poecal.calibration.fit.compliance_notes import compliance_lines, compliance_of
    rng = np.random.default_rng(2)  # j2 fits at -0.45 ± 0.99 µrad/(N m)
    nominal = poecal.robots.load("puma560")  # no compliance at all: both fit near 0
    meas = simulate_measurements(with_unit_load(nominal), random_configurations(nominal, 60,
                                                                                rng), rng)
    res = poecal.calibrate(nominal, meas, terms="compliance")
    joints = {j.name: j for j in compliance_of(res) if j.estimated}
    assert set(joints) == {"j2", "j3"}
    neg = [j for j in joints.values() if j.negative]
    assert neg and all(-2 * j.std_error < j.value < 0 for j in neg)
    assert res.warnings == []
    text = "\n".join(compliance_lines(res))
    for j in neg:
        assert (f"  joint {j.name}: {j.text()}  negative but within 2 standard errors of 0: "
                "stiffer than these data resolve (too little load variation), read as 0") in text


# §8: the compliance output names the joints it skips, and why ---------------------------

def test_the_compliance_output_names_the_joints_it_skips(cli, tmp_path, puma_csv):
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.yaml",
            "--terms", "compliance", "--report", tmp_path / "r.html")
    assert r.code == 0, r.err
    skipped = [ln for ln in r.out.splitlines() if ln.startswith("  not estimated for")]
    assert len(skipped) == 1, r.out
    assert skipped[0].startswith("  not estimated for joints j1, j4, j5, j6: their gravity "
                                 "torque changes by at most ")
    assert skipped[0].endswith("N m): axes along gravity or through the loads they carry, so "
                               "a compliance cannot be told from a zero offset")
    html = (tmp_path / "r.html").read_text()
    for j in ("j1", "j4", "j5", "j6"):
        assert f"<li>joint {j}&#x27;s compliance is not estimated: its gravity torque" in html


# §5: convert --to offsets --data with too few readings names --data and the file ---------

@pytest.fixture(scope="module")
def calibrated_puma(tmp_path_factory, puma_csv):
    d = tmp_path_factory.mktemp("cal")
    from poecal.cli.main import main
    assert main(["calibrate", "builtin:puma560", str(puma_csv), "-o", str(d / "cal.yaml"),
                 "-q"]) == 0
    return d / "cal.yaml"


def test_offsets_with_too_few_readings_name_data_and_the_file(cli, tmp_path, puma_csv,
                                                              calibrated_puma):
    two = tmp_path / "two.csv"
    two.write_text("".join(puma_csv.read_text().splitlines(keepends=True)[:3]))
    r = cli("convert", calibrated_puma, tmp_path / "o.offsets.yaml", "--to", "offsets",
            "--nominal", "builtin:puma560", "--data", two)
    assert r.code == 2, r.err
    assert r.err_lines == [f"poecal: error: {two}: --data: 2 distinct configurations give 12 "
                           "pose equations, fewer than the 16 parameters the offsets fit "
                           "determines (joint offsets, base and tool frames): give at least 3 "
                           "distinct configurations"]
    assert not (tmp_path / "o.offsets.yaml").exists()


def test_python_offsets_with_too_few_configurations_say_so(calibrated_puma):
    from poecal.exports import controller_offsets
    cal = poecal.load_any_model(calibrated_puma)
    with pytest.raises(poecal.IdentifiabilityError) as e:
        controller_offsets(cal, poecal.robots.load("puma560"), np.zeros((1, 6)))
    assert e.value.where == "configurations"
    assert str(e.value).startswith("configurations: 1 distinct configuration gives 6 pose "
                                   "equations, fewer than the 16 parameters")


# §8: the offsets' figures are an approximation's error, not a failed check --------------

def test_offsets_say_how_closely_they_reproduce_the_model(cli, tmp_path, puma_csv,
                                                          calibrated_puma):
    r = cli("convert", calibrated_puma, tmp_path / "o.offsets.yaml", "--to", "offsets",
            "--nominal", "builtin:puma560", "--data", puma_csv)
    assert r.code == 0, r.err
    lines = r.out.splitlines()
    assert lines[0] == (f"wrote 'PUMA 560 (Corke, standard DH)' (6 joints) to "
                        f"{tmp_path / 'o.offsets.yaml'}: joint offsets with base and tool "
                        "frames for a controller")
    assert "checked by FK" not in r.out
    acc = poecal.io.read_document(tmp_path / "o.offsets.yaml")["accuracy"]
    o, nom = acc["offsets"], acc["nominal"]
    assert lines[1] == (f"offsets + base + tool keep {acc['kept_percent']:.3g}% of the "
                        "correction: they reproduce the calibrated model to within "
                        f"{o['position_max_mm']:.3g} mm, {o['rotation_max_mrad']:.3g} mrad "
                        f"({o['position_rms_mm']:.3g} mm RMS) over the 40 distinct "
                        "configurations given, the approximation's error (what a "
                        "controller's nominal kinematics with offsets cannot absorb), not a "
                        "failed check")
    assert lines[2].startswith(f"the nominal is {nom['position_rms_mm']:.3g} mm RMS from the "
                               "calibrated model there: both figures are of the tool point "
                               "against the calibrated model, where calibrate's 'nominal' row "
                               "is the nominal's error against the measurements")


# §8: DH/MDH tables beyond the robot's reach are refused by default ----------------------

@pytest.mark.parametrize("name, kind", [("o.dh.yaml", "DH"), ("o.mdh.yaml", "modified DH")])
def test_a_dh_table_beyond_the_reach_is_refused_naming_hayati(cli, tmp_path, calibrated_puma,
                                                              name, kind):
    r = cli("convert", calibrated_puma, tmp_path / name)
    assert r.code == 2, r.err
    assert len(r.err_lines) == 1
    msg = r.err_lines[0]
    assert msg.startswith(f"poecal: error: {tmp_path / name}: the {kind} parameters of j2, j3 "
                          "would be beyond the robot's reach (up to ")
    assert msg.endswith(" m): their axes are nearly parallel, where DH is singular, and any "
                        "rounding of such a table (a controller's single precision, a "
                        "printout) ruins it; write --to hayati (NAME.hayati.yaml), which keeps "
                        "them small, or --allow-beyond-reach to write this table anyway "
                        "(Python: to=\"hayati\", allow_beyond_reach=True); nothing was written")
    assert not (tmp_path / name).exists()
    # Hayati rows keep them small; --allow-beyond-reach writes the table, warned
    r = cli("convert", calibrated_puma, tmp_path / "o.hayati.yaml")
    assert r.code == 0 and r.err == "", r.err
    far = max(max(abs(x.d), abs(x.a)) for x in poecal.load_dh(tmp_path / "o.hayati.yaml").rows)
    assert far < 2.0
    r = cli("convert", calibrated_puma, tmp_path / name, "--allow-beyond-reach")
    assert r.code == 0 and "written as asked (--allow-beyond-reach)" in r.err, r.err
    far = max(max(abs(x.d), abs(x.a)) for x in poecal.load_dh(tmp_path / name).rows)
    assert far > 10.0


def test_calibrate_refuses_a_dh_output_beyond_the_reach_too(cli, tmp_path, puma_csv):
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.dh.yaml", "-q")
    assert r.code == 2 and "write --to hayati" in r.err, r.err
    assert not (tmp_path / "c.dh.yaml").exists()
    r = cli("calibrate", "builtin:puma560", puma_csv, "-o", tmp_path / "c.dh.yaml", "-q",
            "--allow-beyond-reach")
    assert r.code == 0 and (tmp_path / "c.dh.yaml").exists(), r.err


def test_select_and_calibrate_print_the_same_before_figures(cli, tmp_path, bent_data):
    """The same on the command line: the summaries' and the printed 'nominal' rows."""
    nominal, meas, hold = bent_data
    poecal.dump_measurements(meas, nominal, tmp_path / "data.csv")
    poecal.dump_measurements(hold, nominal, tmp_path / "hold.csv")
    runs = {}
    for name, how in (("select", ("--select",)), ("calibrate", ("--terms", "compliance"))):
        r = cli("calibrate", "builtin:puma560", tmp_path / "data.csv", "--holdout",
                tmp_path / "hold.csv", "-o", tmp_path / f"{name}.yaml", *how, "--json",
                tmp_path / f"{name}.json")
        assert r.code == 0, r.err
        rows = [ln for ln in r.out.splitlines() if "nominal (base registered)" in ln]
        runs[name] = (json.loads((tmp_path / f"{name}.json").read_text()), rows)
    (sel, sel_rows), (cal, cal_rows) = runs["select"], runs["calibrate"]
    assert len(sel_rows) == 2 and sel_rows == cal_rows  # calibration and held-out rows
    for key in ("before", "before_unregistered"):
        for part in (sel, sel["holdout"]):
            ref = cal if part is sel else cal["holdout"]
            assert part[key]["position_rms"] == pytest.approx(ref[key]["position_rms"],
                                                              rel=SAME)
