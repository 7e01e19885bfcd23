"""Issue 18: the checks at the public boundary, and the ``plan`` figures that must agree.

Every public function checks its arguments with the one module
:mod:`poecal.kinematics.checks`: a wrong kind of object is a TypeError naming the
argument, what was expected and how to get it (for a file's name: the call that
reads it); a wrong value a DataError (a ValueError) naming the argument.  Before, the
calls below raised AttributeError, a bare numpy ValueError, or -- ``sigmas=None`` --
planned as if the noise were 1 m.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import poecal
from poecal.calibration.planning import candidate_configurations
from poecal.calibration.planning import plan as planning
from poecal.cli.plans import joints_csv
from poecal.kinematics import checks

SRC = Path(__file__).resolve().parents[2] / "src" / "poecal"

UR10_HINT = "load it with poecal.load_any_model('builtin:ur10')"
SIGMAS_HINT = ("the default is poecal.Sigmas() (10 µm, 100 µrad); give your instrument's as "
               "poecal.Sigmas(position_m=..., rotation_rad=...)")


@pytest.fixture(scope="module")
def ur10() -> poecal.RobotModel:
    return poecal.load_any_model("builtin:ur10")


@pytest.fixture(scope="module")
def puma() -> poecal.RobotModel:
    return poecal.robots.load("puma560")


@pytest.fixture(scope="module")
def q(ur10) -> np.ndarray:
    return poecal.random_configurations(ur10, 6, np.random.default_rng(0))


@pytest.fixture(scope="module")
def meas(ur10, q) -> poecal.Measurements:
    return poecal.planned_measurements(ur10, q)


PLAN = {"n_candidates": 100, "n_evaluation": 20, "random_draws": 2}

TYPE_ERRORS = {
    "planned_measurements(model str)": (
        lambda m, q, d: poecal.planned_measurements("builtin:ur10", q),
        f"model: expected a RobotModel, got str ('builtin:ur10'); {UR10_HINT}"),
    "planned_measurements(q str)": (
        lambda m, q, d: poecal.planned_measurements(m, "plan.csv"),
        "q: expected joint values, an array of shape (..., 6), got str ('plan.csv'); read it "
        "with poecal.load_joints('plan.csv', model)"),
    "refit_base(model str)": (
        lambda m, q, d: poecal.refit_base("builtin:ur10", d),
        f"model: expected a RobotModel, got str ('builtin:ur10'); {UR10_HINT}"),
    "refit_base(meas str)": (
        lambda m, q, d: poecal.refit_base(m, "tracker.csv"),
        "meas: expected Measurements, got str ('tracker.csv'); read it with "
        "poecal.load_measurements('tracker.csv', model)"),
    "join_tracker(model=None)": (
        lambda m, q, d: poecal.io.join_tracker("t.csv", "j.csv", model=None),
        "model: expected a RobotModel, got NoneType; load one with poecal.robots.load(...) or "
        "poecal.load_any_model(...)"),
    "join_tracker(tolerance_s str)": (
        lambda m, q, d: poecal.io.join_tracker("t.csv", "j.csv", m, tolerance_s="0.1"),
        "tolerance_s: expected a number of seconds, got str '0.1'"),
    "plan_configurations(model str)": (
        lambda m, q, d: poecal.plan_configurations("builtin:ur10", 8),
        f"model: expected a RobotModel, got str ('builtin:ur10'); {UR10_HINT}"),
    "plan_configurations(tracker str)": (
        lambda m, q, d: poecal.plan_configurations(m, 8, tracker="2.5,0,0.8"),
        "tracker: expected a Tracker or None, got str ('2.5,0,0.8'); e.g. "
        "poecal.Tracker(position=(2.5, 0, 0.8), range_m=(1.5, 6))"),
    "plan_configurations(rng int)": (
        lambda m, q, d: poecal.plan_configurations(m, 8, rng=5),
        "rng: expected a numpy.random.Generator or None, got int; make one with "
        "numpy.random.default_rng(seed)"),
    "plan_configurations(candidates str)": (
        lambda m, q, d: poecal.plan_configurations(m, 8, candidates="cands.csv"),
        "candidates: expected an (m, 6) array of joint values, got str ('cands.csv'); read it "
        "with poecal.load_joints('cands.csv', model)"),
    "plan_configurations(margin str)": (
        lambda m, q, d: poecal.plan_configurations(m, 8, margin="0.1"),
        "margin: expected a number, got str '0.1'"),
    "plan_configurations(n_candidates float)": (
        lambda m, q, d: poecal.plan_configurations(m, 8, n_candidates=2.5),
        "n_candidates: expected an integer, got float 2.5"),
    "plan_configurations(sigmas=None)": (
        lambda m, q, d: poecal.plan_configurations(m, 8, sigmas=None),
        f"sigmas: expected Sigmas, got NoneType; {SIGMAS_HINT}"),
    "calibrate(sigmas=None)": (
        lambda m, q, d: poecal.calibrate(m, d, sigmas=None),
        f"sigmas: expected Sigmas, got NoneType; {SIGMAS_HINT}"),
    "analyze(sigmas=None)": (
        lambda m, q, d: poecal.analyze(m, d, sigmas=None),
        f"sigmas: expected Sigmas, got NoneType; {SIGMAS_HINT}"),
    "refit_base(sigmas=None)": (
        lambda m, q, d: poecal.refit_base(m, d, sigmas=None),
        f"sigmas: expected Sigmas, got NoneType; {SIGMAS_HINT}"),
    "select_terms(sigmas=None)": (
        lambda m, q, d: poecal.select_terms(m, d, k=2, sigmas=None),
        f"sigmas: expected Sigmas, got NoneType; {SIGMAS_HINT}"),
    "cross_validate(rng int)": (
        lambda m, q, d: poecal.cross_validate(m, d, k=2, rng=3),
        "rng: expected a numpy.random.Generator or None, got int; make one with "
        "numpy.random.default_rng(seed)"),
    "validate(model path)": (
        lambda m, q, d: poecal.validate(Path("ur10.yaml"), d),
        "model: expected a RobotModel, got PosixPath ('ur10.yaml'); load it with "
        "poecal.load_any_model('ur10.yaml')"),
    "compensate(model str)": (
        lambda m, q, d: poecal.compensate("builtin:ur10", q),
        f"model: expected a RobotModel, got str ('builtin:ur10'); {UR10_HINT}"),
    "compensate(q str)": (
        lambda m, q, d: poecal.compensate(m, "q.csv"),
        "q: expected joint values, an array of shape (..., 6), got str ('q.csv'); read it "
        "with poecal.load_joints('q.csv', model)"),
    "compensate(targets str)": (
        lambda m, q, d: poecal.compensate(m, q, targets="targets.csv"),
        "targets: expected an (N, 4, 4) array of numbers, got str ('targets.csv'); read it "
        "with poecal.load_targets('targets.csv', model).poses"),
    "compensate(tolerance_m str)": (  # before: "'>' not supported between 'str' and 'int'"
        lambda m, q, d: poecal.compensate(m, q, nominal=m, tolerance_m="1e-6"),
        "tolerance_m: expected a number, got str '1e-6'"),
    "inverse_kinematics(max_iterations float)": (
        lambda m, q, d: poecal.inverse_kinematics(m, np.tile(np.eye(4), (len(q), 1, 1)), q,
                                                  max_iterations=2.5),
        "max_iterations: expected an integer, got float 2.5"),
    "calibrate(parameters int)": (  # before: AttributeError 'int' has no attribute 'strip'
        lambda m, q, d: poecal.calibrate(m, d, parameters=123),
        "parameters: expected a ParameterSpec or the name of a parameter set (offsets, "
        "offsets+tool, offsets+base+tool, full, full+base, paper, frames), got int"),
    "analyze(parameters None)": (
        lambda m, q, d: poecal.analyze(m, d, parameters=None),
        "parameters: expected a ParameterSpec or the name of a parameter set (offsets, "
        "offsets+tool, offsets+base+tool, full, full+base, paper, frames), got NoneType"),
    "marker_positions(markers str)": (  # before: numpy's "could not convert string to float"
        lambda m, q, d: poecal.marker_positions(m, q, "smr1"),
        "markers: expected an (m, 3) array of tool-frame points (m), got str ('smr1'); leave "
        "it out for the model's markers"),
    "plan_configurations(markers str)": (  # before: "the model has no marker 's'"
        lambda m, q, d: poecal.plan_configurations(m, 8, markers="smr1,smr2"),
        "markers: expected a list of names, got str ('smr1,smr2'); write ['smr1', 'smr2']"),
    "simulate_calibration(markers str)": (
        lambda m, q, d: poecal.simulate_calibration(m, 5, np.random.default_rng(),
                                                    kind="position", markers="smr1"),
        "markers: expected a list of names, got str ('smr1'); write ['smr1']"),
    "planned_measurements(markers not names)": (
        lambda m, q, d: poecal.planned_measurements(m, q, markers=("smr1", 2)),
        "markers: expected a list of names, got tuple"),
    "simulate_calibration(model str)": (
        lambda m, q, d: poecal.simulate_calibration("builtin:ur10", 5, np.random.default_rng()),
        f"nominal: expected a RobotModel, got str ('builtin:ur10'); {UR10_HINT}"),
    "simulate_calibration(perturbation float)": (
        lambda m, q, d: poecal.simulate_calibration(m, 5, np.random.default_rng(),
                                                    perturbation=1e-3),
        "perturbation: expected a Perturbation, got float; e.g. "
        "Perturbation(position_m=5e-3, angle_rad=np.deg2rad(1))"),
    "simulate_measurements(q str)": (
        lambda m, q, d: poecal.simulate_measurements(m, "q.csv", np.random.default_rng()),
        "q: expected an (m, 6) array of joint values, got str ('q.csv'); read it with "
        "poecal.load_joints('q.csv', model)"),
    "simulate_measurements(noise int)": (
        lambda m, q, d: poecal.simulate_measurements(m, q, np.random.default_rng(), noise=3),
        "noise: expected a TrackerNoise or None (noise-free), got int; e.g. "
        "TrackerNoise(position_m=15e-6, position_per_m=6e-6)"),
    "forward_kinematics(model str)": (
        lambda m, q, d: poecal.forward_kinematics("ur5", q),
        "model: expected a RobotModel, got str ('ur5'); load it with "
        "poecal.load_any_model('builtin:ur5')"),
    "dump_measurements(meas str)": (
        lambda m, q, d: poecal.dump_measurements("d.csv", m, "never-written.csv"),
        "meas: expected Measurements, got str ('d.csv'); read it with "
        "poecal.load_measurements('d.csv', model)"),
}


@pytest.mark.parametrize("case", TYPE_ERRORS)
def test_a_wrong_kind_of_argument_is_a_type_error_naming_it(case, ur10, q, meas):
    call, expect = TYPE_ERRORS[case]
    with pytest.raises(TypeError) as e:  # before: AttributeError or numpy's ValueError
        call(ur10, q, meas)
    assert str(e.value) == expect


VALUE_ERRORS = {
    "n_candidates=-5": (dict(n_candidates=-5), "n_candidates",  # before: numpy ValueError
                        "must be at least 1, got -5"),
    "n=0": (dict(n=0), "n", "must be at least 1, got 0"),
    "margin=0.5": (dict(margin=0.5), "margin",
                   "must be a finite number of at least 0 and below 0.5, got 0.5"),
    "min_distance=nan": (dict(min_distance=np.nan), "min_distance",  # before: accepted
                         "must be a finite number of at least 0 and at most 1e+06 rad, got nan"),
    "n_evaluation=0": (dict(n_evaluation=0), "n_evaluation", "must be at least 1, got 0"),
    "random_draws=-1": (dict(random_draws=-1), "random_draws", "must be at least 1, got -1"),
    "candidates NaN": (dict(candidates=np.full((9, 6), np.nan)), "candidates row 0",
                       "value 1 is NaN or infinite"),
    "candidates shape": (dict(candidates=np.zeros((9, 5))), "candidates",
                         "expected an (m, 6) array of joint values, got shape (9, 5)"),
}


@pytest.mark.parametrize("case", VALUE_ERRORS)
def test_a_wrong_value_is_a_value_error_naming_the_argument(case, ur10):
    kw, where, problem = VALUE_ERRORS[case]
    kw = {**PLAN, "n": 8, **kw}
    with pytest.raises(poecal.DataError) as e:
        poecal.plan_configurations(ur10, kw.pop("n"), **kw)
    assert isinstance(e.value, ValueError)
    assert e.value.where == where and str(e.value) == f"{where}: {problem}"


@pytest.mark.parametrize("call", [
    lambda m, q: poecal.forward_kinematics(m, q, frame="wrld"),
    lambda m, q: poecal.forward_kinematics(m, q[0], frame="World"),
    lambda m, q: poecal.forward_kinematics_body(m, q, frame="measurement"),
    lambda m, q: poecal.marker_positions(m, q, frame="tracker")])
def test_an_unknown_frame_is_refused_not_taken_for_the_base_frame(call, ur10, q):
    with pytest.raises(poecal.DataError) as e:  # before: the base frame, silently
        call(ur10, q)
    assert str(e.value).startswith("frame: expected one of 'base', 'world', got '")


def test_marker_points_must_be_k_by_3(ur10, q):
    with pytest.raises(poecal.DataError) as e:  # before: reshaped to (2, 3) silently
        poecal.marker_positions(ur10, q, np.zeros(6))
    assert str(e.value) == ("markers: expected an (m, 3) array of tool-frame points (m), got "
                            "shape (6,)")
    x = poecal.marker_positions(ur10, q, [[0.0, 0.0, 0.0]])
    assert np.allclose(x[:, 0], poecal.forward_kinematics(ur10, q)[:, :3, 3], atol=1e-12)
    names = poecal.planned_measurements(ur10, q, markers=np.array(["smr2"]))
    assert len(names) == len(q) and set(names.marker.tolist()) == {1}


def test_sigmas_none_is_refused_not_planned_as_one_metre(ur10):
    # Before: sigmas=None planned silently with unscaled errors (as if sigma were 1 m):
    # the predicted accuracy came out ~1e5 times too large.
    with pytest.raises(TypeError, match=r"^sigmas: expected Sigmas, got NoneType; the default"):
        poecal.plan_configurations(ur10, 8, sigmas=None, **PLAN)
    plan = poecal.plan_configurations(ur10, 8, **PLAN)  # the documented default, explicitly
    same = poecal.plan_configurations(ur10, 8, sigmas=poecal.Sigmas(), **PLAN)
    assert plan.position_std_rms == pytest.approx(same.position_std_rms, rel=1e-12)
    assert 1e-6 < plan.position_std_rms < 1e-3  # µm, not metres


def test_the_sigmas_type_check_is_the_shared_one():
    with pytest.raises(TypeError) as e:
        poecal.Sigmas(position_m="1e-5")
    assert str(e.value) == "Sigmas.position_m: expected a number, got str '1e-5'"
    with pytest.raises(TypeError) as e:
        poecal.Sigmas(rotation_rad=True)
    assert str(e.value) == "Sigmas.rotation_rad: expected a number, got bool True"


def test_planned_measurements_checks_the_shape_and_still_takes_one_configuration(ur10, q):
    with pytest.raises(poecal.DataError) as e:
        poecal.planned_measurements(ur10, q[None])
    assert str(e.value) == ("q: expected an (N, 6) table of joint values (or one "
                            "configuration), got shape (1, 6, 6)")
    one = poecal.planned_measurements(ur10, q[0])
    assert len(one) == 3 and np.allclose(one.q, q[0], rtol=0, atol=0)


def test_the_checks_are_one_module():
    """One copy of each check: every "expected a RobotModel" message and every
    Generator check in the source is poecal.kinematics.checks's."""
    from poecal.calibration import measurements, simulate

    assert measurements.require_model is checks.require_model
    assert simulate.require_rng is checks.require_rng
    assert simulate.require_count is checks.require_count
    copies = []
    for path in SRC.rglob("*.py"):
        if path.name == "checks.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.name in checks.__all__:
                copies.append(f"{path.relative_to(SRC)}:{node.lineno} def {node.name}")
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and (
                    "expected a RobotModel" in node.value
                    or "expected a numpy.random.Generator" in node.value):
                copies.append(f"{path.relative_to(SRC)}:{node.lineno}")
    assert copies == []


