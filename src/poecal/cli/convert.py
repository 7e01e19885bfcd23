"""``poecal convert``: between model formats, and exports for controllers and drivers."""

from __future__ import annotations

import argparse
from dataclasses import replace

import poecal
from poecal.cli import arguments
from poecal.cli.context import Console, model_path, session, shown
from poecal.cli.options import ModelSource
from poecal.cli.text import angle, length
from poecal.errors import DataError
from poecal.models import FORMATS, Written, output_format

HELP = "convert a model between formats: poecal .yaml/.json, .urdf, DH tables, controller files"


def register(sub, common) -> None:
    p = sub.add_parser("convert", parents=[common], help=HELP, description=(
        HELP + ". The input type comes from the extension (.urdf) or the content (a 'dh: 1' "
        "table or a 'poecal: 1' model); the output from --to, or from OUT's name: .urdf, "
        "NAME.dh.yaml (standard DH), NAME.mdh.yaml (modified DH), NAME.hayati.yaml, "
        "NAME.offsets.yaml, else a poecal model. Every output is checked by FK on write and "
        "its worst deviation printed (offsets: how closely they reproduce the calibrated "
        "model). A DH or MDH table beyond the robot's reach (nearly parallel axes) is "
        "refused unless --allow-beyond-reach: --to hayati keeps it small. A model read from "
        "a URDF is written as that URDF with the calibrated joints."))
    arguments.add_model(p, "input")
    p.add_argument("output", metavar="OUT", help="file to write (.yaml, .yml, .json, .urdf)")
    p.add_argument("--to", choices=("auto", *[k for k in FORMATS if k != "urdf"]),
                   default="auto", help="output kind (default: from OUT's name): "
                   + "; ".join(f"{k}: {v}" for k, v in FORMATS.items() if k != "urdf"))
    p.add_argument("--nominal", metavar="NOMINAL",
                   help="offsets: the controller's nominal model the offsets correct")
    p.add_argument("--data", metavar="DATA",
                   help="offsets: fit and judge at this file's configurations (default: "
                        "2,000 random ones within the limits)")
    arguments.add_beyond_reach(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    fmt = output_format(model_path(args.output), args.to)
    source = ModelSource.from_args(args, "input")
    if fmt == "offsets" and not args.nominal:
        raise DataError("needs --nominal, the controller's model", where="--to offsets")
    nominal = replace(source, spec=args.nominal) if args.nominal else None
    with session(source, nominal=nominal, data=args.data,
                 model_outputs=[args.output]) as (inputs, out):
        model, nom = inputs.model, inputs.nominal
        q = None if inputs.data is None else inputs.data.q

        def write(path: str, inputs: list[str]) -> Written:
            try:
                return poecal.dump_any_model(model, path, to=args.to, inputs=inputs,
                                             nominal=nom, configurations=q,
                                             allow_beyond_reach=args.allow_beyond_reach)
            except poecal.IdentifiabilityError as e:  # too few configurations: the file's
                if args.data is None or e.where != "configurations":
                    raise
                raise DataError(e.message, source=args.data, where="--data") from None

        w = out.write(args.output, write)
    # An offsets export is an approximation: its notes say how close, not "checked".
    check = ("" if fmt == "offsets" else f"; checked by FK: worst deviation "
             f"{length(w.position_deviation_m)}, {angle(w.rotation_deviation_rad)}")
    Console.from_args(args).echo(
        f"wrote {model.name!r} ({model.n_joints} joints) to {shown(args.output)}: "
        f"{FORMATS[fmt]}{check}", *w.notes)
    return 0
