"""``poecal demo``: calibrate a built-in robot on simulated laser-tracker data, end to end."""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import poecal
from poecal.cli import arguments, images
from poecal.cli.context import Console, Outputs, warn
from poecal.cli.text import demo_lines
from poecal.report import calibration_summary

HELP = "calibrate a built-in PUMA 560 on simulated laser-tracker data and write a report"

#: The hidden geometry errors: every axis tilted and shifted, offsets, tool and markers moved.
PERTURBATION = poecal.Perturbation(position_m=2e-3, angle_rad=np.deg2rad(0.2),
                                   offset_rad=np.deg2rad(0.2), marker_m=1e-3,
                                   base_m=1e-3, base_rad=np.deg2rad(0.05))
#: A laser tracker: 15 µm + 6 µm/m (1 sigma per axis).
NOISE = poecal.TrackerNoise(position_m=15e-6, position_per_m=6e-6)
FILES = {"nominal": "nominal.yaml", "truth": "true-hidden.yaml", "data": "measurements.csv",
         "holdout": "holdout.csv", "model": "calibrated.yaml", "json": "summary.json",
         "report": "report.html"}


def register(sub, common) -> None:
    p = sub.add_parser("demo", parents=[common], help=HELP, description=(
        HELP + ". A seeded 'true' robot about 1 cm off nominal is measured at random "
        "configurations with three tracker reflectors; poecal calibrates the nominal model "
        "on one set and validates on held-out configurations. Offline, a few seconds."))
    p.add_argument("-o", "--output-dir", default="demo-output", metavar="DIR",
                   help="folder for the outputs (default demo-output)")
    arguments.add_seed(p, 1)
    p.add_argument("--robot", default="puma560",
                   help=f"built-in robot ({', '.join(poecal.robots.names())}; default puma560)")
    for flag, n, what in (("--poses", 60, "calibration"), ("--holdout-poses", 40, "held-out")):
        p.add_argument(flag, type=arguments.positive_int, default=n, metavar="N",
                       help=f"{what} configurations, at least 1 (default {n})")
    images.add_demo_camera(p)
    p.set_defaults(func=run)


def demo_robot(name: str) -> poecal.RobotModel:
    """The demo's nominal robot (with its three reflectors) 1.9 m from the tracker, turned."""
    base = poecal.se3.from_rotation_translation(poecal.so3.exp(np.array([0, 0, np.pi / 6])),
                                                np.array([1.6, 0.9, -0.3]))
    return poecal.robots.load(name).replace(base=base)


def run(args: argparse.Namespace) -> int:
    if args.camera:
        return images.demo_views(args, poecal.robots.load(args.robot), PERTURBATION)
    t0 = time.perf_counter()
    console = Console.from_args(args)
    arguments.memory_check(args.poses + args.holdout_poses, demo_robot(args.robot),
                           "--poses" if args.poses >= args.holdout_poses else "--holdout-poses")
    with Outputs([]) as out:  # the folder, if it creates it, goes again on failure
        outdir = out.make_folder(args.output_dir)
        paths = {k: outdir / v for k, v in FILES.items()}
        for p in paths.values():
            out.add(p)
        nominal = demo_robot(args.robot)
        sim = poecal.simulate_calibration(nominal, args.poses, np.random.default_rng(args.seed),
                                          perturbation=PERTURBATION, noise=NOISE,
                                          kind="position", n_holdout=args.holdout_poses)
        held = sim.holdout
        # What a file round trip would give: the data know where they came from.
        meas = dataclasses.replace(sim.measurements, source=str(paths["data"]))
        with console.progress(50, "calibrating") as cb:
            result = poecal.calibrate(nominal, meas, holdout=held, callback=cb)
        for key, model in (("nominal", nominal), ("truth", sim.true), ("model", result.model)):
            out.write_model(model, paths[key])
        for key, data in (("data", meas), ("holdout", held)):
            out.write_measurements(data, nominal, paths[key])
        record = {"role": "model", "path": f"builtin:{args.robot} ({nominal.name})", "sha256": None}
        options = {"argv_command": "demo", "seed": args.seed, "poses": args.poses,
                   "holdout_poses": args.holdout_poses}
        out.write_reports(lambda: calibration_summary(result, command="demo", inputs=[record],
                                                      options=options), json_path=paths["json"],
                          html_path=paths["report"])
    for text in result.warnings:
        warn(text)
    console.echo(*demo_lines(result, sim), f"report: {paths['report']}  (also "
                 f"{', '.join(FILES[k] for k in FILES if k != 'report')} in {outdir}; "
                 f"{time.perf_counter() - t0:.1f} s)")
    return 0
