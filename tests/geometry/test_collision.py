"""Shapes, link frames and coal's collision queries, on solids whose distances are known."""

from __future__ import annotations

import numpy as np
import pytest

from poecal import robots
from poecal.errors import ModelError
from poecal.geometry import (
    Box,
    Capsule,
    Cell,
    CollisionScene,
    Cylinder,
    Halfspace,
    LinkGeometry,
    Mesh,
    RobotGeometry,
    Sphere,
    link_frames,
)
from poecal.geometry.shapes import axis_pose
from poecal.kinematics.fk import forward_kinematics

pytest.importorskip("coal", reason="coal is a test dependency (the cell extra)")


def at(x=0.0, y=0.0, z=0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def cube_mesh(edge: float, T=None) -> Mesh:
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) - 0.5
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return Mesh(v * edge, np.array(faces), at() if T is None else T, source="cube")


def test_shapes_refuse_what_is_no_solid():
    with pytest.raises(ModelError, match="a box size must be a positive length"):
        Box((1.0, 0.0, 1.0))
    with pytest.raises(ModelError, match="3 edge lengths"):
        Box((1.0, 1.0))
    with pytest.raises(ModelError, match="not a rigid transform"):
        Sphere(0.1, np.diag([2.0, 1, 1, 1]))
    with pytest.raises(ModelError, match="4x4"):
        Cylinder(0.1, 1.0, np.eye(3))
    with pytest.raises(ModelError, match="index vertices outside"):
        Mesh(np.zeros((3, 3)), [[0, 1, 3]])
    with pytest.raises(ModelError, match="zero length"):
        axis_pose([0, 0, 0], [0, 0, 0])
    assert Capsule(0.1, 0.0).length == 0.0  # a sphere
    s = Sphere(0.1, at(1, 2, 3))
    assert not s.pose.flags.writeable
    np.testing.assert_array_equal(s.placed(at(z=1)).pose[:3, 3], [1, 2, 4])


def test_a_cylinder_axis_becomes_its_frame_z():
    T = axis_pose([1, 2, 3], [0, 3, 4])
    np.testing.assert_allclose(T[:3, 2], [0, 0.6, 0.8])
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-15)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_a_halfspace_seen_from_another_frame():
    # the floor z <= 0.5 of a frame raised 1 m and turned upside down
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    flip[2, 3] = 1.0
    h = Halfspace((0, 0, 1), 0.5).placed(flip)
    assert h.normal == pytest.approx((0, 0, -1)) and h.offset == pytest.approx(-0.5)
    with pytest.raises(ModelError, match="normal"):
        Halfspace((0, 0, 0))


def _two_link_arm():
    """elbow3r (j1 about z, j2 and j3 about -y at x = 0 and 1) with a sphere on the first
    two moving links, a capsule along x on the last and a box on the base."""
    m = robots.load("elbow3r")
    along_x = axis_pose([-0.1, 0, 0], [1, 0, 0])
    links = (LinkGeometry("base", -1, np.eye(4), (Box((0.2, 0.2, 0.2)),)),
             LinkGeometry("l1", 0, np.eye(4), (Sphere(0.1, at(x=0.5)),)),
             LinkGeometry("l2", 1, at(x=1.0), (Sphere(0.1, at(x=0.5)),)),
             LinkGeometry("l3", 2, at(x=2.0), (Capsule(0.05, 0.2, along_x),)))
    return m, RobotGeometry(links, source="test")


def test_link_frames_follow_the_product_of_exponentials():
    m, g = _two_link_arm()
    q = np.array([[0.3, -0.7, 1.1], [0.0, 0.0, 0.0]])
    F = link_frames(g, m, q)
    assert F.shape == (2, 4, 4, 4)
    np.testing.assert_array_equal(F[:, 0], np.broadcast_to(np.eye(4), (2, 4, 4)))
    # the last link's frame at home = M is the tool
    M = np.linalg.inv(g.links[3].home) @ m.home
    np.testing.assert_allclose(F[:, 3] @ M, forward_kinematics(m, q), atol=1e-12)
    assert link_frames(g, m, q[0]).shape == (1, 4, 4, 4)


def test_adjacent_links_are_never_checked_and_a_skip_set_is_honoured():
    _, g = _two_link_arm()
    assert g.self_pairs() == ((0, 2), (0, 3), (1, 3))
    assert g.self_pairs([("l3", "l1")]) == ((0, 2), (0, 3))
    with pytest.raises(ModelError, match="without geometry: nope"):
        g.self_pairs([("l1", "nope")])


