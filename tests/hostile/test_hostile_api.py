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
    assert str(info.value) == ("model: expected a RobotModel, got str; load one with "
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
@pytest.mark.parametrize("bad", ["ur5", None])
def test_readers_refuse_a_non_model_before_reading(load, bad, tmp_path):
    with pytest.raises(TypeError, match=f"^model: expected a RobotModel, got "
                                        f"{type(bad).__name__}; load one with"):
        load(tmp_path / "never-opened.csv", bad)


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
    assert str(info.value) == (f"row 2: sigma_position must be positive, from 1e-12 to 1e+06, "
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
     "nominal: expected a RobotModel, got str; load one with poecal.robots.load"),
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
