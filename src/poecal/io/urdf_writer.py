"""Writing URDF; a calibrated URDF is a drop-in replacement: the original, the chain's joints moved.

:func:`dump_urdf` writes a model read from a URDF as described below, and any other
model with :func:`poecal.io.urdf.model_to_urdf_string` (one link per joint).

A model read from a URDF (:func:`poecal.io.load_urdf`) remembers that file
(:class:`~poecal.kinematics.model.UrdfSource`).  :func:`calibrated_urdf` writes it back
byte for byte -- links, joint names and types, limits, dynamics, safety
controllers, mimic tags, visuals, collisions, inertials, meshes, transmissions,
gazebo and other extension elements, comments and formatting -- except:

* the ``<origin>`` of the joints of the chain ``base_link -> tip_link`` from the
  first moving joint on (and of the fixed joints to the marker links), so that the
  URDF's forward kinematics equals the calibrated POE model at every link of the
  chain, its markers included;
* a comment before ``<robot>`` saying that the file is calibrated, by what and when.
* a ``<poecal_chain>`` element, the first child of ``<robot>`` (in place of the one a
  URDF poecal wrote before has), naming the chain and its marker links, so commands on
  the file need no chain options (:mod:`poecal.io.urdf_stored_chain`; URDF readers
  ignore it).

The calibrated link frames.  Each moving joint's child link keeps its nominal frame
moved by the smallest rigid motion that carries the nominal joint axis onto the
calibrated one (the rotation between the two directions, then onto the calibrated
line: its point nearest the nominal link origin; a prismatic joint's position is
free, so only its direction turns).  Its local ``<axis>`` is therefore unchanged,
and link ``i`` of the URDF is at ``exp([S_1] q_1) ... exp([S_i] q_i) C_i`` with ``C_i``
that frame -- the calibrated model's link frames.  Joint offsets are folded into
the screws first (:meth:`RobotModel.with_offsets_folded`), so joint readings keep
their meaning and the limits stay valid.  Fixed joints between moving ones keep
their nominal origin; the last fixed joint before the tip carries the calibrated
tool frame ``M``, and the joint into each marker link the calibrated marker
position.  Links off the chain (another branch, a gripper, a sensor, an extra
``base`` frame) stay where they were relative to their parent link.  The model's
measurement-frame ``base`` (a tracker registration) is not part of the robot and
is not written.

The ``<inertial>`` elements stay as they are, so the file read back has the same
link masses (as loads at the calibrated link frames).  A URDF cannot carry the
model's non-geometric joint errors (compliance, transmission harmonics): non-zero
ones are dropped with an :class:`~poecal.io.ExportWarning`, and so are loads that are
not links of the URDF (a payload) and a non-standard gravity.

The written text is checked: read back with :func:`poecal.io.load_urdf`, its FK
must equal the model's geometric FK to 1e-9 (relative to the reach) at random
configurations.

What the writer cannot edit in place is known when the model is read, and
:func:`dropin_problem` says it in one line (``calibrate -o X.urdf`` asks before the
fit; :func:`calibrated_urdf` refuses the same way): a source that is not in an
ASCII-compatible encoding (UTF-16 or UTF-32: the edits are bytes), a chain joint (or
its ``<origin>``) that comes from an XML entity (``&origin;``: there is no text of
its own to edit), and a chain joint with two ``<origin>`` elements (which one is
meant is ambiguous; poecal reads the first).  An entity inside an attribute value
(``xyz="&x;"``) is fine: the value is rewritten.  The header comment takes any robot
name or note: ``--`` runs are broken up, a byte of a file name that is not UTF-8 is
written ``\\xNN`` (:func:`poecal.io.source.printable`), and a character the
document's declared encoding cannot hold as ``\\uXXXX``.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata
import os
import re
import xml.parsers.expat
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poecal.errors import ModelError, OutputError
from poecal.io._warnings import warn_joint_errors_dropped
from poecal.io.atomic import atomic_write_bytes, atomic_write_text
from poecal.io.source import printable
from poecal.io.urdf import load_urdf, model_to_urdf_string, origin_attrs, warn_loads_dropped
from poecal.io.urdf_stored_chain import StoredChain, chain_edit
from poecal.io.urdf_tree import (
    UrdfJoint,
    chain_between,
    parse_urdf,
    read_tree,
    read_urdf_bytes,
    tag_end,
)
from poecal.kinematics.checks import require_model, require_path
from poecal.kinematics.fk import forward_kinematics, marker_positions
from poecal.kinematics.frames import onto_axis
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations
from poecal.lie import se3

__all__ = ["dump_urdf", "calibrated_urdf", "source_urdf", "dropin_problem", "moving_link_frames"]


@dataclass
class _Tag:
    start: int  # byte offset of "<"
    end: int  # byte offset just past ">"


@dataclass(frozen=True)
class _Tags:
    """Where the writer edits: each top-level ``<joint>`` start tag and its ``<origin>``
    children, by joint name; the ``<robot`` start tag; the joints whose start tag or
    ``<origin>`` is not in the text itself (an XML entity's replacement)."""

    joints: dict[str, _Tag]
    origins: dict[str, list[_Tag]]
    robot: int
    from_entity: set[str]


def _literal(data: bytes, at: int, name: str) -> bool:
    """Whether the start tag ``<name`` is written at byte ``at`` (not an entity's text)."""
    tag = b"<" + name.encode()
    return data.startswith(tag, at) and data[at + len(tag):at + len(tag) + 1] in \
        (b" ", b"\t", b"\n", b"\r", b"/", b">")


def _start_tags(data: bytes) -> _Tags:
    """The byte spans the writer edits (:class:`_Tags`)."""
    joints: dict[str, _Tag] = {}
    origins: dict[str, list[_Tag]] = {}
    from_entity: set[str] = set()
    stack: list[str] = []
    state = {"robot": -1, "joint": None}
    p = xml.parsers.expat.ParserCreate()

    def start(name, attrs):
        at = p.CurrentByteIndex
        if not stack and name == "robot":
            state["robot"] = at
        elif len(stack) == 1 and name == "joint":
            state["joint"] = attrs.get("name")
            joints[state["joint"]] = _Tag(at, tag_end(data, at))
            if not _literal(data, at, name):
                from_entity.add(state["joint"])
        elif len(stack) == 2 and stack[1] == "joint" and name == "origin" and state["joint"]:
            origins.setdefault(state["joint"], []).append(_Tag(at, tag_end(data, at)))
            if not _literal(data, at, name):
                from_entity.add(state["joint"])
        stack.append(name)

    def end(name):
        stack.pop()

    p.StartElementHandler = start
    p.EndElementHandler = end
    p.Parse(data, True)
    return _Tags(joints, origins, state["robot"], from_entity)


def _encoding(data: bytes) -> str | None:
    """The document's encoding if the writer can edit its bytes (ASCII-compatible: the
    declared one, else UTF-8), None if it cannot (UTF-16, UTF-32)."""
    head = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if head[:2] in (b"\xff\xfe", b"\xfe\xff") or b"\x00" in head[:4]:
        return None
    m = re.match(rb"\s*<\?xml[^>]*?encoding\s*=\s*[\"']([A-Za-z0-9._-]+)[\"']", head)
    name = m.group(1).decode("ascii") if m else "utf-8"
    try:
        ascii_ok = "<>".encode(name) == b"<>"
    except LookupError:  # expat read it, Python has no codec by that name: write ASCII
        return "ascii"
    return name if ascii_ok else None


def _edit_problem(data: bytes, joints: Iterable[str], urdf: str = "the URDF") -> str | None:
    """Why the writer cannot edit the ``<origin>`` of ``joints`` in the URDF ``data``
    (named ``urdf`` in the message)."""
    if _encoding(data) is None:
        return (f"{urdf} is UTF-16 or UTF-32 encoded, and a drop-in URDF is the source with "
                "its bytes edited; convert it to UTF-8 first (iconv -f UTF-16 -t UTF-8, and "
                "change its encoding declaration), or write a .yaml model")
    tags = _start_tags(data)
    for name in joints:
        if name in tags.from_entity:
            return (f"joint {name!r} of {urdf} (or its <origin>) comes from an XML entity, "
                    "which a drop-in URDF cannot edit in place; write the joint out in the "
                    "file (expand the entity), or write a .yaml model")
        if len(tags.origins.get(name, ())) > 1:
            return (f"joint {name!r} of {urdf} has {len(tags.origins[name])} <origin> "
                    "elements (a URDF joint has one; poecal reads the first); remove the "
                    "others, or write a .yaml model")
    return None


def _set_attrs(tag: bytes, attrs: dict[str, str]) -> bytes:
    for k, v in attrs.items():
        pat = re.compile(rb"(\s" + k.encode() + rb"\s*=\s*)([\"'])(.*?)\2", re.S)
        if pat.search(tag):
            tag = pat.sub(lambda m, v=v: m.group(1) + m.group(2) + v.encode() + m.group(2),
                          tag, count=1)
        else:
            close = tag.rfind(b"/>") if tag.rstrip().endswith(b"/>") else tag.rfind(b">")
            tag = tag[:close].rstrip() + b" " + k.encode() + b'="' + v.encode() + b'"' + \
                tag[close:]
    return tag


def _link_frames(model: RobotModel, chain: list[UrdfJoint], source: str) -> list[np.ndarray]:
    """The calibrated home frame of every chain link (see the module docstring)."""
    m = model.with_offsets_folded()
    moving = [k for k, j in enumerate(chain) if j.type != "fixed"]
    names = [chain[k].name for k in moving]
    if names != list(m.joint_names):
        raise OutputError(f"the model's joints ({', '.join(m.joint_names)}) are not the moving "
                          f"joints of the URDF chain ({', '.join(names)})", source=source)
    N = np.eye(4)
    nominal, frames = [], []
    for k, j in enumerate(chain):
        N = N @ j.origin
        nominal.append(N)
        if k < moving[0]:
            frames.append(N)  # before the first moving joint: unchanged
        elif j.type == "fixed":  # carried rigidly by the previous chain link
            frames.append(frames[-1] @ se3.inverse(nominal[-2]) @ N)
        else:
            jc = m.joints[moving.index(k)]
            frames.append(onto_axis(N, j.axis / np.linalg.norm(j.axis), jc.axis,
                                    None if jc.type == "prismatic" else jc.point))
    return frames


def _source_chain(model: RobotModel, data: bytes
                  ) -> tuple[dict, dict, list[UrdfJoint], str]:
    """Links, joints by child link, the chain ``base_link -> tip_link`` of the URDF
    ``data`` the model came from, and the name to report it by."""
    u = model.urdf
    root, source = parse_urdf(data, u.path or "<urdf string>")
    links, by_child = read_tree(root, source)
    return links, by_child, chain_between(links, by_child, u.base_link, u.tip_link, source), \
        source


def moving_link_frames(model: RobotModel) -> list[np.ndarray]:
    """The calibrated home frame (base frame) of the child link of each of the model's
    joints, as the drop-in URDF places them (module docstring); the model must come
    from a URDF."""
    _, _, chain, source = _source_chain(model, source_urdf(model))
    frames = _link_frames(model, chain, source)
    return [F for j, F in zip(chain, frames) if j.type != "fixed"]


def _edited_joints(model: RobotModel, data: bytes) -> list[str]:
    """The joints whose ``<origin>`` the writer may change: the chain's, and those on the
    way from the tip to each marker link."""
    u = model.urdf
    links, by_child, chain, source = _source_chain(model, data)
    names = [j.name for j in chain]
    for mk in u.marker_links:
        names += [j.name for j in chain_between(links, by_child, u.tip_link, mk, source)]
    return names


def dropin_problem(model: RobotModel, urdf_name: str | None = None) -> str | None:
    """Why ``model`` cannot be written as a drop-in URDF (None if it can, or has no URDF).

    The command line asks this of every ``.urdf`` model output once the model is read
    (:func:`poecal.cli.context.session`), before any work.  The tip link must be
    attached by a fixed joint: a tip that is the child of a moving joint has no joint
    to carry a calibrated tool frame.  And the source must
    be one the writer can edit (module docstring): ASCII-compatible, the edited joints
    and their single ``<origin>`` written in the file, not in an entity.  The message
    names the URDF ``urdf_name`` (default: its absolute path).  A source URDF that is
    missing or has changed since the model was read raises (:func:`source_urdf`).
    """
    u = model.urdf
    if u is None:
        return None
    data = source_urdf(model)  # raises if it is missing or changed since it was read
    last = _source_chain(model, data)[2][-1]
    if last.type != "fixed":
        return (f"the tip link {u.tip_link!r} is the child of the moving joint {last.name!r}, "
                "so a calibrated tool frame has no fixed joint to go into; calibrate with "
                "--tip-link at a link fixed to it (a flange or tool frame), or write a .yaml "
                "model")
    name = urdf_name or u.path
    named = f"the source URDF {name!r}" if name else "the source URDF"
    return _edit_problem(data, _edited_joints(model, data), named)


def calibrated_urdf(model: RobotModel, data: bytes, *, note: str = "") -> bytes:
    """The URDF ``data`` with the chain's joints set to ``model`` (module docstring).

    Raises
    ------
    OutputError
        The model does not fit the URDF's chain, or the tip link is the child of a
        moving joint (there is no fixed joint to carry the calibrated tool frame).
    """
    u = model.urdf
    links, by_child, chain, source = _source_chain(model, data)
    problem = _edit_problem(data, _edited_joints(model, data))
    if problem:
        raise OutputError(problem, source=source)
    warn_joint_errors_dropped(model, "a URDF")
    warn_loads_dropped(model, links)  # the URDF's own links keep their <inertial>
    frames = _link_frames(model, chain, source)
    M = model.with_offsets_folded().home
    new = {j.name: frames[k] for k, j in enumerate(chain)}
    if chain[-1].type != "fixed":
        if np.abs(se3.inverse(frames[-1]) @ M - np.eye(4)).max() > 1e-9:
            raise OutputError(dropin_problem(model), source=source)
    else:
        new[chain[-1].name] = M
    # markers: the fixed joint into each marker link carries the calibrated position
    for mk in u.marker_links:
        sub = chain_between(links, by_child, u.tip_link, mk, source)
        T = M
        N_tip = np.eye(4)
        for j in sub:
            N_tip = N_tip @ j.origin
            T = M @ N_tip  # rigid from the calibrated tool frame
            new[j.name] = T
        C = np.array(T)
        C[:3, 3] = (M @ np.append(model.marker(mk).position, 1.0))[:3]
        new[sub[-1].name] = C
    # each joint's new origin: its parent link's calibrated frame to its child's
    by_name = {j.name: j for j in by_child.values()}
    link_frame = {u.base_link: np.eye(4)}
    edits = {}
    for name, C in new.items():  # in chain order, then each marker's joints in order
        j = by_name[name]
        link_frame[j.child] = C
        O = se3.inverse(link_frame[j.parent]) @ C
        if np.abs(O - j.origin).max() > 1e-12:
            edits[name] = O
    return _edit(data, edits, model, note, source)


def _edit(data: bytes, edits: dict[str, np.ndarray], model: RobotModel, note: str,
          source: str) -> bytes:
    tags = _start_tags(data)
    joints, origins, robot_at = tags.joints, tags.origins, tags.robot
    pieces = []
    for name, O in edits.items():
        attrs = origin_attrs(O)
        if name in origins:
            t = origins[name][0]
            pieces.append((t.start, t.end, _set_attrs(data[t.start:t.end], attrs)))
        else:  # no <origin>: it was the identity; add one after the joint's start tag
            t = joints[name]
            line = data.rfind(b"\n", 0, t.start) + 1
            indent = re.match(rb"[ \t]*", data[line:t.start]).group(0) + b"  "
            tag = f'<origin xyz="{attrs["xyz"]}" rpy="{attrs["rpy"]}"/>'.encode()
            pieces.append((t.end, t.end, b"\n" + indent + tag))
    stamp = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    text = (f"poecal {_version()}, {stamp}: calibrated kinematics of {model.name!r}; "
            f"chain {model.urdf.base_link} -> {model.urdf.tip_link}, origins of "
            f"{len(edits)} joints changed ({', '.join(edits) or 'none'}); everything else "
            f"is the original file{'; ' + note if note else ''}")
    comment = ("<!-- " + _comment_text(text) + " -->\n").encode(_encoding(data) or "utf-8",
                                                                 "backslashreplace")
    pieces.append((robot_at, robot_at, comment))
    pieces.append(chain_edit(data, StoredChain(model.urdf.base_link, model.urdf.tip_link,
                                               tuple(model.urdf.marker_links))))
    out = bytearray()
    at = 0
    for start, end, repl in sorted(pieces, key=lambda x: (x[0], x[1])):
        out += data[at:start] + repl
        at = end
    out += data[at:]
    result = bytes(out)
    _check(result, model, source)
    return result


def _comment_text(text: str) -> str:
    """``text`` as an XML comment can hold it: no ``--`` (``- -``), no lone surrogate."""
    text = printable(text)
    while "--" in text:
        text = text.replace("--", "- -")
    return text


def _version() -> str:
    try:
        return importlib.metadata.version("poecal")
    except importlib.metadata.PackageNotFoundError:
        return "(not installed)"


def _check(data: bytes, model: RobotModel, source: str) -> None:
    u = model.urdf
    model = model.replace(joint_errors=None)  # what a URDF carries
    back = load_urdf(data, u.base_link, u.tip_link, marker_links=u.marker_links)
    q = random_configurations(model, 64, np.random.default_rng(0))
    reach = 1.0 + float(np.abs(model.home[:3, 3]).max())
    err = float(np.abs(forward_kinematics(back, q) - forward_kinematics(model, q)).max())
    if model.markers:
        err = max(err, float(np.abs(marker_positions(back, q) - marker_positions(model, q)).max()))
    if err > 1e-9 * reach:
        raise ModelError(f"internal: the calibrated URDF does not reproduce the model (max "
                         f"error {err:.3g}); please report it", source=source)


def dump_urdf(model: RobotModel, path: str | os.PathLike, *, inputs: Iterable = (),
              note: str = "", **kw) -> Path:
    """Write ``model`` as a URDF to ``path`` atomically.

    A model read from a URDF (``model.urdf`` set) is written as that URDF with only its
    chain's joint origins changed (:func:`calibrated_urdf`; ``note``
    goes into its header comment); the source file must still be the one read (its
    SHA-256) and is an input: writing over it is refused.  Any other model is written by
    :func:`model_to_urdf_string` (``**kw``).
    """
    require_path(path)
    require_model(model)
    if model.urdf is None:
        return atomic_write_text(path, model_to_urdf_string(model, **kw), inputs=inputs)
    return atomic_write_bytes(path, calibrated_urdf(model, source_urdf(model), note=note),
                              inputs=[*inputs, model.urdf.path])


def source_urdf(model: RobotModel) -> bytes:
    """The bytes of the URDF ``model`` was read from, checked against its SHA-256."""
    u = model.urdf
    if u.text is not None:
        return u.text
    data, source, _ = read_urdf_bytes(u.path)
    if hashlib.sha256(data).hexdigest() != u.sha256:
        raise OutputError(f"the model came from this URDF, which has changed since (SHA-256 "
                          f"{u.sha256[:12]}... when read); restore it, or convert the model "
                          "without its URDF source", source=source)
    return data
