"""Via configurations around refused moves (poecal.calibration.planning.vias)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

import poecal
from poecal.calibration.planning.constraints import Check, Constraint, Constraints
from poecal.calibration.planning.vias import allowed_moves, corners, route_through

STEPS = 200


@dataclass(frozen=True)
class Pillar(Constraint):
    """A forbidden square of joints 1 and 2 (|q1|, |q2| < half): configurations in it and
    straight moves through it are refused (the line sampled at STEPS points)."""

    half: float = 0.3
    name: ClassVar[str] = "pillar"

    def inside(self, q: np.ndarray) -> np.ndarray:
        return (np.abs(q[..., 0]) < self.half) & (np.abs(q[..., 1]) < self.half)

    def check(self, model, q):
        return (Check(self.name, "outside the pillar", ~self.inside(q)),)

    def check_moves(self, model, q_from, q_to):
        t = np.linspace(0.0, 1.0, STEPS)[:, None, None]
        line = q_from[None] + t * (q_to - q_from)[None]
        hit = self.inside(line).any(axis=0)
        return (Check(self.name, "no move through the pillar", ~hit,
                      np.where(hit, "through the pillar", "")),)


def dense_clear(a: np.ndarray, b: np.ndarray, half: float = 0.3) -> bool:
    """Independent of the constraint's own sampling: 20,001 points along the line."""
    t = np.linspace(0.0, 1.0, 20001)[:, None]
    line = a + t * (b - a)
    return not ((np.abs(line[:, 0]) < half) & (np.abs(line[:, 1]) < half)).any()


@pytest.fixture()
def model():
    return poecal.robots.load("ur10")


def _pool(rng, n=400):
    pool = rng.uniform(-2.0, 2.0, size=(n, 6))
    return pool[~Pillar().inside(pool)]


def test_a_move_through_the_pillar_is_driven_around_it(model):
    rng = np.random.default_rng(1)
    q = np.zeros((3, 6))
    q[0, :2] = (-1.0, 0.0)   # -> through the pillar -> (1, 0)
    q[1, :2] = (1.0, 0.0)
    q[2, :2] = (1.0, 1.0)    # clear of it
    route = route_through(model, q, Constraints((Pillar(),)), _pool(rng))
    assert route.n_vias >= 1 and route.blocked == ()
    # the measured rows are the plan's, in order; the vias sit in the blocked move only
    np.testing.assert_array_equal(route.q[route.measure], q)
    assert route.measure[0] and route.measure[-2:].all()
    for a, b in zip(route.q[:-1], route.q[1:]):
        assert dense_clear(a, b)
    assert not Pillar().inside(route.q).any()


def test_corners_take_each_joint_from_one_end():
    a, b = np.zeros(3), np.array([1.0, 2.0, 3.0])
    c = corners(a, b)
    assert c.shape == (6, 3)
    assert {tuple(r) for r in c} == {(x, y, z) for x in (0, 1) for y in (0, 2) for z in (0, 3)
                                     } - {(0, 0, 0), (1, 2, 3)}


def test_the_start_move_is_checked_and_a_hopeless_move_is_named(model):
    q = np.zeros((1, 6))
    q[0, :2] = (1.0, 0.0)
    start = np.zeros(6)
    start[:2] = (-1.0, 0.0)
    route = route_through(model, q, Constraints((Pillar(),)), np.empty((0, 6)), start=start)
    assert route.q.shape == (1, 6) and route.measure.tolist() == [True]
    assert route.blocked == (0,) and route.reasons == ("pillar: through the pillar",)
    # with a pool the start move gets its via, before the first measured row
    route = route_through(model, q, Constraints((Pillar(),)), _pool(np.random.default_rng(2)),
                          start=start)
    assert route.measure.tolist() == [False, True] and route.blocked == ()
    assert dense_clear(start, route.q[0]) and dense_clear(route.q[0], route.q[1])


def test_allowed_moves_route_unchanged_and_speeds_price_the_via(model):
    q = np.random.default_rng(3).uniform(0.5, 2.0, size=(5, 6))
    route = route_through(model, q, Constraints(()), np.empty((0, 6)))
    np.testing.assert_array_equal(route.q, q)
    assert route.measure.all() and route.blocked == () and route.n_vias == 0
    assert allowed_moves((), 4).tolist() == [True] * 4
    # a slow joint 3 makes vias that move it expensive: the chosen via moves it least
    a, b = np.zeros(6), np.zeros(6)
    a[:2], b[:2] = (-1.0, 0.0), (1.0, 0.0)
    pool = np.zeros((2, 6))
    pool[0, :3] = (0.0, 0.8, 1.5)   # clear, but moves joint 3 by 1.5 rad
    pool[1, :3] = (0.0, -1.2, 0.0)  # clear, joint 3 still, joint 2 further
    slow = np.array([1.0, 1.0, 0.01, 1.0, 1.0, 1.0])
    via = route_through(model, np.vstack([a, b]), Constraints((Pillar(),)), pool,
                        speeds=slow).q[1]
    np.testing.assert_array_equal(via, pool[1])
    fast = np.array([1.0, 1.0, 100.0, 1.0, 1.0, 1.0])
    via = route_through(model, np.vstack([a, b]), Constraints((Pillar(),)), pool,
                        speeds=fast).q[1]
    np.testing.assert_array_equal(via, pool[0])


def test_a_ur10_plan_is_driven_clear_of_the_floor_and_itself(tmp_path):
    """The README's UR10 plan: every row and every move of the written route clear, checked
    at a step four times finer than the planner's (0.5 degrees)."""
    from poecal.calibration.planning import cell_collision

    model = poecal.robots.load("ur10")
    plan = poecal.plan_configurations(
        model, 15, tracker=poecal.Tracker(position=(2.5, 0, 0.8), range_m=(1.5, 4),
                                          cone_axis=(-1, 0, 0), cone_half_angle=np.deg2rad(60)),
        constraints=(cell_collision(model, None, cell=None, floor="cell", link_radius=0.05,
                                    clearance=0.02),),
        sigmas=poecal.Sigmas(position_m=35e-6), rng=np.random.default_rng(0))
    route = plan.route
    assert route.blocked == () and route.measure.sum() == 15
    np.testing.assert_allclose(np.sort(route.q[route.measure], axis=0),
                               np.sort(plan.q, axis=0), atol=0)
    fine = cell_collision(model, None, cell=None, floor="cell", link_radius=0.05,
                          clearance=0.02)
    for a, b in zip(route.q[:-1], route.q[1:]):
        steps = int(np.ceil(np.abs(b - a).max() / np.deg2rad(0.5))) + 1
        line = a + np.linspace(0.0, 1.0, steps)[:, None] * (b - a)
        assert all(c.passed.all() for c in fine.check(model, line))
    # the drive order (with its vias) is quicker than the order the exchange chose
    assert plan.move_time < plan.unordered_move_time
