"""``poecal demo``: calibrate a built-in robot on simulated laser-tracker data, end to end."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import poecal
from poecal.cli._common import Outputs, echo, progress
from poecal.cli._format import stats_table
from poecal.cli.simulate import simulate
from poecal.errors import OutputError
from poecal.report import calibration_summary, write_report

HELP = "calibrate a built-in PUMA 560 on simulated laser-tracker data and write a report"

#: The hidden geometry errors: every axis tilted and shifted, offsets, tool and markers moved.
PERTURBATION = poecal.Perturbation(position_m=2e-3, angle_rad=np.deg2rad(0.2),
                                   offset_rad=np.deg2rad(0.2), marker_m=1e-3,
                                   base_m=1e-3, base_rad=np.deg2rad(0.05))
#: A laser tracker: 15 µm + 6 µm/m (1 sigma per axis).
NOISE = poecal.TrackerNoise(position_m=15e-6, position_per_m=6e-6)
FILES = {"nominal": "nominal.yaml", "truth": "true-hidden.yaml",
         "data": "measurements.csv", "holdout": "holdout.csv",
         "model": "calibrated.yaml", "json": "summary.json", "report": "report.html"}


def register(sub, common) -> None:
    p = sub.add_parser("demo", parents=[common], help=HELP, description=(
        HELP + ". A seeded 'true' robot about 1 cm off nominal is measured at random "
        "configurations with three tracker reflectors; poecal calibrates the nominal model "
        "on one set and validates on held-out configurations. Offline, a few seconds."))
    p.add_argument("-o", "--output-dir", default="demo-output", metavar="DIR",
                   help="folder for the outputs (default demo-output)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument("--robot", default=None,
                   help=f"built-in robot ({', '.join(poecal.robots.names())}; default puma560)")
    p.add_argument("--poses", type=int, default=60, metavar="N",
                   help="calibration configurations (default 60)")
    p.add_argument("--holdout-poses", type=int, default=40, metavar="N",
                   help="held-out configurations (default 40)")
    p.set_defaults(func=run)


def demo_robot(name: str | None) -> poecal.RobotModel:
    """The demo's nominal robot, 2 m from the tracker, with three reflectors."""
    if name is None:
        name = "puma560" if "puma560" in poecal.robots.names() else "ur5"
    model = poecal.robots.load(name)
    if not model.markers:
        model = model.replace(markers=(
            poecal.Marker("smr1", [0.06, 0.0, 0.05]), poecal.Marker("smr2", [-0.03, 0.052, 0.05]),
            poecal.Marker("smr3", [-0.03, -0.052, 0.05])))
    # The tracker at the origin of the measurement frame, the robot 1.9 m away, turned.
    base = poecal.se3.from_rotation_translation(poecal.so3.exp(np.array([0, 0, np.pi / 6])),
                                                np.array([1.6, 0.9, -0.3]))
    return model.replace(base=base)


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    outdir = Path(args.output_dir)
    if outdir.exists() and not outdir.is_dir():
        raise OutputError("exists and is not a folder", source=str(outdir))
    outdir.mkdir(parents=True, exist_ok=True)
    paths = {k: outdir / v for k, v in FILES.items()}
    with Outputs([]) as out:
        for p in paths.values():
            out.add(p)
        nominal = demo_robot(args.robot)
        rng = np.random.default_rng(args.seed)
        true, meas = simulate(nominal, poses=args.poses, rng=rng, perturbation=PERTURBATION,
                              noise=NOISE, kind="position", markers=None)
        qh = poecal.random_configurations(nominal, args.holdout_poses, rng, margin=0.05)
        held = poecal.simulate_measurements(true, qh, rng, kind="position", noise=NOISE)
        # What a file round trip would give: the data know where they came from.
        meas = poecal.Measurements(**{**meas.__dict__, "source": str(paths["data"])})
        with progress(args, 50, "calibrating") as cb:
            result = poecal.calibrate(nominal, meas, callback=cb)
        summary = calibration_summary(
            result, meas, holdout=held, command="demo",
            inputs=[{"role": "model", "path": f"builtin:{args.robot or 'default'} "
                                              f"({nominal.name})", "sha256": None}],
            options={"argv_command": "demo", "seed": args.seed, "poses": args.poses,
                     "holdout_poses": args.holdout_poses})
        out.write_model(nominal, paths["nominal"])
        out.write_model(true, paths["truth"])
        out.write_measurements(meas, nominal, paths["data"])
        out.write_measurements(held, nominal, paths["holdout"])
        out.write_model(result.model, paths["model"])
        write_report(summary, out, json_path=paths["json"], html_path=paths["report"])
    noise_rms = float(np.sqrt(3 * np.mean(held.sigma_position**2)))
    # Only a simulation knows the truth: the model's own error, free of tracker noise.
    truth_err = np.linalg.norm(poecal.marker_positions(result.model, held.q, frame="world")
                               - poecal.marker_positions(true, held.q, frame="world"), axis=-1)
    hb, ha = summary["holdout"]["before"], summary["holdout"]["after"]
    echo(args,
         f"{nominal.name}: {args.poses} configurations x {len(nominal.markers)} tracker "
         f"reflectors, calibrated {result.identifiability.rank} parameters in "
         f"{result.iterations} iterations",
         stats_table([("calibration set, nominal", result.before),
                      ("calibration set, calibrated", result.after),
                      ("held-out, nominal", poecal.ErrorStats(**hb)),
                      ("held-out, calibrated", poecal.ErrorStats(**ha))]),
         f"held-out position error: {hb['position_rms'] * 1e3:.3g} mm RMS -> "
         f"{ha['position_rms'] * 1e3:.3g} mm RMS",
         f"(the tracker noise alone gives {noise_rms * 1e3:.3g} mm RMS on these points; the "
         f"calibrated model is {np.sqrt(np.mean(truth_err**2)) * 1e3:.3g} mm RMS from the "
         f"hidden true robot)",
         f"report: {paths['report']}  (also {', '.join(FILES[k] for k in FILES if k != 'report')}"
         f" in {outdir}; {time.perf_counter() - t0:.1f} s)")
    return 0
