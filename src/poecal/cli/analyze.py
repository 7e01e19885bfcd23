"""``poecal analyze``: identifiability of a parameter set from a set of configurations."""

from __future__ import annotations

import argparse
import dataclasses

import poecal
from poecal.cli import arguments, options, plans
from poecal.cli.camera import CameraOptions, add_camera
from poecal.cli.context import Console
from poecal.cli.options import ModelSource, split_names
from poecal.report import json_text
from poecal.report.numbers import short_quantity

HELP = "identifiability of the parameters from the data's configurations (no fit)"

#: Exit status when the data determine fewer parameters than generic data would.
DEFICIENT = 3


def register(sub, common) -> None:
    p = sub.add_parser("analyze", parents=[common], help=HELP, description=(
        HELP + ": rank against the expected count, condition number, observability indices "
        "O1-O5, the unidentifiable directions in words and the predicted accuracy of a "
        "calibration on these configurations. Only the joint readings (and which markers "
        "are read) matter, so this checks a measurement plan before the campaign. Exit status 3 "
        "when the data are deficient (rank below the expected rank)."))
    arguments.add_model(p)
    p.add_argument("data", metavar="DATA",
                   help="measurement CSV (image points with --target), or a joints-only CSV "
                        "(a plan: each row a configuration, measured as --kind and --markers "
                        "say, or with --target one image of the target)")
    plans.add_measured(p)
    p.add_argument("--parameters", default="full", choices=poecal.SUBSETS,
                   help="parameter set (default full)")
    p.add_argument("--terms", metavar="T1,T2",
                   help=f"non-geometric terms on top of the set ({', '.join(poecal.TERMS)})")
    arguments.add_sigmas(p)
    add_camera(p)
    p.add_argument("--json", metavar="PATH", help="write the result as JSON ('-' for stdout)")
    p.set_defaults(func=run)


def describe(ident: poecal.Identifiability, parameter_set: str) -> list[str]:
    """The analysis in words."""
    lines = [
        f"{ident.n_measurements} measurements ({ident.n_equations} equations), parameter set "
        f"'{parameter_set}': {ident.n_parameters} parameters",
        f"rank {ident.rank} (expected {ident.expected_rank} with generic data)"
        + ("  <- the data are deficient: measure more varied configurations"
           if ident.data_deficient else ""),
        f"condition number {short_quantity(ident.condition_number, digits=4)}",
        "observability " + "  ".join(f"{k} {short_quantity(v)}"
                                     for k, v in ident.observability.items()),
    ]
    if directions := ident.describe():
        lines += ["unidentifiable directions:"] + [f"  {s}" for s in directions]
    if ident.hints:
        lines += ["why:"] + [f"  {s}" for s in ident.hints]
    if (pa := ident.accuracy) is not None:  # always, from poecal.analyze
        lines.append(f"predicted accuracy at these configurations: "
                     f"{short_quantity(pa.position_std_rms, 'um')} RMS, "
                     f"{short_quantity(pa.position_std_max, 'um')} max (1 sigma, tool point)")
    return lines


def run(args: argparse.Namespace) -> int:
    camera = CameraOptions.from_args(args)
    sigmas = dataclasses.replace(options.sigmas(args.sigma_position_um, args.sigma_rotation_urad),
                                 pixel=camera.sigma_pixel)
    to_file = args.json not in (None, "-")
    with plans.measured_or_planned(ModelSource.from_args(args), args.data,
                                   outputs=[args.json if to_file else None], kind=args.kind,
                                   markers=split_names(args.markers, "--markers"), camera=camera
                                   ) as (inputs, out, meas, planned):
        terms = split_names(args.terms)
        ident = poecal.analyze(inputs.model, meas, args.parameters, sigmas=sigmas, terms=terms)
        if args.json:
            d = {**ident.as_dict(), "inputs": inputs.records(),
                 "parameter_set": args.parameters, "terms": list(terms), "joints_only": planned}
            out.write_text(args.json, json_text(d))  # '-': in full, however the reader takes it
        if args.json == "-":
            return DEFICIENT if ident.data_deficient else 0
        lines = describe(ident, args.parameters)
    head = [plans.reading(args.data, inputs.model, meas)] if planned else []
    Console.from_args(args).echo(*head, *lines)
    return DEFICIENT if ident.data_deficient else 0