def test_distances_and_clearance_on_known_solids():
    m, g = _two_link_arm()
    wall = Box((0.2, 2.0, 2.0), at(x=2.5))  # its face at x = 2.4
    scene = CollisionScene(g, [wall], obstacle_names=["wall"], floor=Halfspace(offset=-0.5))
    assert scene.pair_names == (("l1", "wall"), ("l1", "floor"), ("l2", "wall"),
                                ("l2", "floor"), ("l3", "wall"), ("l3", "floor"),
                                ("base", "l2"), ("base", "l3"), ("l1", "l3"))
    F = link_frames(g, m, np.zeros((1, 3)))
    D = scene.distances(F)[0]
    # l1's sphere at x=0.5, l2's at x=1.5, l3's capsule from x=1.8 to 2.0 (radius 0.05)
    expect = [1.8, 0.4, 0.8, 0.4, 0.35, 0.45, 1.3, 1.65, 1.15]
    np.testing.assert_allclose(D, expect, atol=1e-9)
    assert not scene.check(F, 0.3).colliding[0]
    hit = scene.check(F, 0.36)
    assert hit.colliding[0] and str(hit.first(0)) == "l3 and wall"
    assert hit.first(0).distance == pytest.approx(0.35, abs=1e-9)
    every = scene.check(F, 0.44, all_hits=True).hits[0]
    assert {(h.first, h.second) for h in every} == {("l3", "wall"), ("l1", "floor"),
                                                     ("l2", "floor")}
    # folded back: l3 swings into the base box
    F2 = link_frames(g, m, [[0.0, 0.0, np.pi], [0.0, 0.0, 0.0]])
    check = scene.check(F2)
    assert check.colliding.tolist() == [True, False]
    assert (check.first(0).first, check.first(0).second) == ("base", "l3")


def test_a_link_fixed_to_the_base_is_not_checked_against_the_cell():
    m, g = _two_link_arm()
    scene = CollisionScene(g, floor=Halfspace(offset=0.05))  # the base box is below it
    F = link_frames(g, m, np.zeros(3))
    assert ("base", "floor") not in scene.pair_names
    assert scene.check(F, 0.0).colliding.tolist() == [True]  # the spheres dip below it
    assert scene.check(F, 0.0).first(0).second == "floor"


def test_meshes_against_primitives_and_each_other():
    a = LinkGeometry("a", 0, np.eye(4), (cube_mesh(1.0),))
    b = LinkGeometry("b", 2, at(x=3.0), (cube_mesh(1.0),))
    m = robots.load("elbow3r")
    scene = CollisionScene(RobotGeometry((a, b)), [Sphere(0.5, at(y=2.0))])
    F = np.stack([np.eye(4), at(x=3.0)])[None]
    np.testing.assert_allclose(scene.distances(F)[0], [1.0, np.sqrt(8.5) - 0.5, 2.0],
                               atol=1e-9)
    hits = scene.check(F, 2.01, all_hits=True).hits[0]
    assert [str(h) for h in hits] == ["a and obstacles[0]", "a and b"]
    assert not scene.check(F, 0.99).colliding[0]
    assert link_frames(RobotGeometry((a, b)), m, np.zeros(3)).shape == (1, 2, 4, 4)


def test_touching_pairs_at_zero_are_what_a_skip_set_leaves_out():
    m, g = _two_link_arm()
    scene = CollisionScene(g, [Sphere(1.0, at(x=0.5))])  # the cell is not asked
    F = link_frames(g, m, np.zeros(3))[0]
    assert scene.touching_pairs(F) == ()
    assert scene.touching_pairs(F, clearance=1.16) == (("l1", "l3"),)


def test_frames_of_the_wrong_shape_are_refused():
    _, g = _two_link_arm()
    scene = CollisionScene(g)
    with pytest.raises(ModelError, match=r"shape \(N, 4, 4, 4\)"):
        scene.check(np.zeros((2, 3, 4, 4)))
    with pytest.raises(ModelError, match="clearance"):
        scene.check(np.broadcast_to(np.eye(4), (4, 4, 4)), -0.1)


