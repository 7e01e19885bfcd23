"""Via configurations around refused moves (poecal.calibration.planning.vias)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

import poecal
from poecal.calibration.planning.constraints import Check, Constraint, Constraints
from poecal.calibration.planning.order import move_times
from poecal.calibration.planning.vias import allowed_moves, route_through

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


def test_a_move_through_the_pillar_gets_one_cheapest_via(model):
    rng = np.random.default_rng(1)
    q = np.zeros((3, 6))
    q[0, :2] = (-1.0, 0.0)   # -> through the pillar -> (1, 0)
    q[1, :2] = (1.0, 0.0)
    q[2, :2] = (1.0, 1.0)    # clear of it
    pool = _pool(rng)
    route = route_through(model, q, Constraints((Pillar(),)), pool)
    assert route.n_vias == 1 and route.blocked == ()
    assert route.measure.tolist() == [True, False, True, True]
    np.testing.assert_array_equal(route.q[route.measure], q)
    for a, b in zip(route.q[:-1], route.q[1:]):
        assert dense_clear(a, b)
    # the via is the cheapest of the pool whose two moves are clear
    cost = move_times(q[:1], pool, np.ones(6))[0] + move_times(pool, q[1:2], np.ones(6))[:, 0]
    clear = np.array([dense_clear(q[0], v) and dense_clear(v, q[1]) for v in pool])
    got = np.flatnonzero((pool == route.q[1]).all(axis=1))
    assert len(got) == 1 and cost[got[0]] == pytest.approx(cost[clear].min(), rel=1e-12)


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
