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

import difflib
import os
import weakref
import xml.etree.ElementTree as ET
import xml.parsers.expat
from pathlib import Path

import numpy as np

from poecal.errors import ModelError
from poecal.io._schema import MAX_MODEL_NUMBER
from poecal.io.source import Source, read_bytes
from poecal.kinematics.joint_errors import Load
from poecal.kinematics.values import MAX_COORDINATE
from poecal.lie import so3

__all__ = ["UrdfJoint", "tag_end", "read_urdf_bytes", "parse_urdf", "read_tree", "chain_between",
           "chain_loads", "line_of", "xacro_hint", "mesh_files", "read_floats", "read_origin"]


class UrdfJoint:
    """One ``<joint>`` of a URDF: name, type, parent and child links, origin (4x4),
    axis (as written), limits, velocity (``<limit velocity>``, None if 0 or missing), mimic
    flag, and ``where`` (``"line N: joint 'NAME'"``, for
    messages)."""

    __slots__ = ("name", "type", "parent", "child", "origin", "axis", "limits", "velocity",
                 "mimic", "where")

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
    data = read_bytes(path_or_string, ModelError, what="a URDF file")  # a Source: not reopened
    if Path(source).suffix.lower() == ".xacro":
        return _expand_xacro(source, data), source, None
    if isinstance(path_or_string, Source):  # a pipe or stdin has no path to record
        return data, source, path_or_string.resolved if path_or_string.regular else None
    return data, source, os.fspath(Path(source).resolve())


def _expand_xacro(source: str, data: bytes) -> bytes:
    """The URDF a ``.xacro`` file expands to, when the ``xacro`` package is installed (the
    model then keeps the expanded text, not the file); without it a ModelError says how."""
    try:
        import xacro
    except ImportError:
        raise ModelError(f"a xacro file, not a URDF: {xacro_hint(source)}", source=source) from None
    try:
        return xacro.process_file(source).toxml().encode("utf-8")
    except Exception as e:  # xacro's own errors (a missing include, a bad macro, ...)
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise ModelError(f"xacro could not expand it: {first}", source=source) from None


def mesh_files(data: bytes, folder: str | os.PathLike | None) -> list[str]:
    """The mesh files the URDF ``data`` names by a plain path or a ``file://`` URL
    (relative ones in ``folder``, skipped without it); ``package://`` and other URLs need
    a resolver poecal does not have.  A URDF that does not parse names none."""
    from urllib.parse import unquote

    try:
        root = ET.fromstring(data)
    except ET.ParseError:
        return []
    out: list[str] = []
    for el in root.iter("mesh"):
        name = el.get("filename") or ""
        if name.startswith("file://"):
            name = unquote(name[len("file://"):])
        elif not name or "://" in name:
            continue
        if not os.path.isabs(name):
            if folder is None:
                continue
            name = os.path.join(folder, name)
        if name not in out:
            out.append(name)
    return out


def parse_urdf(data: bytes, source: str) -> tuple[ET.Element, str]:
    """The ``<robot>`` element of URDF bytes; every failure a one-line ModelError.

    A xacro file (``<xacro:...>`` elements) is refused with how to expand it.  The line
    of each ``<link>`` and ``<joint>`` is kept for messages (:func:`line_of`).
    """
    try:
        root = ET.fromstring(data)
    except ET.ParseError as e:
        line = e.position[0] if getattr(e, "position", None) else None
        if b"xacro" in data:
            raise ModelError(f"invalid XML: {e}; {xacro_hint(source)}", source=source,
                             where=f"line {line}" if line else None) from None
        raise ModelError(f"invalid XML: {e}", source=source,
                         where=f"line {line}" if line else None) from None
    if root.tag != "robot":
        raise ModelError(f"not a URDF: the root element is <{root.tag}>, expected <robot>",
                         source=source)
    if any(isinstance(el.tag, str) and "xacro" in el.tag for el in root.iter()):
        raise ModelError(f"this is a xacro file, not a URDF: {xacro_hint(source)}", source=source)
    for el, line in zip(list(root), _top_level_lines(data)):
        _LINES[el] = line
    return root, source


