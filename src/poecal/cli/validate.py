"""``poecal validate``: error statistics of a model on measurements, without fitting."""

from __future__ import annotations

import argparse

import poecal
from poecal.cli._common import (
    Outputs,
    add_model_args,
    collect_warnings,
    echo,
    input_record,
    load_model_arg,
    pio,
)
from poecal.cli._format import stats_table
from poecal.report import validation_summary, write_report

HELP = "error statistics of a model on measurements (no fit)"


def register(sub, common) -> None:
    p = sub.add_parser("validate", parents=[common], help=HELP, description=HELP + ".")
    add_model_args(p)
    p.add_argument("data", metavar="DATA", help="measurement CSV")
    p.add_argument("--json", metavar="SUMMARY.json", help="write the JSON summary")
    p.add_argument("--report", metavar="REPORT.html", help="write the HTML report")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with Outputs([args.model, args.data]) as out:
        out.add(args.json)
        out.add(args.report)
        with collect_warnings():
            model = load_model_arg(args.model, args.base_link, args.tip_link, args.marker_links)
            meas = pio.load_measurements(args.data, model)
        stats = poecal.validate(model, meas)
        if args.json or args.report:
            summary = validation_summary(
                model, meas, inputs=[input_record("model", args.model),
                                     input_record("data", args.data)],
                options={"argv_command": "validate", "base_link": args.base_link,
                         "tip_link": args.tip_link})
            write_report(summary, out, json_path=args.json, html_path=args.report)
    echo(args, stats_table([(model.name, stats)]))
    return 0
