"""``poecal analyze``: identifiability of a parameter set from a set of configurations."""

from __future__ import annotations

import argparse
import json

import numpy as np

import poecal
from poecal.cli._common import (
    Outputs,
    add_model_args,
    add_weights_args,
    collect_warnings,
    echo,
    input_record,
    load_model_arg,
    pio,
    weights_from_args,
)
from poecal.errors import IdentifiabilityError
from poecal.report.summary import to_jsonable

HELP = "identifiability of the parameters from the data's configurations (no fit)"


def register(sub, common) -> None:
    p = sub.add_parser("analyze", parents=[common], help=HELP, description=(
        HELP + ": rank against the expected count, condition number, observability indices "
        "O1-O5, the unidentifiable directions in words and the predicted accuracy of a "
        "calibration on these configurations. Only the joint readings (and which markers "
        "are read) matter, so this checks a measurement plan before the campaign."))
    add_model_args(p)
    p.add_argument("data", metavar="DATA", help="measurement CSV (or a planned one)")
    p.add_argument("--parameters", default="full", choices=poecal.SUBSETS,
                   help="parameter set (default full)")
    add_weights_args(p)
    p.add_argument("--json", metavar="PATH", help="write the result as JSON ('-' for stdout)")
    p.set_defaults(func=run)


def analysis(model: poecal.RobotModel, meas: poecal.Measurements, parameters: str,
             weights: poecal.Weights) -> dict:
    ident = poecal.analyze(model, meas, parameters, weights=weights)
    d = ident.as_dict()
    d["data_deficient"] = ident.data_deficient
    d["unidentifiable_parameters"] = [lab for lab, bad in zip(ident.labels, ident.unidentifiable)
                                      if bad]
    d["measurements"] = len(meas)
    d["equations"] = meas.n_residuals
    try:
        s = ident.predicted_accuracy(np.unique(meas.q, axis=0))
        d["predicted_accuracy"] = {"position_std_rms": float(np.sqrt(np.mean(s**2))),
                                   "position_std_max": float(s.max())}
    except IdentifiabilityError as e:
        d["predicted_accuracy"] = None
        d["predicted_accuracy_note"] = e.message
    return to_jsonable(d)


def run(args: argparse.Namespace) -> int:
    with Outputs([args.model, args.data]) as out:
        if args.json not in (None, "-"):
            out.add(args.json)
        with collect_warnings():
            model = load_model_arg(args.model, args.base_link, args.tip_link, args.marker_links)
            meas = pio.load_measurements(args.data, model)
        d = analysis(model, meas, args.parameters, weights_from_args(args))
        d["inputs"] = [input_record("model", args.model), input_record("data", args.data)]
        d["parameter_set"] = args.parameters
        text = json.dumps(d, indent=2, allow_nan=False) + "\n"
        if args.json == "-":
            print(text, end="")
            return 0
        if args.json:
            out.write_text(args.json, text)
    o = d["observability"]
    lines = [
        f"{d['measurements']} measurements ({d['equations']} equations), parameter set "
        f"'{args.parameters}': {d['parameters']} parameters",
        f"rank {d['rank']} (expected {d['expected_rank']} with generic data)"
        + ("  <- the data are deficient: measure more varied configurations"
           if d["data_deficient"] else ""),
        f"condition number {d['condition_number'] if d['condition_number'] is None else format(d['condition_number'], '.4g')}",  # noqa: E501
        "observability " + "  ".join(f"{k} {v:.3g}" for k, v in o.items()),
    ]
    if d["unidentifiable_directions"]:
        lines.append("unidentifiable directions:")
        lines += [f"  {s}" for s in d["unidentifiable_directions"]]
    if d["hints"]:
        lines.append("why:")
        lines += [f"  {s}" for s in d["hints"]]
    pa = d["predicted_accuracy"]
    if pa:
        lines.append(f"predicted accuracy at these configurations: "
                     f"{pa['position_std_rms'] * 1e6:.3g} µm RMS, "
                     f"{pa['position_std_max'] * 1e6:.3g} µm max (1 sigma, tool point)")
    else:
        lines.append(f"predicted accuracy: not available ({d['predicted_accuracy_note']})")
    echo(args, *lines)
    return 0