def test_a_world_cell_is_moved_into_the_base_frame():
    base = at(1.0, 0.0, 0.5)  # the robot base stands 0.5 m up, 1 m along x
    cell = Cell("world", 0.0, (Sphere(0.1, at(2.0, 0.0, 1.0)),))
    obstacles, floor = cell.in_base(base)
    np.testing.assert_allclose(obstacles[0].pose[:3, 3], [1.0, 0.0, 0.5])
    assert floor.offset == pytest.approx(-0.5) and floor.normal == pytest.approx((0, 0, 1))
    assert cell.described == "floor at z = 0 m (world frame), 1 obstacle"
    with pytest.raises(ModelError, match="base pose"):
        cell.in_base()
    same, f = Cell("base", None, ()).in_base(base)
    assert same == () and f is None


def test_capsules_along_the_links_of_a_model_without_shapes():
    from poecal.geometry import capsule_geometry

    m = robots.load("elbow3r")  # axes: z and -y at the origin, -y at x = 1; tool at x = 2
    g = capsule_geometry(m, 0.1)
    assert g.names == ("j1", "j2", "j3") and g.source == "capsules of radius 0.1 m"
    assert [lk.shapes[0].length for lk in g.links] == pytest.approx([0.0, 1.0, 1.0])
    np.testing.assert_allclose(g.links[2].shapes[0].pose[:3, 3], [1.5, 0, 0], atol=1e-12)
    scene = CollisionScene(g)
    assert scene.pair_names == (("j1", "j3"),)
    F = link_frames(g, m, [[0.3, 0.2, 0.0], [0.0, 0.0, np.pi]])
    np.testing.assert_allclose(scene.distances(F)[:, 0], [0.8, -0.2], atol=1e-9)
    assert scene.check(F, 0.05).colliding.tolist() == [False, True]
    with pytest.raises(ModelError, match="link radius"):
        capsule_geometry(m, 0.0)
    ur = capsule_geometry(robots.load("ur10"), 0.06)
    assert len(ur.links) == 6 and all(lk.shapes[0].length >= 0 for lk in ur.links)


def test_a_tool_shape_rides_on_the_tool_frame():
    m, g = _two_link_arm()
    with_tool = g.with_tool(m, [Box((0.1, 0.1, 0.3), at(z=0.2))], name="nest")
    assert with_tool.names[-1] == "nest" and with_tool.links[-1].joint == 2
    q = np.array([[0.2, 0.4, -0.3]])
    F = link_frames(with_tool, m, q)
    np.testing.assert_allclose(F[0, -1], forward_kinematics(m, q[0]), atol=1e-12)
    scene = CollisionScene(with_tool, floor=Halfspace(offset=0.0))
    assert ("nest", "floor") in scene.pair_names
    assert scene.check(link_frames(with_tool, m, [[0.0, -0.3, 0.0]])).first(0) is not None


def test_without_coal_the_queries_say_what_to_install(monkeypatch):
    import sys

    from poecal.errors import PoecalError

    _, g = _two_link_arm()
    monkeypatch.setitem(sys.modules, "coal", None)
    with pytest.raises(PoecalError, match=r"need the coal package: pip install 'poecal\[cell\]'"):
        CollisionScene(g)


def test_bounding_boxes_hold_their_solids():
    from poecal.geometry.bounds import bounds, corners, overlap

    turn = axis_pose([0.1, 0.2, 0.3], [1, 1, 0])
    for shape, extent in [(Box((0.2, 0.4, 0.6)), [0.2, 0.4, 0.6]),
                          (Sphere(0.1), [0.2] * 3), (Cylinder(0.1, 0.5), [0.2, 0.2, 0.5]),
                          (Capsule(0.1, 0.5), [0.2, 0.2, 0.7]),
                          (cube_mesh(0.3), [0.3] * 3)]:
        np.testing.assert_allclose(np.ptp(corners(shape), axis=0), extent, atol=1e-12)
        moved = corners(shape.placed(turn))
        np.testing.assert_allclose(moved.mean(axis=0), [0.1, 0.2, 0.3], atol=1e-12)
    lo, hi = bounds(corners(Box((2.0, 2.0, 2.0))), np.stack([np.eye(4), at(x=5.0)]))
    np.testing.assert_allclose(lo, [[-1, -1, -1], [4, -1, -1]])
    assert overlap(lo, hi, np.array([2.5, 0, 0]), np.array([3.0, 0, 0]), 1.0).tolist() == [
        False, True]
