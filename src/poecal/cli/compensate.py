"""``poecal compensate``: joint readings that make the real robot do what a program asks."""

from __future__ import annotations

import argparse
import re
from dataclasses import replace

import numpy as np

import poecal
from poecal.cli import arguments
from poecal.cli.context import Console, session, shown, warn
from poecal.cli.options import ModelSource, positive
from poecal.cli.text import angle, length
from poecal.errors import DataError, ModelError

HELP = "compensate a robot program: joint readings at which the calibrated model reaches its poses"
#: A calibration corrects joints by milliradians; a correction this large (degrees) is a
#: flip to another solution branch, not a correction.
DEFAULT_MAX_MOVE_DEG = 5.0
#: Errors of :func:`poecal.compensate` that name a row of its arrays: named as file lines.
_ROW = re.compile(r"(?P<what>T_target|q) row (?P<row>[0-9]+)")
#: ``pose entry K`` (1-based, row-major in the 4x4 matrix) of those errors.
_ENTRY = re.compile(r"^pose entry (?P<k>[0-9]+) is ")


def _entry_words(message: str) -> str:
    """``message`` with a ``pose entry K`` of the 4x4 matrix named as the tool position
    coordinate (``x``, ``y``, ``z``, in m) or the rotation entry it is."""
    m = _ENTRY.match(message)
    if m is None or not 1 <= int(m["k"]) <= 16:
        return message
    r, c = divmod(int(m["k"]) - 1, 4)
    name = (f"position {'xyz'[r]} (m)" if c == 3 and r < 3 else
            f"rotation entry R[{r + 1}][{c + 1}]" if r < 3 else f"bottom-row entry {c + 1}")
    return f"{name} is {message[m.end():]}"


def register(sub, common) -> None:
    p = sub.add_parser("compensate", parents=[common], help=HELP, description=(
        HELP + ". TARGETS.csv holds the program's joint readings (the measurement format's "
        "joint columns) and, optionally, the desired tool poses x, y, z, qx, qy, qz, qw; "
        "without them the desired poses are the nominal model's at those readings. OUT.csv "
        "has the same joint columns (names, units and order as in TARGETS), corrected, with "
        "position_error (m), rotation_error (rad), status and compensated (1, or 0 for a row "
        "not reached, which keeps the program's readings). Rows that cannot be reached are "
        "named; the command then fails unless --allow-unreached. A joint that moves more "
        "than --max-joint-move-deg from the program's reading is warned about (another "
        "solution branch)."))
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
                   help="write the rows that cannot be reached with the program's readings "
                        "unchanged and compensated 0 (with a warning), instead of failing")
    p.add_argument("--max-joint-move-deg", type=arguments.number(0.0, 360.0, above=True),
                   default=DEFAULT_MAX_MOVE_DEG, metavar="D",
                   help="warn when a revolute joint's correction exceeds D degrees: the "
                        "solution is probably on another branch (elbow, wrist flip) than the "
                        f"program's; above 0, at most 360 (default {DEFAULT_MAX_MOVE_DEG:g})")
    p.set_defaults(func=run)


def _unreached(t: poecal.io.Targets, res: poecal.IKResult) -> str:
    bad = res.unreached
    listed = "; ".join(f"line {t.rows[i]}: {res.reasons[i]}" for i in bad[:5])
    more = f"; and {bad.size - 5} more" if bad.size > 5 else ""
    return f"{bad.size} of {len(t.q)} targets not reached: {listed}{more}"


def _flips(t: poecal.io.Targets, res: poecal.IKResult, model: poecal.RobotModel,
           limit_deg: float) -> str | None:
    """The warning for reached rows where a revolute (or helical) joint moved more than
    ``limit_deg`` from the program's reading, or None."""
    turning = np.array([j.type != "prismatic" for j in model.joints])
    move = np.where(turning, np.abs(res.q - t.q), 0.0)
    move[~res.reached] = 0.0
    rows = np.flatnonzero(move.max(axis=1) > np.deg2rad(limit_deg))
    if rows.size == 0:
        return None
    shown_rows = []
    for i in rows[:5]:
        k = int(np.argmax(move[i]))
        shown_rows.append(f"line {t.rows[i]}: joint {model.joints[k].name!r} by "
                          f"{np.rad2deg(move[i, k]):.3g}°")
    more = f"; and {rows.size - 5} more" if rows.size > 5 else ""
    return (f"{t.source}: {rows.size} of {len(t.q)} compensated rows move a joint more than "
            f"{limit_deg:g}° from the program's reading, probably onto another solution "
            f"branch (check them before running the program; --max-joint-move-deg sets the "
            f"limit): {'; '.join(shown_rows)}{more}")


def _compensate(t: poecal.io.Targets, model: poecal.RobotModel,
                nominal: poecal.RobotModel | None, **kw) -> poecal.IKResult:
    """:func:`poecal.compensate`, its errors about a row named as the file's line."""
    try:
        return poecal.compensate(model, t.q, nominal=nominal, targets=t.poses, **kw)
    except DataError as e:
        m = _ROW.fullmatch(e.where or "")
        if m is None or int(m["row"]) >= len(t.rows):
            raise
        what = ("joint readings" if m["what"] == "q" else "desired pose" if t.poses is not None
                else "NOMINAL's tool pose at the joint readings")
        raise DataError(f"{what}: {_entry_words(e.message)}", source=t.source,
                        where=f"line {t.rows[int(m['row'])]}") from None


def run(args: argparse.Namespace) -> int:
    tol_m = positive(args.tolerance_um, "--tolerance-um") * 1e-6
    tol_rad = positive(args.tolerance_urad, "--tolerance-urad") * 1e-6
    source = ModelSource.from_args(args)
    nominal = replace(source, spec=args.nominal) if args.nominal else None
    with session(source, targets=args.targets, nominal=nominal,
                 outputs=[args.output]) as (inputs, out):
        t, model = inputs.targets, inputs.model
        if inputs.nominal is not None and inputs.nominal.n_joints != model.n_joints:
            nom = inputs.nominal
            raise ModelError(f"{nom.n_joints} joints ({', '.join(nom.joint_names)}), the "
                             f"calibrated model {args.model} has {model.n_joints} (and "
                             f"{args.targets} its joint columns); give --nominal the model "
                             "the program was planned on", source=f"--nominal {args.nominal}")
        if t.poses is None and inputs.nominal is None:
            raise DataError("no desired poses (x, y, z, qx, qy, qz, qw columns): give the model "
                            "the program was planned on with --nominal", source=t.source)
        if t.poses is None and args.frame == "world":
            gap = np.linalg.norm(inputs.nominal.base[:3, 3] - model.base[:3, 3])
            if gap > 0.01:
                warn(f"NOMINAL and MODEL place the robot base {gap:.3g} m apart in the "
                     "measurement frame; --frame base takes their robot base frames as one")
        res = _compensate(t, model, inputs.nominal, frame=args.frame, tolerance_m=tol_m,
                          tolerance_rad=tol_rad, unreached="seed")
        if res.unreached.size and not args.allow_unreached:
            raise DataError(_unreached(t, res) + "; use --allow-unreached to write them "
                            "with the program's readings unchanged (compensated 0)",
                            source=t.source)
        flips = _flips(t, res, model, args.max_joint_move_deg)
        out.write(args.output, lambda p, inputs: poecal.io.dump_compensation(t, res, p,
                                                                             inputs=inputs))
    if res.unreached.size:
        warn(f"{t.source}: {_unreached(t, res)} (written with the program's readings "
             "unchanged, compensated 0)")
    if flips:
        warn(flips)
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
