"""``poecal convert``: between poecal YAML/JSON model files, URDF, and DH tables."""

from __future__ import annotations

import argparse

from poecal.cli._common import (
    Outputs,
    add_model_args,
    collect_warnings,
    echo,
    load_model_arg,
    pio,
)

HELP = "convert a model between poecal .yaml/.json, .urdf and DH tables"


def register(sub, common) -> None:
    p = sub.add_parser("convert", parents=[common], help=HELP, description=(
        HELP + ". The input type is found from the extension (.urdf) or the file's "
        "content (a 'dh: 1' table or a 'poecal: 1' model); the output type from OUT's "
        "extension: .urdf, .yaml/.yml/.json for a poecal model, or --to dh (or an OUT "
        "ending in .dh.yaml/.dh.json) for a modified-DH (Craig) table with base and tool "
        "frames, which reproduces the model's kinematics exactly (checked on write)."))
    add_model_args(p, "input")
    p.add_argument("output", metavar="OUT", help="file to write (.yaml, .yml, .json, .urdf)")
    p.add_argument("--to", choices=("auto", "model", "dh"), default="auto",
                   help="output kind (default: from OUT's name)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with Outputs([args.input]) as out:
        out.add(args.output)
        with collect_warnings():
            model = load_model_arg(args.input, args.base_link, args.tip_link, args.marker_links)
        name = str(args.output).lower()
        as_dh = args.to == "dh" or (args.to == "auto" and name.endswith(
            (".dh.yaml", ".dh.yml", ".dh.json")))
        if as_dh:
            table = pio.model_to_dh(model)
            pio.dump_dh(table, args.output, inputs=out.inputs)
            out.record(args.output)
        else:
            out.write_model(model, args.output)
    kind = "modified-DH table" if as_dh else ""
    echo(args, f"wrote {model.name!r} ({model.n_joints} joints) to {args.output} {kind}".rstrip())
    return 0
