"""The cell and the robot itself as a plan's constraint (planning/collision.py), on the UR10
of example-robot-data with its collision meshes, checked independently with pinocchio's
collision model over coal (its own URDF parser, mesh loader and kinematics)."""

from __future__ import annotations

import importlib
import importlib.metadata
from pathlib import Path

import numpy as np
import pytest

import poecal
from poecal.calibration.planning.collision import CellCollision, cell_collision, move_samples
from poecal.errors import DataError
from poecal.geometry import Box, Cell, capsule_geometry, link_frames
from poecal.io import load_urdf, model_collision_geometry

pytest.importorskip("coal", reason="coal is a test dependency (the cell extra)")
pytest.importorskip("trimesh", reason="trimesh is a test dependency (the cell extra)")
pin = pytest.importorskip("pinocchio", reason="pinocchio is a test dependency")
coal = importlib.import_module("coal")

CLEARANCE = 0.02
BOX_POSE = np.eye(4)
BOX_POSE[:3, 3] = (0.7, 0.0, 0.4)  # in front of the robot, in the base frame
BOX_SIZE = (0.3, 0.8, 0.8)


def ur10_urdf() -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or ():
        if f.as_posix().endswith("ur_description/urdf/ur10_robot.urdf"):
            return Path(dist.locate_file(f)).resolve()
    pytest.fail("example-robot-data has no UR10 URDF")


@pytest.fixture(scope="module")
def ur10():
    path = ur10_urdf()
    prefix = path.parents[5]  # PREFIX/share/example-robot-data/robots/ur_description/urdf
    model = load_urdf(path, "world", "tool0")
    geometry = model_collision_geometry(model, environ={"AMENT_PREFIX_PATH": str(prefix)})
    return path, prefix, model, geometry


def pinocchio_distances(path: Path, prefix: Path, q: np.ndarray, exempt=()) -> np.ndarray:
    """Per configuration, the least distance of any moving link's collision geometry to
    the floor z = 0 and to the box (pinocchio + coal): ``(N, 2)``."""
    pm = pin.buildModelFromUrdf(str(path))
    gm = pin.buildGeomFromUrdf(pm, str(path), pin.COLLISION, package_dirs=[str(prefix / "share")])
    moving = [i for i, o in enumerate(gm.geometryObjects) if o.parentJoint > 0
              and o.name.rsplit("_", 1)[0] not in exempt]
    floor = gm.addGeometryObject(pin.GeometryObject(
        "floor", 0, 0, pin.SE3.Identity(), coal.Halfspace(np.array([0, 0, 1.0]), 0.0)))
    box = gm.addGeometryObject(pin.GeometryObject("box", 0, 0, pin.SE3(BOX_POSE),
                                                  coal.Box(*BOX_SIZE)))
    pairs = [(i, w) for w in (floor, box) for i in moving]
    for i, w in pairs:
        gm.addCollisionPair(pin.CollisionPair(i, w))
    pd, gd = pm.createData(), pin.GeometryData(gm)
    out = np.empty((len(q), 2))
    for k, qk in enumerate(q):
        pin.computeDistances(pm, pd, gm, gd, qk)
        d = np.array([r.min_distance for r in gd.distanceResults])
        out[k] = [d[:len(moving)].min(), d[len(moving):].min()]
    return out


def test_a_plan_with_the_default_floor_has_nothing_below_it(ur10):
    path, prefix, model, g = ur10
    collision = cell_collision(model, g)
    assert collision.floor == 0.0 and collision.floor_exempt == ()
    plan = poecal.plan_configurations(model, 12, n_candidates=300, n_evaluation=100,
                                      random_draws=5, constraints=(collision,))
    names = [s[0] for s in plan.stages]
    assert names[-3:] == ["cell", "self", "pool"] or names[-2:] == ["cell", "self"]
    d = pinocchio_distances(path, prefix, plan.q)
    assert (d[:, 0] >= CLEARANCE - 1e-9).all(), d[:, 0]
    # and random candidates do go below it: the constraint removed some
    drawn = poecal.random_configurations(model, 200, np.random.default_rng(1))
    below = pinocchio_distances(path, prefix, drawn)[:, 0] < 0
    assert below.any()
    verdict = collision.check(model, drawn)[0]
    assert not verdict.passed[below].any()  # every one pinocchio finds below is refused
    assert all(" and floor" in t or " and " in t for t in verdict.detail[below])


def test_a_box_in_front_is_avoided_and_colliding_moves_are_reported(ur10):
    path, prefix, model, g = ur10
    cell = Cell("base", 0.0, (Box(BOX_SIZE, BOX_POSE),), source="cell.yaml")
    collision = cell_collision(model, g, cell=cell)
    plan = poecal.plan_configurations(model, 10, n_candidates=300, n_evaluation=100,
                                      random_draws=5, constraints=(collision,))
    d = pinocchio_distances(path, prefix, plan.q)
    assert (d >= CLEARANCE - 1e-9).all(), d
    moves = {c.name: c for c in plan.moves}
    assert {"cell", "self"} <= set(moves)
    # the plan is ordered among orders whose straight moves are clear (safe_order), so its
    # own moves all pass; the moves between every pair of planned poses include both kinds
    assert all(c.passed.all() for c in plan.moves)
    i, j = np.triu_indices(len(plan.q), 1)
    checked = {c.name: c for c in collision.check_moves(model, plan.q[i], plan.q[j])}
    # every move reported as colliding with the cell collides somewhere along the line as
    # pinocchio sees it, at the same samples; the others stay clear of the floor and box
    q, move, _ = move_samples(model, plan.q[i], plan.q[j])
    seen = pinocchio_distances(path, prefix, q).min(axis=1) < CLEARANCE
    hit = np.zeros(len(i), bool)
    np.logical_or.at(hit, move, seen)
    np.testing.assert_array_equal(~checked["cell"].passed, hit)
    assert hit.any() and not hit.all()  # both kinds of move were asked
    for m in np.flatnonzero(~checked["cell"].passed):
        assert "% of the move" in checked["cell"].detail[m]
        assert ("obstacles[0]" in checked["cell"].detail[m]
                or "floor" in checked["cell"].detail[m])


