"""``poecal calibrate``: fit a model to measurements, write the calibrated model and report."""

from __future__ import annotations

import argparse

import poecal
from poecal.cli import arguments
from poecal.cli.camera import CameraOptions, add_camera
from poecal.cli.context import Console, session, warn
from poecal.cli.options import FitOptions, ModelSource, TermOptions
from poecal.cli.outputs import written
from poecal.cli.text import calibration_table, selection_table
from poecal.io import printable
from poecal.report import calibration_summary

HELP = "calibrate a model on measurements"


def register(sub, common) -> None:
    p = sub.add_parser("calibrate", parents=[common], help=HELP, description=(
        HELP + ". Writes the calibrated model (poecal .yaml/.json or .urdf by OUT's "
        "extension) and, on request, the JSON summary and the HTML report."))
    arguments.add_model(p)
    p.add_argument("data", metavar="DATA",
                   help="measurement CSV (poses, marker positions or image points)")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="calibrated model to write (.yaml, .json or .urdf)")
    arguments.add_fit(p)
    arguments.add_terms(p)
    add_camera(p, calibrate=True)
    arguments.add_reports(p)
    arguments.add_beyond_reach(p)
    arguments.add_trust(p, strict="a fit that does not converge is an error (exit 2, nothing "
                                   "written) instead of a warning")
    p.add_argument("--holdout", metavar="DATA2",
                   help="held-out measurement CSV, only validated (before and after)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    console = Console.from_args(args)
    fit = FitOptions.from_args(args)
    terms = TermOptions.from_args(args)
    source = ModelSource.from_args(args)
    camera = CameraOptions.from_args(args)
    with session(source, data=args.data, holdout=args.holdout, model_outputs=[args.output],
                 outputs=[args.json, args.report, camera.camera_out],
                 camera=camera) as (inputs, out):
        model = terms.prepare(inputs.model)
        settings = camera.settings(terms.settings(fit, inputs.holdout))
        selection = None
        if terms.select:
            selection = poecal.select_terms(model, inputs.data, k=terms.folds,
                                            settings=settings)
            result = selection.result
        else:
            with console.progress(fit.max_iterations, "calibrating") as callback:
                result = poecal.calibrate(model, inputs.data, settings=settings,
                                          callback=callback)
        fit.check_identifiable(result, inputs.data)
        if args.strict and not result.converged:
            raise poecal.PoecalError(result.warnings[0], source=args.data, where="--strict")
        out.write_model(result.model, args.output, note=f"calibrated on {printable(args.data)}",
                        allow_beyond_reach=args.allow_beyond_reach)
        if camera.camera_out:
            out.write_camera(result.model, camera.camera_out)
        options = {"argv_command": args.command, **fit.record(), **terms.record(),
                   **camera.record(),
                   "base_link": source.base_link, "tip_link": source.tip_link}
        out.write_reports(lambda: calibration_summary(result, inputs=inputs.records(),
                                                      options=options, selection=selection),
                          json_path=args.json, html_path=args.report)
    for text in result.warnings:
        warn(text)
    console.echo(*([selection_table(selection)] if selection is not None else []),
                 calibration_table(result), written([(args.output, "calibrated model"),
                                                     (camera.camera_out, "calibrated camera"),
                                                     (args.json, "JSON summary"),
                                                     (args.report, "HTML report")]))
    return 0
