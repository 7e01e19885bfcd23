"""Via configurations: making every move of a plan allowed, or saying which is not.

A plan is driven as straight lines in joint space between consecutive configurations.
Where the constraints refuse such a move (:meth:`Constraints.check_moves`: the cell,
self-collision), :func:`route_through` drives around it through via configurations: the
quickest path of allowed moves on a lazy roadmap (Bohlin and Kavraki 2000) whose nodes
are the move's ends, its corners (:func:`corners`: some joints at one end's values, the
others at the other's, which the configuration checks allow) and the ``tries``
configurations of ``pool`` (the candidates the constraints already kept) cheapest for
the move.  Only the moves of the path being tried are checked, so a refused move costs a
bounded number of move checks (:data:`ROUNDS` paths at most).  A move no path repairs
stays in the route and is named in :attr:`Route.blocked`: the planner warns about it, it
never hides it.  Vias are driven, not measured (the plan file's ``measure`` column is 0
on them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from poecal.calibration.planning.constraints import Check, Constraints
from poecal.calibration.planning.order import move_times, turn_variants
from poecal.kinematics.model import RobotModel

__all__ = ["Route", "route_through", "allowed_moves", "corners", "MAX_CORNER_JOINTS"]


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
    direct : tuple of Check
        The constraints' verdicts on the straight moves between consecutive planned
        configurations, before any via (from the start first, when there is one).
    """

    q: np.ndarray
    measure: np.ndarray
    blocked: tuple[int, ...] = ()
    reasons: tuple[str, ...] = ()
    direct: tuple[Check, ...] = ()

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


