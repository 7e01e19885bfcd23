"""``poecal validate``: error statistics of a model on measurements, without fitting."""

from __future__ import annotations

import argparse

import poecal
from poecal.cli import arguments
from poecal.cli.context import Console, session
from poecal.cli.options import ModelSource
from poecal.cli.text import stats_table
from poecal.report import validation_summary

HELP = "error statistics of a model on measurements (no fit)"


def register(sub, common) -> None:
    p = sub.add_parser("validate", parents=[common], help=HELP, description=HELP + ".")
    arguments.add_model(p)
    p.add_argument("data", metavar="DATA", help="measurement CSV")
    arguments.add_reports(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    source = ModelSource.from_args(args)
    with session(source, data=args.data, outputs=[args.json, args.report]) as (inputs, out):
        stats = poecal.validate(inputs.model, inputs.data)
        options = {"argv_command": "validate", "base_link": source.base_link,
                   "tip_link": source.tip_link}
        out.write_reports(lambda: validation_summary(inputs.model, inputs.data,
                                                     inputs=inputs.records(), options=options),
                          json_path=args.json, html_path=args.report)
    Console.from_args(args).echo(stats_table([(inputs.model.name, stats)]))
    return 0