@pytest.mark.parametrize("obj, shown", [
    ("cands.csv", "'cands.csv'"), (Path("a/b.csv"), "'a/b.csv'"),
    ("x" * 41, "path"), ("bad\nname.csv", "path"), (3, "path")])
def test_a_file_name_is_repeated_only_when_short_and_printable(obj, shown):
    assert checks.example(obj) == shown
    hint = checks.file_hint(obj, "read it with f({})")
    assert hint == ("" if isinstance(obj, int) else f"read it with f({shown})")


# -- section 3: a plan that takes every candidate ----------------------------------------
def test_the_random_equivalent_is_compared_with_a_tolerance(puma):
    cand = poecal.random_configurations(puma, 8, np.random.default_rng(4), margin=0.05)
    plan = poecal.plan_configurations(puma, 8, candidates=cand, n_evaluation=50)
    space = plan.space
    assert len(space.q) == 8 and plan.random_equivalent == 8
    assert plan.random_draws == 1  # the only 8-subset of 8 candidates is the plan itself
    assert plan.random_position_std_rms == pytest.approx(plan.position_std_rms, rel=1e-12)
    # The same subset summed in another order can differ in the last bit: a plan
    # accuracy one part in 1e14 below the random one still "reaches" it (before: None,
    # printed as "more than all 8 candidates" next to identical accuracies).
    below = plan.position_std_rms * (1 - 1e-14)
    rng = np.random.default_rng(0)
    assert planning._random_equivalent(space, 8, below, rng, 3) == 8
    assert planning._random_equivalent(space, 8, plan.position_std_rms * 0.5, rng, 3) is None


