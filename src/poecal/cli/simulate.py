"""``poecal simulate``: measurements of a perturbed ("true") copy of a model."""

from __future__ import annotations

import argparse

import numpy as np

import poecal
from poecal.cli._common import Outputs, add_model_args, echo, load_model_arg
from poecal.errors import DataError, ModelError

HELP = "simulate tracker measurements of a perturbed copy of a model"


def register(sub, common) -> None:
    p = sub.add_parser("simulate", parents=[common], help=HELP, description=(
        HELP + ". The 'true' robot is MODEL with every joint axis tilted and shifted, joint "
        "offsets, tool and markers moved by random errors of the given sizes; its "
        "measurements at random configurations within the joint limits are written as a "
        "measurement CSV."))
    add_model_args(p)
    p.add_argument("-o", "--output", required=True, metavar="DATA.csv",
                   help="measurement CSV to write")
    p.add_argument("--poses", type=int, default=50, metavar="N",
                   help="number of configurations (default 50)")
    p.add_argument("--kind", choices=("position", "pose"), default=None,
                   help="marker positions (laser tracker; default when the model has markers) "
                        "or full tool poses")
    p.add_argument("--markers", metavar="A,B,C",
                   help="markers measured at each configuration (default: all of the model's)")
    p.add_argument("--noise-um", type=float, default=15.0, metavar="A",
                   help="position noise, constant part, µm (default 15)")
    p.add_argument("--noise-um-per-m", type=float, default=6.0, metavar="B",
                   help="position noise per metre from the instrument, µm/m (default 6)")
    p.add_argument("--noise-urad", type=float, default=50.0, metavar="R",
                   help="rotation noise of pose data, µrad (default 50)")
    p.add_argument("--perturb-mm", type=float, default=1.0, metavar="X",
                   help="standard deviation of axis, tool and marker shifts, mm (default 1)")
    p.add_argument("--perturb-deg", type=float, default=0.1, metavar="Y",
                   help="standard deviation of axis and tool tilts and joint offsets, "
                        "degrees (default 0.1)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--truth", metavar="TRUE.yaml",
                   help="also write the hidden true model (.yaml/.json/.urdf)")
    p.set_defaults(func=run)


def simulate(nominal: poecal.RobotModel, *, poses: int, rng: np.random.Generator,
             perturbation: poecal.Perturbation, noise: poecal.TrackerNoise, kind: str,
             markers: list[str] | None) -> tuple[poecal.RobotModel, poecal.Measurements]:
    """The true model and its simulated measurements (shared with ``poecal demo``)."""
    true = poecal.perturb_model(nominal, rng, perturbation)
    q = poecal.random_configurations(nominal, poses, rng, margin=0.05)
    meas = poecal.simulate_measurements(true, q, rng, kind=kind, noise=noise, markers=markers)
    return true, meas


def run(args: argparse.Namespace) -> int:
    model = load_model_arg(args.model, args.base_link, args.tip_link, args.marker_links)
    if args.poses < 1:
        raise DataError(f"must be at least 1, got {args.poses}", where="--poses")
    for name in ("noise_um", "noise_um_per_m", "noise_urad", "perturb_mm", "perturb_deg"):
        v = getattr(args, name)
        if not (0 <= v < float("inf")):
            raise DataError(f"must be a non-negative number, got {v}",
                            where="--" + name.replace("_", "-"))
    kind = args.kind or ("position" if model.markers else "pose")
    markers = None
    if args.markers:
        markers = [m.strip() for m in args.markers.split(",") if m.strip()]
        for m in markers:
            if m not in model.marker_names:
                raise ModelError(f"the model has no marker {m!r} (it has "
                                 f"{', '.join(model.marker_names) or 'none'})",
                                 source=args.model, where="--markers")
    with Outputs([args.model]) as out:
        out.add(args.output)
        out.add(args.truth)
        mm, rad = args.perturb_mm * 1e-3, np.deg2rad(args.perturb_deg)
        true, meas = simulate(
            model, poses=args.poses, rng=np.random.default_rng(args.seed),
            perturbation=poecal.Perturbation(position_m=mm, angle_rad=rad, offset_rad=rad,
                                             marker_m=mm),
            noise=poecal.TrackerNoise(position_m=args.noise_um * 1e-6,
                                      position_per_m=args.noise_um_per_m * 1e-6,
                                      rotation_rad=args.noise_urad * 1e-6),
            kind=kind, markers=markers)
        out.write_measurements(meas, model, args.output)
        if args.truth:
            out.write_model(true, args.truth)
    echo(args, f"wrote {len(meas)} {kind} measurements at {args.poses} configurations to "
               f"{args.output}; nominal error {poecal.validate(model, meas).position_rms * 1e3:.3g}"
               " mm RMS")
    return 0
