"""The drive order that avoids the moves the constraints refuse, asking only about the
moves it considers.

Checking every pair of ``N`` planned configurations costs ``N (N - 1) / 2`` move checks
(the cell's: tens of collision queries each).  :func:`safe_order` asks lazily instead:
it orders the plan for the least move time (:func:`~poecal.calibration.planning.order.
drive_order`), checks the moves of that order it has not checked yet, marks the refused
ones (each then costs more than any path of allowed moves) and orders again, until an
order uses no move it has not checked, or ``rounds`` are done.  A straight move is
refused or allowed both ways (the cell, self-collision), so a pair is checked once.
The moves an order still has to refuse are for :func:`~poecal.calibration.planning.vias.
route_through`.
"""

from __future__ import annotations

import numpy as np

from poecal.calibration.planning.constraints import Constraints
from poecal.calibration.planning.order import drive_order
from poecal.calibration.planning.vias import allowed_moves
from poecal.kinematics.model import RobotModel

__all__ = ["safe_order", "ROUNDS"]

#: Orders tried at most (each checks only the moves it uses that no order before did).
ROUNDS = 8


def safe_order(model: RobotModel, q: np.ndarray, constraints: Constraints,
               speeds: np.ndarray, start: np.ndarray | None = None,
               rounds: int = ROUNDS) -> np.ndarray:
    """The order ``(N,)`` of the rows of ``q`` ``(N, n)`` with the least move time among
    the orders found using the fewest refused moves (module docstring)."""
    q = np.asarray(q, dtype=float)
    N = len(q)
    known: dict[tuple[int, int], bool] = {}  # (i, j), i < j; (-1, j): from start
    order = drive_order(q, speeds, start)
    for _ in range(rounds):
        edges = [(-1, int(order[0]))] if start is not None and N else []
        edges += [tuple(sorted((int(a), int(b)))) for a, b in zip(order[:-1], order[1:])]
        new = [e for e in edges if e not in known]
        if not new:
            break
        heads = np.array([np.asarray(start, float) if i < 0 else q[i] for i, _ in new])
        tails = q[[j for _, j in new]]
        ok = allowed_moves(constraints.check_moves(model, heads, tails), len(new))
        known.update(zip(new, ok.tolist()))
        if ok.all():
            break
        refused = np.zeros((N, N), dtype=bool)
        refused_start = np.zeros(N, dtype=bool)
        for (i, j), good in known.items():
            if not good:
                if i < 0:
                    refused_start[j] = True
                else:
                    refused[i, j] = refused[j, i] = True
        order = drive_order(q, speeds, start, refused=refused, refused_start=refused_start)
    return order
