"""What a calibration returns: immutable data in, the JSON form out, keys as documented."""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import pytest

import poecal
from poecal.calibration import schema


@pytest.fixture(scope="module")
def fitted():
    nominal = poecal.robots.load("ur5")
    sim = poecal.simulate_calibration(nominal, 30, np.random.default_rng(4), kind="position",
                                      n_holdout=10)
    return nominal, sim, poecal.calibrate(nominal, sim.measurements, holdout=sim.holdout)


def test_measurements_are_read_only_copies():
    q = np.zeros((3, 6))
    marker = np.array([0, 1, 2])
    meas = poecal.Measurements.from_positions(q, np.zeros((3, 3)), marker)
    for name in ("q", "positions", "marker", "rows"):
        arr = getattr(meas, name)
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError):
            arr[0] = 1
    # the caller's arrays are not frozen or shared
    assert q.flags.writeable and marker.flags.writeable
    q[0, 0] = 5.0
    assert meas.q[0, 0] == 0.0
    assert not meas.subset([0, 2]).q.flags.writeable


def _assert_stats_close(a, b, rel: float) -> None:
    """Two ErrorStats from different code paths: counts and Nones alike, floats within ``rel``
    (numpy's SIMD dispatch changes the last bit between CPUs, so never ``==``)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, float) and isinstance(y, float):
            assert x == pytest.approx(y, rel=rel, abs=0), f.name
        else:
            assert x == y, f.name


def test_holdout_errors_are_those_of_validate(fitted):
    nominal, sim, res = fitted
    _assert_stats_close(res.holdout.before_stats, poecal.validate(nominal, sim.holdout), 1e-12)
    after = poecal.validate(res.model, sim.holdout)
    assert res.holdout.after_stats.position_rms == pytest.approx(after.position_rms, rel=1e-12)
    # the calibration-set errors come from the final residuals: the same as a fresh FK
    fresh = poecal.validate(res.model, sim.measurements)
    assert res.after.position_rms == pytest.approx(fresh.position_rms, rel=1e-9)
    _assert_stats_close(res.before, poecal.validate(nominal, sim.measurements), 1e-12)


def _check(value, hint, path: str) -> None:
    """``value`` matches the TypedDict (recursively): every key declared, required ones there."""
    origin = typing.get_origin(hint)
    if typing.is_typeddict(hint):
        assert isinstance(value, dict), path
        hints = typing.get_type_hints(hint)
        extra = set(value) - set(hints)
        assert not extra, f"{path}: keys not in {hint.__name__}: {sorted(extra)}"
        missing = set(hint.__required_keys__) - set(value)
        assert not missing, f"{path}: {hint.__name__} keys missing: {sorted(missing)}"
        for k, v in value.items():
            _check(v, hints[k], f"{path}.{k}")
    elif origin is list:
        assert isinstance(value, list), path
        for i, v in enumerate(value):
            _check(v, typing.get_args(hint)[0], f"{path}[{i}]")
    elif origin is dict and typing.get_args(hint):
        assert isinstance(value, dict), path
        for k, v in value.items():
            _check(v, typing.get_args(hint)[1], f"{path}.{k}")


def test_calibration_json_form_is_the_documented_schema(fitted):
    _, _, res = fitted
    d = res.as_dict()
    _check(d, schema.CalibrationDict, "calibration")
    assert "holdout" in d and set(d["data"]) == {"calibration", "holdout"}
    assert d["identifiability"]["rank"] == res.identifiability.rank
    rows = d["parameter_table"]
    assert len(rows) == res.identifiability.n_parameters
    # marker coordinates have values of their own: nominal + change = calibrated
    mk = [r for r in rows if r["parameter"].startswith("marker ")]
    assert mk and all(abs(r["calibrated"] - r["nominal"] - r["change"]) < 1e-15 for r in mk)
    assert any(abs(r["nominal"]) > 0.01 for r in mk)


def test_validation_and_cross_validation_json_forms(fitted):
    nominal, sim, res = fitted
    data = poecal.DataErrors(sim.holdout, after=poecal.measurement_errors(res.model,
                                                                          sim.holdout))
    from poecal.calibration.fit.results import validation_as_dict

    _check(validation_as_dict(res.model, data), schema.ValidationDict, "validation")
    cv = poecal.cross_validate(nominal, sim.measurements, k=3)
    _check(cv.as_dict(), schema.CrossValidationDict, "cross-validation")
    ident = poecal.analyze(nominal, sim.measurements)
    d = ident.as_dict()
    _check(d, schema.IdentifiabilityDict, "analysis")
    assert d["predicted_accuracy"]["configurations"] == 30


def test_simulation_truth_error_is_zero_for_the_true_robot(fitted):
    _, sim, res = fitted
    assert np.all(sim.truth_error(sim.true) == 0.0)
    e = sim.truth_error(res.model)
    assert e.shape == (30, 3) and 0 < e.max() < 1e-4  # one row per held-out reading