def test_plan_that_uses_every_candidate_says_so(cli, puma, tmp_path):
    cand = tmp_path / "cands.csv"
    q = poecal.random_configurations(puma, 8, np.random.default_rng(4), margin=0.05)
    cand.write_text(joints_csv(puma, q))
    # issue 20: the base plane is the floor by default and 2 of these 8 cross it; without
    # a floor all 8 stay, and the candidates line names the collision checks' stages
    r = cli("plan", "builtin:puma560", "-n", 8, "-o", tmp_path / "p.csv", "--candidates", cand,
            "--json", tmp_path / "p.json", "--no-floor")
    assert r.code == 0, r.err
    lines = r.out.splitlines()
    assert lines[0].startswith("planned 8 configurations (I-optimal, measuring smr1, smr2, "
                               "smr3 at each) from 8 candidates for ")
    assert lines[1].startswith("candidates: 8 given, 8 within the joint limits")
    assert lines[2].endswith(" µm for all 8 candidates (the plan takes every one)")
    assert lines[3] == "random configurations for the same predicted accuracy: 8"
    s = json.loads((tmp_path / "p.json").read_text())
    assert s["random_equivalent"] == 8 and s["random_draws"] == 1


# -- section 5: plan errors name the candidates file and the model file -----------------
def test_too_few_candidates_names_the_candidates_file(cli, puma, tmp_path):
    cand = tmp_path / "cands.csv"
    cand.write_text(joints_csv(puma, poecal.random_configurations(
        puma, 8, np.random.default_rng(4), margin=0.05)))
    r = cli("plan", "builtin:puma560", "-n", 10, "-o", tmp_path / "p.csv", "--candidates", cand)
    assert r.code == 2 and not (tmp_path / "p.csv").exists()
    assert r.err_lines == [  # before: "poecal: error: --candidates: only 8 ..." (which file?)
        f"poecal: error: --candidates {cand}: only 8 candidate configurations are left (8 "
        "given, 8 within the joint limits less the margin); 10 are needed"]
    r = cli("plan", "builtin:puma560", "-n", 8, "-o", tmp_path / "p.csv", "--candidates", cand,
            "--limits-margin", "0.45")
    assert r.code == 2 and len(r.err_lines) == 1
    assert r.err_lines[0].startswith(f"poecal: error: --candidates {cand}: --limits-margin: "
                                     "only "), r.err
    assert r.err_lines[0].endswith(" within the joint limits less the margin); 8 are needed")


