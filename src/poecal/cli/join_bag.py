"""``poecal join MODEL BAG``: a ROS bag's joint states and readings -> a measurement file.

The second form of ``poecal join`` (:mod:`poecal.cli.join` registers both): its options,
the checks that keep each form's options to it, and its run.  The rules are
:mod:`poecal.io.rosbag`'s.
"""

from __future__ import annotations

import argparse

import poecal
from poecal.cli import arguments
from poecal.cli.context import Console, session, shown
from poecal.cli.options import ModelSource, positive
from poecal.errors import DataError
from poecal.report.numbers import short_quantity

__all__ = ["USAGE", "DESCRIPTION", "add_options", "is_bag_form", "run"]

_MODEL = "[--base-link BASE_LINK] [--tip-link TIP_LINK] [--marker-links A,B,C]"
USAGE = (f"%(prog)s [-h] [-q] {_MODEL}\n"
         "                   MODEL TRACKER.csv JOINTS.csv -o DATA.csv --by {time,order}\n"
         "                   [--tolerance-s T] [--drop-unmatched]\n"
         f"       %(prog)s [-h] [-q] {_MODEL}\n"
         "                   MODEL BAG -o DATA.csv --joint-topic TOPIC\n"
         "                   (--marker-topic [NAME=]TOPIC ... | --pose-topic TOPIC)\n"
         "                   [--by time] [--tolerance-s T] [--still-rad R] [--drop-unmatched]")
DESCRIPTION = (
    "The second form reads a ROS bag BAG instead -- a ROS 2 bag folder (sqlite3 or MCAP "
    "storage), its .mcap or .db3 file, or a ROS 1 .bag, read with rosbags (pip install "
    "'poecal[ros]') -- and joins the sensor_msgs/JointState messages of --joint-topic with "
    "the geometry_msgs/PointStamped readings of each --marker-topic (or the PoseStamped or "
    "TransformStamped tool poses of --pose-topic) by their header stamps: each reading takes "
    "the joint state nearest in time, within --tolerance-s T, and the robot must stand "
    "still there (every joint's positions within --still-rad over the T seconds either "
    "side); readings taken while it moved, or without a joint state, are errors naming "
    "their count and stamps unless --drop-unmatched. All readings share one frame_id.")
_BAG_ONLY = {"joint_topic": "--joint-topic", "marker_topic": "--marker-topic",
             "pose_topic": "--pose-topic", "still_rad": "--still-rad"}


def add_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("a ROS bag (poecal join MODEL BAG ...)")
    g.add_argument("--joint-topic", metavar="TOPIC",
                   help="the sensor_msgs/JointState topic (such as /joint_states)")
    g.add_argument("--marker-topic", action="append", metavar="[NAME=]TOPIC",
                   help="the geometry_msgs/PointStamped topic of marker NAME (one of MODEL's "
                        "markers; without NAME, or for a model without markers, the "
                        "tool-frame origin); once per reflector")
    g.add_argument("--pose-topic", metavar="TOPIC",
                   help="the geometry_msgs/PoseStamped or TransformStamped topic of the "
                        "tool's poses (instead of --marker-topic)")
    g.add_argument("--still-rad", type=arguments.number(0, above=True), metavar="R",
                   help="the largest range of any joint's positions within T seconds of a "
                        f"reading, rad (m for prismatic joints; default {poecal.io.STILL_RAD:g})")


def is_bag_form(args: argparse.Namespace) -> bool:
    """Whether ``args`` are the bag form (no JOINTS.csv), each form's options checked:
    a usage error (DataError naming the option) for one that belongs to the other."""
    if args.joints is not None:
        given = [opt for dest, opt in _BAG_ONLY.items() if getattr(args, dest) is not None]
        if given:
            raise DataError("belongs to the ROS bag form (poecal join MODEL BAG ...); a tracker "
                            "export and a joint log take --by, --tolerance-s and "
                            "--drop-unmatched", where=given[0])
        if args.by is None:
            raise DataError("required with a tracker export and a joint log: --by time or "
                            "--by order", where="--by")
        return False
    if args.joint_topic is None:
        raise DataError("give JOINTS.csv, the joint log, or for a ROS bag --joint-topic "
                        "TOPIC, its sensor_msgs/JointState topic", source=args.tracker)
    if args.by == "order":
        raise DataError("a ROS bag is joined by time, by the messages' header stamps; --by "
                        "order is for a tracker export and a joint log", where="--by")
    return True


def _marker_topics(specs: list[str]) -> dict[str, str]:
    """``[NAME=]TOPIC`` options -> marker name (``""``: the tool-frame origin) -> topic."""
    out: dict[str, str] = {}
    for spec in specs:
        name, _, topic = spec.rpartition("=")
        if not topic:
            raise DataError(f"expected [NAME=]TOPIC, got {spec!r}", where="--marker-topic")
        if name in out:
            what = f"marker {name!r}" if name else "the tool-frame origin (a TOPIC without NAME)"
            raise DataError(f"{what} is given twice", where="--marker-topic")
        out[name] = topic
    return out


def run(args: argparse.Namespace) -> int:
    tol = positive(args.tolerance_s, "--tolerance-s")
    markers = _marker_topics(args.marker_topic or [])
    still = poecal.io.STILL_RAD if args.still_rad is None else args.still_rad
    with session(ModelSource.from_args(args), outputs=[args.output]) as (inputs, out):
        # The bag is read in place (a folder is no one file): its files are inputs all the same.
        out.add_inputs({f: f"a file of the ROS bag {args.tracker!r}"
                        for f in poecal.io.bag_files(args.tracker)})
        joined = poecal.io.join_bag(args.tracker, inputs.model, joint_topic=args.joint_topic,
                                    marker_topics=markers, pose_topic=args.pose_topic,
                                    tolerance_s=tol, still_rad=still,
                                    drop_unmatched=args.drop_unmatched)
        meas = joined.measurements
        out.write_measurements(meas, inputs.model, args.output)
    echo = Console.from_args(args).echo
    if joined.ignored_joints:
        n = len(joined.ignored_joints)
        echo(f"ignored {n} joint{'s' * (n > 1)} of {args.joint_topic} the model lacks: "
             f"{', '.join(joined.ignored_joints)}")
    if joined.skipped_joint_states:
        echo(f"skipped {joined.skipped_joint_states} messages of {args.joint_topic} naming "
             "none of the model's joints")
    topics = len(set(joined.topics))
    echo(f"joined {len(meas)} readings of {topics} topic{'s' * (topics > 1)} with "
         f"{joined.configurations} joint states of {args.joint_topic} by header stamp (largest "
         f"time gap {short_quantity(joined.largest_gap_s, 'ms')}); wrote {shown(args.output)}")
    return 0
