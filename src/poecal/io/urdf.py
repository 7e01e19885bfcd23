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
lower/upper come from the URDF (continuous joints have no limits, and neither have
joints whose limits exceed 1e6, the ``+-1e16`` some URDFs write for none), and so does
``<limit velocity>``, the joint's ``max_speed`` (rad/s, m/s; 0 or missing: unknown,
negative: an error).  Mimic,
floating and planar joints on the chain are refused.  Links fixed to the tip link
can be named as tracker markers (``marker_links``): each becomes a marker at its
origin in the tool frame.  The links' ``<inertial>`` masses and centres of mass
become the model's gravity loads (:func:`poecal.io.urdf_tree.chain_loads`: every
link the chain moves, the hand after the tip and gripper fingers at their zero
position included), in ``JointErrors.zeros(n, loads=..., load_source="urdf")``
with the default gravity ``(0, 0, -9.80665)`` m/s^2 in the ``base_link`` frame;
without any mass the model has no joint errors.  Inertia tensors, meshes and
everything else are ignored.

The chain's ends: ``base_link`` and ``tip_link`` if given; with no chain given (no
base link, tip link or marker links), the one a URDF written by poecal stores
(:mod:`poecal.io.urdf_stored_chain`: ends and marker links); the tip alone gives the
chain from the root of the tree above it; the marker links alone give the tip (the
deepest link above all of them); the base alone needs one leaf below it; neither
needs a single chain.  Otherwise the error says which options to give, in the
command line's words (``--tip-link NAME``).  The tree is checked first
(:func:`poecal.io.urdf_tree.read_tree`: names, types, links, loops, each message
with the line); joint names a measurement file would misread are refused
(:mod:`poecal.io.names`).  A ``.xacro`` file is expanded when the ``xacro`` package
is installed, else refused saying how to expand it.

