"""The row maps of poecal.calibration.identification.rows against the twist-column path, and
the chunked Gram."""

from __future__ import annotations

import numpy as np
import pytest

from poecal import robots
from poecal.calibration.identification import parameters as P
from poecal.calibration.identification.residuals import (
    Sigmas,
    residual_blocks,
    residual_system,
    residuals,
)
from poecal.calibration.identification.solvers import solve
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.identification.svd import gram, gram_system
from poecal.calibration.simulate import (
    Perturbation,
    perturb_model,
    random_configurations,
    simulate_measurements,
)
from poecal.kinematics import Joint, Marker, RobotModel
from poecal.kinematics.stations import Station
from poecal.lie import se3

PREFIX_BLOCKS = (P.JointOffsets, P.JointAxes, P.ToolFrame, P.BaseFrame)


def _mixed() -> RobotModel:
    joints = (
        Joint.revolute("r1", [0, 0, 1], [0.1, 0.0, 0.0], offset=0.2),
        Joint.prismatic("p2", [1, 1, 0], normalize=True, offset=-0.05),
        Joint.helical("h3", [1, 0, 0], [0.0, 0.3, 0.2], pitch=0.05),
        Joint.revolute("r4", [0, 1, 0], [0.5, 0.0, 0.1], offset=-0.4),
    )
    return RobotModel(joints, se3.exp([0.3, -0.2, 0.9, 0.7, 0.1, 0.4]), name="mixed",
                      base=se3.exp([0.1, 0.2, -0.3, 1, 2, 3]),
                      markers=(Marker("a", [0.05, 0, 0]), Marker("b", [0, 0.04, 0.02])))


def _data(model, kind, rng, n=30):
    return simulate_measurements(model, random_configurations(model, n, rng), rng, kind=kind)


def _twist_path(model, meas, blocks, sigmas=Sigmas()):
    """residual_blocks with every block's columns from twist_columns (the reference)."""
    saved = {cls: cls.prefix_terms for cls in PREFIX_BLOCKS}
    try:
        for cls in PREFIX_BLOCKS:
            cls.prefix_terms = lambda self, model: None
        return residual_blocks(model, meas, blocks, sigmas)
    finally:
        for cls, f in saved.items():
            cls.prefix_terms = f


CASES = [(name, kind, spec) for name in ("puma560", "mixed") for kind in ("pose", "position")
         for spec in ("full", "full+base", "offsets+base+tool", "paper")]


@pytest.mark.parametrize(("name", "kind", "spec"), CASES)
def test_prefix_columns_equal_the_twist_columns(name, kind, spec):
    model = _mixed() if name == "mixed" else robots.load(name)
    rng = np.random.default_rng(4)
    meas = _data(model, kind, rng)
    m, sp = ParameterSpec.named(spec).for_data(model, meas)
    m = perturb_model(m, rng, Perturbation(position_m=2e-3, angle_rad=0.01, offset_rad=0.01))
    blocks = sp.build(m, meas)
    assert any(b.prefix_terms(m) is not None for b in blocks)
    r, J = residual_blocks(m, meas, blocks)
    r0, J0 = _twist_path(m, meas, blocks)
    np.testing.assert_array_equal(r, r0)
    assert J.shape == J0.shape == (6 if kind == "pose" else 3, J.shape[1], len(meas))
    np.testing.assert_allclose(J, J0, rtol=0, atol=1e-12 * np.abs(J0).max())


def test_prefix_columns_in_station_frames():
    model = robots.load("puma560").replace(stations=(
        Station("s0", np.eye(4)), Station("s1", se3.exp([0.1, -0.2, 0.3, 1.0, 0.5, -0.2]))))
    rng = np.random.default_rng(8)
    q = random_configurations(model, 20, rng)
    meas = simulate_measurements(model, q, rng, station=np.arange(20) % 2)
    assert meas.n_stations == 2
    blocks = ParameterSpec.named("full+base").for_data(model, meas)[1].build(model, meas)
    r, J = residual_blocks(model, meas, blocks)
    r0, J0 = _twist_path(model, meas, blocks)
    np.testing.assert_allclose(J, J0, rtol=0, atol=1e-12 * np.abs(J0).max())