def xacro_hint(source: str) -> str:
    """How to expand the xacro file ``source``, in the shell words for that file."""
    import shlex

    name = os.path.basename(source)
    if not name or name.startswith("<"):
        name = "robot.urdf.xacro"
    stem = name[:-len(".xacro")] if name.endswith(".xacro") else f"{Path(name).stem}.expanded"
    target = stem if stem.endswith(".urdf") else f"{stem}.urdf"
    return (f"expand it first: pip install xacro, then xacro {shlex.quote(name)} > "
            f"{shlex.quote(target)} (poecal expands .xacro files itself when the xacro "
            "package is installed)")
_LINES: weakref.WeakKeyDictionary[ET.Element, int] = weakref.WeakKeyDictionary()


def _top_level_lines(data: bytes) -> list[int]:
    """The line of each child element of the root, in order (``ET`` keeps no lines)."""
    lines: list[int] = []
    depth = [0]
    p = xml.parsers.expat.ParserCreate()

    def start(name, attrs):
        if depth[0] == 1:
            lines.append(p.CurrentLineNumber)
        depth[0] += 1

    def end(name):
        depth[0] -= 1

    p.StartElementHandler, p.EndElementHandler = start, end
    try:
        p.Parse(data, True)
    except xml.parsers.expat.ExpatError:  # ET read it; nothing to add then
        return []
    return lines


def tag_end(data: bytes, start: int) -> int:
    """The offset just past the ``>`` that closes the tag starting at byte ``start`` of
    ``data`` (a ``>`` inside a quoted attribute value does not close it); ``len(data)``
    if none does."""
    quote = None
    for i in range(start, len(data)):
        c = data[i:i + 1]
        if quote:
            if c == quote:
                quote = None
        elif c in (b'"', b"'"):
            quote = c
        elif c == b">":
            return i + 1
    return len(data)


def line_of(el: ET.Element, what: str) -> str:
    """``"line N: WHAT"`` for an element :func:`parse_urdf` read (``WHAT`` without a line)."""
    line = _LINES.get(el)
    return f"line {line}: {what}" if line else what


def _floats(text: str | None, n: int, default: list[float], source: str, where: str, *,
            limit: float = MAX_MODEL_NUMBER) -> np.ndarray:
    if text is None:
        return np.array(default, float)
    try:
        vals = [float(x) for x in text.split()]
    except ValueError:
        raise ModelError(f"expected {n} numbers, got {_short(text)}", source=source,
                         where=where) from None
    if len(vals) != n or not np.all(np.isfinite(vals)):
        raise ModelError(f"expected {n} finite numbers, got {_short(text)}", source=source,
                         where=where)
    if max(abs(v) for v in vals) > limit:
        raise ModelError(f"{_short(text)} is too large to be a physical value (a URDF number "
                         f"may be up to {limit:g} in magnitude)", source=source,
                         where=where)
    return np.array(vals)


def _short(text: str) -> str:
    return repr(text if len(text) <= 80 else text[:60] + "...")


def _origin(el: ET.Element | None, source: str, where: str) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    xyz = _floats(el.get("xyz"), 3, [0, 0, 0], source, f"{where} origin xyz")
    rpy = _floats(el.get("rpy"), 3, [0, 0, 0], source, f"{where} origin rpy")
    T[:3, :3] = so3.from_rpy_radians(rpy)
    T[:3, 3] = xyz
    return T


#: The checked reading of a number attribute and of an ``<origin>`` (for
#: :mod:`poecal.io.urdf_collision`).
read_floats = _floats
read_origin = _origin