def test_a_prismatic_joint_without_limits_names_the_model_file(cli, puma, tmp_path):
    joints = list(puma.joints)
    joints[2] = poecal.Joint("slide", "prismatic", np.array([0, 0, 0, 0, 0, 1.0]))
    model = tmp_path / "slide.yaml"
    poecal.dump_model(puma.replace(joints=tuple(joints)), model)
    r = cli("plan", model, "-n", 8, "-o", tmp_path / "p.csv", "--pool", 50)
    assert r.code == 2 and not (tmp_path / "p.csv").exists()
    assert r.err_lines == [  # before: "poecal: error: joint slide: prismatic ..." (no file)
        f"poecal: error: {model}: joints[2] (slide): prismatic joint 'slide' has no limits: "
        "give its limits in the model to plan within them"]


# -- section 8: the candidate counts agree ----------------------------------------------
def test_the_stages_end_with_the_number_of_candidates_returned(puma):
    tracker = poecal.Tracker(position=(2.0, 0.0, 0.5), range_m=(1.5, 2.5))
    q, stages = candidate_configurations(puma, 200, np.random.default_rng(0), tracker=tracker)
    assert stages[0][:2] == ("n_candidates", "drawn") and stages[0][2] % 200 == 0
    assert stages[0][2] > 200  # a second batch was drawn ...
    assert stages[-2][0] == "range" and stages[-2][2] > 200  # ... and more than 200 survived
    assert stages[-1] == ("pool", "kept (the pool size)", 200) and len(q) == 200
    q, stages = candidate_configurations(puma, 200, np.random.default_rng(0))
    assert [s[2] for s in stages] == [200, 200] and len(q) == 200  # no pool stage needed


