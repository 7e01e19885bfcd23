"""``poecal simulate``: measurements of a perturbed ("true") copy of a model."""

from __future__ import annotations

import argparse

import numpy as np

import poecal
from poecal.cli import arguments
from poecal.cli.context import Console, session, shown
from poecal.cli.images import add_simulate_camera, simulate_views
from poecal.cli.options import ModelSource, marker_names
from poecal.cli.plans import option_errors
from poecal.report.numbers import short_quantity

HELP = "simulate tracker measurements of a perturbed copy of a model"


def register(sub, common) -> None:
    p = sub.add_parser("simulate", parents=[common], help=HELP, description=(
        HELP + ". The 'true' robot is MODEL with every joint axis tilted and shifted, joint "
        "offsets, tool and markers moved by random errors of the given sizes; its "
        "measurements at random configurations within the joint limits are written as a "
        "measurement CSV."))
    arguments.add_model(p)
    p.add_argument("-o", "--output", required=True, metavar="DATA.csv",
                   help="measurement CSV to write")
    p.add_argument("--poses", type=arguments.positive_int, default=50, metavar="N",
                   help="number of configurations (default 50; refused if the rows would "
                        "not fit in the available memory)")
    p.add_argument("--kind", choices=("position", "pose"), default=None,
                   help="marker positions (laser tracker; default when the model has markers) "
                        "or full tool poses")
    p.add_argument("--markers", metavar="A,B,C",
                   help="markers measured at each configuration (default: all of the model's)")
    for flag, default, most, text in (
            ("--noise-um", 15.0, 1e6, "position noise, constant part, µm"),
            ("--noise-um-per-m", 6.0, 1e6, "position noise per metre from the instrument, µm/m"),
            ("--noise-urad", 50.0, 1e6, "rotation noise of pose data, µrad"),
            ("--perturb-mm", 1.0, 1e3, "standard deviation of axis, tool and marker shifts, mm"),
            ("--perturb-deg", 0.1, 180, "standard deviation of axis and tool tilts and joint "
                                        "offsets, degrees")):
        p.add_argument(flag, type=arguments.number(0.0, most), default=default, metavar="X",
                       help=f"{text}, 0 to {most:g} (default {default:g})")
    p.add_argument("--stations", type=arguments.integer(1, 1000), default=1, metavar="K",
                   help="tracker stations around the robot, 3 m out (default 1: the data's "
                        "frame; at most 1000); with K >= 2 each reading is taken from the nearest "
                        "one, in its frame, and labelled in a station column")
    arguments.add_seed(p, 0)
    p.add_argument("--truth", metavar="TRUE.yaml",
                   help="also write the hidden true model (.yaml/.json/.urdf)")
    add_simulate_camera(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    mm, rad = args.perturb_mm * 1e-3, np.deg2rad(args.perturb_deg)
    perturbation = poecal.Perturbation(position_m=mm, angle_rad=rad, offset_rad=rad,
                                       marker_m=mm)
    if args.camera or args.target:
        return simulate_views(args, perturbation)
    noise = poecal.TrackerNoise(position_m=args.noise_um * 1e-6,
                                position_per_m=args.noise_um_per_m * 1e-6,
                                rotation_rad=args.noise_urad * 1e-6)
    with session(ModelSource.from_args(args), outputs=[args.output],
                 model_outputs=[args.truth]) as (inputs, out):
        model = inputs.model
        markers = marker_names(model, args.markers, args.model)
        kind = args.kind or ("position" if model.markers else "pose")
        arguments.memory_check(args.poses, model, "--poses", kind=kind, markers=markers)
        with option_errors(model, args.model):
            sim = poecal.simulate_calibration(
                model, args.poses, np.random.default_rng(args.seed),
                perturbation=perturbation,
                noise=noise, kind=kind, markers=markers, stations=args.stations)
        meas = sim.measurements
        out.write_measurements(meas, model, args.output)
        if args.truth:
            out.write_model(sim.true, args.truth)
    nominal = poecal.validate(model.replace(stations=sim.true.stations), meas).position_rms
    Console.from_args(args).echo(
        f"wrote {len(meas)} {kind} measurements at {args.poses} configurations to "
        f"{shown(args.output)}; nominal error {short_quantity(nominal, 'mm')} RMS"
        + (f" (from {args.stations} stations, each placed where it truly is)"
           if args.stations > 1 else ""))
    return 0
