"""One typed calibration problem: FitSettings, shared by calibrate, select_terms,
cross_validate, the result and the CLI, and the one dict it becomes (the summary's)."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration.fit.baseline import Baseline
from poecal.calibration.fit.calibrate import assess, prepare, solve_problem

#: The summary's ``options`` keys, in their order (docs and readers rely on them).
OPTION_KEYS = ["parameters", "method", "loss", "f_scale", "sigma_position_m",
               "sigma_rotation_rad", "sigma_joint", "rtol", "outlier_threshold", "register",
               "estimate_markers", "terms", "sigma_pixel_px", "refine_intrinsics"]


@pytest.fixture(scope="module")
def problem():
    nominal = poecal.robots.load("ur5")
    sim = poecal.simulate_calibration(nominal, 30, np.random.default_rng(4), kind="position",
                                      n_holdout=10)
    return nominal, sim


KEYWORDS = {"method": "lm", "loss": "huber", "sigmas": poecal.Sigmas(position_m=20e-6),
            "register": True, "outlier_threshold": 2.5, "terms": "harmonics1"}


def test_settings_and_keywords_make_the_same_fit(problem):
    nominal, sim = problem
    a = poecal.calibrate(nominal, sim.measurements, holdout=sim.holdout, **KEYWORDS)
    settings = poecal.FitSettings(holdout=sim.holdout, **KEYWORDS)
    b = poecal.calibrate(nominal, sim.measurements, settings=settings)
    assert b.settings is settings
    assert a.options == b.options
    assert list(a.options) == OPTION_KEYS
    assert a.options["terms"] == ["harmonics1"] and a.options["register"] is True
    np.testing.assert_array_equal(a.data.after.position, b.data.after.position)
    np.testing.assert_array_equal(a.holdout.after.position, b.holdout.after.position)
    np.testing.assert_array_equal(a.holdout.before.position, b.holdout.before.position)


def test_the_stages_are_calibrate(problem):
    nominal, sim = problem
    settings = poecal.FitSettings(holdout=sim.holdout)
    p = prepare(nominal, sim.measurements, settings)
    assert p.start is (p.model if p.registration.model is None else p.registration.model)
    res = assess(p, sim.measurements, settings, solve_problem(p, sim.measurements, settings))
    ref = poecal.calibrate(nominal, sim.measurements, holdout=sim.holdout)
    np.testing.assert_array_equal(res.data.after.position, ref.data.after.position)
    np.testing.assert_array_equal(res.data.before.position, ref.data.before.position)
    assert res.registered == ref.registered


def test_settings_with_keywords_is_an_error(problem):
    nominal, sim = problem
    with pytest.raises(TypeError, match="give the settings or the keywords loss, not both"):
        poecal.calibrate(nominal, sim.measurements, settings=poecal.FitSettings(),
                         loss="huber")
    with pytest.raises(TypeError, match="settings: expected FitSettings, got dict"):
        poecal.calibrate(nominal, sim.measurements, settings={"loss": "huber"})


def test_settings_check_what_calibrate_checks():
    with pytest.raises(poecal.DataError, match="register must be True, False or 'auto'"):
        poecal.FitSettings(register="yes")
    with pytest.raises(TypeError, match="sigmas: expected Sigmas, got NoneType"):
        poecal.FitSettings(sigmas=None)


def test_the_summary_dict_is_made_in_one_place():
    s = poecal.FitSettings(parameters=poecal.ParameterSpec(), terms=("harmonics2",),
                           sigmas=poecal.Sigmas(joint=1e-5))
    d = s.as_dict(3)
    assert list(d) == OPTION_KEYS
    assert d["parameters"] == "custom" and d["terms"] == ["harmonics2"]
    assert d["sigma_joint"] == [1e-5] * 3


def test_cross_validate_and_select_terms_take_settings(problem):
    nominal, sim = problem
    settings = poecal.FitSettings(method="lm", outlier_threshold=2.5)
    a = poecal.cross_validate(nominal, sim.measurements, k=3, settings=settings)
    b = poecal.cross_validate(nominal, sim.measurements, k=3, method="lm",
                          outlier_threshold=2.5)
    assert a.as_dict() == b.as_dict()
    sel = poecal.select_terms(nominal, sim.measurements, k=3, candidates=((),),
                              settings=settings.replace(holdout=sim.holdout))
    ref = poecal.select_terms(nominal, sim.measurements, k=3, candidates=((),),
                              method="lm", outlier_threshold=2.5, holdout=sim.holdout)
    assert sel.as_dict() == ref.as_dict()
    assert sel.result.options == ref.result.options
    assert sel.result.options["parameters"] == "custom"  # the geometric spec of the set


def test_one_baseline_gives_a_result_its_before_figures(problem):
    nominal, sim = problem
    res = poecal.calibrate(nominal, sim.measurements, holdout=sim.holdout)
    base = Baseline.of_result(res)
    assert base.before is res.data.before and base.holdout_before is res.holdout.before
    held = base.held_out(res.model)
    np.testing.assert_array_equal(held.after.position, res.holdout.after.position)
    assert base.data(res.data.after).before is res.data.before
