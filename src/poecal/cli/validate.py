"""``poecal validate``: error statistics of a model on measurements, without fitting."""

from __future__ import annotations

import argparse

import poecal
from poecal import Redundancy, reach_m, require_redundancy
from poecal.cli import arguments
from poecal.cli.camera import CameraOptions, add_camera
from poecal.cli.context import Console, session, warn
from poecal.cli.options import ModelSource
from poecal.cli.text import registration_line, stats_table
from poecal.report import validation_summary

HELP = "error statistics of a model on measurements (no fit)"
#: An RMS error beyond this fraction of the reach, without --register, prints a hint.
HINT_FRACTION = 0.01
#: Below this ``sqrt(redundant / equations)`` the registered errors are warned about.
UNDERSTATED = 0.7


def register(sub, common) -> None:
    p = sub.add_parser("validate", parents=[common], help=HELP, description=HELP + ".")
    arguments.add_model(p)
    p.add_argument("data", metavar="DATA", help="measurement CSV")
    add_camera(p)
    arguments.add_reports(p)
    arguments.add_trust(p, register="first refit the model's base frame (and the poses of the "
                                    "data's stations) to the data, nothing else: for data "
                                    "taken after the tracker was moved")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    source = ModelSource.from_args(args)
    with session(source, data=args.data, outputs=[args.json, args.report],
                 camera=CameraOptions.from_args(args)) as (inputs, out):
        model, red = inputs.model, None
        if args.register:
            red = require_redundancy(inputs.data)
            model = poecal.refit_base(inputs.model, inputs.data)
        stats = poecal.validate(model, inputs.data)
        options = {"argv_command": "validate", "base_link": source.base_link,
                   "tip_link": source.tip_link, "register": args.register}
        given = inputs.model if args.register else None
        summary = None
        if args.register or args.json or args.report:
            summary = validation_summary(model, inputs.data, given=given,
                                         inputs=inputs.records(), options=options)
        out.write_reports(lambda: summary, json_path=args.json, html_path=args.report)
    lines = [stats_table([(inputs.model.name, stats)])]
    if summary is not None and "registration" in summary:
        lines.append(registration_line(summary["registration"]) + f"; {_left(red)}")
    if red is not None and red.understated < UNDERSTATED:
        warn(f"{args.data}: --register: {_left(red)}: the registered errors understate the "
             f"model's by about {1 - red.understated:.0%} (RMS x sqrt(redundant / "
             "equations)); measure more readings for a check you can trust")
    reach = reach_m(inputs.model)
    if (not args.register and stats.quantity == "length"
            and stats.position_rms > HINT_FRACTION * reach):
        lines.append(f"hint: the error is {stats.position_rms / reach:.0%} of the robot's reach "
                     f"({reach:.3g} m); if the data were taken from another tracker placement, "
                     "check with --register (refits the base frame alone)")
    Console.from_args(args).echo(*lines)
    return 0


def _left(red: Redundancy) -> str:
    """``"3 redundant equations remain (9 equations, 6 registered parameters)"``."""
    return (f"{red.redundant} redundant equation{'s remain' if red.redundant != 1 else ' remains'} "
            f"({sum(red.equations)} equations, {red.parameters} registered parameters)")
