"""Measurement planning: the criteria, their low-rank updates, DETMAX and the constraints."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration.identifiability.analysis import predicted_position_std
from poecal.calibration.planning import (
    Tracker,
    candidate_configurations,
    design_space,
    exchange,
    joint_bounds,
    planned_measurements,
    update_objectives,
)
from poecal.calibration.simulate import Perturbation, TrackerNoise
from poecal.errors import DataError, ModelError
from poecal.kinematics.model import Joint


@pytest.fixture(scope="module")
def puma():
    return poecal.robots.load("puma560")


@pytest.fixture(scope="module")
def space(puma):
    rng = np.random.default_rng(11)
    q, _ = candidate_configurations(puma, 150, rng)
    return design_space(puma, q, evaluation=poecal.random_configurations(puma, 60, rng))


def _objective(space, design, criterion):
    """The criterion recomputed from scratch, from the stacked rows of the design."""
    B = space.rows[design].reshape(-1, space.rank)
    M = B.T @ B
    if criterion == "I":
        return np.trace(np.linalg.inv(M) @ space.weight)
    if criterion == "O3":
        return -np.linalg.svd(B, compute_uv=False)[-1] ** 2
    return -np.linalg.slogdet(M)[1]


@pytest.mark.parametrize("criterion", ["I", "D", "O3"])
def test_batched_updates_equal_the_criterion_recomputed_from_scratch(space, criterion):
    design = np.arange(0, 60, 6)  # 10 configurations, 90 rows for 33 parameters
    M = space.information(design)
    others = np.setdiff1d(np.arange(len(space.q)), design)
    added = update_objectives(space, M, others, criterion, +1)
    dropped = update_objectives(space, M, design, criterion, -1)
    for c, v in zip(others[::7], added[::7]):
        assert v == pytest.approx(_objective(space, np.append(design, c), criterion), rel=1e-8)
    for i, v in enumerate(dropped):
        assert v == pytest.approx(_objective(space, np.delete(design, i), criterion), rel=1e-8)
    # a point whose removal leaves the rest singular scores inf, not a finite number
    few = design[:5]  # 5 configurations determine the 33, any 4 do not (rank 27)
    M = space.information(few)
    assert np.linalg.eigvalsh(M)[0] > 1e-6
    for crit in ("I", "D"):
        assert np.all(np.isinf(update_objectives(space, M, few, crit, -1)))
    assert np.all(np.abs(update_objectives(space, M, few, "O3", -1)) < 1e-9)


@pytest.mark.parametrize("parameters, kind", [("full", "position"), ("full", "pose"),
                                              ("full+base", "position"), ("paper", "pose")])
def test_I_is_the_mean_predicted_variance_of_analyze(puma, parameters, kind):
    rng = np.random.default_rng(5)
    q, _ = candidate_configurations(puma, 120, rng, kind=kind)
    ev = poecal.random_configurations(puma, 40, rng)
    sp = design_space(puma, q, evaluation=ev, kind=kind, parameters=parameters)
    design, _ = exchange(sp, 10, "I")
    # independently: analyze the planned measurements and average its predicted variance
    ident = poecal.analyze(puma, planned_measurements(puma, q[design], kind), parameters)
    assert ident.rank == ident.expected_rank == sp.rank
    points = puma.marker_names if kind == "position" else [None]
    var = np.mean([predicted_position_std(ident.model, ident.blocks, ident.covariance, ev,
                                          marker=m) ** 2 for m in points])
    assert sp.value(design, "I") == pytest.approx(var, rel=1e-7)
    assert 1e-12 < var < 1e-8  # micrometres, as 10 µm sigmas on a 1 m arm give


def test_O1_ranks_as_D_and_O3_is_the_smallest_scaled_singular_value(space):
    d_design, _ = exchange(space, 8, "D")
    o1_design, _ = exchange(space, 8, "O1")
    assert np.array_equal(d_design, o1_design)
    B = space.rows[d_design].reshape(-1, space.rank) / np.sqrt(8)
    s = np.linalg.svd(B, compute_uv=False)
    assert space.value(d_design, "O3") == pytest.approx(s[-1], rel=1e-9)
    assert space.value(d_design, "O1") == pytest.approx(np.exp(np.mean(np.log(s)))
                                                        / np.sqrt(8 * 3), rel=1e-9)


@pytest.mark.parametrize("criterion", ["I", "D", "O3"])
def test_the_exchange_beats_every_random_design(space, criterion):
    design, accepted = exchange(space, 8, criterion)
    assert len(set(design.tolist())) == 8
    rng = np.random.default_rng(2)
    best = min(space.objective(space.information(rng.choice(len(space.q), 8, replace=False)),
                               criterion) for _ in range(50))
    assert space.objective(space.information(design), criterion) < best


def test_a_plan_beats_random_configurations_on_the_held_out_error(puma):
    rng = np.random.default_rng(21)
    plan = poecal.plan_configurations(puma, 10, n_candidates=300, n_evaluation=200,
                                      random_draws=10, rng=np.random.default_rng(3))
    assert plan.value < plan.random_value  # I, m^2
    assert plan.position_std_rms < 0.85 * plan.random_position_std_rms
    assert plan.random_equivalent is not None and plan.random_equivalent > 12
    true = poecal.perturb_model(puma, rng, Perturbation(position_m=1e-3,
                                                        angle_rad=np.deg2rad(0.05),
                                                        offset_rad=np.deg2rad(0.05),
                                                        marker_m=1e-3))
    qv = poecal.random_configurations(puma, 500, rng)
    noise = TrackerNoise(position_m=10e-6, position_per_m=0.0)

    def heldout_ms(q):  # mean squared held-out error of one calibration on q (m^2)
        meas = poecal.simulate_measurements(true, q, rng, kind="position", noise=noise)
        cal = poecal.calibrate(puma, meas).model
        d = (poecal.marker_positions(cal, qv, frame="world")
             - poecal.marker_positions(true, qv, frame="world"))
        return np.mean(np.sum(d**2, -1))

    # RMS over noise draws (the plan) and over random designs of the same candidates
    planned = np.sqrt(np.mean([heldout_ms(plan.q) for _ in range(4)]))
    cand = plan.space.q
    random = np.sqrt(np.mean([heldout_ms(cand[rng.choice(len(cand), 10, replace=False)])
                              for _ in range(8)]))
    assert planned < 0.85 * random
    # and the plan's prediction is what its calibrations achieve
    assert planned == pytest.approx(plan.position_std_rms, rel=0.25)


def test_every_planned_configuration_meets_the_constraints(puma):
    tracker = Tracker(position=(2.0, 0.5, 0.4), range_m=(1.4, 2.6), cone_axis=(-1.0, 0.0, 0.0),
                      cone_half_angle=np.deg2rad(35))
    plan = poecal.plan_configurations(puma, 9, n_candidates=200, margin=0.1, tracker=tracker,
                                      min_distance=np.deg2rad(30), n_evaluation=100,
                                      random_draws=3, rng=np.random.default_rng(4))
    stages = dict((a, c) for a, _, c in plan.stages)
    assert stages["n_candidates"] > stages["range"] >= stages["cone"] >= len(plan.space.q)
    lo, hi = joint_bounds(puma, 0.1)
    assert np.all((plan.q >= lo) & (plan.q <= hi))
    span = np.array([b - a for a, b in (j.limits for j in puma.joints)])
    assert np.all(lo == pytest.approx(np.array([j.limits[0] for j in puma.joints]) + 0.1 * span))
    x = poecal.marker_positions(puma, plan.q, frame="world") - np.array([2.0, 0.5, 0.4])
    dist = np.linalg.norm(x, axis=-1)
    assert np.all((dist >= 1.4) & (dist <= 2.6))
    angle = np.arccos(-x[..., 0] / dist)
    assert np.all(angle <= np.deg2rad(35))
    d = np.linalg.norm(plan.q[:, None] - plan.q[None], axis=-1)
    assert np.all(d[~np.eye(9, dtype=bool)] >= np.deg2rad(30))


def test_the_candidates_given_are_the_ones_chosen_from(puma):
    given = poecal.random_configurations(puma, 60, np.random.default_rng(8), margin=0.1)
    given[:5] = np.array([j.limits[1] for j in puma.joints])  # at the limit: filtered out
    plan = poecal.plan_configurations(puma, 8, candidates=given, n_evaluation=100,
                                      random_draws=3)
    assert plan.stages[0] == ("candidates", "given", 60)
    assert plan.stages[1][2] == 55
    rows = {tuple(r) for r in given[5:]}
    assert all(tuple(r) in rows for r in plan.q)


def test_planned_measurements_are_what_the_nominal_model_predicts(puma):
    q = poecal.random_configurations(puma, 4, np.random.default_rng(1))
    meas = planned_measurements(puma, q, markers=["smr3", "smr1"])
    assert meas.kind == "position" and len(meas) == 8
    assert meas.marker.tolist() == [2, 0] * 4
    assert poecal.validate(puma, meas).position_rms < 1e-12
    poses = planned_measurements(puma, q, "pose")
    assert poses.kind == "pose" and poecal.validate(puma, poses).position_rms < 1e-12
    bare = puma.replace(markers=())
    assert planned_measurements(bare, q).kind == "pose"
    assert planned_measurements(bare, q, "position").marker.tolist() == [-1] * 4


def test_joint_ranges_and_their_margins():
    m = poecal.robots.load("elbow3r")  # no limits: revolute joints span ±pi
    lo, hi = joint_bounds(m, 0.25)
    assert lo == pytest.approx([-np.pi / 2] * 3) and hi == pytest.approx([np.pi / 2] * 3)
    for bad in (-0.1, 0.5):
        with pytest.raises(DataError) as e:
            joint_bounds(m, bad)
        assert e.value.where == "margin"
    slide = poecal.RobotModel([Joint.revolute("a", [0, 0, 1], [0, 0, 0]),
                               Joint.prismatic("d", [1, 0, 0])], np.eye(4))
    with pytest.raises(ModelError, match="prismatic joint 'd' has no limits"):
        joint_bounds(slide)


def test_bad_requests_name_the_argument(puma):
    kw = {"n_candidates": 100, "n_evaluation": 50, "random_draws": 2}
    with pytest.raises(DataError, match="plan at least 4") as e:
        poecal.plan_configurations(puma, 3, **kw)
    assert e.value.where == "n"
    with pytest.raises(DataError, match=r"only 0 candidate configurations are left .*0 with "
                                        r"every point 5-6 m from the tracker.*8 are needed") as e:
        poecal.plan_configurations(puma, 8, tracker=Tracker(range_m=(5.0, 6.0)), **kw)
    assert e.value.where == "range"
    with pytest.raises(DataError) as e:
        poecal.plan_configurations(puma, 8, criterion="A", **kw)
    assert e.value.where == "criterion"
    with pytest.raises(DataError) as e:
        Tracker(cone_axis=(1.0, 0.0, 0.0), cone_half_angle=0.0)
    assert e.value.where == "cone"
    with pytest.raises(DataError) as e:
        poecal.plan_configurations(puma, 8, min_distance=np.deg2rad(500), **kw)
    assert e.value.where == "min_distance"


def test_wrong_python_types_are_clear_errors(puma):
    with pytest.raises(TypeError) as e:
        poecal.plan_configurations("ur5", 5)
    assert str(e.value) == ("model: expected a RobotModel, got str ('ur5'); load it with "
                            "poecal.load_any_model('builtin:ur5')")
    for n, shown in (("5", "str '5'"), (2.5, "float 2.5"), (True, "bool True")):
        with pytest.raises(TypeError) as e:  # a wrong type (the issue-18 rule)
            poecal.plan_configurations(puma, n)
        assert str(e.value) == f"n: expected an integer, got {shown}"
    with pytest.raises(DataError) as e:
        poecal.plan_configurations(puma, 0)
    assert e.value.where == "n" and str(e.value) == "n: must be at least 1, got 0"
    with pytest.raises(DataError, match=r"\(m, 6\) array .* shape \(1, 2\)") as e:
        poecal.plan_configurations(puma, 8, candidates=[[1.0, 2.0]])
    assert e.value.where == "candidates"
