"""The planning room's constraints: each on hand-made configurations, a plugged-in one
honoured by the planner, and the moves between consecutive planned configurations."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

import poecal
from poecal.calibration.planning import (
    Check,
    Condition,
    Constraint,
    Constraints,
    JointLimits,
    Tracker,
    TrackerCone,
    TrackerRange,
    candidate_configurations,
    default_constraints,
)
from poecal.errors import DataError
from poecal.kinematics.model import Joint

KW = {"n_candidates": 200, "n_evaluation": 100, "random_draws": 3}
TOOL = np.zeros((1, 3))  # the tool origin, in the tool frame


@pytest.fixture(scope="module")
def puma():
    return poecal.robots.load("puma560")


@pytest.fixture(scope="module")
def arm():
    """One revolute joint about z through the origin, the tool 1 m out along x: the tool
    point at ``q`` is ``(cos q, sin q, 0)``."""
    M = np.eye(4)
    M[0, 3] = 1.0
    return poecal.RobotModel([Joint.revolute("a", [0, 0, 1], [0, 0, 0])], M)


def _passed(constraint, model, q):
    """The one check of ``constraint`` on the configurations ``q`` (one a row)."""
    (check,) = constraint.check(model, np.asarray(q, float).reshape(len(q), model.n_joints))
    return check.passed.tolist()


def test_joint_limits_allow_the_range_less_the_margin(puma):
    lo = np.array([j.limits[0] for j in puma.joints])
    hi = np.array([j.limits[1] for j in puma.joints])
    mid, pad = (lo + hi) / 2, 0.1 * (hi - lo)
    over = mid.copy()
    over[2] = hi[2] - pad[2] + 1e-9  # joint 3 just past the limit less the margin
    edge = mid.copy()
    edge[2] = hi[2] - pad[2]  # on it: allowed
    assert _passed(JointLimits(0.1), puma, [mid, over, edge, hi]) == [True, False, True, False]
    assert _passed(JointLimits(), puma, [hi]) == [True]
    assert JointLimits().check_moves(puma, mid[None], hi[None]) == ()  # a box: nothing to check
    with pytest.raises(DataError) as e:
        JointLimits(0.5)
    assert e.value.where == "margin"


def test_tracker_range_just_inside_and_just_outside(arm):
    # tracker at (3, 0, 0): the tool point is sqrt(10 - 6 cos q) away, 2.5 m at cos q = 0.625
    edge = np.arccos(0.625)
    rng = TrackerRange(Tracker(position=(3.0, 0.0, 0.0), range_m=(1.5, 2.5)), TOOL)
    assert _passed(rng, arm, [0.0, edge - 1e-6, edge + 1e-6, np.pi]) == [True, True, False,
                                                                        False]
    near = TrackerRange(Tracker(position=(3.0, 0.0, 0.0), range_m=(2.2, 9.0)), TOOL)
    assert _passed(near, arm, [0.0, edge]) == [False, True]  # 2 m is nearer than 2.2 m
    (check,) = rng.check(arm, np.zeros((1, 1)))
    assert (check.name, check.description) == ("range", "with every point 1.5-2.5 m from "
                                               "the tracker")


def test_tracker_cone_just_inside_and_just_outside(arm):
    # at q = pi/2 the tool point (0, 1, 0) is atan(1/3) off the axis from (3, 0, 0) along -x
    off = np.arctan(1 / 3)
    q = [[0.0], [np.pi / 2], [-np.pi / 2], [np.pi]]
    for half, expected in ((off + 1e-6, [True, True, True, True]),
                           (off - 1e-6, [True, False, False, True])):
        tracker = Tracker(position=(3.0, 0.0, 0.0), cone_axis=(-1.0, 0.0, 0.0),
                          cone_half_angle=half)
        assert _passed(TrackerCone(tracker, TOOL), arm, q) == expected
    behind = Tracker(position=(3.0, 0.0, 0.0), cone_axis=(1.0, 0.0, 0.0), cone_half_angle=0.5)
    assert _passed(TrackerCone(behind, TOOL), arm, q) == [False] * 4
    with pytest.raises(DataError) as e:
        TrackerCone(Tracker(), TOOL).check(arm, np.zeros((1, 1)))
    assert e.value.where == "cone"


def test_the_tracker_checks_are_the_two_constraints(puma):
    tracker = Tracker(position=(2.0, 0.5, 0.4), range_m=(1.4, 2.6), cone_axis=(-1.0, 0.0, 0.0),
                      cone_half_angle=np.deg2rad(35))
    q = poecal.random_configurations(puma, 300, np.random.default_rng(2))
    points = poecal.marker_positions(puma, q, frame="world")
    old = tracker.checks(points)
    new = default_constraints(puma, tracker=tracker).check(puma, q)
    assert [c.name for c in new] == ["margin", "range", "cone"]
    for (name, text, mask), check in zip(old, new[1:]):
        assert (name, text) == (check.name, check.description)
        assert np.array_equal(mask, check.passed)
    assert 0 < new[1].passed.sum() < 300 and 0 < new[2].passed.sum() < 300


@dataclass(frozen=True, eq=False)
class Recording(Constraint):
    """Allows configurations with joint 1 at or below 0; remembers what it was asked."""

    name = "q1"
    asked: list = field(default_factory=list)
    moves: list = field(default_factory=list)

    def check(self, model, q):
        self.asked.append(q.copy())
        return (Check("q1", "with joint 1 at or below 0", q[:, 0] <= 0),)

    def check_moves(self, model, q_from, q_to):
        self.moves.append((q_from.copy(), q_to.copy()))
        return (Check("q1 moves", "with joint 1 falling", q_to[:, 0] <= q_from[:, 0]),)


def test_each_constraint_is_asked_about_what_the_ones_before_left(puma):
    tracker = Tracker(position=(2.0, 0.5, 0.4), range_m=(1.4, 2.6))
    q = poecal.random_configurations(puma, 400, np.random.default_rng(3))
    rec = Recording()
    ok, stages = (default_constraints(puma, tracker=tracker) + (rec,)).select(puma, q)
    in_range = tracker.range_check(poecal.marker_positions(puma, q, frame="world")).passed
    assert np.array_equal(rec.asked[0], q[in_range])  # only the ones in range, in order
    assert np.array_equal(ok, in_range & (q[:, 0] <= 0))
    assert [(a, c) for a, _, c in stages] == [("margin", 400), ("range", in_range.sum()),
                                              ("q1", ok.sum())]


def test_a_plugged_in_constraint_is_honoured_by_the_planner(puma):
    rec = Recording()
    plan = poecal.plan_configurations(puma, 8, constraints=[rec], **KW)
    assert np.all(plan.q[:, 0] <= 0) and np.all(plan.space.q[:, 0] <= 0)
    assert plan.stages[-2][0] == "q1" and plan.stages[-1] == ("pool", "kept (the pool size)",
                                                              200)
    assert plan.as_dict()["constraints"][2] == {
        "constraint": "q1", "description": "with joint 1 at or below 0",
        "remaining": plan.stages[2][2]}
    # the moves between consecutive configurations first, in the plan's order (issue 20:
    # then the detours around the moves it refuses)
    q_from, q_to = rec.moves[0]
    assert np.array_equal(q_from, plan.q[:-1]) and np.array_equal(q_to, plan.q[1:])
    (moves,) = plan.moves
    assert moves.name == "q1 moves" and len(moves.passed) == 7
    assert np.array_equal(moves.passed, plan.q[1:, 0] <= plan.q[:-1, 0])
    # one that removes every candidate is named where the error says so
    nothing = Condition("upright", "upright", lambda m, q: np.zeros(len(q), dtype=bool))
    with pytest.raises(DataError, match="only 0 candidate configurations are left .*0 "
                                        "upright.*8 are needed") as e:
        poecal.plan_configurations(puma, 8, constraints=[nothing], **KW)
    assert e.value.where == "upright"


def test_a_constraint_that_allows_everything_changes_nothing_but_the_stages(puma):
    tracker = Tracker(position=(2.0, 0.5, 0.4), range_m=(1.4, 2.6), cone_axis=(-1.0, 0.0, 0.0),
                      cone_half_angle=np.deg2rad(60))
    plain = poecal.plan_configurations(puma, 8, tracker=tracker, **KW)
    anything = Condition("any", "anything", lambda m, q: np.ones(len(q), dtype=bool))
    more = poecal.plan_configurations(puma, 8, tracker=tracker, constraints=(anything,), **KW)
    assert np.array_equal(plain.q, more.q) and plain.value == more.value
    assert plain.moves == () and more.moves == ()  # none of today's checks moves
    assert [s[0] for s in more.stages] == ["n_candidates", "margin", "range", "cone", "any",
                                           "pool"]
    assert more.stages[:4] == plain.stages[:4] and more.stages[4][2] == plain.stages[3][2]


def test_given_candidates_are_checked_by_the_plugged_in_constraints(puma):
    given = poecal.random_configurations(puma, 50, np.random.default_rng(8))
    q, stages = candidate_configurations(puma, 10, None, given=given, margin=0.0,
                                         constraints=[Recording()])
    assert np.array_equal(q, given[given[:, 0] <= 0])
    assert stages[-1] == ("q1", "with joint 1 at or below 0", int(np.sum(given[:, 0] <= 0)))


def test_what_is_not_a_constraint_is_told(puma):
    with pytest.raises(TypeError, match=r"constraints\[1\]: expected a Constraint"):
        Constraints((JointLimits(), "floor"))
    with pytest.raises(TypeError, match="constraints: expected a sequence of Constraint"):
        poecal.plan_configurations(puma, 8, constraints=JointLimits(), **KW)
    short = Condition("short", "short", lambda m, q: np.ones(2, dtype=bool))
    with pytest.raises(TypeError, match="short.check: 2 verdicts for 5 rows"):
        Constraints((short,)).check(puma, np.zeros((5, 6)))
    with pytest.raises(TypeError, match="expected a 1-D boolean mask"):
        Check("x", "x", np.zeros(3))
    with pytest.raises(TypeError, match="2 details for 3 rows"):
        Check("x", "x", np.ones(3, dtype=bool), detail=["", ""])
    with pytest.raises(DataError, match=r"expected \(k, 3\) points") as e:
        TrackerRange(Tracker(), np.zeros(3))
    assert e.value.where == "points"


def test_the_planner_draws_through_the_one_sampler():
    # candidates and evaluation configurations come from kinematics/sampling.py
    room = Path(poecal.__file__).parent / "calibration" / "planning"
    bad = [p.name for p in room.glob("*.py") if ".uniform(" in p.read_text()]
    assert not bad, "planning modules drawing their own configurations: " + ", ".join(bad)
