"""URDF ``<collision>`` geometry: ``package://`` as ROS resolves it, shapes and meshes, and
the collision queries on real URDFs checked against pinocchio's collision model (coal too,
but its own URDF parser, mesh loader and kinematics)."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import numpy as np
import pytest

from poecal import robots
from poecal.errors import ModelError
from poecal.geometry import Box, CollisionScene, Cylinder, Halfspace, Mesh, Sphere, link_frames
from poecal.io.packages import UnresolvedURI, package_dir, parse_package_dirs, resolve_uri
from poecal.io.urdf import load_urdf
from poecal.io.urdf_collision import model_collision_geometry, urdf_collision_geometry

trimesh = pytest.importorskip("trimesh", reason="trimesh is a test dependency (the cell extra)")
pytest.importorskip("coal", reason="coal is a test dependency (the cell extra)")


def package(folder, name):
    folder.mkdir(parents=True)
    (folder / "package.xml").write_text(f"<package format='3'><name> {name} </name></package>")
    return folder


# -- package:// ----------------------------------------------------------------------------
def test_package_uris_resolve_as_ros_does(tmp_path):
    ws = tmp_path / "ws" / "src"
    found = package(ws / "deep" / "down" / "arm_folder", "arm_description")
    package(ws / "other", "other_pkg")
    package(ws / "other" / "nested", "hidden_by_its_parent")  # rospack does not look in
    package(ws / ".git" / "x", "in_a_hidden_folder")
    (tmp_path / "install" / "share" / "gripper").mkdir(parents=True)
    env = {"ROS_PACKAGE_PATH": f"{tmp_path / 'nothing'}:{ws}",
           "AMENT_PREFIX_PATH": f"{tmp_path / 'empty'}:{tmp_path / 'install'}"}
    assert package_dir("arm_description", environ=env) == found
    assert package_dir("gripper", environ=env) == tmp_path / "install" / "share" / "gripper"
    assert package_dir("hidden_by_its_parent", environ=env) is None
    assert package_dir("in_a_hidden_folder", environ=env) is None
    assert package_dir("arm_description") is None  # no environment given: none read
    # an explicit NAME=DIR comes first
    mine = tmp_path / "mine"
    assert package_dir("arm_description", {"arm_description": mine}, env) == mine
    uri = "package://arm_description/meshes/base%20link.stl"
    assert resolve_uri(uri, None, environ=env) == found / "meshes" / "base link.stl"
    with pytest.raises(UnresolvedURI, match="package 'nope' not found .*--package-dir nope=DIR"):
        resolve_uri("package://nope/x.stl", None, environ=env)
    with pytest.raises(UnresolvedURI, match="package://NAME/PATH"):
        resolve_uri("package://arm_description", None, environ=env)


def test_files_and_relative_paths(tmp_path):
    assert resolve_uri("file:///a/b.stl", tmp_path) == Path("/a/b.stl")
    assert resolve_uri("meshes/b.stl", tmp_path) == tmp_path / "meshes" / "b.stl"
    assert resolve_uri("file://meshes/b.stl", tmp_path) == tmp_path / "meshes" / "b.stl"
    with pytest.raises(UnresolvedURI, match="scheme 'http' is not read"):
        resolve_uri("http://example.org/b.stl", tmp_path)
    with pytest.raises(UnresolvedURI, match="no folder"):
        resolve_uri("b.stl", None)
    assert parse_package_dirs(["a=/x", " b = y "]) == {"a": Path("/x"), "b": Path("y")}
    with pytest.raises(ValueError, match="NAME=DIR"):
        parse_package_dirs(["a"])


# -- a URDF of every kind of geometry ------------------------------------------------------
URDF = """\
<robot name="two">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="upper">
    <collision><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.05" length="0.5"/>
      </geometry></collision>
    <collision><origin xyz="0 0 0.5" rpy="0 1.5707963267948966 0"/>
      <geometry><mesh filename="package://arm/meshes/part.stl" scale="0.001 0.002 0.001"/>
      </geometry></collision>
  </link>
  <link name="lower"><collision><geometry><sphere radius="0.04"/></geometry></collision></link>
  <link name="tool"><collision><geometry><mesh filename="meshes/part.stl"/></geometry>
    </collision></link>
  <link name="bare"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/><limit lower="-3" upper="3"/></joint>
  <joint name="j3" type="fixed"><parent link="lower"/><child link="tool"/>
    <origin xyz="0.3 0 0"/></joint>
  <joint name="j4" type="fixed"><parent link="tool"/><child link="bare"/></joint>
