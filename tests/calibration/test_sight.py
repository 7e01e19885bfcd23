"""The tracker's sight of each reflector (planning/sight.py, issue 20 §3): the acceptance
angle on hand-made poses with exactly known angles, the beam blocked by a box and by the
robot's own link (a UR5's forearm mesh from example-robot-data, checked independently by
segment-triangle intersection), and plans whose every configuration passes an independent
check."""

from __future__ import annotations

import dataclasses
import importlib.metadata
from pathlib import Path

import numpy as np
import pytest

from poecal import robots
from poecal.calibration.planning import (
    Tracker,
    TrackerAcceptance,
    TrackerSight,
    default_constraints,
    plan_configurations,
)
from poecal.errors import DataError
from poecal.geometry import Box, Cell, Mesh, Sphere, capsule_geometry, link_frames
from poecal.kinematics.fk import forward_kinematics
from poecal.lie import so3

pytest.importorskip("coal", reason="coal is a test dependency (the cell extra)")

Q0 = np.array([0.3, -1.2, 1.5, -0.8, 1.2, 0.0])


def with_normals(model, normals):
    """``model`` with its markers' normals (None: none) replaced."""
    ms = tuple(dataclasses.replace(m, normal=None if n is None else np.asarray(n, float))
               for m, n in zip(model.markers, normals))
    return model.replace(markers=ms)


def world(model, q, point):
    T = forward_kinematics(model, q, frame="world")
    return T[:3, :3] @ point + T[:3, 3], T[:3, :3]


# -- acceptance ------------------------------------------------------------------------
def test_acceptance_on_hand_made_poses_with_known_angles():
    m = with_normals(robots.load("ur5"), [(0, 0, 1), (1, 0, 1), None])
    p = m.marker_positions  # (3, 3)
    x, R = world(m, Q0, p[0])
    n = R @ np.array([0.0, 0.0, 1.0])
    side = np.cross(n, [0.3, 0.4, 0.5])
    side /= np.linalg.norm(side)
    for deg, passes in ((0.0, True), (29.9, True), (31.0, False)):
        toward = so3.exp(side * np.deg2rad(deg)) @ n  # deg away from the normal
        tracker = Tracker(tuple(x + 2.5 * toward), acceptance_angle=np.deg2rad(30))
        c = TrackerAcceptance(tracker, p[:1], [[0, 0, 1.0]], ("smr1",))
        assert c.angles(m, Q0[None])[0, 0] == pytest.approx(np.deg2rad(deg), abs=1e-9)
        (check,) = c.check(m, Q0[None])
        assert check.passed.tolist() == [passes]
        assert check.detail[0] == ("" if passes else "smr1 faces 31 deg away from the tracker")
        # the same at 32 degrees allows it
        wide = TrackerAcceptance(dataclasses.replace(tracker, acceptance_angle=np.deg2rad(32)),
                                 p[:1], [[0, 0, 1.0]], ("smr1",))
        assert wide.check(m, Q0[None])[0].passed.tolist() == [True]
    # the second normal (1, 0, 1) is 45 degrees from the first: a tracker on the first's
    # axis sees smr2's reflector at 45 degrees (less the markers' offset, exactly computed)
    x2, _ = world(m, Q0, p[1])
    tracker = Tracker(tuple(x + 3.0 * n))
    both = default_constraints(m, tracker=tracker).items[-1]
    assert isinstance(both, TrackerAcceptance)
    d = (x + 3.0 * n) - x2
    n2 = R @ (np.array([1.0, 0, 1]) / np.sqrt(2))
    expect = np.arccos(n2 @ d / np.linalg.norm(d))
    a = both.angles(m, Q0[None])[0]
    assert a[0] == pytest.approx(0.0, abs=1e-7) and a[1] == pytest.approx(expect, abs=1e-12)
    assert np.isnan(a[2])  # smr3 has no normal: not checked
    assert both.description == ("with every reflector facing the tracker within 30 deg "
                                "(1 of 3 markers without a normal, not checked)")
    (check,) = both.check(m, Q0[None])
    assert check.passed.tolist() == [expect <= np.deg2rad(30)]


def test_no_normal_no_acceptance_and_bad_angles_are_refused():
    m = robots.load("ur5")  # no normals
    names = [c.name for c in default_constraints(m, tracker=Tracker((3.0, 0, 0)))]
    assert names == ["margin", "range"]
    with pytest.raises(DataError, match="acceptance angle must be above 0") as e:
        Tracker(acceptance_angle=0.0)
    assert e.value.where == "acceptance"
    measured_none = with_normals(m, [None, None, (0, 0, 1)])
    names = [c.name for c in default_constraints(measured_none, tracker=Tracker(),
                                                 markers=["smr1", "smr2"])]
    assert names == ["margin", "range"]  # the normal is on a marker not measured


