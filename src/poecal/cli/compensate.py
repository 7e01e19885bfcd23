"""``poecal compensate``: joint readings that make the real robot do what a program asks."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

import poecal
from poecal.cli import arguments
from poecal.cli.context import Console, session, shown, warn
from poecal.cli.options import ModelSource, positive
from poecal.cli.text import angle, length
from poecal.errors import DataError

HELP = "compensate a robot program: joint readings at which the calibrated model reaches its poses"


def register(sub, common) -> None:
    p = sub.add_parser("compensate", parents=[common], help=HELP, description=(
        HELP + ". TARGETS.csv holds the program's joint readings (the measurement format's "
        "joint columns) and, optionally, the desired tool poses x, y, z, qx, qy, qz, qw; "
        "without them the desired poses are the nominal model's at those readings. OUT.csv "
        "has the same joint columns, corrected, with position_error (m), rotation_error (rad) "
        "and status. Rows that cannot be reached are named; the command then fails unless "
        "--allow-unreached."))
    arguments.add_model(p)
    p.add_argument("targets", metavar="TARGETS.csv", help="joint readings (and desired poses)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.csv", help="CSV to write")
    p.add_argument("--nominal", metavar="NOMINAL",
                   help="the model the program was planned on (when TARGETS has no poses)")
    p.add_argument("--frame", choices=("world", "base"), default="world",
                   help="frame of the desired poses: measurement frame (default; each model's "
                        "base applied) or robot base frame")
    p.add_argument("--tolerance-um", type=arguments.number(), default=1.0, metavar="U",
                   help="position tolerance, µm (default 1)")
    p.add_argument("--tolerance-urad", type=arguments.number(), default=1.0, metavar="R",
                   help="rotation tolerance, µrad (default 1)")
    p.add_argument("--allow-unreached", action="store_true",
                   help="write the best solution of rows that cannot be reached (with a warning)")
    p.set_defaults(func=run)


def _unreached(t: poecal.io.Targets, res: poecal.IKResult) -> str:
    bad = res.unreached
    listed = "; ".join(f"line {t.rows[i]}: {res.reasons[i]}" for i in bad[:5])
    more = f"; and {bad.size - 5} more" if bad.size > 5 else ""
    return f"{bad.size} of {len(t.q)} targets not reached: {listed}{more}"


def run(args: argparse.Namespace) -> int:
    tol_m = positive(args.tolerance_um, "--tolerance-um") * 1e-6
    tol_rad = positive(args.tolerance_urad, "--tolerance-urad") * 1e-6
    source = ModelSource.from_args(args)
    nominal = replace(source, spec=args.nominal) if args.nominal else None
    with session(source, targets=args.targets, nominal=nominal,
                 outputs=[args.output]) as (inputs, out):
        t, model = inputs.targets, inputs.model
        if t.poses is None and inputs.nominal is None:
            raise DataError("no desired poses (x, y, z, qx, qy, qz, qw columns): give the model "
                            "the program was planned on with --nominal", source=t.source)
        if t.poses is None and args.frame == "world":
            gap = np.linalg.norm(inputs.nominal.base[:3, 3] - model.base[:3, 3])
            if gap > 0.01:
                warn(f"NOMINAL and MODEL place the robot base {gap:.3g} m apart in the "
                     "measurement frame; --frame base takes their robot base frames as one")
        res = poecal.compensate(model, t.q, nominal=inputs.nominal, targets=t.poses,
                                frame=args.frame, tolerance_m=tol_m, tolerance_rad=tol_rad)
        if res.unreached.size and not args.allow_unreached:
            raise DataError(_unreached(t, res) + "; use --allow-unreached to write the best "
                            "solutions", source=t.source)
        out.write(args.output, lambda p, inputs: poecal.io.dump_compensation(t, res, p,
                                                                             inputs=inputs))
    if res.unreached.size:
        warn(f"{t.source}: {_unreached(t, res)} (best solutions written)")
    ok = res.reached
    text = f"{int(ok.sum())} of {len(ok)} targets reached within {length(tol_m)} and " \
           f"{angle(tol_rad)}"
    if ok.any():
        dq = np.abs(res.q - t.q)[ok].max(axis=0)
        prismatic = np.array([j.type == "prismatic" for j in model.joints])
        moved = [angle(dq[~prismatic].max())] if (~prismatic).any() else []
        moved += [length(dq[prismatic].max())] if prismatic.any() else []
        text += (f" (worst {length(res.position_error[ok].max())}, "
                 f"{angle(res.rotation_error[ok].max())}); joints corrected by up to "
                 f"{' and '.join(moved)}")
    Console.from_args(args).echo(f"{text}; wrote {shown(args.output)}")
    return 0
