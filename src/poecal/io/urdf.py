"""URDF import (a serial chain between two links) and export, with ``xml.etree`` only.

Import
------
:func:`load_urdf` walks the kinematic tree from ``tip_link`` up to ``base_link``
and builds the POE model of that chain in the ``base_link`` frame.  For each
joint on the path the child frame is ``T_parent @ origin(xyz, rpy) @ motion(q)``
(URDF ``rpy`` is ``Rz(yaw) Ry(pitch) Rx(roll)``), so at ``q = 0`` the joint frame is
``J = T_parent @ origin`` and the screw is ``Ad_J (axis, 0)`` for revolute and
continuous joints and ``Ad_J (0, axis)`` for prismatic joints.  Fixed joints are
folded into the frames, ``M`` is the ``tip_link`` frame at ``q = 0``.  Axes are
normalized (URDF axes are often not exactly unit).  Joint names and ``<limit>``
lower/upper come from the URDF (continuous joints have no limits).  Mimic,
floating and planar joints on the chain are refused.  Links fixed to the tip link
can be named as tracker markers (``marker_links``): each becomes a marker at its
origin in the tool frame.  The links' ``<inertial>`` masses and centres of mass
become the model's gravity loads (:func:`poecal.io.urdf_tree.chain_loads`: every
link the chain moves, the hand after the tip and gripper fingers at their zero
position included), in ``JointErrors.zeros(n, loads=..., load_source="urdf")``
with the default gravity ``(0, 0, -9.80665)`` m/s^2 in the ``base_link`` frame;
without any mass the model has no joint errors.  Inertia tensors, meshes and
everything else are ignored.

Export
------
:func:`model_to_urdf_string` writes the chain with joint offsets folded in
(:meth:`RobotModel.with_offsets_folded`), one link per joint, all link frames
parallel to the base frame at ``q = 0`` and placed on their joint axis, so each
joint's ``<axis>`` is its screw direction in base coordinates.  A fixed joint
puts the tool link at ``M``; markers become fixed child links ``<marker name>``
of the tool link; a non-identity measurement-frame ``base`` becomes a ``world``
link above the base link.  Helical joints have no URDF counterpart and are
refused.  Revolute joints without limits are written as ``continuous``.  The links
written carry no ``<inertial>`` (a model's loads are not written), and a URDF cannot
hold non-geometric joint errors: a model with non-zero compliance or transmission
harmonics is written without them, with a :class:`~poecal.io.ExportWarning`.  A model
keeps no effort or velocity limits, but URDF requires both attributes in every
``<limit>`` (urdfdom, and so ROS and pinocchio, refuse a limit without them): they
are written as ``0`` and a comment in the file says they are placeholders.  A model
read from a URDF is written by :mod:`poecal.io.urdf_writer` instead, as that URDF.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence

import numpy as np

from poecal.errors import ModelError
from poecal.io._warnings import warn_joint_errors_dropped
from poecal.io.urdf_tree import (
    UrdfJoint,
    chain_between,
    chain_loads,
    parse_urdf,
    read_tree,
    read_urdf_bytes,
)
from poecal.kinematics.joint_errors import JointErrors
from poecal.kinematics.model import Joint, Marker, RobotModel, UrdfSource
from poecal.lie import se3, so3

__all__ = ["load_urdf", "model_to_urdf_string", "urdf_links", "read_urdf_bytes", "parse_urdf",
           "UrdfJoint", "origin_attrs", "read_tree", "chain_between"]

_MOVABLE = ("revolute", "continuous", "prismatic")
_REFUSED = ("floating", "planar")


def _parse(path_or_string: str | os.PathLike | bytes) -> tuple[ET.Element, str]:
    data, source, _ = read_urdf_bytes(path_or_string)
    return parse_urdf(data, source)


def urdf_links(path_or_string: str | os.PathLike) -> list[str]:
    """Names of the links in a URDF, in file order."""
    root, source = _parse(path_or_string)
    return read_tree(root, source)[0]


def _descendant_leaves(base: str, links: list[str], by_child: dict[str, UrdfJoint]) -> list[str]:
    parents = {j.parent for j in by_child.values()}
    out = []
    for lk in links:
        if lk in parents:
            continue
        a = lk
        while a in by_child and a != base:
            a = by_child[a].parent
        if a == base and lk != base:
            out.append(lk)
    return out


def _pick_ends(links: list[str], by_child: dict[str, UrdfJoint], source: str) -> tuple[str, str]:
    parents = {j.parent for j in by_child.values()}
    roots = [lk for lk in links if lk not in by_child]
    leaves = [lk for lk in links if lk not in parents]
    if len(roots) == 1 and len(leaves) == 1:
        return roots[0], leaves[0]
    raise ModelError(f"the URDF is not a single chain (roots: {', '.join(roots) or 'none'}; "
                     f"leaves: {', '.join(leaves) or 'none'}); choose the chain with "
                     "--base-link and --tip-link (base_link=, tip_link=)", source=source)


def load_urdf(path_or_string: str | os.PathLike, base_link: str | None = None,
              tip_link: str | None = None, *, marker_links: Sequence[str] = (),
              name: str | None = None) -> RobotModel:
    """The POE model of the serial chain from ``base_link`` to ``tip_link`` of a URDF.

    Parameters
    ----------
    path_or_string : path-like or str
        A URDF file, or the XML text itself (a string starting with ``<``).
    base_link, tip_link : str, optional
        Ends of the chain.  If omitted the URDF must be a single chain and its
        unique root and leaf are used.
    marker_links : sequence of str
        Links rigidly attached to ``tip_link`` (by fixed joints only) that are
        tracker markers: each becomes a :class:`~poecal.kinematics.model.Marker`
        of the same name at its origin in the tool frame.
    name : str, optional
        Model name (default: the URDF's robot name).

    Returns
    -------
    RobotModel
        Screws in the ``base_link`` frame; home ``M`` = ``tip_link`` at ``q = 0``;
        ``joint_errors`` zero with the links' masses as loads (module docstring), or
        None if no link the chain moves has a mass.

    Raises
    ------
    ModelError
        Unknown links, no path between them (the message lists the links), mimic,
        floating or planar joints on the chain, a marker link that moves relative
        to the tip, malformed numbers (of the chain and of the inertials of the
        links it moves), a negative mass.
    """
    data, source, path = read_urdf_bytes(path_or_string)
    root, _ = parse_urdf(data, source)
    links, by_child = read_tree(root, source)
    base_link, tip_link = _chain_ends(links, by_child, base_link, tip_link, source)
    chain = chain_between(links, by_child, base_link, tip_link, source)
    joints, home = _chain_model(chain, source)
    if not joints:
        raise ModelError(f"no movable joints between {base_link!r} and {tip_link!r}",
                         source=source)
    markers = []
    for mk in marker_links:
        if mk not in links:
            raise ModelError(f"no link named {mk!r}; available links: {', '.join(links)}",
                             source=source, where="marker links")
        via, T = _chain_model(chain_between(links, by_child, base_link, mk, source), source)
        if [j.name for j in via] != [j.name for j in joints]:
            raise ModelError(f"link {mk!r} is not rigidly attached to the tip link "
                             "(its chain has other joints)", source=source, where="marker links")
        markers.append(Marker(mk, (se3.inverse(home) @ T)[:3, 3]))
    origin = UrdfSource(path=path, sha256=hashlib.sha256(data).hexdigest(),
                        base_link=base_link, tip_link=tip_link,
                        marker_links=tuple(marker_links), text=data)
    loads = chain_loads(root, by_child, base_link, chain, source)
    errors = JointErrors.zeros(len(joints), loads=loads, load_source="urdf") if loads else None
    return RobotModel(tuple(joints), home, name=name or root.get("name") or "robot",
                      markers=tuple(markers), urdf=origin, joint_errors=errors)


def _chain_ends(links: list[str], by_child: dict[str, UrdfJoint], base_link: str | None,
                tip_link: str | None, source: str) -> tuple[str, str]:
    if tip_link is not None and base_link is None and tip_link in links:
        # Only the tip given: the chain runs down from the root of its ancestry.
        base_link = tip_link
        while base_link in by_child:
            base_link = by_child[base_link].parent
    elif base_link is not None and tip_link is None and base_link in links:
        below = _descendant_leaves(base_link, links, by_child)
        if len(below) != 1:
            raise ModelError(f"several leaf links below {base_link!r} ({', '.join(below)}); "
                             "choose one with --tip-link (tip_link=)", source=source)
        tip_link = below[0]
    elif base_link is None or tip_link is None:
        base_link, tip_link = _pick_ends(links, by_child, source)
    for lk, what in ((base_link, "base"), (tip_link, "tip")):
        if lk not in links:
            raise ModelError(f"no {what} link named {lk!r}; available links: {', '.join(links)}",
                             source=source)
    return base_link, tip_link


def _chain_model(chain: list[UrdfJoint], source: str) -> tuple[list[Joint], np.ndarray]:
    """The POE joints of a chain of URDF joints and its end frame at ``q = 0``."""
    T = np.eye(4)
    joints: list[Joint] = []
    for j in chain:
        where = f"joint {j.name!r}"
        if j.mimic:
            raise ModelError("mimic joints are not supported in a calibrated chain; choose "
                             "another tip link", source=source, where=where)
        if j.type in _REFUSED:
            raise ModelError(f"{j.type} joints are not supported (only revolute, continuous, "
                             "prismatic and fixed)", source=source, where=where)
        if j.type not in _MOVABLE + ("fixed",):
            raise ModelError(f"unknown joint type {j.type!r}", source=source, where=where)
        T = T @ j.origin
        if j.type == "fixed":
            continue
        n = float(np.linalg.norm(j.axis))
        if n < 1e-12:
            raise ModelError("axis has zero length", source=source, where=where)
        a = T[:3, :3] @ (j.axis / n)
        a = a / np.linalg.norm(a)
        try:
            if j.type == "prismatic":
                joints.append(Joint.prismatic(j.name, a, limits=j.limits, normalize=True))
            else:
                joints.append(Joint.revolute(j.name, a, T[:3, 3], limits=j.limits,
                                             normalize=True))
        except ModelError as e:
            raise ModelError(e.message, source=source, where=where) from None
    return joints, T


# -- export -----------------------------------------------------------------------------
def _fmt(x: Iterable[float]) -> str:
    return " ".join(repr(float(v) + 0.0) for v in x)


def origin_attrs(T: np.ndarray) -> dict[str, str]:
    """The ``xyz`` and ``rpy`` attributes of an ``<origin>`` for the pose ``T`` (4x4):
    exact (``repr``) numbers, no ``-0``, rpy zeros for a rotation equal to the identity
    to rounding."""
    rpy = so3.as_rpy_radians(T[:3, :3]) if not np.allclose(T[:3, :3], np.eye(3), 0, 1e-16) \
        else np.zeros(3)
    return {"xyz": _fmt(T[:3, 3]), "rpy": _fmt(rpy)}


def _origin_el(parent: ET.Element, T: np.ndarray) -> None:
    ET.SubElement(parent, "origin", **origin_attrs(T))


def _fixed(robot: ET.Element, name: str, parent: str, child: str, T: np.ndarray, *,
           new_link: str | None = None) -> None:
    ET.SubElement(robot, "link", name=new_link or child)
    j = ET.SubElement(robot, "joint", name=name, type="fixed")
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    _origin_el(j, T)


def model_to_urdf_string(model: RobotModel, *, base_link: str = "base_link",
                         tool_link: str = "tool0", robot_name: str | None = None) -> str:
    """The model's chain as URDF text (see the module docstring for the frames chosen).

    Loading it back with ``load_urdf(text, base_link, tool_link)`` gives the same
    forward kinematics (to round-off) as the model's geometry: non-zero joint errors
    are dropped with an :class:`~poecal.io.ExportWarning`.
    """
    if any(j.type == "helical" for j in model.joints):
        bad = next(j.name for j in model.joints if j.type == "helical")
        raise ModelError("URDF has no helical joints; cannot export", source=model.name,
                         where=f"joint {bad!r}")
    warn_joint_errors_dropped(model, "a URDF")
    m = model.with_offsets_folded()
    robot = ET.Element("robot", name=robot_name or model.name)
    ET.SubElement(robot, "link", name=base_link)
    if not np.array_equal(m.base, np.eye(4)):
        _fixed(robot, "world_to_base", "world", base_link, m.base, new_link="world")
    parent, T_parent = base_link, np.eye(4)
    for j in m.joints:
        child = f"{j.name}_link"
        T = np.eye(4)
        # On the axis for rotations; prismatic joints keep the parent's origin.
        T[:3, 3] = j.point if j.type != "prismatic" else T_parent[:3, 3]
        ET.SubElement(robot, "link", name=child)
        el = ET.SubElement(robot, "joint", name=j.name,
                           type="continuous" if j.type == "revolute" and j.limits is None
                           else j.type)
        ET.SubElement(el, "parent", link=parent)
        ET.SubElement(el, "child", link=child)
        _origin_el(el, se3.inverse(T_parent) @ T)
        ET.SubElement(el, "axis", xyz=_fmt(j.axis))
        if j.limits is not None:
            ET.SubElement(el, "limit", lower=repr(j.limits[0]), upper=repr(j.limits[1]),
                          effort="0", velocity="0")
        parent, T_parent = child, T
    _fixed(robot, f"{tool_link}_fixed_joint", parent, tool_link, se3.inverse(T_parent) @ m.home)
    for mk in m.markers:
        T = np.eye(4)
        T[:3, 3] = mk.position
        _fixed(robot, f"{mk.name}_fixed_joint", tool_link, mk.name, T)
    if any(j.limits is not None for j in m.joints):
        robot.insert(0, ET.Comment(
            " written by poecal from a model without a URDF source: one link per joint, "
            "frames parallel to the base at zero; effort=\"0\" velocity=\"0\" are "
            "placeholders (URDF requires them; the model does not know them) "))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
