"""Reading the topics of a ROS bag that :func:`poecal.io.rosbag.join_bag` joins.

What is read, and the errors, are specified in :mod:`poecal.io.rosbag`; this module
opens the bag with ``rosbags`` (imported here, on first use: the ``ros`` extra) and
turns its messages into arrays: header stamps in integer nanoseconds, joint readings
in the model's joint order, points and poses in SI.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poecal.errors import DataError, PoecalError
from poecal.io.csv_values import QUAT_TOL
from poecal.kinematics.model import RobotModel
from poecal.lie import so3

__all__ = ["JointStates", "Readings", "read_bag", "bag_files", "stamp_text", "ACCEPTED",
           "NEEDS_ROSBAGS"]

NEEDS_ROSBAGS = "reading ROS bags needs rosbags: pip install 'poecal[ros]'"

#: The message types each role takes (rosbags' names; ROS 1 types read as the same).
ACCEPTED = {"joints": ("sensor_msgs/msg/JointState",),
            "point": ("geometry_msgs/msg/PointStamped",),
            "pose": ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TransformStamped")}

_MAGIC = {".bag": (b"#ROSBAG V2.0\n", "a ROS 1 bag (#ROSBAG V2.0)"),
          ".mcap": (b"\x89MCAP0\r\n", "an MCAP file"),
          ".db3": (b"SQLite format 3\x00", "an SQLite3 database")}
_KINDS = ("a ROS 2 bag folder (with metadata.yaml), its .mcap or .db3 storage file, or a "
          "ROS 1 .bag file")
_SHOWN = 12


@dataclass(frozen=True, eq=False)
class JointStates:
    """The JointState messages of one topic, in the bag's order.

    ``stamps`` (k,) int64 header stamps, ns; ``q`` (k, n) the model's joints, rad or m;
    ``ignored`` the joints named that the model lacks; ``skipped`` messages naming none
    of the model's joints (another group's, a gripper's, on the same topic).
    """

    topic: str
    stamps: np.ndarray
    q: np.ndarray
    ignored: tuple[str, ...]
    skipped: int


@dataclass(frozen=True, eq=False)
class Readings:
    """The measurements of one topic: ``stamps`` (k,) int64 header stamps, ns;
    ``values`` (k, 3) points or (k, 4, 4) poses, m; the header ``frames`` and, for
    TransformStamped, the ``child_frames`` (each distinct value once, in order)."""

    topic: str
    msgtype: str
    stamps: np.ndarray
    values: np.ndarray
    frames: tuple[str, ...]
    child_frames: tuple[str, ...] = ()


def stamp_text(ns: int) -> str:
    """A header stamp in ns as seconds, exact (``1714550403.25``)."""
    sec, frac = divmod(int(ns), 10**9)
    return f"{sec}.{frac:09d}".rstrip("0").rstrip(".")


def bag_files(path: str | os.PathLike) -> tuple[str, ...]:
    """The files a bag is made of: ``path`` itself, or for a folder the regular files
    directly in it (metadata.yaml and its storage files); none for a missing path."""
    p = Path(path)
    try:
        if p.is_dir():
            return tuple(os.fspath(x) for x in sorted(p.iterdir()) if x.is_file())
    except OSError:  # an unreadable folder: the reader says so
        return ()
    return (os.fspath(p),) if p.exists() else ()


def _bag_path(path: str | os.PathLike) -> Path:
    """``path`` checked to be a bag that rosbags' AnyReader opens by its name."""
    p, name = Path(path), os.fspath(path)
    if not p.exists():
        raise DataError("file not found (expected a ROS bag: " + _KINDS + ")", source=name)
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return p
        try:
            entries = sorted(x.name for x in p.iterdir())
        except OSError as e:
            raise DataError(f"cannot read the folder: {e.strerror or e}", source=name) from None
        if not entries:
            raise DataError(f"empty folder, not a ROS bag (expected {_KINDS})", source=name)
        storage = [x for x in entries if x.endswith((".mcap", ".db3"))]
        hint = f"; to read its storage file alone, give {p / storage[0]}" if len(storage) == 1 \
            else ""
        raise DataError(f"a folder without metadata.yaml, not a ROS 2 bag (expected {_KINDS})"
                        f"{hint}", source=name)
    if not p.is_file():
        raise DataError(f"not a regular file or folder (a pipe or device?); a ROS bag is "
                        f"{_KINDS}", source=name)
    try:
        with open(p, "rb") as f:
            head = f.read(16)
    except OSError as e:
        raise DataError(f"cannot read the file: {e.strerror or e}", source=name) from None
    found = next((s for s, (magic, _) in _MAGIC.items() if head.startswith(magic)), None)
    if p.suffix in _MAGIC and found == p.suffix:
        return p
    if found is not None:
        raise DataError(f"{_MAGIC[found][1]} named {p.suffix or 'without a suffix'}: the bag "
                        f"reader goes by the name; rename it to end in {found}", source=name)
    if head.startswith(b"#ROSBAG V"):
        raise DataError(f"a ROS 1 bag of format {head[9:12].decode('ascii', 'replace')}; only "
                        "format 2.0 is read (rosbag reindex / rosbag fix convert older "
                        "bags)", source=name)
    what = f"not {_MAGIC[p.suffix][1]}" if p.suffix in _MAGIC else "not a ROS bag"
    raise DataError(f"{what} (expected {_KINDS})", source=name)