</robot>
"""


@pytest.fixture
def two(tmp_path):
    arm = package(tmp_path / "src" / "arm", "arm")
    (arm / "meshes").mkdir()
    trimesh.creation.box((10.0, 10.0, 10.0)).export(arm / "meshes" / "part.stl")
    (tmp_path / "robot" / "meshes").mkdir(parents=True)
    trimesh.creation.box((0.1, 0.1, 0.1)).export(tmp_path / "robot" / "meshes" / "part.stl")
    path = tmp_path / "robot" / "two.urdf"
    path.write_text(URDF)
    return path, {"ROS_PACKAGE_PATH": str(tmp_path / "src")}


def test_every_kind_of_collision_element(two):
    path, env = two
    g = urdf_collision_geometry(path, environ=env)
    assert g.names == ("base", "upper", "lower", "tool") and g.source == "urdf collision"
    assert [lk.joint for lk in g.links] == [-1, 0, 1, 1]
    base, upper, lower, tool = g.links
    assert isinstance(base.shapes[0], Box) and base.shapes[0].size == (0.2, 0.2, 0.1)
    cyl, mesh = upper.shapes
    assert isinstance(cyl, Cylinder) and (cyl.radius, cyl.length) == (0.05, 0.5)
    np.testing.assert_allclose(cyl.pose[:3, 3], [0, 0, 0.25])
    assert isinstance(mesh, Mesh) and mesh.source == "package://arm/meshes/part.stl"
    np.testing.assert_allclose(np.ptp(mesh.vertices, axis=0), [0.01, 0.02, 0.01])
    np.testing.assert_allclose(mesh.pose[:3, 2], [1, 0, 0], atol=1e-12)  # Ry(90 deg)
    assert isinstance(lower.shapes[0], Sphere) and lower.shapes[0].radius == 0.04
    np.testing.assert_allclose(upper.home[:3, 3], [0, 0, 0.1])
    np.testing.assert_allclose(lower.home[:3, 3], [0, 0, 0.6])
    np.testing.assert_allclose(tool.home[:3, 3], [0.3, 0, 0.6])
    np.testing.assert_allclose(np.ptp(tool.shapes[0].vertices, axis=0), [0.1] * 3)
    # adjacent: base-upper, upper-lower, lower-tool (one body); checked: base against both
    assert [(g.names[i], g.names[j]) for i, j in g.self_pairs()] == [("base", "lower"),
                                                                      ("base", "tool")]
    # placed by the model of the same chain: the tool's sphere follows the tool frame
    m = load_urdf(path)
    q = np.array([[0.4, -0.6], [1.0, 0.2]])
    F = link_frames(g, m, q)
    from poecal.kinematics.fk import forward_kinematics

    np.testing.assert_allclose(F[:, 3], forward_kinematics(m, q), atol=1e-12)
    assert model_collision_geometry(m, environ=env).names == g.names


def test_a_shorter_chain_fixes_the_links_below_it(two):
    path, env = two
    g = urdf_collision_geometry(path, "base", "upper", environ=env)
    assert [lk.joint for lk in g.links] == [-1, 0, 0, 0]  # lower and tool: joint j2 held
    loose = '<link name="loose"><collision><geometry><sphere radius="1"/></geometry>' \
        "</collision></link>\n</robot>"
    path.write_text(URDF.replace("</robot>", loose))
    g = urdf_collision_geometry(path, "base", "tool", environ=env)
    assert g.names == ("base", "upper", "lower", "tool")  # not a link of this robot


@pytest.mark.parametrize(("edit", "message"), [
    (("package://arm/meshes/part.stl", "package://arm/meshes/nope.stl"),
     "link 'upper' collision[1] mesh: mesh file package://arm/meshes/nope.stl not found"),
    (("package://arm/", "package://ghost/"), "mesh package://ghost/meshes/part.stl: package "
     "'ghost' not found"),
    (('<sphere radius="0.04"/>', "<sphere/>"), "collision[0] sphere: <sphere> needs a radius"),
    (('<sphere radius="0.04"/>', '<sphere radius="-1"/>'), "a sphere radius must be a "
     "positive length"),
    (('<sphere radius="0.04"/>', '<capsule radius="1" length="1"/>'), "<collision> needs a "
     "<geometry> holding one of <box>, <cylinder>, <sphere>, <mesh>, got <capsule>"),
    (('<box size="0.2 0.2 0.1"/>', '<box size="0.2 0.2"/>'), "size: expected 3 finite numbers"),
    (('scale="0.001 0.002 0.001"', 'scale="nan 1 1"'), "scale: expected 3 finite numbers"),
    (('<origin xyz="0 0 0.25"/>', '<origin xyz="0 0 1e12"/>'), "too large to be a physical"),
    (('<mesh filename="meshes/part.stl"/>', '<mesh/>'), "<mesh> needs a filename"),
])
def test_bad_collision_elements_are_one_line_naming_the_link(two, edit, message):
    path, env = two
    path.write_text(URDF.replace(*edit))
    with pytest.raises(ModelError) as e:
        urdf_collision_geometry(path, environ=env)
    assert str(e.value).startswith(f"{path}: line ") and "\n" not in str(e.value)
    assert message in str(e.value), str(e.value)


def test_a_model_names_its_urdf_file_and_a_written_urdf_its_chain(two, erd_robots,
                                                                   tmp_path):
    path, env = two
    m = load_urdf(path)
    (path.parent / "meshes" / "part.stl").unlink()
    with pytest.raises(ModelError, match=re.escape(f"{path}: line 11: link 'tool' collision[0] "
                                                   "mesh: mesh file meshes/part.stl not found "
                                                   "(looked for")):
        model_collision_geometry(m, environ=env)
    from poecal.io.urdf_writer import dump_urdf

    ur5 = load_urdf(erd_robots / "ur_description/urdf/ur5_robot.urdf", "world", "tool0")
    written = dump_urdf(ur5, tmp_path / "ur5-calibrated.urdf")
    prefix = {"AMENT_PREFIX_PATH": str(erd_robots.parents[2])}
    g = urdf_collision_geometry(written, environ=prefix)  # no chain given: the stored one
    assert g.names == model_collision_geometry(ur5, environ=prefix).names


def test_a_model_without_a_urdf_has_no_collision_geometry():
    with pytest.raises(ModelError, match="not read from a URDF"):
        model_collision_geometry(robots.load("ur5"))


def test_urdf_text_needs_a_folder_for_relative_meshes(two):
    path, env = two
    with pytest.raises(ModelError, match="meshes/part.stl: a relative path in URDF text"):
        urdf_collision_geometry(URDF, environ=env)
    g = urdf_collision_geometry(URDF, environ=env, folder=path.parent)
    assert g.names[-1] == "tool"


# -- real URDFs against pinocchio ----------------------------------------------------------
@pytest.mark.parametrize(("urdf", "base", "tip", "n_pin"), [
    ("ur_description/urdf/ur5_robot.urdf", "world", "tool0", 6),
    ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp", 9),
    # display-grade meshes as collision geometry (up to 54,000 triangles a link): the
    # scene's hull and distance shortcuts (geometry/collision.py CoalShapes) against
    # pinocchio's plain queries
    ("so_arm_description/urdf/so101.urdf", "base_link", "gripper_link", 6),
])
def test_distances_and_collisions_agree_with_pinocchio(erd_robots, urdf, base, tip, n_pin):
    pin = importlib.import_module("pinocchio")
    coal = importlib.import_module("coal")
    path = erd_robots / urdf
    prefix = erd_robots.parents[2]  # PREFIX/share/example-robot-data/robots
    model = load_urdf(path, base, tip)
    g = model_collision_geometry(model, environ={"AMENT_PREFIX_PATH": str(prefix)})
    assert all(lk.shapes for lk in g.links) and len(g.links) >= 7
    assert any(isinstance(s, Mesh) for lk in g.links for s in lk.shapes)
    box_pose = np.eye(4)
    box_pose[:3, 3] = (0.45, 0.1, 0.35)
    scene = CollisionScene(g, [Box((0.2, 0.3, 0.4), box_pose)], floor=Halfspace(offset=0.0))
    rng = np.random.default_rng(20)
    q = rng.uniform(-2.5, 2.5, (12, model.n_joints))
    D = scene.distances(link_frames(g, model, q))

    pm = pin.buildModelFromUrdf(str(path))
    gm = pin.buildGeomFromUrdf(pm, str(path), pin.COLLISION, package_dirs=[str(prefix / "share")])
    assert pm.nq == n_pin
    ids = {}
    for i, o in enumerate(gm.geometryObjects):
        ids.setdefault(o.name.rsplit("_", 1)[0], []).append(i)
    ids["obstacles[0]"] = [gm.addGeometryObject(pin.GeometryObject(
        "box", 0, 0, pin.SE3(box_pose), coal.Box(0.2, 0.3, 0.4)))]
    ids["floor"] = [gm.addGeometryObject(pin.GeometryObject(
        "floor", 0, 0, pin.SE3.Identity(), coal.Halfspace(np.array([0, 0, 1.0]), 0.0)))]
    columns = []
    for a, b in scene.pair_names:
        columns.append([])
        for ia in ids[a]:
            for ib in ids[b]:
                columns[-1].append(len(gm.collisionPairs))
                gm.addCollisionPair(pin.CollisionPair(ia, ib))
    pd, gd = pm.createData(), pin.GeometryData(gm)
    hits = []
    for k in range(len(q)):
        qk = np.concatenate([q[k], np.zeros(n_pin - model.n_joints)])  # fingers closed
        pin.computeDistances(pm, pd, gm, gd, qk)
        d = np.array([min(gd.distanceResults[p].min_distance for p in col) for col in columns])
        touching = d <= 0
        np.testing.assert_array_equal(D[k] <= 0, touching)
        np.testing.assert_allclose(D[k][~touching], d[~touching], rtol=0, atol=1e-9)
        pin.computeCollisions(pm, pd, gm, gd, qk, False)
        hits.append(any(r.isCollision() for r in gd.collisionResults))
    check = scene.check(link_frames(g, model, q))
    assert check.colliding.tolist() == hits
    assert 0 < sum(hits) < len(q)  # both kinds of configuration were asked
    for k in np.flatnonzero(check.colliding):
        assert D[k][scene.pair_names.index((check.first(k).first, check.first(k).second))] <= 0
    # with a clearance: every pair closer than it, and no other (the bounding-box test
    # before coal's drops none)
    every = scene.check(link_frames(g, model, q), 0.05, all_hits=True).hits
    for k in range(len(q)):
        close = {scene.pair_names[p] for p in np.flatnonzero(D[k] < 0.05)}
        assert {(h.first, h.second) for h in every[k]} == close


def test_dae_and_obj_meshes_read_and_a_missing_reader_is_one_line(erd_robots, tmp_path,
                                                                   monkeypatch):
    from poecal.errors import DataError
    from poecal.io.meshes import read_mesh

    dae = erd_robots / "ur_description" / "meshes" / "ur5" / "visual" / "base.dae"
    mesh = read_mesh(dae, error=ModelError, source="x", where="y")
    assert len(mesh.faces) > 100 and np.ptp(mesh.vertices, axis=0).max() < 0.2  # metres
    trimesh.creation.icosphere().export(tmp_path / "ball.obj")
    ball = read_mesh(tmp_path / "ball.obj", [2.0, 1.0, 1.0], error=DataError, source="c",
                     where="w")
    np.testing.assert_allclose(np.ptp(ball.vertices, axis=0), [4.0, 2.0, 2.0], atol=1e-9)
    monkeypatch.setitem(__import__("sys").modules, "trimesh", None)
    with pytest.raises(DataError, match=r"^c: w: reading the mesh file .*ball.obj needs "
                                        r"trimesh: pip install 'poecal\[cell\]'"):
        read_mesh(tmp_path / "ball.obj", error=DataError, source="c", where="w")


def test_the_file_formats_import_no_collision_library():
    import subprocess
    import sys

    code = ("import sys, poecal.io, poecal.geometry; "
            "print(sorted({'coal', 'trimesh', 'collada'} & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