def test_plan_prints_consistent_candidate_counts(cli, tmp_path):
    # Before: "from 200 candidates" and then "400 drawn, ..., 298 with every point ...".
    r = cli("plan", "builtin:puma560", "-n", 8, "-o", tmp_path / "p.csv", "--pool", 200,
            "--tracker", "2,0,0.5", "--range", "1.5,2.5", "--json", tmp_path / "p.json")
    assert r.code == 0, r.err
    s = json.loads((tmp_path / "p.json").read_text())
    counts = [c["remaining"] for c in s["constraints"]]
    assert s["candidates"] == 200 and counts[-1] == 200 and counts[0] > 200
    assert s["constraints"][-1]["constraint"] == "pool"
    lines = r.out.splitlines()
    assert " from 200 candidates for " in lines[0]
    drawn, limits, in_range, clear, own = counts[:5]  # issue 20: the cell and self stages
    assert lines[1] == (f"candidates: {drawn} drawn, {limits} within the joint limits less the "
                        f"margin, {in_range} with every point 1.5-2.5 m from the tracker, {clear} "
                        f"clear of the floor and obstacles by 0.02 m, {own} clear of its own "
                        "links by 0.02 m, 200 kept (the pool size)")


@pytest.mark.parametrize("path", [None, 5, "", b"m.yaml"], ids=["None", "int", "empty", "bytes"])
@pytest.mark.parametrize("writer", ["dump_model", "dump_any_model", "dump_urdf", "dump_poses"])
def test_an_output_path_that_is_not_a_file_name_is_a_type_error_naming_it(writer, path, ur10,
                                                                           tmp_path,
                                                                           monkeypatch):
    monkeypatch.chdir(tmp_path)
    call = {"dump_model": lambda: poecal.io.dump_model(ur10, path),
            "dump_any_model": lambda: poecal.dump_any_model(ur10, path),
            "dump_urdf": lambda: poecal.io.dump_urdf(ur10, path),
            "dump_poses": lambda: poecal.io.dump_poses(ur10, np.zeros((2, 6)), path)}[writer]
    with pytest.raises(TypeError) as e:  # before: Python's "expected str, bytes or os.PathLike"
        call()
    assert str(e.value).startswith(
        f"path: expected a file name (str or os.PathLike, not empty), got {type(path).__name__}")
    assert list(tmp_path.iterdir()) == []