# -- line of sight: a box --------------------------------------------------------------
def test_the_beam_is_blocked_by_a_box_between_tracker_and_marker_and_clear_when_moved():
    m = robots.load("ur5")
    p = m.marker_positions[:1]
    x, _ = world(m, Q0, p[0])
    t = x + np.array([2.0, 0.5, 0.3])
    mid = (x + t) / 2
    side = np.cross(t - x, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)  # across the beam
    # a ball of 0.1 m off the beam's middle: blocked while its centre is closer than its
    # radius plus the beam's (2 mm) to the beam; then a box across the beam, and moved
    for off, blocked in ((0.0, True), (0.101, True), (0.103, False), (0.3, False)):
        ball = Sphere(0.1, np.eye(4))
        ball = ball.placed(np.block([[np.eye(3), (mid + off * side)[:, None]],
                                     [np.zeros((1, 3)), np.ones((1, 1))]]))
        cell = Cell("world", None, (ball,), ("fixture",))
        s = TrackerSight(Tracker(tuple(t)), p, ("smr1",), cell=cell)
        (check,) = s.check(m, Q0[None])
        assert check.passed.tolist() == [not blocked], off
        assert check.detail[0] == ("beam to smr1 blocked by fixture" if blocked else "")
    for off, blocked in ((0.0, True), (0.5, False)):
        pose = np.eye(4)
        pose[:3, 3] = mid + off * side
        cell = Cell("world", None, (Box((0.3, 0.3, 0.3), pose),), ("fixture",))
        s = TrackerSight(Tracker(tuple(t)), p, ("smr1",), cell=cell)
        assert s.check(m, Q0[None])[0].passed.tolist() == [not blocked]
    # a cell in the base frame of a robot standing elsewhere: the box moves with the base
    base = np.eye(4)
    base[:3, 3] = (0.0, 0.0, 0.7)
    mb = m.replace(base=base)
    xb, _ = world(mb, Q0, p[0])
    pose = np.eye(4)
    pose[:3, 3] = (xb + (xb + [2.0, 0.5, 0.3])) / 2 - base[:3, 3]
    cell = Cell("base", None, (Box((0.2, 0.2, 0.2), pose),))
    s = TrackerSight(Tracker(tuple(xb + [2.0, 0.5, 0.3])), p, ("smr1",), cell=cell)
    assert s.check(mb, Q0[None])[0].detail[0] == "beam to smr1 blocked by obstacles[0]"
    # the floor: a marker below it (a floor 1 m above the base plane here) has no beam
    high = Cell("base", 1.0)
    s = TrackerSight(Tracker((3.0, 0.0, 2.0)), p, ("smr1",), cell=high)
    assert s.check(mb, Q0[None])[0].detail[0] == "beam to smr1 blocked by floor"


def test_the_last_millimetres_at_the_reflector_are_not_checked():
    m = robots.load("ur5")
    p = m.marker_positions[:1]
    x, _ = world(m, Q0, p[0])
    u = np.array([1.0, 0.0, 0.0])
    pose = np.eye(4)
    pose[:3, 3] = x + u * 0.015  # a plate 15 mm from the reflector's centre, on the beam
    cell = Cell("world", None, (Box((0.004, 0.1, 0.1), pose),), ("nest",))
    near = TrackerSight(Tracker(tuple(x + 2 * u)), p, ("smr1",), cell=cell)
    assert near.check(m, Q0[None])[0].passed.tolist() == [True]  # within END_MARGIN
    strict = TrackerSight(Tracker(tuple(x + 2 * u)), p, ("smr1",), cell=cell, end_margin=0.005)
    assert strict.check(m, Q0[None])[0].detail[0] == "beam to smr1 blocked by nest"


# -- line of sight: the robot's own forearm --------------------------------------------
@pytest.fixture(scope="module")
def ur5_urdf():
    from poecal.io.urdf import load_urdf
    from poecal.io.urdf_collision import model_collision_geometry

    dist = importlib.metadata.distribution("example-robot-data")
    f = next(f for f in dist.files or () if f.as_posix().endswith(
        "ur_description/urdf/ur5_robot.urdf"))
    folder = Path(dist.locate_file(f)).resolve().parents[2]
    model = load_urdf(folder / "ur_description/urdf/ur5_robot.urdf", "world", "tool0")
    g = model_collision_geometry(model, environ={"AMENT_PREFIX_PATH": str(folder.parents[2])})
    return model, g