@contextmanager
def _open(path: str | os.PathLike) -> Iterator[object]:
    """The open AnyReader of the bag at ``path``; rosbags' failures (a corrupt file, an
    unsupported storage) as one-line DataErrors naming it."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise DataError(NEEDS_ROSBAGS, source=os.fspath(path)) from None
    p = _bag_path(path)
    # Bags without message definitions (sqlite3 bags before ROS 2 Iron) are read with
    # Humble's: the four message types read here are the same in every ROS 2 release.
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as e:  # rosbags and its storage libraries raise many kinds
        raise DataError(f"cannot read the ROS bag: {e}", source=os.fspath(path)) from None
    try:
        yield reader
    finally:
        reader.close()


def _topic_list(topics: Mapping[str, object]) -> str:
    items = [f"{t} ({getattr(info, 'msgtype', None) or 'several types'})"
             for t, info in sorted(topics.items())]
    more = f" and {len(items) - _SHOWN} more" if len(items) > _SHOWN else ""
    return ", ".join(items[:_SHOWN]) + more if items else "no topics"


def _connections(reader, path: str, topic: str, role: str, what: str) -> tuple[list, str]:
    """The connections of ``topic`` and its type, checked against what ``role`` takes."""
    topics = reader.topics
    if topic not in topics:
        raise DataError(f"{what} topic {topic!r} is not in the bag; it has "
                        f"{_topic_list(topics)}", source=path)
    info = topics[topic]
    types = sorted({c.msgtype for c in info.connections})
    if len(types) != 1 or types[0] not in ACCEPTED[role]:
        raise DataError(f"{what} topic {topic!r} holds {' and '.join(types)}, not "
                        f"{' or '.join(ACCEPTED[role])}", source=path)
    if not sum(c.msgcount for c in info.connections):
        raise DataError(f"{what} topic {topic!r} has no messages", source=path)
    return list(info.connections), types[0]


def _stamp(msg, path: str, topic: str, k: int, received: int) -> int:
    st = msg.header.stamp
    ns = int(getattr(st, "sec", getattr(st, "secs", 0))) * 10**9 + \
        int(getattr(st, "nanosec", getattr(st, "nsecs", 0)))
    if ns == 0:
        raise DataError(f"topic {topic!r}: message {k} (received at {stamp_text(received)} s) "
                        "has no header stamp (0): poecal joins by header stamps, never the "
                        "time a message was recorded; have the publisher stamp its messages",
                        source=path)
    return ns


class _Joints:
    """Collects JointState messages: each name order mapped to the model's once."""

    def __init__(self, model: RobotModel, path: str, topic: str):
        self.names, self.path, self.topic = list(model.joint_names), path, topic
        self.perm: dict[tuple[str, ...], np.ndarray | None] = {}
        self.stamps: list[int] = []
        self.q: list[np.ndarray] = []
        self.ignored: dict[str, None] = {}
        self.skipped = 0

    def _order(self, names: tuple[str, ...], where: str) -> np.ndarray | None:
        if len(set(names)) != len(names):
            twice = next(n for n in names if names.count(n) > 1)
            raise DataError(f"topic {self.topic!r}: {where} names joint {twice!r} twice",
                            source=self.path)
        missing = [n for n in self.names if n not in names]
        if len(missing) == len(self.names):
            return None  # another group's joints on the same topic
        if missing:
            listed = ", ".join(names[:_SHOWN]) + (" ..." if len(names) > _SHOWN else "")
            raise DataError(f"topic {self.topic!r}: {where} has no joint {missing[0]!r} of the "
                            f"model ({len(missing)} of its {len(self.names)} joints missing; "
                            f"the message names {listed or 'no joints'})", source=self.path)
        for n in names:
            if n not in self.names:
                self.ignored.setdefault(n)
        return np.array([names.index(n) for n in self.names])

    def add(self, msg, k: int, received: int) -> None:
        names = tuple(str(n) for n in msg.name)
        where = f"message {k} (received at {stamp_text(received)} s)"
        if names not in self.perm:
            self.perm[names] = self._order(names, where)
        perm = self.perm[names]
        if perm is None:
            self.skipped += 1
            return
        pos = np.asarray(msg.position, dtype=float)
        if pos.shape != (len(names),):
            raise DataError(f"topic {self.topic!r}: {where} has {len(names)} joint names and "
                            f"{pos.size} positions", source=self.path)
        q = pos[perm]
        if not np.all(np.isfinite(q)):
            k = int(np.flatnonzero(~np.isfinite(q))[0])
            raise DataError(f"topic {self.topic!r}: {where}: joint {self.names[k]!r} is {q[k]} "
                            "(NaN or infinity)", source=self.path)
        self.stamps.append(_stamp(msg, self.path, self.topic, k, received))
        self.q.append(q)

    def result(self) -> JointStates:
        if not self.q:
            raise DataError(f"topic {self.topic!r}: no JointState message names the model's "
                            f"joints ({', '.join(self.names)})", source=self.path)
        return JointStates(self.topic, np.array(self.stamps, dtype=np.int64), np.array(self.q),
                           tuple(self.ignored), self.skipped)