def test_residual_system_layout_and_its_gram():
    model = robots.load("puma560")
    rng = np.random.default_rng(2)
    meas = _data(model, "pose", rng, n=25)
    blocks = ParameterSpec.named("full").build(model, meas)
    A = residual_system(model, meas, blocks)
    p = sum(b.size for b in blocks)
    assert A.shape == (p + 1, 6, 25) and A.flags.c_contiguous
    res = residuals(model, meas, blocks)
    # the layout is the point; the two paths may differ in the last bit (SIMD), never more
    np.testing.assert_allclose(A[p].T.reshape(-1), res.r, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(A[:p].transpose(2, 1, 0).reshape(-1, p), res.J, rtol=1e-13,
                               atol=1e-13 * np.abs(res.J).max())
    G = gram(res.J, res.r)
    np.testing.assert_allclose(gram_system(A.copy()), G, rtol=1e-13, atol=1e-13 * np.abs(G).max())
    w = rng.uniform(0.2, 1.0, 25)
    Gw = gram(res.J * np.repeat(np.sqrt(w), 6)[:, None], res.r * np.repeat(np.sqrt(w), 6))
    np.testing.assert_allclose(gram_system(A, np.sqrt(w)), Gw, rtol=1e-13,
                               atol=1e-13 * np.abs(Gw).max())


@pytest.mark.parametrize("loss", ["linear", "huber"])
def test_chunked_solve_equals_one_chunk(loss):
    nominal = robots.load("puma560")
    rng = np.random.default_rng(12)
    true = perturb_model(nominal, rng, Perturbation(position_m=1e-3, angle_rad=1e-3,
                                                    offset_rad=1e-3))
    meas = simulate_measurements(true, random_configurations(nominal, 300, rng), rng)
    spec = ParameterSpec.named("full")
    model, spec = spec.for_data(nominal, meas)
    one = solve(model, meas, spec, loss=loss, chunk=10_000)
    many = solve(model, meas, spec, loss=loss, chunk=37)
    assert len(one.history) == len(many.history)
    np.testing.assert_allclose(many.model.screws, one.model.screws, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(many.model.home, one.model.home, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(many.gram, one.gram, rtol=1e-10, atol=1e-10 * np.abs(one.gram).max())
    np.testing.assert_allclose(many.r, one.r, rtol=1e-9, atol=1e-9)


def test_reused_work_arrays_give_the_same_systems():
    """A solver's evaluations share their large arrays (``work``): each result equals a
    fresh evaluation, for a changed model and a chunk of another size too."""
    nominal = robots.load("puma560")
    rng = np.random.default_rng(6)
    meas = _data(nominal, "pose", rng, n=40)
    blocks = ParameterSpec.named("full").build(nominal, meas)
    other = perturb_model(nominal, rng, Perturbation(position_m=1e-3, angle_rad=1e-3,
                                                     offset_rad=1e-3))
    work: dict = {}
    for m, part in [(nominal, meas), (other, meas), (other, meas.subset(np.arange(13))),
                    (nominal, meas)]:
        fresh = residual_system(m, part, blocks)
        again = residual_system(m, part, blocks, work=work).copy()
        np.testing.assert_array_equal(again, fresh)
    assert len(work) > 0


def test_measurement_errors_in_chunks_equal_one_pass(monkeypatch):
    import sys

    residual_module = sys.modules["poecal.calibration.identification.residuals"]
    model = robots.load("puma560")
    rng = np.random.default_rng(9)
    for kind in ("pose", "position"):
        meas = _data(model, kind, rng, n=50)
        whole = residual_module.measurement_errors(model, meas)
        monkeypatch.setattr(residual_module, "ERROR_CHUNK", 7)
        parts = residual_module.measurement_errors(model, meas)
        monkeypatch.undo()
        # the same arithmetic on other block sizes: equal to round-off (SIMD tails)
        np.testing.assert_allclose(parts.position, whole.position, rtol=1e-9, atol=1e-15)
        if kind == "pose":
            np.testing.assert_allclose(parts.rotation, whole.rotation, rtol=1e-9, atol=1e-15)
        else:
            assert parts.rotation is None and whole.rotation is None
