"""``poecal join``: a tracker point export and a controller joint log -> a measurement file."""

from __future__ import annotations

import argparse

import poecal
from poecal.cli import arguments, join_bag
from poecal.cli.context import Console, session, shown, warn
from poecal.cli.options import ModelSource, positive
from poecal.report.numbers import short_quantity

HELP = "join a tracker point export with a controller joint log into a measurement file"


def register(sub, common) -> None:
    p = sub.add_parser("join", parents=[common], help=HELP, usage=join_bag.USAGE, description=(
        HELP + ". TRACKER.csv has x, y, z (units as 'X [mm]', 'X (mm)', 'X_mm', 'X mm' or SI), "
        "optionally the point name (marker, point, 'Point Name', name, target, smr), station "
        "and sigma_position, and a time stamp (time, timestamp, t, stamp; seconds or ISO 8601 "
        "date-times) and/or a sequence number (seq, sequence, index, n). JOINTS.csv has "
        "MODEL's joint columns and a time stamp and/or sequence number. DATA.csv is a "
        "measurement file for 'poecal calibrate', in time (or sequence) order. Tracker rows "
        "without a match are errors naming their lines, unless --drop-unmatched; so are two "
        "joint-log rows equally near one reading, and a marker read twice at one "
        "configuration (several markers per configuration are fine). " + join_bag.DESCRIPTION))
    arguments.add_model(p)
    p.add_argument("tracker", metavar="TRACKER.csv|BAG", help="tracker point export, or a ROS bag")
    p.add_argument("joints", metavar="JOINTS.csv", nargs="?",
                   help="controller joint log (none with a ROS bag)")
    p.add_argument("-o", "--output", required=True, metavar="DATA.csv",
                   help="measurement CSV to write")
    p.add_argument("--by", choices=("time", "order"),
                   help="time: each tracker row takes the joint-log row nearest in time; "
                        "order: equal sequence numbers when both files have them, else the "
                        "rows in order (as many in both files); a ROS bag: time")
    p.add_argument("--tolerance-s", type=arguments.number(), default=0.05, metavar="T",
                   help="--by time: the largest time between a reading and its joint-log row "
                        "(a bag: joint state), seconds (default 0.05)")
    p.add_argument("--drop-unmatched", action="store_true",
                   help="leave out tracker rows without a match (with a warning naming their "
                        "lines; a bag: readings without a still robot) instead of failing")
    join_bag.add_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if join_bag.is_bag_form(args):
        return join_bag.run(args)
    tol = positive(args.tolerance_s, "--tolerance-s")
    with session(ModelSource.from_args(args), outputs=[args.output],
                 others={"tracker": args.tracker, "joint log": args.joints}) as (inputs, out):
        model, src = inputs.model, inputs.sources  # each file read once (a pipe, '-')
        joined = poecal.io.join_tracker(src["tracker"], src["joint log"], model, by=args.by,
                                        tolerance_s=tol, drop_unmatched=args.drop_unmatched)
        meas = joined.measurements
        out.write_measurements(meas, model, args.output)
    if joined.dropped.size:
        lines = ", ".join(str(n) for n in joined.dropped[:5])
        more = f" and {joined.dropped.size - 5} more" if joined.dropped.size > 5 else ""
        warn(f"{args.tracker}: left out {joined.dropped.size} tracker rows without a match "
             f"(lines {lines}{more})")
    gap = "" if joined.largest_gap_s is None else \
        f" (largest time gap {short_quantity(joined.largest_gap_s, 'ms')})"
    Console.from_args(args).echo(
        f"joined {len(meas)} tracker readings with {joined.configurations} joint-log rows by "
        f"{joined.matched_by}{gap}; wrote {shown(args.output)}")
    return 0