def _point(msg) -> tuple[np.ndarray, str]:
    p = msg.point
    return np.array([p.x, p.y, p.z], dtype=float), ""


def _pose(msg) -> tuple[np.ndarray, str]:
    if hasattr(msg, "transform"):  # TransformStamped: the child frame in the header's
        t, r, child = msg.transform.translation, msg.transform.rotation, msg.child_frame_id
    else:
        t, r, child = msg.pose.position, msg.pose.orientation, ""
    return np.array([t.x, t.y, t.z, r.x, r.y, r.z, r.w], dtype=float), str(child)


class _Measured:
    """Collects PointStamped, PoseStamped or TransformStamped messages of one topic."""

    def __init__(self, path: str, topic: str, msgtype: str):
        self.path, self.topic, self.msgtype = path, topic, msgtype
        self.read: Callable = _point if msgtype in ACCEPTED["point"] else _pose
        self.stamps: list[int] = []
        self.values: list[np.ndarray] = []
        self.frames: dict[str, None] = {}
        self.children: dict[str, None] = {}

    def add(self, msg, k: int, received: int) -> None:
        v, child = self.read(msg)
        if not np.all(np.isfinite(v)):
            raise DataError(f"topic {self.topic!r}: message {k} (stamp "
                            f"{stamp_text(_stamp(msg, self.path, self.topic, k, received))} s) "
                            "holds NaN or infinity", source=self.path)
        self.stamps.append(_stamp(msg, self.path, self.topic, k, received))
        self.values.append(v)
        self.frames.setdefault(str(msg.header.frame_id))
        if child:
            self.children.setdefault(child)

    def result(self) -> Readings:
        if not self.values:
            raise DataError(f"topic {self.topic!r} has no messages", source=self.path)
        v = np.array(self.values)
        if v.shape[1] == 7:
            norm = np.linalg.norm(v[:, 3:], axis=1)
            bad = np.flatnonzero(np.abs(norm - 1.0) > QUAT_TOL)
            if bad.size:
                i = int(bad[0])
                raise DataError(f"topic {self.topic!r}: message {i + 1} (stamp "
                                f"{stamp_text(self.stamps[i])} s): quaternion (x, y, z, w) has "
                                f"norm {norm[i]:.6g}, expected 1 within {QUAT_TOL:g}",
                                source=self.path)
            T = np.zeros((len(v), 4, 4))
            T[:, :3, :3] = so3.from_quaternion_xyzw(v[:, 3:])  # normalizes
            T[:, :3, 3], T[:, 3, 3] = v[:, :3], 1.0
            v = T
        return Readings(self.topic, self.msgtype, np.array(self.stamps, dtype=np.int64), v,
                        tuple(self.frames), tuple(self.children))


def read_bag(path: str | os.PathLike, model: RobotModel, joint_topic: str,
             measured: Mapping[str, str]) -> tuple[JointStates, list[Readings]]:
    """The joint states of ``joint_topic`` and the readings of each topic of ``measured``
    (topic -> ``"point"`` or ``"pose"``), in that order, read in one pass over the bag."""
    name = os.fspath(path)
    with _open(path) as reader:
        conns, _ = _connections(reader, name, joint_topic, "joints", "the joint")
        collect: dict[str, _Joints | _Measured] = {joint_topic: _Joints(model, name, joint_topic)}
        for topic, role in measured.items():
            c, msgtype = _connections(reader, name, topic, role, f"the {role}")
            conns += c
            collect[topic] = _Measured(name, topic, msgtype)
        count = dict.fromkeys(collect, 0)
        try:
            for conn, received, raw in reader.messages(connections=conns):
                count[conn.topic] += 1
                msg = reader.deserialize(raw, conn.msgtype)
                collect[conn.topic].add(msg, count[conn.topic], received)
        except PoecalError:
            raise
        except Exception as e:  # a corrupt chunk or message: rosbags' and its storages' errors
            raise DataError(f"cannot read the ROS bag: {type(e).__name__}: {e}",
                            source=name) from None
    joints = collect.pop(joint_topic).result()
    return joints, [c.result() for c in collect.values()]  # type: ignore[misc]
