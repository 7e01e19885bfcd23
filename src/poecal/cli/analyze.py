"""``poecal analyze``: identifiability of a parameter set from a set of configurations."""

from __future__ import annotations

import argparse

import poecal
from poecal.cli import arguments, plans
from poecal.cli.context import Console
from poecal.cli.options import ModelSource, positive, split_names
from poecal.report import json_text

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
                   help="measurement CSV, or a joints-only CSV (a plan: each row a "
                        "configuration, measured as --kind and --markers say)")
    plans.add_measured(p)
    p.add_argument("--parameters", default="full", choices=poecal.SUBSETS,
                   help="parameter set (default full)")
    p.add_argument("--terms", metavar="T1,T2",
                   help=f"non-geometric terms on top of the set ({', '.join(poecal.TERMS)})")
    arguments.add_sigmas(p)
    p.add_argument("--json", metavar="PATH", help="write the result as JSON ('-' for stdout)")
    p.set_defaults(func=run)


def describe(d: dict, parameter_set: str) -> list[str]:
    """The analysis in words, from its JSON form."""
    cond = d["condition_number"]
    lines = [
        f"{d['measurements']} measurements ({d['equations']} equations), parameter set "
        f"'{parameter_set}': {d['parameters']} parameters",
        f"rank {d['rank']} (expected {d['expected_rank']} with generic data)"
        + ("  <- the data are deficient: measure more varied configurations"
           if d["data_deficient"] else ""),
        f"condition number {cond if cond is None else format(cond, '.4g')}",
        "observability " + "  ".join(f"{k} {v:.3g}" for k, v in d["observability"].items()),
    ]
    if d["unidentifiable_directions"]:
        lines += ["unidentifiable directions:"] + [f"  {s}" for s in
                                                   d["unidentifiable_directions"]]
    if d["hints"]:
        lines += ["why:"] + [f"  {s}" for s in d["hints"]]
    pa = d["predicted_accuracy"]
    lines.append(f"predicted accuracy at these configurations: "
                 f"{pa['position_std_rms'] * 1e6:.3g} µm RMS, "
                 f"{pa['position_std_max'] * 1e6:.3g} µm max (1 sigma, tool point)")
    return lines


def run(args: argparse.Namespace) -> int:
    sigmas = poecal.Sigmas(positive(args.sigma_position_um, "--sigma-position-um") * 1e-6,
                           positive(args.sigma_rotation_urad, "--sigma-rotation-urad") * 1e-6)
    to_file = args.json not in (None, "-")
    with plans.measured_or_planned(ModelSource.from_args(args), args.data,
                                   outputs=[args.json if to_file else None], kind=args.kind,
                                   markers=split_names(args.markers, "--markers")
                                   ) as (inputs, out, meas, planned):
        terms = split_names(args.terms)
        ident = poecal.analyze(inputs.model, meas, args.parameters, sigmas=sigmas, terms=terms)
        d = {**ident.as_dict(), "inputs": inputs.records(), "parameter_set": args.parameters,
             "terms": list(terms), "joints_only": planned}
        if args.json == "-":
            out.write_text("-", json_text(d))  # in full, however the reader takes it
            return DEFICIENT if d["data_deficient"] else 0
        if to_file:
            out.write_text(args.json, json_text(d))
    head = [plans.reading(args.data, inputs.model, meas)] if planned else []
    Console.from_args(args).echo(*head, *describe(d, args.parameters))
    return DEFICIENT if d["data_deficient"] else 0
