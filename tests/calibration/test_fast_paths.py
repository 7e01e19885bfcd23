"""The shortcuts of the calibration's hot path give what the general path gives.

Issue 12 (speed): the "auto" registration is decided on the points of the base fit
(no chain evaluation of its own), "before" comes from the solver's first evaluation,
subsets of checked data are views, and the errors of a large data set reuse one
chunk's arrays.  Each shortcut is checked against the general path here.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from poecal import robots
from poecal.calibration.fit.calibrate import calibrate
from poecal.calibration.identification.registration import register_base, register_base_errors
from poecal.calibration.identification.residuals import measurement_errors
from poecal.calibration.measurements import Measurements
from poecal.calibration.simulate import (
    Perturbation,
    perturb_model,
    random_configurations,
    simulate_measurements,
)
from poecal.errors import DataError
from poecal.lie import se3

# the modules (the package exports functions of the same names)
C = importlib.import_module("poecal.calibration.fit.start")  # the registration stage
Rz = importlib.import_module("poecal.calibration.identification.residuals")
MOVED = se3.exp([0.3, -0.2, 0.5, 2.0, -1.0, 0.5])  # an instrument metres away, rotated


def _data(kind: str, n: int = 200, base: np.ndarray | None = None, seed: int = 3):
    nominal = robots.load("puma560")
    rng = np.random.default_rng(seed)
    true = perturb_model(nominal, rng, Perturbation(position_m=1e-3, angle_rad=1e-3,
                                                    offset_rad=1e-3))
    if base is not None:
        true = true.replace(base=base @ true.base)
    q = random_configurations(nominal, n, rng)
    return nominal, simulate_measurements(true, q, rng, kind=kind)


@pytest.mark.parametrize("kind", ["pose", "position"])
def test_register_base_errors_equal_measurement_errors(kind):
    nominal, meas = _data(kind, base=MOVED)
    registered, reg, raw = register_base_errors(nominal, meas)
    assert np.array_equal(registered.base, register_base(nominal, meas).base)
    np.testing.assert_allclose(reg, measurement_errors(registered, meas).position,
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(raw, measurement_errors(nominal, meas).position,
                               rtol=0, atol=1e-12)
    assert raw.min() > 1.0 > 0.05 > reg.max()  # metres off before, millimetres after


@pytest.mark.parametrize(("base", "registered"), [(None, False), (MOVED, True)])
def test_auto_registration_shortcut_gives_the_general_result(monkeypatch, base, registered):
    """The same fit, "before" and "unregistered" with the shortcut and without it."""
    nominal, meas = _data("pose", base=base)
    fast = calibrate(nominal, meas)
    monkeypatch.setattr(C, "_auto_registration", lambda model, meas: None)
    slow = calibrate(nominal, meas)
    assert fast.registered is slow.registered is registered
    np.testing.assert_allclose(fast.start.base, slow.start.base, rtol=0, atol=1e-15)
    for a, b in [(fast.data.before, slow.data.before), (fast.data.after, slow.data.after)]:
        np.testing.assert_allclose(a.position, b.position, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(a.rotation, b.rotation, rtol=1e-12, atol=1e-15)
    if registered:
        np.testing.assert_allclose(fast.data.unregistered.position,
                                   slow.data.unregistered.position, rtol=1e-12)
    else:
        assert fast.data.unregistered is None and slow.data.unregistered is None
    np.testing.assert_allclose(fast.model.home, slow.model.home, rtol=0, atol=1e-12)


def test_before_from_the_first_evaluation_equals_a_validation():
    nominal, meas = _data("position", base=MOVED)
    res = calibrate(nominal, meas)
    assert res.registered
    e = measurement_errors(res.start, meas)
    np.testing.assert_allclose(res.data.before.position, e.position, rtol=1e-12, atol=1e-15)


def test_subset_is_a_read_only_view_equal_to_the_indexed_subset():
    _, meas = _data("pose", n=20)
    view = meas.subset(slice(5, 12))
    copy = meas.subset(np.arange(5, 12))
    assert isinstance(view, Measurements) and len(view) == 7
    assert np.shares_memory(view.q, meas.q) and not np.shares_memory(copy.q, meas.q)
    for name in ("q", "poses", "rows"):
        assert np.array_equal(getattr(view, name), getattr(copy, name))
        assert not getattr(view, name).flags.writeable
        assert not getattr(copy, name).flags.writeable
    assert len(meas.subset(meas.q[:, 0] > 0)) == int(np.sum(meas.q[:, 0] > 0))  # a mask
    with pytest.raises(DataError, match="1-d index"):
        meas.subset(3)


def test_chunked_errors_with_reused_arrays_equal_one_pass(monkeypatch):
    nominal, meas = _data("pose", n=50)
    one = measurement_errors(nominal, meas)
    monkeypatch.setattr(Rz, "ERROR_CHUNK", 7)  # a last chunk of another size, too
    many = measurement_errors(nominal, meas)
    np.testing.assert_allclose(many.position, one.position, rtol=1e-13, atol=0)
    np.testing.assert_allclose(many.rotation, one.rotation, rtol=1e-12, atol=1e-18)
    # and bit for bit those of each chunk evaluated on its own (no stale reused array)
    for i in range(0, 50, 7):
        part = measurement_errors(nominal, meas.subset(np.arange(i, min(i + 7, 50))))
        assert np.array_equal(many.position[i:i + 7], part.position)
        assert np.array_equal(many.rotation[i:i + 7], part.rotation)
    empty = measurement_errors(nominal, meas.subset(slice(0, 0)))
    assert empty.position.shape == (0,)
