"""``poecal fk``: predicted tool poses or marker positions for joint readings."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from poecal.cli._common import (
    Outputs,
    add_model_args,
    collect_warnings,
    echo,
    load_model_arg,
    pio,
)

HELP = "predicted tool poses or marker positions for joint readings"


def register(sub, common) -> None:
    p = sub.add_parser("fk", parents=[common], help=HELP, description=(
        HELP + ". Writes a CSV in the measurement format (joints, x, y, z and "
        "qx, qy, qz, qw or a marker column), in the measurement frame (model base applied)."))
    add_model_args(p)
    p.add_argument("joints", metavar="JOINTS.csv", help="CSV with one column per joint")
    p.add_argument("-o", "--output", metavar="POSES.csv", help="CSV to write (default: stdout)")
    p.add_argument("--kind", choices=("pose", "position"), default="pose",
                   help="tool poses (default) or the model's marker positions")
    p.add_argument("--frame", choices=("world", "base"), default="world",
                   help="measurement frame (default) or robot base frame")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with Outputs([args.model, args.joints]) as out:
        out.add(args.output)
        with collect_warnings():
            model = load_model_arg(args.model, args.base_link, args.tip_link, args.marker_links)
            q = pio.load_joints(args.joints, model)
        if args.output is None:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "poses.csv"
                pio.dump_poses(model, q, path, kind=args.kind, frame=args.frame)
                sys.stdout.write(path.read_text())
            return 0
        pio.dump_poses(model, q, args.output, kind=args.kind, frame=args.frame,
                       inputs=out.inputs)
        out.record(args.output)
    echo(args, f"wrote {len(q)} configurations to {args.output}")
    return 0
