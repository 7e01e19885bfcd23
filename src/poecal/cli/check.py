"""``poecal check``: whether a list of configurations, and the moves between them, collide.

Every configuration of JOINTS.csv and every move between two consecutive ones (the
straight line in joint space, checked at steps of at most 2 degrees / 1 cm) is checked
against the cell (its floor and obstacles; without ``--cell``, the base plane) and the
robot itself (:class:`poecal.CellCollision`); what collides is printed with the CSV's
line numbers.  Exit status 0 when all is clear, :data:`COLLIDES` (4) when something
collides (1 is an internal error, 3 analyze's deficient data), 2 for bad input.
"""

from __future__ import annotations

import argparse

import numpy as np

from poecal.cli import arguments
from poecal.cli.context import Console, session
from poecal.cli.options import ModelSource
from poecal.cli.plan import cell

HELP = "check configurations and the moves between them against the cell and the robot"
#: The exit status when a configuration or a move collides.
COLLIDES = 4


def register(sub, common) -> None:
    p = sub.add_parser("check", parents=[common], help=HELP, description=(
        HELP + ": every row of JOINTS.csv (a plan, a program, your own poses: joint "
        "columns, optionally x,y,z,qx,qy,qz,qw as compensate's TARGETS) and every move "
        "between consecutive rows (the joint-space straight line, at steps of at most "
        "2 deg / 1 cm), against the floor (default the base plane) and obstacles of "
        "--cell and the robot's own links. Exit status 0 when all is clear, "
        f"{COLLIDES} when something collides, 2 for bad input."))
    arguments.add_model(p)
    p.add_argument("joints", metavar="JOINTS.csv", help="the configurations, one per row")
    cell.add_cell_options(p)
    p.set_defaults(func=run)


def report(collision, model, q: np.ndarray, lines: np.ndarray, source: str) -> list[str]:
    """What collides, per configuration and per move (CSV line numbers), in words."""
    out = [f"{source}: line {lines[r]}: {'; '.join(f)}"
           for r, f in enumerate(cell.failures(collision.check(model, q), len(q))) if f]
    if len(q) > 1:
        moves = collision.check_moves(model, q[:-1], q[1:])
        out += [f"{source}: move from line {lines[m]} to line {lines[m + 1]}: {'; '.join(f)}"
                for m, f in enumerate(cell.failures(moves, len(q) - 1)) if f]
    return out


def run(args: argparse.Namespace) -> int:
    cells = cell.CellOptions.from_args(args)
    with session(ModelSource.from_args(args), targets=args.joints, outputs=[]) as (inputs, _):
        collision, said = cells.constraint(inputs.model)
        t = inputs.targets
        found = report(collision, inputs.model, t.q, np.asarray(t.rows), t.source)
    n = len(t.q)
    bad_q = sum(1 for line in found if ": move from line " not in line)
    summary = (f"{t.source}: {bad_q} of {n} configurations and {len(found) - bad_q} of "
               f"{max(n - 1, 0)} moves collide" if found else
               f"{t.source}: all {n} configurations and {max(n - 1, 0)} moves are clear")
    Console.from_args(args).echo(said, *found, summary)
    return COLLIDES if found else 0
