"""Reading a URDF's tree: links, joints, chains between two links, and the loads a chain carries.

The parsing half of :mod:`poecal.io.urdf` (which builds the POE model from it) and of
:mod:`poecal.io.urdf_writer` (which edits a URDF in place), with ``xml.etree`` only.
Every malformed number, tag or tree is a one-line :class:`~poecal.errors.ModelError`
naming the file and the joint or link.

Loads (:func:`chain_loads`).  A link's ``<inertial>`` gives its mass (``<mass
value>``, kg) and the centre of mass in the link frame (``<origin xyz>``; the
``rpy`` and the ``<inertia>`` tensor do not matter for a point load).  Every link
with a positive mass that a joint of the chain moves becomes a
:class:`~poecal.kinematics.joint_errors.Load` at its centre of mass in the chain's
``base_link`` frame at ``q = 0``, carried by the last chain joint on its path from
``base_link``: the chain's own links, links fixed to them (a flange, a hand after
the tip), and links behind joints off the chain (gripper fingers), which count as
fixed at their zero position.  Links with no or zero mass, and links no chain joint
moves (``base_link`` and what is fixed to it, links above it), are skipped.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from poecal.errors import ModelError
from poecal.kinematics.joint_errors import Load
from poecal.lie import so3

__all__ = ["UrdfJoint", "read_urdf_bytes", "parse_urdf", "read_tree", "chain_between",
           "chain_loads"]


class UrdfJoint:
    """One ``<joint>`` of a URDF: name, type, parent and child links, origin (4x4),
    axis (as written), limits, mimic flag."""

    __slots__ = ("name", "type", "parent", "child", "origin", "axis", "limits", "mimic")

    def __init__(self, **kw):
        for k, v in kw.items():
            setattr(self, k, v)


def read_urdf_bytes(path_or_string: str | os.PathLike | bytes) -> tuple[bytes, str, str | None]:
    """``(bytes, source for messages, absolute path or None)`` of a URDF file or text."""
    if isinstance(path_or_string, bytes):
        return path_or_string, "<urdf string>", None
    if isinstance(path_or_string, str) and path_or_string.lstrip().startswith("<"):
        return path_or_string.encode("utf-8"), "<urdf string>", None
    source = os.fspath(path_or_string)
    try:
        data = Path(path_or_string).read_bytes()
    except FileNotFoundError:
        raise ModelError("file not found", source=source) from None
    except OSError as e:
        raise ModelError(f"cannot read: {e}", source=source) from None
    return data, source, os.fspath(Path(source).resolve())


def parse_urdf(data: bytes, source: str) -> tuple[ET.Element, str]:
    """The ``<robot>`` element of URDF bytes; every failure a one-line ModelError."""
    try:
        root = ET.fromstring(data)
    except ET.ParseError as e:
        line = e.position[0] if getattr(e, "position", None) else None
        raise ModelError(f"invalid XML: {e}", source=source,
                         where=f"line {line}" if line else None) from None
    if root.tag != "robot":
        raise ModelError(f"not a URDF: the root element is <{root.tag}>, expected <robot>",
                         source=source)
    return root, source


def _floats(text: str | None, n: int, default: list[float], source: str, where: str
            ) -> np.ndarray:
    if text is None:
        return np.array(default, float)
    try:
        vals = [float(x) for x in text.split()]
    except ValueError:
        raise ModelError(f"expected {n} numbers, got {text!r}", source=source,
                         where=where) from None
    if len(vals) != n or not np.all(np.isfinite(vals)):
        raise ModelError(f"expected {n} finite numbers, got {text!r}", source=source, where=where)
    return np.array(vals)


def _origin(el: ET.Element | None, source: str, where: str) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    xyz = _floats(el.get("xyz"), 3, [0, 0, 0], source, f"{where} origin xyz")
    rpy = _floats(el.get("rpy"), 3, [0, 0, 0], source, f"{where} origin rpy")
    T[:3, :3] = so3.from_rpy_radians(rpy)
    T[:3, 3] = xyz
    return T


def read_tree(root: ET.Element, source: str) -> tuple[list[str], dict[str, UrdfJoint]]:
    """The link names (file order) and each link's parent joint, by child link name."""
    links = [el.get("name") for el in root.findall("link")]
    by_child: dict[str, UrdfJoint] = {}
    for el in root.findall("joint"):
        name = el.get("name") or "?"
        where = f"joint {name!r}"
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None or not parent.get("link") or not child.get("link"):
            raise ModelError("joint needs <parent link=...> and <child link=...>",
                             source=source, where=where)
        jtype = el.get("type") or ""
        lim = el.find("limit")
        limits = None
        if jtype in ("revolute", "prismatic") and lim is not None \
                and lim.get("lower") is not None and lim.get("upper") is not None:
            lo = _floats(lim.get("lower"), 1, [0], source, f"{where} limit lower")[0]
            hi = _floats(lim.get("upper"), 1, [0], source, f"{where} limit upper")[0]
            limits = (float(lo), float(hi)) if lo <= hi else None
        axis_el = el.find("axis")
        j = UrdfJoint(name=name, type=jtype, parent=parent.get("link"), child=child.get("link"),
                    origin=_origin(el.find("origin"), source, where),
                    axis=_floats(None if axis_el is None else axis_el.get("xyz"), 3, [1, 0, 0],
                                 source, f"{where} axis"),
                    limits=limits, mimic=el.find("mimic") is not None)
        if j.child in by_child:
            raise ModelError(f"link {j.child!r} has two parent joints ({by_child[j.child].name!r}"
                             f" and {name!r})", source=source, where=where)
        by_child[j.child] = j
    return links, by_child


