"""``poecal convert``: between poecal YAML/JSON model files, URDF, and DH tables."""

from __future__ import annotations

import argparse

from poecal.cli import arguments
from poecal.cli.context import Console, session
from poecal.cli.options import ModelSource
from poecal.models import output_format

HELP = "convert a model between poecal .yaml/.json, .urdf and DH tables"


def register(sub, common) -> None:
    p = sub.add_parser("convert", parents=[common], help=HELP, description=(
        HELP + ". The input type is found from the extension (.urdf) or the file's "
        "content (a 'dh: 1' table or a 'poecal: 1' model); the output type from OUT's "
        "extension: .urdf, .yaml/.yml/.json for a poecal model, or --to dh (or an OUT "
        "ending in .dh.yaml/.dh.json) for a modified-DH (Craig) table with base and tool "
        "frames, which reproduces the model's kinematics exactly (checked on write)."))
    arguments.add_model(p, "input")
    p.add_argument("output", metavar="OUT", help="file to write (.yaml, .yml, .json, .urdf)")
    p.add_argument("--to", choices=("auto", "model", "dh"), default="auto",
                   help="output kind (default: from OUT's name)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    fmt = output_format(args.output, args.to)
    with session(ModelSource.from_args(args, "input"), model_outputs=[args.output]) as (inp, out):
        out.write_model(inp.model, args.output, to=args.to)
    kind = " modified-DH table" if fmt == "dh" else ""
    Console.from_args(args).echo(f"wrote {inp.model.name!r} ({inp.model.n_joints} joints) to "
                                 f"{args.output}{kind}")
    return 0
