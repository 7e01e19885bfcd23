"""The cell file (docs/formats.md): a good cell, and each kind of bad entry's one-line error."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from poecal.errors import DataError
from poecal.geometry import Box, Cylinder, Mesh, Sphere
from poecal.io.cell import load_cell

trimesh = pytest.importorskip("trimesh", reason="trimesh is a test dependency (the cell extra)")

GOOD = """\
cell: 1
frame: base            # or world (the measurement frame)
floor: -0.02           # z of the floor in that frame; omit for none
obstacles:
  - box: {center: [0.8, 0, 0.2], size: [0.4, 1.0, 0.4], rpy: [0, 0, 0.3]}
  - sphere: {center: [0, 0.9, 0.5], radius: 0.1}
  - cylinder: {center: [-0.6, 0, 0.5], axis: [0, 0, 2], radius: 0.05, length: 1.0}
  - mesh: {file: parts/fixture.stl, position: [0.5, 0.5, 0], rpy: [0, 0, 1.5707963267948966],
           scale: 0.001}
"""


@pytest.fixture
def cell_dir(tmp_path):
    (tmp_path / "parts").mkdir()
    trimesh.creation.box((100.0, 200.0, 300.0)).export(tmp_path / "parts" / "fixture.stl")
    return tmp_path


def write(folder, text: str, name: str = "cell.yaml"):
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def test_a_good_cell(cell_dir):
    cell = load_cell(write(cell_dir, GOOD))
    assert cell.frame == "base" and cell.floor == -0.02
    assert cell.names == ("obstacles[0] (box)", "obstacles[1] (sphere)",
                          "obstacles[2] (cylinder)", "obstacles[3] (mesh)")
    box, sphere, cyl, mesh = cell.obstacles
    assert isinstance(box, Box) and box.size == (0.4, 1.0, 0.4)
    np.testing.assert_allclose(box.pose[:3, 3], [0.8, 0, 0.2])
    np.testing.assert_allclose(box.pose[:2, 0], [np.cos(0.3), np.sin(0.3)])
    assert isinstance(sphere, Sphere) and sphere.radius == 0.1
    assert isinstance(cyl, Cylinder) and (cyl.radius, cyl.length) == (0.05, 1.0)
    np.testing.assert_allclose(cyl.pose[:3, 2], [0, 0, 1])  # the axis, normalized
    assert isinstance(mesh, Mesh)
    # millimetres scaled to metres, then turned 90 degrees about z: x and y swap
    extent = np.ptp(mesh.vertices @ mesh.pose[:3, :3].T, axis=0)
    np.testing.assert_allclose(extent, [0.2, 0.1, 0.3], atol=1e-12)
    assert cell.described == "floor at z = -0.02 m (base frame), 4 obstacles"


def test_defaults_and_a_world_cell(cell_dir):
    cell = load_cell(write(cell_dir, "cell: 1\n"))
    assert (cell.frame, cell.floor, cell.obstacles) == ("base", None, ())
    assert cell.described == "no floor, 0 obstacles"
    cell = load_cell(write(cell_dir, "cell: 1\nframe: world\nfloor: 0\nobstacles: []\n"))
    assert (cell.frame, cell.floor) == ("world", 0.0)
    mesh = load_cell(write(cell_dir, "cell: 1\nobstacles: [{mesh: {file: parts/fixture.stl}}]"
                           )).obstacles[0]
    np.testing.assert_array_equal(mesh.pose, np.eye(4))


@pytest.mark.parametrize(("body", "where", "message"), [
    ("cell: 2", "cell", "reads cell files of version 1, got 2"),
    ("cell: 1\nframe: tool", "frame", "expected one of base, world, got 'tool'"),
    ("cell: 1\nflor: 0", "flor", "unknown key 'flor' (did you mean 'floor'?)"),
    ("cell: 1\nfloor: '0.0'", "floor", "a number in quotes is text"),
    ("cell: 1\nfloor: 2e6", "floor", "beyond 1e+06 m"),
    ("cell: 1\nobstacles: {box: {}}", "obstacles", "expected a list of obstacles"),
    ("cell: 1\nobstacles: [{cone: {}}]", "obstacles[0]",
     "an obstacle is one of box, sphere, cylinder, mesh (one key), got 'cone'"),
    ("cell: 1\nobstacles: [{box: {center: [0, 0, 0], size: [1, 1, 1]}, sphere: {}}]",
     "obstacles[0]", "got 'box', 'sphere'"),
    ("cell: 1\nobstacles: [7]", "obstacles[0]", "expected a mapping"),
    ("cell: 1\nobstacles:\n  - sphere: {center: [0, 0, 0], radius: 1}\n"
     "  - box: {center: [0, 0, 0], size: [1, 0, 1]}", "obstacles[1].box.size[1]",
     "must be a positive length in metres"),
    ("cell: 1\nobstacles: [{box: {center: [0, 0, 0], size: [1, 1, 1], color: red}}]",
     "obstacles[0].box.color", "unknown key 'color'; allowed keys: center, size, rpy"),
    ("cell: 1\nobstacles: [{box: {center: [0, 0], size: [1, 1, 1]}}]",
     "obstacles[0].box.center", "expected a list of 3 numbers"),
    ("cell: 1\nobstacles: [{sphere: {center: [0, 0, 0]}}]", "obstacles[0].sphere.radius",
     "missing required key 'radius'"),
    ("cell: 1\nobstacles: [{sphere: {center: [0, 0, 1e7], radius: 1}}]",
     "obstacles[0].sphere.center[2]", "1e+07 m is beyond 1e+06 m"),
    ("cell: 1\nobstacles: [{sphere: {center: [0, 0, .nan], radius: 1}}]",
     "obstacles[0].sphere.center[2]", "must be finite"),
    ("cell: 1\nobstacles: [{cylinder: {center: [0, 0, 0], axis: [0, 0, 0], radius: 1, "
     "length: 1}}]", "obstacles[0].cylinder.axis", "the axis has zero length"),
    ("cell: 1\nobstacles: [{box: {center: [0, 0, 0], size: [1, 1, 1], rpy: [0, 0]}}]",
     "obstacles[0].box.rpy", "expected a list of 3 numbers"),
    ("cell: 1\nobstacles: [{mesh: {file: nope.stl}}]", "obstacles[0].mesh.file",
     "mesh file nope.stl not found"),
    ("cell: 1\nobstacles: [{mesh: {file: parts}}]", "obstacles[0].mesh.file",
     "mesh file parts is a folder"),
    ("cell: 1\nobstacles: [{mesh: {file: broken.stl}}]", "obstacles[0].mesh.file",
     "the mesh file broken.stl holds no triangles"),
    ("cell: 1\nobstacles: [{mesh: {file: parts/fixture.stl, scale: 0}}]",
     "obstacles[0].mesh.scale", "must be a positive factor"),
    ("cell: 1\nobstacles: [{mesh: {file: ''}}]", "obstacles[0].mesh.file",
     "expected a non-empty string"),
])
def test_each_bad_entry_is_one_line_naming_the_file_and_the_entry(cell_dir, body, where,
                                                                   message):
    (cell_dir / "broken.stl").write_text("not a mesh\n")
    path = write(cell_dir, body + "\n")
    with pytest.raises(DataError) as e:
        load_cell(path)
    text = str(e.value)
    assert "\n" not in text
    assert text.startswith(f"{path}: {where}: "), text
    assert message in text, text


def test_a_bad_document_is_a_data_error_with_its_line(cell_dir):
    with pytest.raises(DataError, match=r"cell.yaml: line 2: .*duplicate key 'cell'"):
        load_cell(write(cell_dir, "cell: 1\ncell: 1\n"))
    with pytest.raises(DataError, match="expected a mapping"):
        load_cell(write(cell_dir, "- 1\n"))
    with pytest.raises(DataError, match="file is empty"):
        load_cell(write(cell_dir, "\n"))
    with pytest.raises(DataError, match="missing required key 'cell'"):
        load_cell(write(cell_dir, "floor: 0\n"))


def test_a_mesh_path_is_relative_to_the_cell_file(cell_dir, monkeypatch, tmp_path_factory):
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    path = write(cell_dir, "cell: 1\nobstacles: [{mesh: {file: parts/fixture.stl}}]\n")
    assert isinstance(load_cell(path).obstacles[0], Mesh)
    absolute = cell_dir / "parts" / "fixture.stl"
    other = write(cell_dir / "parts", f"cell: 1\nobstacles: [{{mesh: {{file: '{absolute}'}}}}]")
    assert isinstance(load_cell(other).obstacles[0], Mesh)
