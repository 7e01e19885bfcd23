"""Measurements from a ROS bag: joint states and tracker readings joined by header stamp.

:func:`join_bag` reads a bag recorded while the robot stood still at each configuration
to be measured and moved between them, and returns the :class:`~poecal.Measurements` of
a measurement file: the ones :func:`~poecal.io.join_tracker` gives for the same readings
written as a tracker export and a joint log (``poecal join MODEL BAG ...``).

The bag
-------
One of these, told apart by name and first bytes:

* a ROS 2 bag folder: ``metadata.yaml`` and its storage files, storage ``sqlite3``
  (``.db3``) or ``mcap``, compressed (zstd) or not;
* one ROS 2 storage file, ``.mcap`` or ``.db3``, without its folder;
* a ROS 1 bag: a ``.bag`` file of format 2.0 (``#ROSBAG V2.0``), chunks compressed or not.

It is read with the ``rosbags`` library (pure Python, no ROS installation:
``pip install 'poecal[ros]'``), with the message definitions the bag stores (MCAP and
ROS 1 bags always do, sqlite3 bags from ROS 2 Iron on); a bag without them is read with
ROS 2 Humble's, the same for the four types below in every ROS 2 release.

Topics
------
* ``joint_topic``: ``sensor_msgs/JointState``; ``name[i]`` with ``position[i]``, rad
  (revolute) or m (prismatic), as ROS defines them; velocity and effort are not read.
  The names are the model's joint names, exactly, in any order (which may change from
  message to message); names the model lacks are ignored (:attr:`BagJoin.ignored_joints`);
  a message naming none of the model's joints is skipped (another group's joints, a
  gripper's, on the same topic: :attr:`BagJoin.skipped_joint_states`); one naming some
  but not all is an error naming the first missing joint.
* ``marker_topics``: ``geometry_msgs/PointStamped``, one topic per reflector, a mapping
  marker name -> topic; ``point.x, y, z``, m.  The name is one of the model's markers,
  or ``""`` for the tool-frame origin (an empty marker cell of a tracker export); a model
  without markers takes one topic, under any name, as its tool-frame origin.
* ``pose_topic``: ``geometry_msgs/PoseStamped`` (``pose.position``, ``pose.orientation``)
  or ``geometry_msgs/TransformStamped`` (``transform.translation``,
  ``transform.rotation``: the pose of ``child_frame_id`` in ``header.frame_id``): tool
  poses, a measurement file's pose rows (x, y, z, qx, qy, qz, qw); a quaternion within
  1e-3 of unit norm is normalized, one further off is an error.

Marker topics or a pose topic, not both: a measurement set holds positions or poses.
Other topics of the bag are not read.

Stamps
------
Each message's ``header.stamp`` (``sec`` + ``nanosec``; ROS 1 ``secs`` + ``nsecs``),
never the time the bag recorded it: the stamps say when the tracker and the controller
measured, the recording times when the messages arrived.  A stamp of 0 (a publisher that
does not stamp) is an error naming the topic and the message.  The joint states and the
readings must be stamped by one clock.

Frames
------
All readings share one ``header.frame_id`` (the tracker's frame: one station), and a
pose topic of TransformStamped one ``child_frame_id``; else an error naming the topics
and their frames.  (Readings from several tracker stations: a bag, or a join, per
station; or a measurement file with a ``station`` column.)

Matching and the still robot
----------------------------
A reading stamped ``t`` takes the joint state nearest in time, if one is at most
``tolerance_s`` away: the rule of ``by="time"`` in :mod:`poecal.io.tracker_join`
(:func:`~poecal.io.tracker_join.nearest_in_time`); of two equally near (within 1 µs),
the earlier.  And the robot must have stood still: over the joint states stamped within
``[t - tolerance_s, t + tolerance_s]``, every joint's range (largest minus smallest
position) is below ``still_rad`` (rad; m for a prismatic joint).

The default, :data:`STILL_RAD` = 1e-4, lies an order of magnitude from either side: a
robot standing still under servo control reports its joints within a few encoder
counts (1e-6 to 1e-5 rad: an arm's 17- to 20-bit encoders), one moving at only 1 deg/s
turns 1.7e-3 rad in the 0.1 s window of the default tolerance.  At 1 m from the axis
1e-4 rad is 0.1 mm, and the joint state taken, the nearest, is closer still.  A joint
state alone in its window cannot show motion: the check needs joint states at well over
``1 / (2 tolerance_s)`` (ROS controllers publish at 100 Hz and more).

A reading without a joint state within the tolerance, or taken while the robot moved, is
an error: how many of each, and the first five in time order with their topic and stamp
and the joint that moved most (by how much) or how far the nearest joint state is;
unless ``drop_unmatched``, which leaves them out (:attr:`BagJoin.dropped`, with a
:class:`DroppedReadingsWarning`).  With none left it is an error all the same.

The measurements
----------------
In the readings' time order (ties: in the order the topics are given, then the bag's),
each with the joint readings of its joint state; ``source`` is the bag, ``rows`` the
lines of a measurement file written from them (2, 3, ...).  Each reading is one
measurement: a tracker that streams gives many at each stop (thin or average the topic
first); no sigmas (PointStamped carries none).

Errors
------
One-line :class:`~poecal.errors.DataError` naming the bag: not found; not a bag (another
kind of file, a FIFO or device, an empty folder or one without ``metadata.yaml``, a bag
file named with another suffix, a ROS 1 bag of format 1.2); corrupt (rosbags' message);
rosbags not installed; a topic not in the bag (the bag's topics listed, with their
types), of another type (its type and the types accepted), or without messages; a
JointState lacking a model joint, naming a joint twice, with more or fewer positions
than names, or holding NaN; a stamp of 0; NaN in a point or pose; a quaternion far from
unit norm; readings in different frames; readings without a still robot (above).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from poecal.data.measurements import Measurements
from poecal.errors import DataError
from poecal.io.rosbag_messages import Readings, bag_files, read_bag, stamp_text
from poecal.io.tracker_join import nearest_in_time
from poecal.kinematics.checks import require_model, require_path, require_real, require_type
from poecal.kinematics.model import RobotModel

__all__ = ["BagJoin", "join_bag", "bag_files", "window_motion", "STILL_RAD",
           "DroppedReadingsWarning"]

#: The largest range of a joint's positions (rad, or m) around a reading of a still robot.
STILL_RAD = 1e-4
_EPS_S = 1e-12  # rounding, as in nearest_in_time
_SHOWN = 5


class DroppedReadingsWarning(UserWarning):
    """Readings left out by ``drop_unmatched``: no joint state near, or the robot moved."""


@dataclass(frozen=True, eq=False)
class BagJoin:
    """The joined measurements of a bag and how they were matched.

    Attributes
    ----------
    measurements : Measurements
        Positions (marker topics) or poses (a pose topic) with the joint readings, SI.
    stamps, joint_stamps : ndarray, shape (m,)
        Header stamp of each measurement's reading and of its joint state, s.
    topics : tuple of str
        Topic of each measurement's reading.
    dropped : ndarray, shape (d,)
        Header stamps of the readings left out (``drop_unmatched``), s, in time order.
    dropped_topics : tuple of str
        Their topics.
    largest_gap_s : float
        The largest time between a reading and its joint state, s.
    largest_motion : float
        The largest joint range (rad or m) in the windows of the readings kept.
    ignored_joints : tuple of str
        Joints of the JointState messages the model lacks.
    skipped_joint_states : int
        JointState messages naming none of the model's joints.
    frame : str
        The readings' ``header.frame_id``.
    matched_by : str
        ``"time"``.
    """

    measurements: Measurements
    stamps: np.ndarray
    joint_stamps: np.ndarray
    topics: tuple[str, ...]
    dropped: np.ndarray
    dropped_topics: tuple[str, ...]
    largest_gap_s: float
    largest_motion: float
    ignored_joints: tuple[str, ...]
    skipped_joint_states: int
    frame: str
    matched_by: str = "time"

    @property
    def configurations(self) -> int:
        """Number of joint states used."""
        return int(np.unique(self.joint_stamps).size)


def _positive(x: object, arg: str, name: str, unit: str) -> float:
    v = require_real(x, arg, f"a number of {unit}")
    if not (v > 0 and math.isfinite(v)):
        raise DataError(f"the {name} must be a positive number of {unit}, got {v}")
    return v


def _measured(model: RobotModel, joint_topic: str, marker_topics: Mapping[str, str] | None,
              pose_topic: str | None) -> dict[str, int | None]:
    """Each measurement topic -> its marker index (-1: the tool-frame origin; None: poses)."""
    markers = dict(marker_topics or {})
    if not markers and pose_topic is None:
        raise DataError("no measurement topic: give the PointStamped topics of the markers "
                        "(marker_topics, --marker-topic) or a pose topic (pose_topic, "
                        "--pose-topic)")
    if markers and pose_topic is not None:
        raise DataError("marker topics and a pose topic: a measurement set holds positions or "
                        "poses; join them into two files")
    if pose_topic is not None:
        topics: dict[str, int | None] = {pose_topic: None}
    else:
        names = list(model.marker_names)
        if not names and len(markers) > 1:
            raise DataError(f"the model {model.name!r} has no markers, so one topic, its "
                            f"tool-frame origin; got {len(markers)}: {', '.join(markers.values())}")
        topics = {}
        for name, topic in markers.items():
            require_type(name, str, "marker_topics", "a mapping of marker name to topic (str)")
            require_type(topic, str, "marker_topics", "a mapping of marker name to topic (str)")
            if names and name and name not in names:
                raise DataError(f"marker {name!r} (topic {topic!r}) is not in the model (it has "
                                f"{', '.join(names)}); give the topic without a name for the "
                                "tool-frame origin")
            if topic in topics:
                raise DataError(f"topic {topic!r} is given for two markers")
            topics[topic] = names.index(name) if names and name else -1
    if joint_topic in topics:
        raise DataError(f"topic {joint_topic!r} is given as the joint topic and a measurement "
                        "topic")
    return topics


def _one_frame(source: str, readings: list[Readings]) -> str:
    frames = {f for r in readings for f in r.frames}
    children = {f for r in readings for f in r.child_frames}
    if len(frames) > 1:
        listed = "; ".join(f"{r.topic} in {', '.join(map(repr, r.frames))}" for r in readings)
        raise DataError(f"the readings are in {len(frames)} frames (header.frame_id): {listed}; "
                        "poecal needs them in one, the tracker's (one station): a bag, or a "
                        "join, per frame", source=source)
    if len(children) > 1:
        r = readings[0]
        raise DataError(f"topic {r.topic!r}: the transforms are of {len(children)} frames "
                        f"(child_frame_id {', '.join(map(repr, r.child_frames))}); a pose "
                        "topic holds the tool's poses alone", source=source)
    return next(iter(frames))


def window_motion(reading_s: np.ndarray, joint_s: np.ndarray, q: np.ndarray,
                  tolerance_s: float) -> tuple[np.ndarray, np.ndarray]:
    """For each reading time (m,), the largest range (max - min) of a joint over the joint
    states (times ``joint_s`` (k,), ascending; positions ``q`` (k, n)) within
    ``tolerance_s`` of it, and that joint's index; NaN and -1 for an empty window."""
    lo = np.searchsorted(joint_s, reading_s - tolerance_s - _EPS_S, "left")
    hi = np.searchsorted(joint_s, reading_s + tolerance_s + _EPS_S, "right")
    padded = np.vstack([q, q[-1:]])  # so that hi == k is a valid reduceat index
    idx = np.column_stack([lo, hi]).ravel()
    span = (np.maximum.reduceat(padded, idx, axis=0)[::2]
            - np.minimum.reduceat(padded, idx, axis=0)[::2])
    joint = np.argmax(span, axis=1)
    worst = span[np.arange(len(span)), joint]
    empty = hi <= lo
    return np.where(empty, np.nan, worst), np.where(empty, -1, joint)


