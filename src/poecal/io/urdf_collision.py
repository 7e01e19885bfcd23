"""A URDF's ``<collision>`` elements as the robot's link geometry.

Every ``<link>`` with ``<collision>`` elements becomes a :class:`~poecal.geometry.robot.
LinkGeometry`: each element's ``<origin xyz rpy>`` (default the link frame) poses its
``<geometry>``, one of ``<box size="x y z">`` (edge lengths, centred), ``<cylinder
radius length>`` (along z, centred), ``<sphere radius>`` and ``<mesh filename scale>``
(``scale`` "sx sy sz", default 1; the file read with trimesh: STL, OBJ, DAE...).
Mesh URIs are resolved by :func:`poecal.io.packages.resolve_uri` (``package://`` as ROS
does, ``file://``, paths relative to the URDF's folder), with the mappings and the
environment passed in.  A mesh that cannot be found or read is a one-line
:class:`~poecal.errors.ModelError` naming the URI and the link.

The chain is the one :func:`poecal.io.urdf.load_urdf` reads (the same ``base_link`` and
``tip_link``, found the same way, from a ``<poecal_chain>`` too; a model read from a URDF
remembers them): each link's frame at ``q = 0`` is
taken in the ``base_link`` frame with every joint at zero, and its ``joint`` is the index
of the last moving joint of the chain on its path from the root (links behind joints off
the chain, gripper fingers, count as fixed at their zero position; links no chain joint
moves, ``base_link`` and what is above or fixed to it, have ``joint = -1``).  Links of
another tree of the file (not connected to ``base_link``) are left out.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from poecal.errors import ModelError
from poecal.geometry.robot import LinkGeometry, RobotGeometry
from poecal.geometry.shapes import Box, Cylinder, Shape, Sphere
from poecal.io.meshes import read_mesh
from poecal.io.packages import UnresolvedURI, resolve_uri
from poecal.io.urdf_chain import chain_ends
from poecal.io.urdf_stored_chain import stored_chain
from poecal.io.urdf_tree import (
    UrdfJoint,
    chain_between,
    line_of,
    parse_urdf,
    read_floats,
    read_origin,
    read_tree,
    read_urdf_bytes,
)
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = ["urdf_collision_geometry", "model_collision_geometry"]

_KINDS = ("box", "cylinder", "sphere", "mesh")


def urdf_collision_geometry(path_or_string: str | os.PathLike | bytes,
                            base_link: str | None = None, tip_link: str | None = None, *,
                            package_dirs: Mapping[str, str | os.PathLike] | None = None,
                            environ: Mapping[str, str] | None = None,
                            folder: str | os.PathLike | None = None) -> RobotGeometry:
    """The collision geometry of a URDF's links, placed on the chain from ``base_link`` to
    ``tip_link`` (module docstring).

    Parameters
    ----------
    path_or_string : path-like, str or bytes
        A URDF file, or its text (then relative mesh paths need ``folder``).
    base_link, tip_link : str, optional
        The chain's ends, found as :func:`~poecal.io.urdf.load_urdf` finds them.
    package_dirs : mapping of str to path, optional
        ``{NAME: DIR}``: where ``package://NAME/`` points, before the environment.
    environ : mapping, optional
        The environment to read ``ROS_PACKAGE_PATH`` and ``AMENT_PREFIX_PATH`` from (the
        command line passes ``os.environ``; default none).
    folder : path-like, optional
        The folder relative mesh paths start from (default: the URDF file's).
    """
    data, source, path = read_urdf_bytes(path_or_string)
    if folder is None and path is not None:
        folder = os.path.dirname(path)
    root, _ = parse_urdf(data, source)
    links, by_child = read_tree(root, source)
    if base_link is None and tip_link is None:
        stored = stored_chain(root, source)  # a URDF poecal wrote remembers its chain
        if stored is not None:
            base_link, tip_link = stored.base_link, stored.tip_link
    base_link, tip_link = chain_ends(links, by_child, base_link, tip_link, (), source)
    chain = chain_between(links, by_child, base_link, tip_link, source)
    moving = {id(j): k for k, j in enumerate(j for j in chain if j.type != "fixed")}
    frames = _zero_frames(links, by_child)
    to_base = se3.inverse(frames[base_link])
    out = []
    tree = _root(base_link, by_child)
    for el in root.findall("link"):
        name = el.get("name") or "?"
        if _root(name, by_child) != tree:  # another tree of the file: nowhere on this robot
            continue
        shapes = tuple(_shape(c, k, line_of(el, f"link {name!r}"), source, folder,
                              package_dirs, environ)
                       for k, c in enumerate(el.findall("collision")))
        if not shapes:
            continue
        carried = [moving[id(j)] for j in _path(name, by_child) if id(j) in moving]
        out.append(LinkGeometry(name, max(carried, default=-1), to_base @ frames[name], shapes))
    return RobotGeometry(tuple(sorted(out, key=lambda lk: lk.joint)), source="urdf collision")


def model_collision_geometry(model: RobotModel, *,
                             package_dirs: Mapping[str, str | os.PathLike] | None = None,
                             environ: Mapping[str, str] | None = None) -> RobotGeometry:
    """The collision geometry of the URDF ``model`` was read from, on its chain; a model
    not read from a URDF (poecal YAML, DH) is a ModelError: it has no link shapes."""
    origin = model.urdf
    if origin is None:
        raise ModelError(f"the model {model.name!r} was not read from a URDF, so it has no "
                         "collision geometry (give its links a radius instead)")
    if origin.text is None and origin.path is None:
        raise ModelError(f"the URDF of the model {model.name!r} is neither kept nor on disk")
    urdf: str | bytes | None = origin.text
    if origin.path and os.path.isfile(origin.path) and (urdf is None or hashlib.sha256(
            Path(origin.path).read_bytes()).hexdigest() == origin.sha256):
        urdf = origin.path  # the file itself: its name in the messages
    folder = os.path.dirname(origin.path) if origin.path else None
    return urdf_collision_geometry(urdf, origin.base_link, origin.tip_link,
                                   package_dirs=package_dirs, environ=environ, folder=folder)


def _path(link: str, by_child: dict[str, UrdfJoint]) -> list[UrdfJoint]:
    """The joints from the root of the tree down to ``link``."""
    out = []
    while link in by_child and len(out) <= len(by_child):
        out.append(by_child[link])
        link = by_child[link].parent
    return out[::-1]


def _root(link: str, by_child: dict[str, UrdfJoint]) -> str:
    path = _path(link, by_child)
    return path[0].parent if path else link


def _zero_frames(links: list[str], by_child: dict[str, UrdfJoint]) -> dict[str, np.ndarray]:
    """Every link's frame at zero joint values, in the frame of its tree's root."""
    frames: dict[str, np.ndarray] = {}
    for link in links:
        T = np.eye(4)
        for j in _path(link, by_child):
            T = T @ j.origin
        frames[link] = T
    return frames


def _shape(el: ET.Element, k: int, link: str, source: str,
           folder: str | os.PathLike | None, package_dirs, environ) -> Shape:
    """The ``k``-th ``<collision>`` of a link as a shape in the link frame."""
    where = f"{link} collision[{k}]"
    pose = read_origin(el.find("origin"), source, where)
    geometry = el.find("geometry")
    found = [] if geometry is None else [g for g in geometry if g.tag in _KINDS]
    if len(found) != 1:
        tags = [] if geometry is None else [str(g.tag) for g in geometry]
        raise ModelError(f"<collision> needs a <geometry> holding one of "
                         f"{', '.join(f'<{t}>' for t in _KINDS)}, got "
                         f"{', '.join(f'<{t}>' for t in tags) or 'none'}", source=source,
                         where=where)
    g = found[0]
    where = f"{where} {g.tag}"

    def attr(name: str, n: int, default=None) -> np.ndarray:
        text = g.get(name)
        if text is None and default is None:
            raise ModelError(f"<{g.tag}> needs a {name}=\"...\" attribute", source=source,
                             where=where)
        return read_floats(text, n, default, source, f"{where} {name}")

    try:
        if g.tag == "box":
            return Box(tuple(attr("size", 3)), pose)
        if g.tag == "cylinder":
            return Cylinder(attr("radius", 1)[0], attr("length", 1)[0], pose)
        if g.tag == "sphere":
            return Sphere(attr("radius", 1)[0], pose)
    except ModelError as e:
        if e.source is not None:
            raise
        raise ModelError(e.message, source=source, where=where) from None
    uri = g.get("filename") or ""
    if not uri:
        raise ModelError("<mesh> needs a filename=\"...\" attribute", source=source,
                         where=where)
    try:
        file = resolve_uri(uri, folder, package_dirs=package_dirs, environ=environ)
    except UnresolvedURI as e:
        raise ModelError(f"mesh {uri}: {e}", source=source, where=where) from None
    scale = attr("scale", 3, [1.0, 1.0, 1.0])
    return read_mesh(Path(file), scale, error=ModelError, source=source, where=where,
                     pose=pose, label=uri)
