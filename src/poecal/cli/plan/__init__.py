"""``poecal plan``: the configurations to measure, chosen for the accuracy after calibration.

The command (:func:`register`, :func:`run`); its options, checked once, are
:class:`~poecal.cli.plan.options.PlanOptions` (images: :class:`~.options.ViewOptions`).
"""

from __future__ import annotations

import argparse

import poecal
from poecal.cli import arguments, plans
from poecal.cli.context import Console, session, warn
from poecal.cli.options import ModelSource
from poecal.cli.plan import cell
from poecal.cli.plan.options import PlanOptions, ViewOptions, add_motion, add_tracker, add_view
from poecal.cli.plan.sight import SightOptions, add_sight
from poecal.report import json_text

HELP = "choose the configurations to measure (optimal experimental design)"
#: The largest ``--pool``: about 7 minutes and 2.4 GB of candidates (12 kB and 2 ms each).
MAX_POOL = 200_000


def register(sub, common) -> None:
    p = sub.add_parser("plan", parents=[common], help=HELP, description=(
        HELP + ": N configurations within the joint limits (or from --candidates) that "
        "minimize the predicted position error after calibration over the workspace "
        "(I-optimal; or D, O1, O3), chosen by a DETMAX exchange, with the tracker's "
        "constraints. Prints the predicted accuracy of the plan and of as many random "
        "configurations, and how many random ones would do as well."))
    arguments.add_model(p)
    p.add_argument("-n", "--configurations", type=arguments.integer(), required=True, metavar="N",
                   help="number of configurations to plan")
    p.add_argument("-o", "--output", required=True, metavar="PLAN.csv",
                   help="joints-only CSV to write, one row per configuration")
    plans.add_measured(p)
    p.add_argument("--parameters", default="full", choices=poecal.SUBSETS,
                   help="parameter set to identify (default full)")
    p.add_argument("--criterion", default="I", choices=poecal.CRITERIA,
                   help="I: mean predicted position variance over random configurations "
                        "(default); D: log det of the information; O1, O3: observability "
                        "indices (geometric mean, smallest singular value)")
    p.add_argument("--candidates", metavar="JOINTS.csv",
                   help="choose among these configurations (joint columns only) instead of "
                        "random ones")
    p.add_argument("--pool", type=arguments.integer(1, MAX_POOL), default=2000,
                   metavar="C", help="random candidate configurations to choose from, 1 to "
                   f"{MAX_POOL:,} (default 2000; each costs about 2 ms and 12 kB)")
    p.add_argument("--limits-margin", type=arguments.number(), default=0.05, metavar="F",
                   help="stay F of each joint's range away from each limit, 0 <= F < 0.5 "
                        "(default 0.05; joints without limits: revolute ±180 deg)")
    add_tracker(p)
    arguments.add_sigmas(p)
    add_motion(p)
    cell.add_cell_options(p)
    add_sight(p)
    add_view(p)
    p.add_argument("--degrees", action="store_true", help="revolute joints in degrees (_deg)")
    p.add_argument("--seed", type=arguments.integer(), default=0, help="random seed (default 0)")
    p.add_argument("--json", metavar="PATH", help="write the plan and its figures as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    opts, cells, sight, views = (PlanOptions.from_args(args), cell.CellOptions.from_args(args),
                                 SightOptions.from_args(args), ViewOptions.from_args(args))
    with session(ModelSource.from_args(args), joints=args.candidates, camera=views.camera,
                 outputs=[args.output, args.json]) as (inputs, out):
        motion, loaded = opts.motion(inputs.model), cells.loaded_cell()
        collision, said = cells.constraint(inputs.model, loaded)
        seen, sees = sight.kwargs(opts.instrument(), opts.tracker, inputs.model, opts.markers,
                                  collision.robot, loaded, cells.link_radius is not None)
        with plans.option_errors(inputs.model, args.model, args.candidates):
            plan = poecal.plan_configurations(
                inputs.model, opts.n, candidates=inputs.joints, constraints=(collision,),
                **views.kwargs(inputs.model, inputs.target, {**opts.kwargs(), **seen}), **motion)
        out.write_text(args.output, plans.joints_csv(inputs.model, plan.route.q, opts.degrees,
                                                     plan.route.measure))
        if args.json:
            out.write_text(args.json, json_text({**plan.as_dict(),
                                                 "parameter_set": opts.parameters,
                                                 "inputs": inputs.records(),
                                                 "options": {**opts.record(), **cells.record(),
                                                             **sight.record(), **views.record()}}))
    Console.from_args(args).echo(*plans.describe(plan, args.output), said, *sees,
                                 cell.removed_line(plan.stages))
    if (blocked := cell.blocked_warning(plan)) is not None:
        warn(blocked)
    return 0
