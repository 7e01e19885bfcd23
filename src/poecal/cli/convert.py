"""``poecal convert``: between poecal YAML/JSON model files, URDF, and DH tables."""

from __future__ import annotations

import argparse

from poecal.cli._common import Outputs, add_model_args, collect_warnings, echo, load_model_arg

HELP = "convert a model between poecal .yaml/.json, .urdf and DH tables"


def register(sub, common) -> None:
    p = sub.add_parser("convert", parents=[common], help=HELP, description=(
        HELP + ". The input type is found from the extension (.urdf) or the file's "
        "content (a 'dh: 1' table or a 'poecal: 1' model); the output type from OUT's "
        "extension: .urdf, or .yaml/.yml/.json for a poecal model. A DH table is read, "
        "never written: a calibrated POE model has no exact DH form in general."))
    add_model_args(p, "input")
    p.add_argument("output", metavar="OUT", help="file to write (.yaml, .yml, .json, .urdf)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with Outputs([args.input]) as out:
        out.add(args.output)
        with collect_warnings():
            model = load_model_arg(args.input, args.base_link, args.tip_link, args.marker_links)
        out.write_model(model, args.output)
    echo(args, f"wrote {model.name!r} ({model.n_joints} joints) to {args.output}")
    return 0