def test_the_beam_is_blocked_by_the_robots_own_forearm(ur5_urdf, segment_crossings):
    crossings = segment_crossings
    m, g = ur5_urdf
    point = np.array([[0.0, 0.0, 0.05]])  # 5 cm out of the flange
    F = link_frames(g, m, Q0)[0]
    i = g.names.index("forearm_link")
    (mesh,) = g.links[i].shapes
    P = F[i] @ mesh.pose
    inside = (mesh.vertices @ P[:3, :3].T + P[:3, 3]).mean(axis=0)  # the tube's middle
    x, _ = world(m, Q0, point[0])
    behind = x + 2.5 * (inside - x) / np.linalg.norm(inside - x)  # the forearm in between
    s = TrackerSight(Tracker(tuple(behind)), point, ("smr1",), g)
    assert s.check(m, Q0[None])[0].detail.tolist() == ["beam to smr1 blocked by forearm_link"]
    assert crossings(behind, x, mesh, F[i]) >= 2  # in and out of the closed tube
    # straight up from the reflector: no link mesh in the way (independently: no crossing)
    above = x + np.array([0.3, 0.0, 2.5])
    s = TrackerSight(Tracker(tuple(above)), point, ("smr1",), g)
    assert s.check(m, Q0[None])[0].passed.tolist() == [True]
    meshes = [(sh, F[k]) for k, lk in enumerate(g.links) for sh in lk.shapes]
    assert sum(isinstance(sh, Mesh) for sh, _ in meshes) == 7  # and ee_link's box
    assert sum(crossings(above, x, sh, T) for sh, T in meshes) == 0


def test_sight_on_many_configurations_agrees_with_segment_triangle_crossings(ur5_urdf,
                                                                          segment_crossings):
    crossings = segment_crossings
    m, g = ur5_urdf
    point = np.array([[0.0, 0.0, 0.05]])
    rng = np.random.default_rng(7)
    q = rng.uniform(-3.0, 3.0, (40, 6))
    tracker = np.array([1.5, 0.4, 0.6])
    s = TrackerSight(Tracker(tuple(tracker)), point, ("smr1",), g, end_margin=0.0,
                     beam_radius=1e-6)
    blockers = s.blockers(m, q)[:, 0]
    F = link_frames(g, m, q)
    T = forward_kinematics(m, q, frame="world")
    x = T[:, :3, :3] @ point[0] + T[:, :3, 3]
    independent = []
    for c in range(len(q)):
        hit = [lk.name for k, lk in enumerate(g.links) for sh in lk.shapes
               if crossings(tracker, x[c], sh, F[c, k])]
        independent.append(hit)
    for c in range(len(q)):  # the name coal gives is one of the links crossed, or none
        assert (blockers[c] == "") == (not independent[c]), (c, blockers[c], independent[c])
        assert blockers[c] == "" or blockers[c] in independent[c]
    assert 0 < sum(b != "" for b in blockers) < len(q)


# -- plans -----------------------------------------------------------------------------
def test_a_plan_with_acceptance_and_sight_passes_an_independent_check():
    m = with_normals(robots.load("ur5"), [(0, 0, 1), (0, 0, 1), (0, 0, 1)])
    tracker = Tracker((3.0, 0.0, 0.5), acceptance_angle=np.deg2rad(40))
    pose = np.eye(4)
    pose[:3, 3] = (1.5, 0.0, 0.3)
    box = Box((0.2, 0.6, 0.6), pose)
    robot = capsule_geometry(m, 0.05)
    plan = plan_configurations(m, 12, tracker=tracker, n_candidates=400, n_evaluation=100,
                               random_draws=3, robot=robot, cell=Cell("world", None, (box,)))
    names = [s[0] for s in plan.stages]
    assert names[-2:] == ["acceptance", "sight"] or names[-3:-1] == ["acceptance", "sight"]
    left = dict((a, c) for a, _, c in plan.stages)
    assert left["sight"] < left["acceptance"] < left["range"]  # both removed some
    T = forward_kinematics(m, plan.q, frame="world")
    x = np.einsum("cij,kj->cki", T[:, :3, :3], m.marker_positions) + T[:, None, :3, 3]
    n = T[:, :3, 2]  # every normal is the tool's z axis
    d = np.array(tracker.position) - x
    cos = np.einsum("ci,cki->ck", n, d) / np.linalg.norm(d, axis=-1)
    assert np.all(cos >= np.cos(np.deg2rad(40)) - 1e-12)
    # sampled along every beam (but the last 25 mm): outside the box and every capsule
    F = m.base @ link_frames(robot, m, plan.q)
    s = np.linspace(0.0, 1.0, 400)
    for c in range(len(plan.q)):
        for k in range(3):
            L = np.linalg.norm(d[c, k])
            pts = tracker.position + (x[c, k] - tracker.position) * (s * (L - 0.025) / L)[:, None]
            local = pts - box.pose[:3, 3]
            assert not np.any(np.all(np.abs(local) <= np.array(box.size) / 2, axis=1))
            for j, lk in enumerate(robot.links):
                (cap,) = lk.shapes
                P = F[c, j] @ cap.pose
                a = P[:3, 3] - P[:3, 2] * cap.length / 2
                w = P[:3, 2] * cap.length
                tt = np.clip((pts - a) @ w / max(w @ w, 1e-18), 0.0, 1.0)
                gap = np.linalg.norm(pts - (a + tt[:, None] * w), axis=1)
                assert gap.min() > cap.radius, (c, k, lk.name)
