"""The cell file (``CELL.yaml``): the floor and the obstacles around the robot.

The format is specified in docs/formats/cell.md ("The cell file")::

    cell: 1
    frame: base            # or world (the measurement frame); default base
    floor: 0.0             # z of the floor in that frame; omit for none
    obstacles:
      - box: {center: [x, y, z], size: [sx, sy, sz], rpy: [r, p, y]}   # rpy optional
      - sphere: {center: [x, y, z], radius: r}
      - cylinder: {center: [x, y, z], axis: [ax, ay, az], radius: r, length: l}
      - mesh: {file: fixture.stl, position: [x, y, z], rpy: [r, p, y], scale: 1.0}

Metres and radians (``rpy`` as in URDF: ``Rz(yaw) Ry(pitch) Rx(roll)``).  Read strictly
(:mod:`poecal.io._schema`): a key given twice, an unknown key, a missing one, a number in
quotes, a length beyond :data:`~poecal.kinematics.values.MAX_COORDINATE` or a size that is
not positive is a one-line :class:`~poecal.errors.DataError` naming the file and the
entry (``cell.yaml: obstacles[2].box.size[1]: ...``).  Mesh files are relative to the
cell file's folder and read with trimesh (:mod:`poecal.io.meshes`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from poecal.errors import DataError, ModelError
from poecal.geometry.cell import FRAMES, Cell
from poecal.geometry.shapes import Box, Cylinder, Shape, Sphere, axis_pose
from poecal.io._schema import Reader, read_document
from poecal.io.meshes import read_mesh
from poecal.kinematics.values import MAX_COORDINATE
from poecal.lie import so3

__all__ = ["load_cell", "cell_from_dict", "CELL_VERSION"]

CELL_VERSION = 1
_KEYS = {
    "box": (("center", "size"), ("rpy",)),
    "sphere": (("center", "radius"), ()),
    "cylinder": (("center", "axis", "radius", "length"), ()),
    "mesh": (("file",), ("position", "rpy", "scale")),
}


class _CellReader(Reader):
    """The schema's checks, failing with DataError (a cell is data about the robot's
    surroundings, not a model)."""

    def error(self, message: str, where: str | None) -> DataError:
        return DataError(message, source=self.source, where=where)

    def length(self, value: Any, where: str, *, positive: bool = False) -> float:
        x = self.number(value, where)
        if positive and not x > 0.0:
            raise self.error(f"must be a positive length in metres, got {x:g}", where)
        if abs(x) > MAX_COORDINATE:
            raise self.error(f"{x:g} m is beyond {MAX_COORDINATE:g} m: no cell is that big",
                             where)
        return x

    def point(self, value: Any, where: str) -> np.ndarray:
        v = self.vector(value, 3, where)
        for i, x in enumerate(v):
            self.length(x, f"{where}[{i}]")
        return v

    def rotation(self, d: dict, where: str) -> np.ndarray:
        if "rpy" not in d:
            return np.eye(3)
        return so3.from_rpy_radians(self.vector(d["rpy"], 3, f"{where}.rpy"))


def load_cell(path: str | os.PathLike) -> Cell:
    """The cell of a ``CELL.yaml`` (or ``.json``) file (module docstring); every problem a
    one-line DataError naming the file and the entry."""
    source = os.fspath(path)
    try:
        doc = read_document(path)
    except ModelError as e:
        raise DataError(e.message, source=e.source, where=e.where) from None
    return cell_from_dict(doc, source=source, folder=Path(source).parent)


def cell_from_dict(doc: Any, *, source: str = "<cell>",
                   folder: str | os.PathLike | None = None) -> Cell:
    """A cell from its parsed document; mesh files relative to ``folder`` (default: the
    working directory)."""
    r = _CellReader(source)
    d = r.mapping(doc, None)
    r.keys(d, None, required=("cell",), optional=("frame", "floor", "obstacles"))
    version = d["cell"]
    if isinstance(version, bool) or version != CELL_VERSION:
        raise r.error(f"this poecal reads cell files of version {CELL_VERSION}, got "
                      f"{version!r}", "cell")
    frame = d.get("frame", "base")
    if frame not in FRAMES:
        raise r.error(f"expected one of {', '.join(FRAMES)}, got {frame!r}", "frame")
    floor = None if d.get("floor") is None else r.length(d["floor"], "floor")
    items = d.get("obstacles")
    items = [] if items is None else items
    if not isinstance(items, list):
        raise r.error("expected a list of obstacles (each '- box: {...}', '- sphere: ...', "
                      "'- cylinder: ...' or '- mesh: ...')", "obstacles")
    base = Path(folder) if folder is not None else Path()
    shapes = tuple(_obstacle(r, item, f"obstacles[{i}]", base) for i, item in enumerate(items))
    names = tuple(f"obstacles[{i}] ({next(iter(item))})" for i, item in enumerate(items))
    return Cell(frame, floor, shapes, names, source)


def _obstacle(r: _CellReader, item: Any, where: str, folder: Path) -> Shape:
    d = r.mapping(item, where)
    if len(d) != 1 or next(iter(d)) not in _KEYS:
        got = ", ".join(repr(k) for k in d) or "none"
        raise r.error(f"an obstacle is one of {', '.join(_KEYS)} (one key), got {got}", where)
    kind, spec = next(iter(d.items()))
    where = f"{where}.{kind}"
    spec = r.mapping(spec, where)
    required, optional = _KEYS[kind]
    r.keys(spec, where, required=required, optional=optional)
    try:
        if kind == "mesh":
            return _mesh(r, spec, where, folder)
        T = np.eye(4)
        T[:3, 3] = r.point(spec["center"], f"{where}.center")
        if kind == "box":
            size = r.vector(spec["size"], 3, f"{where}.size")
            for i, x in enumerate(size):
                r.length(x, f"{where}.size[{i}]", positive=True)
            T[:3, :3] = r.rotation(spec, where)
            return Box(tuple(size), T)
        radius = r.length(spec["radius"], f"{where}.radius", positive=True)
        if kind == "sphere":
            return Sphere(radius, T)
        axis = r.vector(spec["axis"], 3, f"{where}.axis")
        if not np.linalg.norm(axis) > 0.0:
            raise r.error("the axis has zero length: give its direction", f"{where}.axis")
        length = r.length(spec["length"], f"{where}.length", positive=True)
        return Cylinder(radius, length, axis_pose(T[:3, 3], axis))
    except ModelError as e:  # a shape's own check, past the field checks
        raise r.error(e.message, where) from None


def _mesh(r: _CellReader, spec: dict, where: str, folder: Path) -> Shape:
    name = r.string(spec["file"], f"{where}.file")
    T = np.eye(4)
    if "position" in spec:
        T[:3, 3] = r.point(spec["position"], f"{where}.position")
    T[:3, :3] = r.rotation(spec, where)
    scale = 1.0
    if "scale" in spec:
        scale = r.number(spec["scale"], f"{where}.scale")
        if not scale > 0.0:
            raise r.error(f"must be a positive factor, got {scale:g}", f"{where}.scale")
    file = Path(name) if os.path.isabs(name) else folder / name
    return read_mesh(file, scale, error=DataError, source=r.source, where=f"{where}.file",
                     pose=T, label=name)
