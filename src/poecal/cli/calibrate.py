"""``poecal calibrate``: fit a model to measurements, write the calibrated model and report."""

from __future__ import annotations

import argparse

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
    progress,
    weights_from_args,
)
from poecal.cli._format import stats_table
from poecal.errors import IdentifiabilityError
from poecal.report import calibration_summary, write_report

HELP = "calibrate a model on measurements"


def register(sub, common) -> None:
    p = sub.add_parser("calibrate", parents=[common], help=HELP, description=(
        HELP + ". Writes the calibrated model (poecal .yaml/.json or .urdf by OUT's "
        "extension) and, on request, the JSON summary and the HTML report."))
    add_model_args(p)
    p.add_argument("data", metavar="DATA", help="measurement CSV (poses or marker positions)")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="calibrated model to write (.yaml, .json or .urdf)")
    add_fit_args(p)
    add_report_args(p)
    p.add_argument("--holdout", metavar="DATA2",
                   help="held-out measurement CSV, only validated (before and after)")
    p.set_defaults(func=run)


def add_report_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="SUMMARY.json", help="write the JSON summary")
    p.add_argument("--report", metavar="REPORT.html", help="write the HTML report")


def add_fit_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--parameters", default="full", choices=poecal.SUBSETS,
                   help="parameter set (default full: the minimal identifiable POE set, "
                        "4 per revolute + 2 per prismatic axis + tool or markers)")
    p.add_argument("--method", default="ils", choices=("ils", "lm"),
                   help="iterated least squares (the paper's, default) or Levenberg-Marquardt")
    p.add_argument("--loss", default="linear", choices=("linear", "huber", "soft_l1", "cauchy"),
                   help="robust loss per measurement (default linear)")
    add_weights_args(p)
    reg = p.add_mutually_exclusive_group()
    reg.add_argument("--register", dest="register", action="store_const", const=True,
                     default="auto", help="first fit the base frame to the data in closed form "
                                          "(default: only when that halves the error)")
    reg.add_argument("--no-register", dest="register", action="store_const", const=False,
                     help="never register the base frame first")
    p.add_argument("--max-iterations", type=int, default=50, metavar="N",
                   help="solver iteration limit (default 50)")
    p.add_argument("--allow-deficient", action="store_true",
                   help="write the result even when the data determine fewer parameters than "
                        "generic data would (the undetermined ones stay at their start value)")


def fit_options(args: argparse.Namespace) -> dict:
    return {"parameters": args.parameters, "method": args.method, "loss": args.loss,
            "weights": weights_from_args(args), "register": args.register,
            "max_iterations": args.max_iterations}


def run_fit(args, model: poecal.RobotModel, meas: poecal.Measurements
            ) -> poecal.CalibrationResult:
    opts = fit_options(args)
    with progress(args, opts["max_iterations"], "calibrating") as cb:
        return poecal.calibrate(model, meas, callback=cb, **opts)


def check_identifiable(result: poecal.CalibrationResult, meas: poecal.Measurements,
                       args: argparse.Namespace) -> None:
    """Refuse a data-deficient fit unless ``--allow-deficient`` (no output is written)."""
    ident = result.identifiability
    if ident.data_deficient and not args.allow_deficient:
        what = ident.describe()
        raise IdentifiabilityError(
            f"the data determine only {ident.rank} of the {ident.expected_rank} identifiable "
            f"parameters of the '{args.parameters}' set"
            + (f" ({ident.hints[0]})" if ident.hints else (f" (e.g. {what[0]})" if what else ""))
            + "; measure more varied configurations, choose a smaller --parameters set, or "
              "pass --allow-deficient", source=meas.source)


def run(args: argparse.Namespace) -> int:
    inputs = [args.model, args.data, args.holdout]
    with Outputs(inputs) as out:
        for path in (args.output, args.json, args.report):
            out.add(path)
        with collect_warnings():
            model = load_model_arg(args.model, args.base_link, args.tip_link, args.marker_links)
            meas = pio.load_measurements(args.data, model)
            holdout = pio.load_measurements(args.holdout, model) if args.holdout else None
        result = run_fit(args, model, meas)
        check_identifiable(result, meas, args)
        records = [input_record("model", args.model), input_record("data", args.data)]
        if args.holdout:
            records.append(input_record("holdout", args.holdout))
        summary = None
        if args.json or args.report:
            summary = calibration_summary(result, meas, holdout=holdout, inputs=records,
                                          options=_cli_options(args))
        out.write_model(result.model, args.output)
        if summary is not None:
            write_report(summary, out, json_path=args.json, html_path=args.report)
    rows = [("nominal", result.before), ("calibrated", result.after)]
    if holdout is not None:
        rows += [("held-out nominal", poecal.validate(model, holdout)),
                 ("held-out calibrated", poecal.validate(result.model, holdout))]
    ident = result.identifiability
    echo(args, stats_table(rows),
         f"{ident.rank} of {ident.n_parameters} parameters identifiable "
         f"(expected {ident.expected_rank}), {result.iterations} iterations, "
         f"{'converged' if result.converged else 'NOT converged'}; "
         f"{len(result.outliers)} outliers", f"wrote {args.output}")
    return 0


def _cli_options(args: argparse.Namespace) -> dict:
    keys = ("parameters", "method", "loss", "sigma_position_um", "sigma_rotation_urad",
            "register", "max_iterations", "base_link", "tip_link")
    return {"argv_command": args.command, **{k: getattr(args, k, None) for k in keys}}