def chain_between(links: list[str], by_child: dict[str, UrdfJoint], base_link: str,
                  tip_link: str, source: str) -> list[UrdfJoint]:
    """The URDF joints from ``base_link`` down to ``tip_link``, in order."""
    chain: list[UrdfJoint] = []
    link = tip_link
    while link != base_link:
        j = by_child.get(link)
        if j is None:
            raise ModelError(f"no chain of joints from {base_link!r} to {tip_link!r} "
                             f"({tip_link!r} does not descend from {base_link!r}); available "
                             f"links: {', '.join(links)}", source=source)
        chain.append(j)
        link = j.parent
    chain.reverse()
    return chain




def _path_from(base_link: str, link: str, by_child: dict[str, UrdfJoint]
               ) -> list[UrdfJoint] | None:
    """The joints from ``base_link`` down to ``link`` (None if it does not descend from it)."""
    path: list[UrdfJoint] = []
    while link != base_link:
        j = by_child.get(link)
        if j is None or len(path) > len(by_child):  # a root, or a loop in a broken file
            return None
        path.append(j)
        link = j.parent
    path.reverse()
    return path


def _inertial(el: ET.Element, source: str, where: str) -> tuple[float, np.ndarray]:
    """Mass (kg; 0 without ``<inertial><mass>``) and centre of mass in the link frame."""
    inertial = el.find("inertial")
    mass_el = None if inertial is None else inertial.find("mass")
    if mass_el is None:
        return 0.0, np.zeros(3)
    mass = float(_floats(mass_el.get("value"), 1, [0.0], source, f"{where} mass value")[0])
    if mass < 0.0:
        raise ModelError(f"mass must not be negative, got {mass!r}", source=source,
                         where=f"{where} mass value")
    return mass, _origin(inertial.find("origin"), source, where)[:3, 3]


def chain_loads(root: ET.Element, by_child: dict[str, UrdfJoint], base_link: str,
                chain: list[UrdfJoint], source: str) -> tuple[Load, ...]:
    """The point loads of the links the moving joints of ``chain`` carry (module docstring).

    ``Load.joint`` counts the moving joints of ``chain`` from 0; points are in the
    ``base_link`` frame at ``q = 0`` (every joint's frame is its ``<origin>``).
    """
    index = {id(j): k for k, j in enumerate(j for j in chain if j.type != "fixed")}
    loads = []
    for el in root.findall("link"):
        name = el.get("name") or "?"
        path = _path_from(base_link, name, by_child)
        carried = [index[id(j)] for j in path or () if id(j) in index]
        if not carried:
            continue
        where = f"link {name!r} inertial"
        mass, com = _inertial(el, source, where)
        if mass == 0.0:
            continue
        T = np.eye(4)
        for j in path:
            T = T @ j.origin
        try:
            loads.append(Load(name, mass, T[:3, :3] @ com + T[:3, 3], carried[-1]))
        except ModelError as e:
            raise ModelError(e.message, source=source, where=where) from None
    return tuple(loads)
