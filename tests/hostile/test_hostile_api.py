"""Hostile input to the Python API: wrong types, NaN, infinity, absurd magnitudes, bad indices.

Each must be a TypeError saying what was expected and how to get it, or a poecal error
naming the row and the problem: never an AttributeError, an IndexError, a numpy
traceback ("SVD did not converge") or a RuntimeWarning, and never an ``inf mm`` result.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import poecal
from poecal.calibration.measurements import MAX_MAGNITUDE


@pytest.fixture(scope="module")
def robot() -> poecal.RobotModel:
    return poecal.robots.load("puma560")


@pytest.fixture(scope="module")
def meas(robot) -> poecal.Measurements:
    return poecal.simulate_calibration(robot, 12, np.random.default_rng(0),
                                       kind="position").measurements


MEASUREMENT_FUNCTIONS = {
    "calibrate": lambda m, d: poecal.calibrate(m, d),
    "validate": lambda m, d: poecal.validate(m, d),
    "analyze": lambda m, d: poecal.analyze(m, d),
    "cross_validate": lambda m, d: poecal.cross_validate(m, d),
    "select_terms": lambda m, d: poecal.select_terms(m, d),
    "measurement_errors": lambda m, d: poecal.measurement_errors(m, d),
}


@pytest.mark.parametrize("name", MEASUREMENT_FUNCTIONS)
def test_a_string_instead_of_a_model_is_a_clear_type_error(name, meas):
    with pytest.raises(TypeError) as info:
        MEASUREMENT_FUNCTIONS[name]("ur5", meas)
    assert str(info.value) == ("model: expected a RobotModel, got str ('ur5'); load it with "
                               "poecal.load_any_model('builtin:ur5')")
    with pytest.raises(TypeError) as info:
        MEASUREMENT_FUNCTIONS[name](None, meas)
    assert str(info.value) == ("model: expected a RobotModel, got NoneType; load one with "
                               "poecal.robots.load(...) or poecal.load_any_model(...)")


@pytest.mark.parametrize("name", MEASUREMENT_FUNCTIONS)
@pytest.mark.parametrize("bad, type_name", [(np.zeros((3, 6)), "ndarray"), (None, "NoneType"),
                                            ([[0.0] * 6], "list")])
def test_measurements_of_the_wrong_type_are_a_clear_type_error(name, bad, type_name, robot):
    with pytest.raises(TypeError) as info:
        MEASUREMENT_FUNCTIONS[name](robot, bad)
    msg = str(info.value)
    assert msg.startswith(f"meas: expected Measurements, got {type_name}; ")
    assert "poecal.load_measurements(path, model)" in msg and "from_positions" in msg


def test_keyword_arguments_and_the_holdout_are_checked_too(robot, meas):
    with pytest.raises(TypeError, match="^model: expected a RobotModel, got str"):
        poecal.calibrate(model="ur5", meas=meas)
    with pytest.raises(TypeError, match="^holdout: expected Measurements, got list"):
        poecal.calibrate(robot, meas, holdout=[1, 2])


@pytest.mark.parametrize("load", [poecal.load_measurements, poecal.load_joints,
                                  poecal.load_targets])
@pytest.mark.parametrize("bad, shown", [
    ("ur5", "str ('ur5'); load it with poecal.load_any_model('builtin:ur5')"),
    (None, "NoneType; load one with poecal.robots.load(...) or poecal.load_any_model(...)")])
def test_readers_refuse_a_non_model_before_reading(load, bad, shown, tmp_path):
    with pytest.raises(TypeError) as info:
        load(tmp_path / "never-opened.csv", bad)
    assert str(info.value) == f"model: expected a RobotModel, got {shown}"


@pytest.mark.parametrize("value, problem", [(np.nan, "NaN or infinite"),
                                            (np.inf, "NaN or infinite"),
                                            (-np.inf, "NaN or infinite"),
                                            (1e308, "1e+308, beyond ±1e+06")])
def test_non_finite_or_absurd_joint_values_are_refused_at_construction(value, problem, meas):
    q = meas.q.copy()
    q[4, 2] = value
    with pytest.raises(poecal.DataError) as info:
        poecal.Measurements.from_positions(q, meas.positions, meas.marker)
    assert str(info.value) == f"row 4: joint reading (joint 3) is {problem}"
    # From a file: the line of the file (rows), the file name first.
    with pytest.raises(poecal.DataError) as info:
        poecal.Measurements.from_positions(q, meas.positions, meas.marker, source="d.csv",
                                           rows=np.arange(len(q)) + 10)
    assert str(info.value) == f"d.csv: line 14: joint reading (joint 3) is {problem}"


def test_nan_joint_values_no_longer_reach_the_svd(robot, meas):
    # Before: numpy.linalg.LinAlgError "SVD did not converge" from calibrate.
    q = meas.q.copy()
    q[0, 0] = np.nan
    with pytest.raises(poecal.DataError, match="row 0: joint reading"):
        poecal.calibrate(robot, poecal.Measurements.from_positions(q, meas.positions,
                                                                   meas.marker))


@pytest.mark.parametrize("value", [np.nan, np.inf, 1e308, -2 * MAX_MAGNITUDE])
def test_non_finite_or_absurd_positions_and_poses_are_refused(value, meas):
    x = meas.positions.copy()
    x[7, 1] = value
    with pytest.raises(poecal.DataError, match=r"^row 7: position \(y\) is "):
        poecal.Measurements.from_positions(meas.q, x)
    poses = np.tile(np.eye(4), (len(meas), 1, 1))
    poses[5, 2, 3] = value
    with pytest.raises(poecal.DataError, match=r"^row 5: pose entry \(entry 12\) is "):
        poecal.Measurements.from_poses(meas.q, poses)


def test_the_largest_accepted_magnitude_still_computes(robot, meas):
    x = meas.positions.copy()
    x[3] = MAX_MAGNITUDE
    data = poecal.Measurements.from_positions(meas.q, x, meas.marker)
    errors = poecal.measurement_errors(robot, data)
    assert np.all(np.isfinite(errors.position))
    assert errors.position[3] == pytest.approx(np.sqrt(3) * MAX_MAGNITUDE, rel=1e-5)


@pytest.mark.parametrize("value, shown", [(np.nan, "nan"), (np.inf, "inf"), (0.0, "0"),
                                          (1e-300, "1e-300"), (1e300, "1e+300")])
def test_sigmas_must_be_finite_and_of_a_physical_size(value, shown, meas):
    sp = np.full(len(meas), 1e-5)
    sp[2] = value
    with pytest.raises(poecal.DataError) as info:
        poecal.Measurements.from_positions(meas.q, meas.positions, sigma_position=sp)
    assert str(info.value) == (f"row 2: sigma_position must be positive, from 1e-09 to 1e+06, "
                               f"got {shown}")


def test_a_marker_index_out_of_range_names_the_row(robot, meas):
    marker = meas.marker.copy()
    marker[5] = 7
    data = poecal.Measurements.from_positions(meas.q, meas.positions, marker)
    msg = ("row 5: marker index 7 is beyond the 3 markers of the model 'PUMA 560 (Corke, "
           "standard DH)' (indices 0 to 2; -1: the tool-frame origin; 1 of the 36 rows)")
    for call in (poecal.calibrate, poecal.validate, poecal.analyze):
        with pytest.raises(poecal.DataError) as info:  # before: IndexError
            call(robot, data)
        assert str(info.value) == msg
    marker[5] = -2
    with pytest.raises(poecal.DataError, match="^row 5: marker index -2 is not an index"):
        poecal.Measurements.from_positions(meas.q, meas.positions, marker)


def test_arrays_that_are_not_numbers_are_type_errors(meas):
    with pytest.raises(TypeError, match="^Measurements.q: expected an array of numbers, "
                                        "got str"):
        poecal.Measurements.from_positions("abc", meas.positions)
    with pytest.raises(TypeError, match="^Measurements.marker: expected integer indices"):
        poecal.Measurements.from_positions(meas.q, meas.positions, np.full(len(meas), 0.5))


def test_a_joint_count_other_than_the_models_is_a_data_error(meas):
    data = poecal.Measurements.from_positions(meas.q[:, :5], meas.positions)
    with pytest.raises(poecal.DataError, match="^the data have 5 joint values per row, the "
                                               "model 'UR5 .*' has 6 joints$"):
        poecal.validate(poecal.robots.load("ur5"), data)


@pytest.mark.parametrize("k, expect", [
    (1000, "12 distinct configurations cannot make 1000 folds; choose k from 2 to 12"),
    (13, "12 distinct configurations cannot make 13 folds"),
    (1, "cross-validation needs an integer k >= 2 folds, got 1"),
    (-4, "cross-validation needs an integer k >= 2 folds, got -4"),
    (2.5, "cross-validation needs an integer k >= 2 folds, got 2.5"),
    ("5", "cross-validation needs an integer k >= 2 folds, got '5'"),
])
def test_cross_validation_fold_counts(robot, meas, k, expect):
    for call in (poecal.cross_validate, poecal.select_terms):
        with pytest.raises(poecal.IdentifiabilityError) as info:  # before: ValueError
            call(robot, meas, k=k)
        assert expect in str(info.value)


@pytest.fixture(scope="module")
def huge_model(robot) -> poecal.RobotModel:
    """A model whose tool sits 1e308 m out: finite, but its errors overflow."""
    home = robot.home.copy()
    home[0, 3] = 1e308
    return robot.replace(home=home)


@pytest.mark.parametrize("call", [poecal.validate, poecal.calibrate, poecal.measurement_errors])
def test_non_finite_errors_are_an_error_naming_the_rows_not_a_result(call, huge_model, meas):
    data = poecal.Measurements.from_positions(meas.q, meas.positions, meas.marker,
                                              source="d.csv", rows=meas.rows)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning leaks out
        with pytest.raises(poecal.DataError) as info:  # before: "inf mm" (validate)
            call(huge_model, data)
    assert str(info.value) == (
        "d.csv: line 2: the model 'PUMA 560 (Corke, standard DH)' gives NaN or infinite "
        "errors at 36 of the 36 rows: the data or the model hold values too large to compute "
        "with; check both for huge or mistyped numbers")


def test_non_finite_values_inside_analyze_are_a_data_error(huge_model, meas):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(poecal.DataError) as info:  # before: scipy's ValueError
            poecal.analyze(huge_model, meas)
    assert "gives NaN or infinite results on these data: the data or the model hold" in str(
        info.value)


@pytest.mark.parametrize("call, error, expect", [
    (lambda m, g: poecal.simulate_calibration("ur5", 10, g), TypeError,
     "nominal: expected a RobotModel, got str ('ur5'); load it with "
     "poecal.load_any_model('builtin:ur5')"),
    (lambda m, g: poecal.simulate_calibration(m, 0, g), poecal.DataError,
     "n_configurations: must be at least 1, got 0"),
    (lambda m, g: poecal.simulate_calibration(m, -3, g), poecal.DataError,  # before: ValueError
     "n_configurations: must be at least 1, got -3"),
    (lambda m, g: poecal.simulate_calibration(m, 2.5, g), TypeError,
     "n_configurations: expected an integer, got float 2.5"),
    (lambda m, g: poecal.simulate_calibration(m, 5, g, n_holdout=-1), poecal.DataError,
     "n_holdout: must be at least 0, got -1"),
    (lambda m, g: poecal.simulate_calibration(m, 5, 3), TypeError,  # before: AttributeError
     "rng: expected a numpy.random.Generator, got int; make one with "
     "numpy.random.default_rng(seed)"),
    (lambda m, g: poecal.simulate_calibration(m, 5, g, kind="posit"), poecal.DataError,
     "kind: unknown measurement kind 'posit'; expected 'pose' or 'position'"),
    (lambda m, g: poecal.simulate_calibration(m, 5, g, kind="position", markers=["zz"]),
     poecal.DataError, "markers: the model 'PUMA 560 (Corke, standard DH)' has no marker 'zz'"),
    (lambda m, g: poecal.simulate_measurements(m, np.full((3, 6), np.nan), g), poecal.DataError,
     "row 0: joint reading (joint 1) is NaN or infinite"),
    (lambda m, g: poecal.random_configurations(None, 3, g), TypeError,
     "model: expected a RobotModel, got NoneType"),
    (lambda m, g: poecal.perturb_model("ur5", g), TypeError,
     "model: expected a RobotModel, got str"),
])
def test_simulation_arguments(robot, call, error, expect):
    with pytest.raises(error) as info:
        call(robot, np.random.default_rng(0))
    assert str(info.value).startswith(expect)


# -- issue 12 red-team round: joint arrays at the public boundary ------------------------
@pytest.mark.parametrize("value, problem", [
    (np.nan, "NaN or infinite"),  # before: numpy LinAlgError "SVD did not converge"
    (np.inf, "NaN or infinite"),  # before: RuntimeWarnings and reached=[False, False]
    (1e300, "1e+300, beyond ±1e+06"),
])
def test_compensate_refuses_non_finite_or_huge_joints(robot, value, problem):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(poecal.DataError) as e:
            poecal.compensate(robot, np.full((2, 6), value), nominal=robot)
    assert str(e.value) == f"q row 0: joint value 1 is {problem}"


def test_inverse_kinematics_refuses_non_finite_targets_and_seeds(robot):
    with pytest.raises(poecal.DataError, match=r"^T_target row 0: pose entry 1 is NaN"):
        poecal.inverse_kinematics(robot, np.full((1, 4, 4), np.nan), np.zeros((1, 6)))
    q = np.zeros((1, 6))
    q[0, 2] = -2e6
    with pytest.raises(poecal.DataError, match=r"^q_seed row 0: joint value 3 is -2e\+06"):
        poecal.inverse_kinematics(robot, np.tile(np.eye(4), (1, 1, 1)), q)


def test_the_ik_limit_is_the_measurement_files_limit():
    from poecal.kinematics import ik
    assert ik.MAX_MAGNITUDE == MAX_MAGNITUDE


def test_compensate_and_dump_any_model_refuse_a_non_model(robot, tmp_path):
    with pytest.raises(TypeError, match=r"^nominal: expected a RobotModel, got str"):
        poecal.compensate(robot, np.zeros((1, 6)), nominal="puma560")
    with pytest.raises(TypeError, match=r"^model: expected a RobotModel, got NoneType"):
        poecal.dump_any_model(None, tmp_path / "x.yaml")  # before: AttributeError
    assert not (tmp_path / "x.yaml").exists()


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (1e-30, 0.0, 0.0), (0.0, 0.0, -200.0)])
def test_compliance_refuses_an_unphysical_gravity(robot, meas, gravity):
    model = poecal.with_gravity(robot, gravity)
    with pytest.raises(poecal.ModelError) as e:
        poecal.calibrate(model, meas, terms=("compliance",))
    assert str(e.value).startswith(f"{robot.name}: gravity: compliance terms need a gravity "
                                   "vector of 0.1 to 100 m/s^2")
    assert "with_gravity(model, (0, 0, -9.81))" in str(e.value)


@pytest.mark.parametrize("kw, shown", [
    (dict(position_m=-1e-5), "position_m must be from 1e-09 to 1e+06 (m or rad), got -1e-05"),
    (dict(position_m=0), "position_m must be from 1e-09 to 1e+06 (m or rad), got 0"),
    (dict(position_m=np.nan), "position_m must be from 1e-09 to 1e+06 (m or rad), got nan"),
    (dict(rotation_rad=np.inf), "rotation_rad must be from 1e-09 to 1e+06 (m or rad), got inf"),
    (dict(position_m=1e-12), "position_m must be from 1e-09 to 1e+06 (m or rad), got 1e-12"),
])
def test_sigmas_are_checked_when_made(kw, shown):
    # before: accepted, then "no parameter is identifiable from these data" (a false cause)
    with pytest.raises(poecal.DataError) as e:
        poecal.Sigmas(**kw)
    assert str(e.value) == f"Sigmas.{shown}"
    with pytest.raises(TypeError, match=r"^Sigmas.position_m: expected a number, got str"):
        poecal.Sigmas(position_m="1e-5")


@pytest.mark.parametrize("kw, error, shown", [
    (dict(max_iterations=-3), poecal.DataError, "max_iterations must be at least 1, got -3"),
    (dict(max_iterations=0), poecal.DataError, "max_iterations must be at least 1, got 0"),
    (dict(max_iterations=2.5), TypeError, "max_iterations: expected a whole number, got float"),
    (dict(register="yes"), poecal.DataError, "register must be True, False or 'auto', got 'yes'"),
])
def test_calibrate_checks_its_options(robot, meas, kw, error, shown):
    with pytest.raises(error) as e:  # before: -3 was "did not converge in 0 iterations"
        poecal.calibrate(robot, meas, **kw)
    assert str(e.value) == shown


@pytest.mark.parametrize("kw, shown", [
    (dict(position=(np.nan, 0, 0)), "position: expected finite numbers within ±1e+06, got "
                                    "[nan, 0.0, 0.0]"),
    (dict(position=(2e6, 0, 0)), "position: expected finite numbers within ±1e+06, got "
                                 "[2000000.0, 0.0, 0.0]"),
    (dict(range_m=(np.nan, 3.0)), "range: expected finite numbers within ±1e+06, got [nan, 3.0]"),
    (dict(cone_axis=(np.inf, 0, 0)), "cone: expected finite numbers within ±1e+06, got "
                                     "[inf, 0.0, 0.0]"),
    (dict(position=(0, 0)), "position: expected 3 numbers, got shape (2,)"),
])
def test_tracker_refuses_non_finite_values(kw, shown):
    with pytest.raises(poecal.DataError) as e:  # before: "only 0 candidate configurations"
        poecal.Tracker(**kw)
    assert str(e.value) == shown
    assert poecal.Tracker(range_m=(1.0, np.inf)).range_m == (1.0, np.inf)  # open range: fine


def test_plan_names_tracker_for_a_bad_tracker_position(cli, tmp_path):
    r = cli("plan", "builtin:puma560", "-n", 12, "-o", tmp_path / "p.csv", "--tracker",
            "2e6,0,0", "--range", "1,3")
    assert r.code == 2 and not (tmp_path / "p.csv").exists()
    assert r.err_lines[-1].startswith("poecal: error: --tracker: expected finite numbers"), r.err


def test_a_duplicate_json_key_names_both_lines_like_yaml(tmp_path):
    text = ('{"poecal": 1,\n "joints": [{"name": "j1", "type": "revolute", "axis": [0, 0, 1]}],'
            '\n "tool": {"position": [0, 0, 1]},\n "markers": {"smr1": [0, 0, 0],\n'
            '   "smr2": [0, 1, 0],\n   "smr1": [1, 1, 1]},\n "other": {"smr1": 1}}\n')
    path = tmp_path / "dup.json"
    path.write_text(text)
    with pytest.raises(poecal.ModelError) as e:
        poecal.load_any_model(path)
    # before: "dup.json: line 6: duplicate key 'smr1' (a key may ...)" with no first line
    assert str(e.value) == (f"{path}: line 6: duplicate key 'smr1' (also line 4; a key may "
                            "appear once in a mapping)")


def test_a_marker_missing_from_a_urdf_model_hints_at_marker_links(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(
        '<robot name="arm"><link name="base"/><link name="l1"/><link name="tool0"/>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
        '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        '<joint name="fix" type="fixed"><parent link="l1"/><child link="tool0"/>'
        '<origin xyz="0.5 0 0"/></joint></robot>')
    model = poecal.load_any_model(urdf)
    data = tmp_path / "d.csv"
    data.write_text("j1,x,y,z,marker\n0.1,0.5,0,0,smr1\n")
    with pytest.raises(poecal.DataError) as e:
        poecal.load_measurements(data, model)
    assert str(e.value) == (f"{data}: line 2: marker 'smr1' is not in the model (it has no "
                            "markers); a URDF's markers are the links named with --marker-links "
                            "A,B,C (Python: marker_links=)")