def read_tree(root: ET.Element, source: str) -> tuple[list[str], dict[str, UrdfJoint]]:
    """The link names (file order) and each link's parent joint, by child link name.

    Raises a ModelError naming the line and the link or joint for: a link or joint
    without a name, a name used twice, a joint without a known ``type`` or without
    ``<parent link>``/``<child link>`` naming links of the file, a link with two parent
    joints, joints that form a loop.
    """
    links: list[str] = []
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise ModelError("a <link> needs a name=\"...\" attribute", source=source,
                             where=line_of(el, "link"))
        if name in links:
            raise ModelError(f"duplicate link name {name!r}", source=source,
                             where=line_of(el, f"link {name!r}"))
        links.append(name)
    known = set(links)
    by_child: dict[str, UrdfJoint] = {}
    by_name: dict[str, UrdfJoint] = {}
    for el in root.findall("joint"):
        j = _joint(el, known, links, source)
        if j.name in by_name:
            raise ModelError(f"duplicate joint name {j.name!r} (also {by_name[j.name].where})",
                             source=source, where=j.where)
        if j.child in by_child:
            raise ModelError(f"link {j.child!r} has two parent joints ({by_child[j.child].name!r}"
                             f" and {j.name!r}); a URDF is a tree", source=source, where=j.where)
        by_name[j.name] = by_child[j.child] = j
    _refuse_loops(by_child, source)
    return links, by_child


_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


def _joint(el: ET.Element, known: set[str], links: list[str], source: str) -> UrdfJoint:
    name = el.get("name")
    if not name:
        raise ModelError("a <joint> needs a name=\"...\" attribute", source=source,
                         where=line_of(el, "joint"))
    where = line_of(el, f"joint {name!r}")
    jtype = el.get("type")
    if jtype not in _TYPES:
        what = "needs a type=\"...\" attribute" if not jtype else f"unknown type {jtype!r}"
        raise ModelError(f"{what}; expected one of {', '.join(_TYPES)}", source=source,
                         where=where)
    ends = {}
    for tag in ("parent", "child"):
        e = el.find(tag)
        link = None if e is None else e.get("link")
        if not link:
            raise ModelError(f"joint needs <parent link=...> and <child link=...>; <{tag}> is "
                             "missing or has no link", source=source, where=where)
        if link not in known:
            close = difflib.get_close_matches(link, links, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ModelError(f"the {tag} link {link!r} is not a <link> of the file{hint}",
                             source=source, where=where)
        ends[tag] = link
    if ends["parent"] == ends["child"]:
        raise ModelError(f"the joint's parent and child are the same link {ends['parent']!r}",
                         source=source, where=where)
    lim = el.find("limit")
    limits = None
    if jtype in ("revolute", "prismatic") and lim is not None \
            and lim.get("lower") is not None and lim.get("upper") is not None:
        lo = _floats(lim.get("lower"), 1, [0], source, f"{where} limit lower", limit=np.inf)[0]
        hi = _floats(lim.get("upper"), 1, [0], source, f"{where} limit upper", limit=np.inf)[0]
        # beyond MAX_COORDINATE (URDFs write +-1e16 for "unlimited"): no limits
        big = max(abs(lo), abs(hi)) > MAX_COORDINATE
        limits = (float(lo), float(hi)) if lo <= hi and not big else None
    velocity = None
    if jtype in ("revolute", "continuous", "prismatic") and lim is not None \
            and lim.get("velocity") is not None:
        v = _floats(lim.get("velocity"), 1, [0], source, f"{where} limit velocity")[0]
        if v < 0:
            raise ModelError(f"<limit velocity> must be 0 (unknown) or positive, got {v:g}",
                             source=source, where=where)
        velocity = float(v) if v > 0 else None
    axis_el = el.find("axis")
    return UrdfJoint(name=name, type=jtype, parent=ends["parent"], child=ends["child"],
                     origin=_origin(el.find("origin"), source, where),
                     axis=_floats(None if axis_el is None else axis_el.get("xyz"), 3,
                                  [1, 0, 0], source, f"{where} axis"),
                     limits=limits, velocity=velocity, mimic=el.find("mimic") is not None,
                     where=where)


def _refuse_loops(by_child: dict[str, UrdfJoint], source: str) -> None:
    """Every link's chain of parents must end at a root (a link without a parent joint)."""
    done: set[str] = set()
    for start in by_child:
        path: list[str] = []
        link = start
        while link in by_child and link not in done:
            if link in path:
                loop = path[path.index(link):]
                names = [by_child[lk].name for lk in loop]
                raise ModelError(f"the joints {' -> '.join(repr(n) for n in names)} form a loop "
                                 f"({' -> '.join(loop + [link])}); a URDF is a tree",
                                 source=source, where=by_child[loop[0]].where)
            path.append(link)
            link = by_child[link].parent
        done.update(path)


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