def corners(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The configurations (``2^n - 2`` at most, distinct, neither ``a`` nor ``b``) that
    take some joints from ``a`` and the others from ``b``: through one of them a move
    becomes two, each driving only some joints (the wrist folded first, then the arm
    swung), a classic way around the robot itself."""
    n = len(a)
    if n > MAX_CORNER_JOINTS:
        return np.empty((0, n))
    masks = ((np.arange(1, (1 << n) - 1)[:, None] >> np.arange(n)) & 1).astype(bool)
    out = np.unique(np.where(masks, b, a), axis=0)  # joints a and b share: fewer corners
    return out[~(np.all(out == a, axis=1) | np.all(out == b, axis=1))]


#: Joints up to which a move's corners (2^n - 2 of them) are tried as vias.
MAX_CORNER_JOINTS = 7


def _detour(model: RobotModel, a: np.ndarray, targets: np.ndarray, constraints: Constraints,
            pool: np.ndarray, speeds: np.ndarray, tries: int, batch: int
            ) -> tuple[np.ndarray, int] | None:
    """Via configurations ``(m, n)`` whose moves ``a -> v_1 -> ... -> b`` are all allowed,
    and which of ``targets`` ``(T, n)`` (the same pose: ``b = targets[0]`` and its
    :func:`~poecal.calibration.planning.order.turn_variants`) ``b`` is; or None: a lazy
    roadmap (Bohlin and Kavraki 2000) over ``a``, ``b``, the move's allowed
    :func:`corners` and the ``tries`` configurations of ``pool`` cheapest for the move,
    each joined to its :data:`NEIGHBOURS` nearest in move time (the ends to
    :data:`END_NEIGHBOURS`).  The quickest path is
    found first and only its moves checked (``batch`` at most per call); a refused move
    leaves the roadmap and the next quickest path is tried, for :data:`ROUNDS` rounds."""
    b, T = targets[0], len(targets)
    c = corners(a, b)
    if len(c):
        c = c[allowed_moves(constraints.check(model, c), len(c))]
    if len(pool):
        cost = move_times(a[None], pool, speeds)[0] + move_times(pool, b[None], speeds)[:, 0]
        pool = pool[np.argsort(cost, kind="stable")[:tries]]
    nodes = np.concatenate([a[None], targets, c, pool])
    P = len(nodes)
    if P <= 2:
        return None
    W = move_times(nodes, nodes, speeds)
    k = min(NEIGHBOURS, P - 1)
    near = np.argpartition(W + np.diag(np.full(P, np.inf)), k - 1, axis=1)[:, :k]
    i, j = np.repeat(np.arange(P), k), near.ravel()
    ends = min(END_NEIGHBOURS, P - 1)  # the move's ends reach further: they may sit tight
    far = np.argsort(W[:T + 1] + np.diag(np.full(P, np.inf))[:T + 1], axis=1,
                     kind="stable")[:, :ends]
    i = np.concatenate([i, np.repeat(np.arange(T + 1), ends)])
    j = np.concatenate([j, far.ravel()])
    i, j = np.minimum(i, j), np.maximum(i, j)
    keep = ~((i == 0) & (j == 1)) & ~((i >= 1) & (j <= T))  # the refused move; b to b
    edges = np.unique(np.stack([i[keep], j[keep]], axis=1), axis=0)
    alive = np.ones(len(edges), dtype=bool)
    checked = np.zeros(len(edges), dtype=bool)
    for _ in range(ROUNDS):
        e = edges[alive]
        g = csr_matrix((W[e[:, 0], e[:, 1]] + 1e-12, (e[:, 0], e[:, 1])), shape=(P, P))
        dist, pred = dijkstra(g, directed=False, indices=0, return_predecessors=True)
        end = 1 + int(np.argmin(dist[1:T + 1]))
        if not np.isfinite(dist[end]):
            return None
        path = [end]
        while path[-1] != 0:
            path.append(int(pred[path[-1]]))
        path = path[::-1]
        on = [int(np.flatnonzero((edges[:, 0] == min(u, v)) & (edges[:, 1] == max(u, v)))[0])
              for u, v in zip(path[:-1], path[1:])]
        todo = [x for x in on if not checked[x]][:batch]
        if not todo:
            return nodes[path[1:-1]], end - 1
        heads, tails = nodes[edges[todo, 0]], nodes[edges[todo, 1]]
        ok = allowed_moves(constraints.check_moves(model, heads, tails), len(todo))
        checked[todo] = True
        alive[np.asarray(todo)[~ok]] = False
    return None


#: Roadmap neighbours per node (and of the move's two ends), and the rounds of path
#: checks, of a move's detour.
NEIGHBOURS = 8
END_NEIGHBOURS = 64
ROUNDS = 60


def route_through(model: RobotModel, q: np.ndarray, constraints: Constraints,
                  pool: np.ndarray, *, speeds: np.ndarray | None = None,
                  start: np.ndarray | None = None, bounds: tuple | None = None,
                  tries: int = 400, batch: int = 16) -> Route:
    """The route driving ``q`` ``(N, n)`` in its order (from ``start`` when given) around
    every move ``constraints`` refuse, through vias (module docstring).

    ``speeds`` ``(n,)`` (rad/s; m/s prismatic) price the moves; without them every joint
    counts at 1 rad/s (the largest joint motion).  With the joint ``bounds`` ``(lo, hi)``
    a detour may end at the planned pose with revolute joints whole turns away (the
    route's measured row is then that one).  ``tries`` bounds the pool configurations in
    a move's roadmap, ``batch`` the moves checked per call.
    """
    q = np.asarray(q, dtype=float)
    pool = np.asarray(pool, dtype=float).reshape(-1, q.shape[1])
    speeds = np.ones(q.shape[1]) if speeds is None else np.asarray(speeds, dtype=float)
    if len(q) == 0:
        return Route(q.copy(), np.zeros(0, dtype=bool))
    heads = q[:-1] if start is None else np.vstack([np.asarray(start, dtype=float), q[:-1]])
    tails = q[1:] if start is None else q
    checks = constraints.check_moves(model, heads, tails)
    ok = allowed_moves(checks, len(tails))
    rows = [q[0]] if start is None else []
    measure = [True] if start is None else []
    blocked: list[int] = []
    reasons: list[str] = []
    for i, (a, b) in enumerate(zip(heads, tails)):
        if rows and not np.array_equal(rows[-1], a):
            a = rows[-1]  # the previous detour ended a whole turn away: check from there
            now = constraints.check_moves(model, a[None], b[None])
            ok[i] = allowed_moves(now, 1)[0]
            why = (now, 0)
        else:
            why = (checks, i)
        if not ok[i]:
            targets = b[None] if bounds is None else turn_variants(model, b, *bounds)
            found = _detour(model, a, targets, constraints, pool, speeds, tries, batch)
            if found is None:
                blocked.append(len(rows))
                reasons.append(_reason(*why))
            else:
                v, t = found
                rows.extend(v)
                measure.extend([False] * len(v))
                b = targets[t]
        rows.append(b)
        measure.append(True)
    return Route(np.array(rows).reshape(-1, q.shape[1]), np.array(measure, dtype=bool),
                 tuple(blocked), tuple(reasons), tuple(checks))
