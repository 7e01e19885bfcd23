"""Via configurations: making every move of a plan allowed, or saying which is not.

A plan is driven as straight lines in joint space between consecutive configurations.
Where the constraints refuse such a move (:meth:`Constraints.check_moves`: the cell,
self-collision), :func:`route_through` puts one via configuration between its ends: the
allowed configuration of ``pool`` (the candidates the constraints already kept) with the
least move time ``a -> v -> b`` whose two moves are both allowed.  The candidates are
tried cheapest first, ``batch`` at a time, at most ``tries`` of them per move, so a
blocked move costs a bounded number of move checks.  A move no via repairs stays in
the route and is named in :attr:`Route.blocked`: the planner warns about it, it never
hides it.  Vias are driven, not measured (the plan file's ``measure`` column is 0 on
them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.planning.constraints import Check, Constraints
from poecal.calibration.planning.order import move_times
from poecal.kinematics.model import RobotModel

__all__ = ["Route", "route_through", "allowed_moves"]


@dataclass(frozen=True, eq=False)
class Route:
    """The configurations to drive, in order, measured ones and vias.

    Attributes
    ----------
    q : ndarray, shape (M, n)
        Every configuration to drive to (rad; m for prismatic joints), in order; the
        start configuration is not in it.
    measure : ndarray of bool, shape (M,)
        True where the configuration is measured, False on a via.
    blocked : tuple of int
        Rows of ``q`` whose move into them (from the row before, or from the start for
        row 0) the constraints still refuse: no via of the pool repaired it.
    reasons : tuple of str
        For each blocked row, the first refusing check and its detail (e.g.
        ``"collision: forearm_link and floor"``).
    """

    q: np.ndarray
    measure: np.ndarray
    blocked: tuple[int, ...] = ()
    reasons: tuple[str, ...] = ()

    @property
    def n_vias(self) -> int:
        return int(np.count_nonzero(~self.measure))


def allowed_moves(checks: tuple[Check, ...], rows: int) -> np.ndarray:
    """``(rows,)``: the moves every one of ``checks`` allows (all when there are none)."""
    ok = np.ones(rows, dtype=bool)
    for c in checks:
        ok &= c.passed
    return ok


def _reason(checks: tuple[Check, ...], row: int) -> str:
    for c in checks:
        if not c.passed[row]:
            detail = "" if c.detail is None else str(c.detail[row])
            return f"{c.name}: {detail}" if detail else c.name
    return ""


def _via(model: RobotModel, a: np.ndarray, b: np.ndarray, constraints: Constraints,
         pool: np.ndarray, speeds: np.ndarray, tries: int, batch: int) -> np.ndarray | None:
    """The cheapest configuration of ``pool`` both of whose moves ``a -> v -> b`` are
    allowed, among its ``tries`` cheapest; None if there is none."""
    cost = move_times(a[None], pool, speeds)[0] + move_times(pool, b[None], speeds)[:, 0]
    order = np.argsort(cost, kind="stable")[:tries]
    for i in range(0, len(order), batch):
        v = pool[order[i:i + batch]]
        k = len(v)
        ok = allowed_moves(constraints.check_moves(model, np.repeat(a[None], k, 0), v), k)
        ok &= allowed_moves(constraints.check_moves(model, v, np.repeat(b[None], k, 0)), k)
        if ok.any():
            return v[int(np.argmax(ok))]
    return None


def route_through(model: RobotModel, q: np.ndarray, constraints: Constraints,
                  pool: np.ndarray, *, speeds: np.ndarray | None = None,
                  start: np.ndarray | None = None, tries: int = 64,
                  batch: int = 16) -> Route:
    """The route driving ``q`` ``(N, n)`` in its order (from ``start`` when given) with a
    via from ``pool`` ``(C, n)`` in every move ``constraints`` refuse.

    ``speeds`` ``(n,)`` (rad/s; m/s prismatic) price a via by its move time; without
    them every joint counts at 1 rad/s (the largest joint motion).  ``tries`` bounds the
    vias checked per blocked move (cheapest first, ``batch`` per call of the move
    checks).
    """
    q = np.asarray(q, dtype=float)
    pool = np.asarray(pool, dtype=float).reshape(-1, q.shape[1])
    speeds = np.ones(q.shape[1]) if speeds is None else np.asarray(speeds, dtype=float)
    heads = q[:-1] if start is None else np.vstack([np.asarray(start, dtype=float), q[:-1]])
    tails = q[1:] if start is None else q
    if len(q) == 0:
        return Route(q.copy(), np.zeros(0, dtype=bool))
    checks = constraints.check_moves(model, heads, tails)
    ok = allowed_moves(checks, len(tails))
    rows = [q[0]] if start is None else []
    measure = [True] if start is None else []
    blocked: list[int] = []
    reasons: list[str] = []
    for i, (a, b) in enumerate(zip(heads, tails)):
        if not ok[i]:
            v = _via(model, a, b, constraints, pool, speeds, tries, batch)
            if v is None:
                blocked.append(len(rows))
                reasons.append(_reason(checks, i))
            else:
                rows.append(v)
                measure.append(False)
        rows.append(b)
        measure.append(True)
    return Route(np.array(rows).reshape(-1, q.shape[1]), np.array(measure, dtype=bool),
                 tuple(blocked), tuple(reasons))
