"""Honest numbers where users look (issue 12, part 4): what calibrate, validate and
analyze print, write to the JSON summary and show in the report must not mislead.

Non-convergence is a warning (an error with --strict); the "nominal" row is the
nominal model with its base registered; validate --register refits the base
alone; frames the data cannot determine are named; outliers are judged against
the a posteriori scale and a variance factor far from 1 is warned; analyze exits
3 on deficient data; the messages of rank-0 and collinear data name the file.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import poecal
from poecal.cli.demo import demo_robot


def _write(meas, model, path):
    poecal.dump_measurements(meas, model, path)
    return path


@pytest.fixture(scope="module")
def tracker(tmp_path_factory):
    """A PUMA 560 1.9 m from a simulated tracker (3 reflectors), a held-out set and the
    calibrated model, as files."""
    d = tmp_path_factory.mktemp("numbers")
    nominal = demo_robot("puma560")
    sim = poecal.simulate_calibration(nominal, 40, np.random.default_rng(7), kind="position",
                                      n_holdout=30)
    _write(sim.measurements, nominal, d / "data.csv")
    _write(sim.holdout, nominal, d / "check.csv")
    poecal.dump_model(nominal, d / "nominal.yaml")
    res = poecal.calibrate(nominal, sim.measurements)
    poecal.dump_model(res.model, d / "calibrated.yaml")
    return d, nominal, sim, res


# -- 1. non-convergence ------------------------------------------------------------------

def test_a_fit_that_does_not_converge_warns_even_with_quiet(cli, tracker, tmp_path):
    d = tracker[0]
    r = cli("calibrate", d / "nominal.yaml", d / "data.csv", "-o", tmp_path / "cal.yaml",
            "--max-iterations", "1", "-q", "--json", tmp_path / "s.json")
    assert r.code == 0 and r.out == ""
    assert r.err_lines == [
        "poecal: warning: the fit did not converge in 1 iteration (maximum number of "
        "iterations reached): the calibrated model may be short of the best fit; raise "
        "--max-iterations, or look for gross errors in the data (a robust --loss)"]
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["converged"] is False and s["iterations"] == 1
    assert s["warnings"] == [r.err_lines[0].removeprefix("poecal: warning: ")]


def test_strict_makes_non_convergence_exit_2_and_write_nothing(cli, tracker, tmp_path):
    d = tracker[0]
    r = cli("calibrate", d / "nominal.yaml", d / "data.csv", "-o", tmp_path / "cal.yaml",
            "--max-iterations", "1", "--strict", "--json", tmp_path / "s.json")
    assert r.code == 2
    assert r.err_lines == [f"poecal: error: {d / 'data.csv'}: --strict: the fit did not "
                           "converge in 1 iteration (maximum number of iterations reached): "
                           "the calibrated model may be short of the best fit; raise "
                           "--max-iterations, or look for gross errors in the data (a robust "
                           "--loss)"]
    assert list(tmp_path.iterdir()) == []
    # a fit that converges passes --strict, without a warning
    r = cli("calibrate", d / "nominal.yaml", d / "data.csv", "-o", tmp_path / "cal.yaml",
            "--strict", "-q")
    assert r.code == 0 and r.err == "" and (tmp_path / "cal.yaml").exists()


def test_the_report_shows_the_warning(cli, tracker, tmp_path):
    d = tracker[0]
    r = cli("calibrate", d / "nominal.yaml", d / "data.csv", "-o", tmp_path / "cal.yaml",
            "--max-iterations", "1", "-q", "--report", tmp_path / "r.html")
    assert r.code == 0
    html = (tmp_path / "r.html").read_text()
    assert "<p class=headline>Warning: the fit did not converge in 1 iteration" in html


# -- 2. the nominal row after base registration ------------------------------------------

def test_nominal_row_is_the_registered_nominal_and_the_raw_figure_is_kept(cli, tracker,
                                                                         tmp_path):
    """The tracker data of a robot 1.9 m away calibrated from the built-in model (its base
    at the origin): the nominal row was 1.9e3 mm; now it is the nominal geometry's own
    error, and says so."""
    d, nominal, sim, _ = tracker
    r = cli("calibrate", "builtin:puma560", d / "data.csv", "-o", tmp_path / "cal.yaml",
            "--holdout", d / "check.csv", "--json", tmp_path / "s.json")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["registered"] is True
    raw, reg = s["before_unregistered"]["position_rms"], s["before"]["position_rms"]
    assert 1.5 < raw < 2.5  # metres: the base frame as given is 1.9 m off
    # the registered nominal: the robot's centimetre-level errors, not the tracker's distance
    builtin = poecal.robots.load("puma560")
    registered = poecal.refit_base(builtin, sim.measurements)
    assert 2e-3 < reg < 0.1 and reg < 0.05 * raw
    assert reg == pytest.approx(poecal.validate(registered, sim.measurements).position_rms,
                                rel=0.05)
    assert s["holdout"]["before_unregistered"]["position_rms"] > 1.5
    assert s["holdout"]["before"]["position_rms"] < 0.1
    rows = {ln.split("  ")[0].strip(): ln for ln in r.out.splitlines()}
    assert f"{reg * 1e3:.3g} mm" in rows["nominal (base registered)"]
    assert "held-out nominal (base registered)" in rows
    assert "e+03 mm" not in r.out


def test_a_nominal_that_needs_no_registration_keeps_its_plain_row(cli, tracker, tmp_path):
    d = tracker[0]
    r = cli("calibrate", d / "nominal.yaml", d / "data.csv", "-o", tmp_path / "cal.yaml",
            "--json", tmp_path / "s.json")
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["registered"] is False and s["before_unregistered"] is None
    assert r.out.splitlines()[1].startswith("nominal  ")


# -- 3. validate --register -------------------------------------------------------------

def _moved(meas, T):
    """The same readings seen from a tracker moved by ``T``."""
    p = np.einsum("ij,nj->ni", T[:3, :3], meas.positions) + T[:3, 3]
    return poecal.Measurements.from_positions(meas.q, p, meas.marker,
                                              sigma_position=meas.sigma_position)


def test_validate_register_refits_the_base_of_a_moved_tracker(cli, tracker, tmp_path):
    d, nominal, sim, res = tracker
    T = poecal.se3.from_rotation_translation(poecal.so3.exp(np.array([0.02, -0.05, 0.3])),
                                             np.array([0.25, -0.15, 0.05]))
    moved = _write(_moved(sim.holdout, T), nominal, tmp_path / "moved.csv")
    plain = cli("validate", d / "calibrated.yaml", d / "check.csv", "--json",
                tmp_path / "plain.json")
    e0 = json.loads((tmp_path / "plain.json").read_text())["errors"]["position_rms"]
    assert e0 < 0.1e-3  # the calibrated model is right: tracker noise
    off = cli("validate", d / "calibrated.yaml", moved, "--json", tmp_path / "off.json")
    assert plain.code == off.code == 0
    assert json.loads((tmp_path / "off.json").read_text())["errors"]["position_rms"] > 0.1
    r = cli("validate", d / "calibrated.yaml", moved, "--register", "--json",
            tmp_path / "reg.json", "--report", tmp_path / "reg.html")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "reg.json").read_text())
    e = s["errors"]["position_rms"]
    assert abs(e - e0) < 0.1 * e0, (e, e0)  # the unmoved figure, to within the noise
    reg = s["registration"]
    assert reg["stations"] == [] and reg["before"]["position_rms"] > 0.1
    # the base moved with the tracker: by the shift of the robot's base origin under T
    base = res.model.base[:3, 3]
    assert reg["base_shift_m"] == pytest.approx(np.linalg.norm(T[:3, :3] @ base + T[:3, 3]
                                                               - base), abs=1e-4)
    assert reg["base_rotation_rad"] == pytest.approx(np.linalg.norm([0.02, -0.05, 0.3]),
                                                     abs=1e-4)
    assert r.out.splitlines()[-1].startswith(
        "registered: refitted the base frame to the data (nothing else); the base moved ")
    assert "Registered first: the base frame" in (tmp_path / "reg.html").read_text()
    # only the base moved: the joints and markers are the calibrated ones
    refit = poecal.refit_base(res.model, _moved(sim.holdout, T))
    assert poecal.validate(res.model, _moved(sim.holdout, T), register=True).position_rms \
        == pytest.approx(e, rel=1e-6)
    assert np.allclose(refit.screws, res.model.screws)
    assert np.allclose(refit.marker_positions, res.model.marker_positions)


# -- 4. frames the data cannot determine ------------------------------------------------

def test_reflector_data_say_the_tool_frame_was_kept_at_nominal(cli, tracker, tmp_path):
    d, nominal, sim, res = tracker
    # the hidden robot's tool frame differs from the nominal one; the fit cannot see it
    tool_error = np.linalg.norm(sim.true.home[:3, 3] - nominal.home[:3, 3])
    assert tool_error > 1e-3
    assert res.model.home[:3, 3] == pytest.approx(nominal.home[:3, 3])
    tool = next(k for k in res.kept_fixed if k["frame"] == "tool")
    assert tool == {"frame": "tool", "estimated": False, "rotation_undetermined": 3,
                    "position_undetermined": 3, "kept_at": "nominal", "matched_by": ["markers"],
                    "text": "tool frame: orientation and position not determined by these "
                            "data (a change of it is matched by the markers); kept at nominal"}
    r = cli("calibrate", d / "nominal.yaml", d / "data.csv", "-o", tmp_path / "cal.yaml",
            "--json", tmp_path / "s.json", "--report", tmp_path / "r.html")
    assert r.code == 0
    assert f"  {tool['text']}" in r.out.splitlines()
    s = json.loads((tmp_path / "s.json").read_text())
    assert tool in s["kept_fixed"]
    html = (tmp_path / "r.html").read_text()
    assert "tool (kept at nominal)" in html and f"<li>{tool['text']}</li>" in html


def test_pose_data_determine_the_tool_frame():
    nominal = poecal.robots.load("ur5")
    sim = poecal.simulate_calibration(nominal, 30, np.random.default_rng(4), kind="pose")
    res = poecal.calibrate(nominal, sim.measurements)
    assert [k["frame"] for k in res.kept_fixed] == ["base"]  # folded into the joint axes
    assert res.kept_fixed[0]["rotation_undetermined"] == 3
    assert res.kept_fixed[0]["matched_by"] == ["joint axes", "tool frame"]
    off = poecal.calibrate(nominal, sim.measurements, parameters="offsets", check_fit=False)
    tool = next(k for k in off.kept_fixed if k["frame"] == "tool")
    # a turn of the tool about the last axis is the last joint's offset; the rest is left out
    assert (tool["estimated"], tool["rotation_undetermined"], tool["position_undetermined"]) \
        == (False, 1, 0)
    assert tool["text"] == ("tool frame: not in the 'offsets' parameter set; kept at nominal "
                            "(1 of 3 orientation directions of it the data could not determine "
                            "anyway: a change of it is matched by the joint offsets)")


def test_large_data_are_analysed_on_a_sample_with_the_same_answer(monkeypatch):
    """Above MAX_ROWS readings the null spaces come from evenly spaced readings; the
    answer is the one the whole data give (it cost 5 s on 100k poses before)."""
    from poecal.calibration.identifiability import undetermined

    nominal = poecal.robots.load("ur5")
    sim = poecal.simulate_calibration(nominal, 1500, np.random.default_rng(5),
                                      kind="position")
    assert len(sim.measurements) > undetermined.MAX_ROWS
    res = poecal.calibrate(nominal, sim.measurements)
    sampled = res.kept_fixed
    monkeypatch.setattr(undetermined, "MAX_ROWS", 10**9)
    res.__dict__.pop("kept_fixed")
    assert res.kept_fixed == sampled
    assert [k["frame"] for k in sampled][:2] == ["tool", "base"]
    assert sampled[0]["rotation_undetermined"] == 3 and sampled[0]["position_undetermined"] == 3


# -- 5. outliers against the a posteriori scale -----------------------------------------

@pytest.mark.filterwarnings("ignore:.*outside the model.s limits")
def test_camera_data_with_tracker_sigmas_are_not_all_outliers(shared_dir, root):
    import importlib.util

    spec = importlib.util.spec_from_file_location("franka_camera",
                                                  root / "examples" / "franka_camera.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    model = mod.starting_model()
    meas = poecal.load_measurements(shared_dir / "data/franka-camera/camera_in_board.csv", model)
    res = poecal.calibrate(model, meas)  # default sigmas: a laser tracker's 10 µm, 0.1 mrad
    assert res.variance_factor > 1e3
    assert len(res.outliers) <= 5  # was all 114
    assert np.all(res.scaled_errors > 3)  # every reading is beyond 3 a priori sigmas
    assert res.outlier_scale == pytest.approx(np.sqrt(res.variance_factor), rel=0.2)
    (w,) = res.warnings
    assert w.startswith(f"the variance factor is {res.variance_factor:.3g}, far from 1")
    fp = np.sqrt(res.variance_components["position"]) * 10
    fr = np.sqrt(res.variance_components["rotation"]) * 100
    assert w.endswith(f"about --sigma-position-um {fp:.3g} (now 10) and "
                      f"--sigma-rotation-urad {fr:.3g} (now 100)")
    assert 300 < fp < 3000  # camera noise: about a millimetre
    d = res.as_dict()
    assert d["variance_factor_ok"] is False and d["warnings"] == [w]
    assert d["outlier_scale"] == res.outlier_scale


def test_injected_gross_outliers_are_exactly_the_ones_flagged():
    nominal = poecal.robots.load("ur5")
    sim = poecal.simulate_calibration(nominal, 60, np.random.default_rng(11), kind="position")
    meas = sim.measurements
    bad = np.array([7, 50, 133])
    p = np.array(meas.positions)
    p[bad] += np.array([[2e-3, 0, 0], [0, -3e-3, 0], [0, 0, 2.5e-3]])
    dirty = poecal.Measurements.from_positions(meas.q, p, meas.marker,
                                               sigma_position=meas.sigma_position)
    res = poecal.calibrate(nominal, dirty)
    assert res.outliers.tolist() == bad.tolist()
    # the scale of the good readings, not the one the gross errors inflate
    assert 1 < res.outlier_scale < 0.3 * np.sqrt(res.variance_factor)
    clean = poecal.calibrate(nominal, meas)
    assert clean.outliers.tolist() == [] and clean.warnings == []
    # with sigmas ten times too small the same three, and a warning
    small = poecal.calibrate(nominal, poecal.Measurements.from_positions(
        meas.q, p, meas.marker, sigma_position=meas.sigma_position / 10))
    assert small.outliers.tolist() == bad.tolist()
    assert small.warnings and "the sigma_position column times" in small.warnings[0]


def test_calibrate_prints_the_variance_factor(cli, tracker, tmp_path):
    d = tracker[0]
    r = cli("calibrate", d / "nominal.yaml", d / "data.csv", "-o", tmp_path / "cal.yaml",
            "--json", tmp_path / "s.json")
    s = json.loads((tmp_path / "s.json").read_text())
    assert (f"variance factor {s['variance_factor']:.3g}; 0 outliers (beyond 3 a posteriori "
            "sigmas)") in r.out


# -- 6. analyze's exit status -------------------------------------------------------------

def test_analyze_exits_3_on_deficient_data(cli, tracker, tmp_path):
    d, nominal, sim, _ = tracker
    q = np.array(sim.measurements.q)
    q[:, 4] = 0.3  # joint 5 never moves
    stuck = poecal.Measurements.from_positions(q, sim.measurements.positions,
                                               sim.measurements.marker)
    _write(stuck, nominal, tmp_path / "stuck.csv")
    r = cli("analyze", d / "nominal.yaml", tmp_path / "stuck.csv", "-q")
    assert (r.code, r.out, r.err) == (3, "", "")
    r = cli("analyze", d / "nominal.yaml", tmp_path / "stuck.csv", "--json", "-")
    assert r.code == 3 and json.loads(r.out)["data_deficient"] is True
    assert cli("analyze", d / "nominal.yaml", d / "data.csv", "-q").code == 0


# -- 7. messages name the data file -----------------------------------------------------

def test_collinear_registration_names_the_file_and_lines(cli, tracker, tmp_path):
    d, nominal, sim, _ = tracker
    m = sim.measurements
    one = np.flatnonzero(m.marker == 0)[:1].repeat(40)  # one reflector at one configuration
    same = poecal.Measurements.from_positions(m.q[one], m.positions[one], m.marker[one])
    path = _write(same, nominal, tmp_path / "same.csv")
    r = cli("calibrate", d / "nominal.yaml", path, "-o", tmp_path / "cal.yaml", "--register")
    assert r.code == 2
    assert r.err_lines == [
        f"poecal: error: {path}: lines 2-41: cannot register the model to the data: the "
        "measured points are collinear (all 40 readings); the base frame needs points that "
        "are not on one line: measure more varied configurations, or do not register the "
        "base first (--no-register)"]


def test_no_identifiable_parameter_names_the_file(cli, tmp_path):
    joint = poecal.Joint("spin", "revolute", np.array([0, 0, 1.0, 0, 0, 0]))
    model = poecal.RobotModel(joints=(joint,), home=np.eye(4), name="spinner",
                              markers=(poecal.Marker("top", np.array([0, 0, 0.1])),))
    poecal.dump_model(model, tmp_path / "spinner.yaml")
    q = np.linspace(-1, 1, 12)[:, None]
    meas = poecal.Measurements.from_positions(q, np.tile([0, 0, 0.1], (12, 1)),
                                              np.zeros(12, int))
    path = _write(meas, model, tmp_path / "on-axis.csv")
    r = cli("calibrate", tmp_path / "spinner.yaml", path, "-o", tmp_path / "cal.yaml",
            "--parameters", "offsets", "--no-register")
    assert r.code == 2
    assert r.err_lines == [f"poecal: error: {path}: no parameter is identifiable from these "
                           "data"]


def test_validate_register_refits_a_moved_station_too(cli, tmp_path):
    nominal = poecal.robots.load("ur10")
    sim = poecal.simulate_calibration(nominal, 45, np.random.default_rng(3), kind="position",
                                      n_holdout=45, stations=3)
    res = poecal.calibrate(nominal, sim.measurements)
    poecal.dump_model(res.model, tmp_path / "cal.yaml")
    held = sim.holdout
    ref = held.station_names[int(held.station[0])]
    other = next(n for n in held.station_names if n != ref)
    rows = held.station == held.station_names.index(other)
    T = poecal.se3.from_rotation_translation(poecal.so3.exp(np.array([0, 0, 0.2])),
                                             np.array([0.3, 0.1, 0.0]))
    p = np.array(held.positions)
    p[rows] = p[rows] @ T[:3, :3].T + T[:3, 3]  # that station stood elsewhere this time
    moved = poecal.Measurements.from_positions(held.q, p, held.marker, station=held.station,
                                               station_names=held.station_names,
                                               sigma_position=held.sigma_position)
    _write(held, res.model, tmp_path / "held.csv")
    _write(moved, res.model, tmp_path / "moved.csv")
    e0 = poecal.validate(res.model, held).position_rms
    assert poecal.validate(res.model, moved).position_rms > 0.05
    r = cli("validate", tmp_path / "cal.yaml", tmp_path / "moved.csv", "--register", "--json",
            tmp_path / "s.json")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "s.json").read_text())
    assert abs(s["errors"]["position_rms"] - e0) < 0.1 * e0, (s["errors"], e0)
    assert s["registration"]["stations"] == sorted(set(held.station_names) - {ref},
                                                   key=held.station_names.index)
    assert f"and the poses of stations {', '.join(s['registration']['stations'])}" in r.out


# -- issue 12 red-team round: a picometre sigma ---------------------------------------------
def test_the_smallest_sigma_keeps_the_rank(tracker):
    """One row at the smallest accepted sigma (1e-9 m) among rows at 10 µm: the rank
    stays full.  1e-12 (accepted before) made calibrate see 13 of 33 parameters."""
    _, nominal, sim, _ = tracker
    m = sim.measurements
    sp = np.full(len(m), 1e-5)
    sp[3] = 1e-9
    meas = poecal.Measurements.from_positions(m.q, m.positions, m.marker, sigma_position=sp)
    res = poecal.calibrate(nominal, meas)
    assert res.identifiability.rank == res.identifiability.expected_rank
    sp[3] = 1e-12
    with pytest.raises(poecal.DataError, match=r"^row 3: sigma_position must be positive, from "
                                                r"1e-09 to 1e\+06, got 1e-12"):
        poecal.Measurements.from_positions(m.q, m.positions, m.marker, sigma_position=sp)


def test_few_configurations_are_explained_from_the_counts(tracker):
    """3 configurations x 3 markers: not "repeated poses" (what analyze said before)."""
    _, nominal, sim, _ = tracker
    m = sim.measurements
    rows = np.flatnonzero(np.isin(m.q[:, 0], np.unique(m.q[:, 0])[:3]))
    assert len(rows) == 9
    few = m.subset(rows)
    hints = poecal.analyze(nominal, few).hints
    assert ("only 3 distinct configurations among 9 measurements (3 markers read at each): "
            "readings at the same configuration add no joint geometry; measure at least 12 "
            "different configurations") in hints
    again = m.subset(np.r_[rows, rows[:2]])
    assert any(h.startswith("only 3 distinct configurations among 11 measurements (3 markers "
                            "read at each; 2 repeated readings)")
               for h in poecal.analyze(nominal, again).hints)


def test_validate_hints_at_register_for_an_error_beyond_the_reach(cli, tracker, tmp_path):
    d, nominal, sim, _ = tracker
    m = sim.holdout
    moved = poecal.Measurements.from_positions(m.q, m.positions + [1.5, 0.0, 0.0], m.marker)
    data = _write(moved, nominal, tmp_path / "moved.csv")
    r = cli("validate", d / "calibrated.yaml", data)
    assert r.code == 0, r.err
    hint = [ln for ln in r.out.splitlines() if ln.startswith("hint: ")]
    assert len(hint) == 1 and hint[0].endswith("if the data were taken from another tracker "
                                               "placement, check with --register (refits the "
                                               "base frame alone)"), r.out
    assert "hint:" not in cli("validate", d / "calibrated.yaml", data, "--register").out
    assert "hint:" not in cli("validate", d / "calibrated.yaml", d / "check.csv").out