def _unmatched(model: RobotModel, topics: np.ndarray, ns: np.ndarray, bad: np.ndarray,
               moving: np.ndarray, motion: np.ndarray, joint: np.ndarray, gap: np.ndarray,
               tol: float, still: float) -> str:
    """``"<count> of <m> readings ...: <the first five>"``, the readings ``bad`` (index
    array, time order) that have no still robot."""
    shown = []
    for i in bad[:_SHOWN]:
        if moving[i]:
            j = model.joints[int(joint[i])]
            unit = "m" if j.type == "prismatic" else "rad"
            why = f"joint {j.name!r} moved {motion[i]:.3g} {unit}"
        else:
            why = f"nearest joint state {gap[i]:.3g} s away"
        shown.append(f"{topics[i]} at {stamp_text(ns[i])} s ({why})")
    more = f" and {bad.size - _SHOWN} more" if bad.size > _SHOWN else ""
    n_moving = int(moving[bad].sum())
    return (f"{bad.size} of {len(ns)} readings without a still robot to take the joints from "
            f"({n_moving} taken while a joint moved {still:g} rad (m) or more within "
            f"±{tol:g} s, {bad.size - n_moving} without a joint state within {tol:g} s): "
            f"{', '.join(shown)}{more}")


def join_bag(bag: str | os.PathLike, model: RobotModel, *, joint_topic: str,
             marker_topics: Mapping[str, str] | None = None, pose_topic: str | None = None,
             tolerance_s: float = 0.05, still_rad: float = STILL_RAD,
             drop_unmatched: bool = False) -> BagJoin:
    """The measurements of a ROS bag (topics, stamps and rules in the module docstring).

    Parameters
    ----------
    bag : path-like
        A ROS 2 bag folder, an ``.mcap`` or ``.db3`` file, or a ROS 1 ``.bag`` file.
    model : RobotModel
    joint_topic : str
        The ``sensor_msgs/JointState`` topic.
    marker_topics : mapping of str to str, optional
        Marker name (``""``: the tool-frame origin) -> its ``PointStamped`` topic.
    pose_topic : str, optional
        The ``PoseStamped`` or ``TransformStamped`` topic of the tool's poses.
    tolerance_s : float
        The largest time between a reading and its joint state, and the half width of
        the window in which the robot must stand still, s.
    still_rad : float
        The largest range of any joint's positions in that window, rad (m).
    drop_unmatched : bool
        Leave out the readings without a still robot (a warning) instead of failing.

    Raises
    ------
    DataError
        One line naming the bag (and topic, message) and the problem.
    """
    require_model(model)
    source = os.fspath(require_path(bag, "bag"))
    require_type(joint_topic, str, "joint_topic", "a topic name (str)")
    require_type(marker_topics, Mapping, "marker_topics",
                 "a mapping of marker name to topic (str)", optional=True)
    require_type(pose_topic, str, "pose_topic", "a topic name (str)", optional=True)
    tol = _positive(tolerance_s, "tolerance_s", "time tolerance", "seconds")
    still = _positive(still_rad, "still_rad", "still threshold", "radians (metres)")
    measured = _measured(model, joint_topic, marker_topics, pose_topic)
    kinds = {t: ("pose" if k is None else "point") for t, k in measured.items()}
    joints, readings = read_bag(bag, model, joint_topic, kinds)
    frame = _one_frame(source, readings)
    ns = np.concatenate([r.stamps for r in readings])
    values = np.concatenate([r.values for r in readings])
    counts = [len(r.stamps) for r in readings]
    topics = np.repeat(np.array([r.topic for r in readings], dtype=object), counts)
    marker = np.repeat([-1 if measured[r.topic] is None else measured[r.topic]
                        for r in readings], counts)
    origin = int(joints.stamps.min())  # seconds from here: full precision in float
    jorder = np.argsort(joints.stamps, kind="stable")
    js = (joints.stamps[jorder] - origin) / 1e9
    q = joints.q[jorder]
    ts = (ns - origin) / 1e9
    near = nearest_in_time(ts, js, tol)
    motion, joint = window_motion(ts, js, q, tol)
    has = (near.match >= 0) & ~np.isnan(motion)
    moving = has & (motion >= still)
    by_time = np.argsort(ts, kind="stable")
    ok = (has & ~moving)[by_time]
    keep, bad = by_time[ok], by_time[~ok]
    if bad.size:
        what = _unmatched(model, topics, ns, bad, moving, motion, joint, near.gap, tol, still)
        if drop_unmatched and keep.size:
            warnings.warn(DroppedReadingsWarning(f"{source}: left out {what}"), stacklevel=2)
        elif not moving.any() and not keep.size:
            raise DataError(f"{what}; no reading is near a joint state (readings "
                            f"{stamp_text(ns.min())} to {stamp_text(ns.max())} s, joint states "
                            f"{stamp_text(joints.stamps.min())} to "
                            f"{stamp_text(joints.stamps.max())} s): are both stamped by one "
                            "clock?", source=source)
        else:
            fix = "no reading is left" if drop_unmatched else \
                "leave them out with drop_unmatched (--drop-unmatched)"
            raise DataError(f"{what}; {fix}", source=source)
    qk = q[near.match[keep]]
    meas = (Measurements.from_poses(qk, values[keep], source=source) if pose_topic is not None
            else Measurements.from_positions(qk, values[keep], marker[keep], source=source))
    return BagJoin(meas, ns[keep] / 1e9, joints.stamps[jorder][near.match[keep]] / 1e9,
                   tuple(topics[keep]), ns[bad] / 1e9, tuple(topics[bad]),
                   float(near.gap[keep].max()), float(motion[keep].max()),
                   joints.ignored, joints.skipped, frame)
