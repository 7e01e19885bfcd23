"""``poecal fk``: predicted tool poses or marker positions for joint readings."""

from __future__ import annotations

import argparse

import poecal
from poecal.cli import arguments
from poecal.cli.context import Console, session, shown
from poecal.cli.options import ModelSource

HELP = "predicted tool poses or marker positions for joint readings"


def register(sub, common) -> None:
    p = sub.add_parser("fk", parents=[common], help=HELP, description=(
        HELP + ". Writes a CSV in the measurement format (joints, x, y, z and "
        "qx, qy, qz, qw or a marker column), in the measurement frame (model base applied)."))
    arguments.add_model(p)
    p.add_argument("joints", metavar="JOINTS.csv", help="CSV with one column per joint")
    p.add_argument("-o", "--output", metavar="POSES.csv",
                   help="CSV to write (default, or '-': stdout)")
    p.add_argument("--kind", choices=("pose", "position"), default="pose",
                   help="tool poses (default) or the model's marker positions")
    p.add_argument("--frame", choices=("world", "base"), default="world",
                   help="measurement frame (default) or robot base frame")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with session(ModelSource.from_args(args), joints=args.joints,
                 outputs=[args.output]) as (inputs, out):
        text = poecal.io.poses_csv(inputs.model, inputs.joints, kind=args.kind,
                                   frame=args.frame)
        if args.output in (None, "-"):
            out.write_text("-", text)  # in full, however the reader takes it
            return 0
        out.write_text(args.output, text)
    n = len(inputs.joints)
    Console.from_args(args).echo(f"wrote {n} configurations to {shown(args.output)}")
    return 0