@pytest.mark.parametrize(("kwargs", "error", "message"), [
    ({"link_radius": -1.0}, DataError, "link_radius: must be a finite number of at least 0"),
    ({"link_radius": float("nan")}, DataError, "link_radius: must be a finite number"),
    ({"link_radius": "0.05"}, TypeError, "link_radius: expected a number, got str"),
    ({"link_radius": 0.05, "floor": 1e300}, DataError, "floor: must be a finite number"),
    ({"link_radius": 0.05, "floor": True}, TypeError, "floor: expected a number, got bool"),
    ({"link_radius": 0.05, "clearance": -0.01}, DataError, "clearance: must be a finite"),
])
def test_bad_numbers_name_the_argument(kwargs, error, message):
    with pytest.raises(error, match=message):
        cell_collision(poecal.robots.load("ur10"), **kwargs)


def test_moves_are_sampled_at_2_degrees_and_1_cm():
    m = poecal.robots.load("ur10")
    q0 = np.zeros((2, 6))
    q1 = np.array([[np.deg2rad(10), 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, np.deg2rad(1)]])
    q, move, t = move_samples(m, q0, q1)
    assert np.bincount(move).tolist() == [6, 2]  # 5 steps of 2 deg, ends included; 1 step
    assert np.abs(np.diff(q[move == 0, 0])).max() <= np.deg2rad(2) + 1e-12
    np.testing.assert_allclose(t[move == 0], [0, 0.2, 0.4, 0.6, 0.8, 1])


def test_capsules_touching_pairs_links_on_the_floor_and_the_tool():
    m = poecal.robots.load("ur10")
    shapes = capsule_geometry(m, 0.05)
    nest = Box((0.05, 0.05, 0.05))
    c = cell_collision(m, link_radius=0.05, tool=[nest], skip=[("ghost", "elbow")])
    assert c.robot.source.startswith("capsules") and c.robot.names[-1] == "tool"
    assert c.floor_exempt == ("shoulder_pan",)  # it turns on the base plane
    assert ("ghost", "elbow") not in c.skip  # pairs of links without geometry dropped
    F0 = link_frames(c.robot, m, np.zeros(6))
    assert c._scenes[2].check(F0, CLEARANCE).colliding.tolist() == [False]
    assert len(shapes.links) == 6
    q = np.array([[0, 1.2, 0, 0, 0, 0], [0, -1.57, 0, -1.57, 0, 0]])
    cell, own = c.check(m, q)
    assert cell.passed.tolist() == [False, True] and cell.detail[0].endswith("and floor")
    assert own.passed.tolist() == [True, True]
    none = cell_collision(m, link_radius=0.05, floor=None)
    assert none.check(m, q)[0].passed.all() and "no floor" in none.described


def test_bad_values_are_errors_naming_the_argument():
    m = poecal.robots.load("ur10")
    with pytest.raises(DataError, match="clearance"):
        CellCollision(capsule_geometry(m, 0.05), clearance=-1)
    with pytest.raises(DataError, match="link geometry or a link radius"):
        cell_collision(m)
    with pytest.raises(poecal.ModelError, match="positive number of metres"):
        cell_collision(m, link_radius=0.0)


def test_a_world_cell_is_placed_by_the_models_base():
    m = poecal.robots.load("ur10")
    base = np.eye(4)
    base[:3, 3] = (1.0, 0.0, 0.5)  # on a 0.5 m pedestal, 1 m along the world's x
    m = m.replace(base=base)
    box = np.eye(4)
    box[:3, 3] = (1.8, 0.0, 0.5)
    cell = Cell("world", 0.0, (Box((0.2, 0.2, 0.2), box),), source="cell.yaml")
    c = cell_collision(m, link_radius=0.05, cell=cell)
    assert c.floor.offset == pytest.approx(-0.5)
    np.testing.assert_allclose(c.obstacles[0].pose[:3, 3], (0.8, 0.0, 0.0))
    assert "floor at z = -0.5 m of the base frame" in c.described
    # a wall mount: the world floor is a wall of the base frame, checked as such
    wall = base.copy()
    wall[:3, :3] = poecal.so3.exp(np.array([0.0, np.pi / 2, 0.0]))
    floor_only = Cell("world", 0.0, source="cell.yaml")
    c = cell_collision(m.replace(base=wall), link_radius=0.05, cell=floor_only)
    np.testing.assert_allclose(c.floor.normal, (-1.0, 0.0, 0.0), atol=1e-12)
    assert "floor n.x <= " in c.described
    q = np.zeros((1, 6))
    q[0, 1] = -np.pi / 2  # the upper arm along the base z: out of the wall, clear of the floor
    assert c.check(m.replace(base=wall), q)[0].passed.all()