Export
------
:func:`model_to_urdf_string` writes the chain with joint offsets folded in
(:meth:`RobotModel.with_offsets_folded`), one link per joint, all link frames
parallel to the base frame at ``q = 0`` and placed on their joint axis, so each
joint's ``<axis>`` is its screw direction in base coordinates.  A fixed joint
puts the tool link at ``M``; markers become fixed child links ``<marker name>``
of the tool link; a non-identity measurement-frame ``base`` becomes a ``world``
link above the base link.  A ``<poecal_chain>`` element names the chain (from ``world``
if written, else the base link, to the tool link; the marker links), so the file reads
back without chain options as the model, its measurement-frame base included.  Helical
joints have no URDF counterpart and are refused.  Revolute joints without limits
are written as ``continuous``.  The links written carry no ``<inertial>``: a
model's loads and gravity are not written (an
:class:`~poecal.io.ExportWarning` names them, except the masses of the links of a URDF
the model was read from), and a URDF cannot
hold non-geometric joint errors: a model with non-zero compliance or transmission
harmonics is written without them, with a :class:`~poecal.io.ExportWarning`.  A model
keeps no effort limits, but URDF requires ``effort`` and ``velocity`` in every
``<limit>`` (urdfdom, and so ROS and pinocchio, refuse a limit without them): effort is
written as ``0``, and velocity as the joint's ``max_speed`` or ``0`` when unknown, and a
comment in the file says so; a continuous joint with a ``max_speed`` gets a ``<limit>``
with only ``effort`` and ``velocity``.  A model
read from a URDF is written by :mod:`poecal.io.urdf_writer` instead, as that URDF.
"""

from __future__ import annotations

import hashlib
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence

import numpy as np

from poecal.errors import ModelError
from poecal.io._schema import marker_name_problem
from poecal.io._warnings import ExportWarning, warn_joint_errors_dropped
from poecal.io.names import joint_name_problem
from poecal.io.urdf_chain import chain_ends, marker_link_names, unknown_link
from poecal.io.urdf_stored_chain import StoredChain, add_chain_element, stored_chain
from poecal.io.urdf_tree import (
    UrdfJoint,
    chain_between,
    chain_loads,
    parse_urdf,
    read_tree,
    read_urdf_bytes,
)
from poecal.kinematics.joint_errors import STANDARD_GRAVITY, JointErrors
from poecal.kinematics.model import Joint, Marker, RobotModel, UrdfSource
from poecal.lie import se3, so3

__all__ = ["load_urdf", "model_to_urdf_string", "urdf_links", "read_urdf_bytes", "parse_urdf",
           "UrdfJoint", "origin_attrs", "read_tree", "chain_between", "marker_link_names",
           "warn_loads_dropped"]

_MOVABLE = ("revolute", "continuous", "prismatic")
_REFUSED = ("floating", "planar")


def _parse(path_or_string: str | os.PathLike | bytes) -> tuple[ET.Element, str]:
    data, source, _ = read_urdf_bytes(path_or_string)
    return parse_urdf(data, source)


def urdf_links(path_or_string: str | os.PathLike) -> list[str]:
    """Names of the links in a URDF, in file order."""
    root, source = _parse(path_or_string)
    return read_tree(root, source)[0]


def load_urdf(path_or_string: str | os.PathLike, base_link: str | None = None,
              tip_link: str | None = None, *, marker_links: Sequence[str] | str = (),
              name: str | None = None) -> RobotModel:
    """The POE model of the serial chain from ``base_link`` to ``tip_link`` of a URDF.

    Parameters
    ----------
    path_or_string : path-like or str
        A URDF file, or the XML text itself (a string starting with ``<``).
    base_link, tip_link : str, optional
        Ends of the chain.  Without ``base_link`` it is the root of the tree above the
        tip; without ``tip_link`` it is the one leaf below ``base_link``, or the link
        the marker links hang from; with neither (and no ``marker_links``) the chain
        a URDF written by poecal stores (its ``<poecal_chain>`` element, base, tip and
        marker links), else the URDF must be a single chain.
    marker_links : sequence of str, or str
        Links rigidly attached to ``tip_link`` (by fixed joints only) that are
        tracker markers: each becomes a :class:`~poecal.kinematics.model.Marker`
        of the same name at its origin in the tool frame.  One string is read as
        ``--marker-links`` reads it: comma-separated names (``"smr1,smr2,smr3"``).
        Without ``tip_link`` the tip is the deepest link above all marker links.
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
    TypeError
        ``base_link``, ``tip_link``, ``name`` or ``marker_links`` of a wrong type.
    ModelError
        Unknown links (the message lists the close names), a marker link given twice,
        no path between the links (the message lists the links), mimic,
        floating or planar joints on the chain, a marker link that moves relative
        to the tip, malformed numbers (of the chain and of the inertials of the
        links it moves), a negative mass, joint names a measurement file would
        misread (:mod:`poecal.io.names`), and every malformed tree
        (:func:`poecal.io.urdf_tree.read_tree`: loops, a link with two parents, ...).
    """
    for what, v in (("base_link", base_link), ("tip_link", tip_link), ("name", name)):
        if v is not None and not isinstance(v, str):
            raise TypeError(f"{what} must be a link name (str) or None, got "
                            f"{type(v).__name__}")
    data, source, path = read_urdf_bytes(path_or_string)
    try:
        markers_given = marker_link_names(marker_links)
    except ModelError as e:
        raise ModelError(e.message, source=source, where=e.where) from None
    root, _ = parse_urdf(data, source)
    links, by_child = read_tree(root, source)
    if base_link is None and tip_link is None and not markers_given:
        stored = stored_chain(root, source)  # a URDF poecal wrote remembers its chain
        if stored is not None:
            stored.check(links, root, source)
            base_link, tip_link, markers_given = stored.base_link, stored.tip_link, \
                stored.marker_links
    base_link, tip_link = chain_ends(links, by_child, base_link, tip_link, markers_given,
                                      source)
    chain = chain_between(links, by_child, base_link, tip_link, source)
    joints, home = _chain_model(chain, source)
    if not joints:
        raise ModelError(f"no movable joints between {base_link!r} and {tip_link!r}",
                         source=source)
    markers = []
    for mk in markers_given:
        if mk not in links:
            raise ModelError(unknown_link(mk, links, "link"), source=source,
                             where="marker links")
        problem = marker_name_problem(mk)
        if problem:
            raise ModelError(problem, source=source, where="marker links")
        via, T = _chain_model(chain_between(links, by_child, base_link, mk, source), source)
        if [j.name for j in via] != [j.name for j in joints]:
            raise ModelError(f"link {mk!r} is not rigidly attached to the tip link {tip_link!r} "
                             "(its chain has other joints)", source=source, where="marker links")
        markers.append(Marker(mk, (se3.inverse(home) @ T)[:3, 3]))
    origin = UrdfSource(path=path, sha256=hashlib.sha256(data).hexdigest(),
                        base_link=base_link, tip_link=tip_link,
                        marker_links=markers_given, text=data)
    loads = chain_loads(root, by_child, base_link, chain, source)
    errors = JointErrors.zeros(len(joints), loads=loads, load_source="urdf") if loads else None
    return RobotModel(tuple(joints), home, name=name or root.get("name") or "robot",
                      markers=tuple(markers), urdf=origin, joint_errors=errors)


def _chain_model(chain: list[UrdfJoint], source: str) -> tuple[list[Joint], np.ndarray]:
    """The POE joints of a chain of URDF joints and its end frame at ``q = 0``."""
    T = np.eye(4)
    joints: list[Joint] = []
    for j in chain:
        where = j.where
        if j.mimic:
            raise ModelError("mimic joints are not supported in a calibrated chain; choose "
                             "another tip link", source=source, where=where)
        if j.type in _REFUSED:
            raise ModelError(f"{j.type} joints are not supported (only revolute, continuous, "
                             "prismatic and fixed)", source=source, where=where)
        T = T @ j.origin
        if j.type == "fixed":
            continue
        problem = joint_name_problem(j.name, len(joints))
        if problem:
            raise ModelError(problem, source=source, where=where)
        n = float(np.linalg.norm(j.axis))
        if n < 1e-12:
            raise ModelError("axis has zero length", source=source, where=where)
        a = T[:3, :3] @ (j.axis / n)
        a = a / np.linalg.norm(a)
        try:
            if j.type == "prismatic":
                joints.append(Joint.prismatic(j.name, a, limits=j.limits, normalize=True,
                                              max_speed=j.velocity))
            else:
                joints.append(Joint.revolute(j.name, a, T[:3, 3], limits=j.limits,
                                             normalize=True, max_speed=j.velocity))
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


def warn_loads_dropped(model: RobotModel, kept: Iterable[str] = (), *,
                       target: str | None = None, stacklevel: int = 3) -> None:
    """Warn (:class:`~poecal.io.ExportWarning`) that a URDF loses the model's gravity loads
    other than the links named in ``kept`` (those whose ``<inertial>`` the URDF keeps),
    and a gravity other than the standard one; nothing if nothing is lost."""
    je = model.joint_errors
    if je is None:
        return
    kept = set(kept)
    lost = [ld.name for ld in je.loads if ld.name not in kept]
    g = np.asarray(je.gravity, float)
    what = []
    if lost:
        what.append(f"the loads {', '.join(repr(n) for n in lost)} "
                    f"({sum(ld.mass_kg for ld in je.loads if ld.name in lost):.6g} kg)")
    if not np.array_equal(g, [0.0, 0.0, -STANDARD_GRAVITY]):
        what.append(f"the gravity {_fmt(g)} m/s^2")
    if what:
        warnings.warn(ExportWarning(
            f"{target or model.name}: a URDF carries masses only as its links' <inertial>; "
            f"{' and '.join(what)} of the model are not written (a poecal .yaml keeps "
            "them)"), stacklevel=stacklevel)


def _source_links(model: RobotModel) -> list[str]:
    """The links of the URDF a model came from (their masses are the URDF's, not the
    user's: dropping them loses nothing the user gave); none without one."""
    u = model.urdf
    if u is None:
        return []
    try:
        data = u.text if u.text is not None else read_urdf_bytes(u.path)[0]
        return read_tree(parse_urdf(data, "<urdf>")[0], "<urdf>")[0]
    except ModelError:  # the source is gone or broken: its loads are what we know of it
        return [ld.name for ld in model.joint_errors.loads] if model.joint_errors else []


def model_to_urdf_string(model: RobotModel, *, base_link: str = "base_link",
                         tool_link: str = "tool0", robot_name: str | None = None) -> str:
    """The model's chain as URDF text (see the module docstring for the frames chosen).

    Loading it back with ``load_urdf(text, base_link, tool_link)`` gives the same
    forward kinematics (to round-off) in the robot base frame as the model's geometry,
    and with no chain options (the stored chain: from ``world``, if the model's base is
    not the identity) in the measurement frame: non-zero joint errors,
    the model's loads (payloads; not the masses of the links of the URDF the model came
    from) and a non-standard gravity are dropped, each with an
    :class:`~poecal.io.ExportWarning` naming them.
    """
    if any(j.type == "helical" for j in model.joints):
        bad = next(j.name for j in model.joints if j.type == "helical")
        raise ModelError("URDF has no helical joints; cannot export", source=model.name,
                         where=f"joint {bad!r}")
    warn_joint_errors_dropped(model, "a URDF")
    warn_loads_dropped(model, _source_links(model))  # this writer writes no <inertial>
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
        speed = "0" if j.max_speed is None else repr(j.max_speed)
        if j.limits is not None:
            ET.SubElement(el, "limit", lower=repr(j.limits[0]), upper=repr(j.limits[1]),
                          effort="0", velocity=speed)
        elif j.max_speed is not None and j.type == "revolute":  # continuous
            ET.SubElement(el, "limit", effort="0", velocity=speed)
        parent, T_parent = child, T
    _fixed(robot, f"{tool_link}_fixed_joint", parent, tool_link, se3.inverse(T_parent) @ m.home)
    for mk in m.markers:
        T = np.eye(4)
        T[:3, 3] = mk.position
        _fixed(robot, f"{mk.name}_fixed_joint", tool_link, mk.name, T)
    # the stored chain starts at the world link when there is one, so that the file read
    # back without chain options has the model's measurement-frame base too
    add_chain_element(robot, StoredChain("world" if robot.find("link[@name='world']")
                                         is not None else base_link, tool_link,
                                         tuple(mk.name for mk in m.markers)))
    if any(j.limits is not None for j in m.joints):
        robot.insert(0, ET.Comment(
            " written by poecal from a model without a URDF source: one link per joint, "
            "frames parallel to the base at zero; effort=\"0\" velocity=\"0\" are "
            "placeholders (URDF requires them; the model does not know them) "
            if all(j.max_speed is None for j in m.joints) else
            " written by poecal from a model without a URDF source: one link per joint, "
            "frames parallel to the base at zero; effort=\"0\" is a placeholder and so is "
            "velocity=\"0\" (URDF requires them; the model does not know them) "))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
