"""The drive order of a plan: least total move time (calibration/planning/order.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import poecal
from poecal.calibration.planning import order
from poecal.calibration.planning.order import drive_order, joint_speeds, move_times, path_time
from poecal.robots import load as load_robot


def _brute(q, v, start):
    return min(path_time(q[list(p)], v, start) for p in itertools.permutations(range(len(q))))


def test_move_time_is_the_slowest_joint():
    v = np.array([1.0, 2.0, 0.5])
    assert move_times([0, 0, 0], [0.5, -3.0, 0.2], v) == pytest.approx(1.5)
    M = move_times(np.zeros((2, 3)), np.array([[1.0, 0, 0], [0, 0, 1.0]]), v)
    np.testing.assert_allclose(M, [[1.0, 2.0], [1.0, 2.0]])
    assert path_time([[1.0, 0, 0], [1.0, 0, 1.0]], v, start=[0, 0, 0]) == pytest.approx(3.0)


@pytest.mark.parametrize("n", range(2, 8))
@pytest.mark.parametrize("with_start", [False, True])
def test_order_is_the_brute_force_optimum(n, with_start):
    rng = np.random.default_rng(100 * n + with_start)
    for _ in range(4):
        q = rng.uniform(-3, 3, (n, 6))
        v = rng.uniform(0.5, 3, 6)
        start = rng.uniform(-3, 3, 6) if with_start else None
        o = drive_order(q, v, start)
        assert sorted(o.tolist()) == list(range(n))
        assert path_time(q[o], v, start) == pytest.approx(_brute(q, v, start), rel=1e-12)


def test_heuristic_beats_the_unordered_and_nearly_the_optimum(monkeypatch):
    monkeypatch.setattr(order, "EXACT_UP_TO", 0)  # the 2-opt / Or-opt path on small cases
    rng = np.random.default_rng(7)
    ratio = []
    for n in (5, 6, 7):
        for _ in range(5):
            q, v = rng.uniform(-3, 3, (n, 6)), rng.uniform(0.5, 3, 6)
            o = drive_order(q, v)
            assert sorted(o.tolist()) == list(range(n))
            t = path_time(q[o], v)
            assert t <= path_time(q, v) + 1e-12
            ratio.append(t / _brute(q, v, None))
    assert max(ratio) < 1.1 and np.mean(ratio) < 1.01


def test_large_order_never_exceeds_unordered_and_is_deterministic():
    rng = np.random.default_rng(3)
    q = rng.uniform(-3, 3, (60, 6))
    v = np.full(6, 2.0)
    start = np.zeros(6)
    o = drive_order(q, v, start)
    assert sorted(o.tolist()) == list(range(60))
    assert path_time(q[o], v, start) < 0.7 * path_time(q, v, start)
    np.testing.assert_array_equal(o, drive_order(q, v, start))


def test_start_is_respected():
    # on a line: from 10 the best tour runs down, from 0 up
    q = np.array([[3.0], [1.0], [4.0], [0.0], [2.0]])
    v = np.ones(1)
    np.testing.assert_array_equal(q[drive_order(q, v, [10.0])].ravel(), [4, 3, 2, 1, 0])
    np.testing.assert_array_equal(q[drive_order(q, v, [-1.0])].ravel(), [0, 1, 2, 3, 4])
    q = np.linspace(0, 5, 30)[np.random.default_rng(0).permutation(30)][:, None]
    np.testing.assert_allclose(q[drive_order(q, v, [6.0])].ravel(), np.linspace(5, 0, 30))


def test_joint_speeds_from_model_or_given():
    ur10 = load_robot("ur10")
    np.testing.assert_array_equal(joint_speeds(ur10), [2.16, 2.16, 3.15, 3.2, 3.2, 3.2])
    np.testing.assert_array_equal(joint_speeds(ur10, 1.0), np.ones(6))
    puma = load_robot("puma560")
    with pytest.raises(poecal.DataError, match="--joint-speed-deg-s"):
        joint_speeds(puma)
    with pytest.raises(poecal.DataError, match="1 or 6"):
        joint_speeds(puma, [1.0, 2.0])
    with pytest.raises(poecal.DataError, match="positive"):
        joint_speeds(puma, [0.0])


def _plan(model, **kw):
    return poecal.plan_configurations(model, 12, n_candidates=200, n_evaluation=60,
                                      random_draws=3, **kw)


def test_plan_is_in_drive_order_with_move_times():
    ur10 = load_robot("ur10")
    start = np.array([0, -1.57, 0, -1.57, 0, 0])
    p = _plan(ur10, start=start)
    v = ur10.max_speeds
    assert p.move_time == pytest.approx(path_time(p.q, v, start))
    assert p.move_time <= p.unordered_move_time
    np.testing.assert_array_equal(p.q[drive_order(p.q, v, start)], p.q)  # already optimal
    d = p.as_dict()
    assert d["move_time"] == p.move_time and d["start"] == start.tolist()
    assert d["unordered_move_time"] == p.unordered_move_time
    # the same configurations as without ordering, and the same accuracy
    q = _plan(ur10.replace(joints=tuple(j.__class__(j.name, j.type, j.screw, j.offset,
                                                    j.limits) for j in ur10.joints)))
    assert q.move_time is None and q.unordered_move_time is None
    # the same poses: the ordered plan's joints spanning two turns go the short way
    # (issue 20: order.middle_turn), a whole number of turns from the unordered plan's
    d = q.q[:, None, :] - p.q[None, :, :]
    same = np.all(np.abs(np.remainder(d + np.pi, 2 * np.pi) - np.pi) < 1e-9, axis=-1)
    assert same.sum(axis=1).min() >= 1 and same.sum(axis=0).min() >= 1
    assert q.position_std_rms == pytest.approx(p.position_std_rms, rel=1e-9)


def test_plan_without_speeds_keeps_the_order_or_asks_for_them():
    puma = load_robot("puma560")
    assert _plan(puma).move_time is None
    assert _plan(puma, joint_speeds=1.0).move_time is not None
    with pytest.raises(poecal.DataError, match="--joint-speed-deg-s"):
        _plan(puma, start=np.zeros(6))
