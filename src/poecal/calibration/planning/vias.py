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
from poecal.calibration.planning.order import move_times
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
    """The ``2^n - 2`` configurations that take some joints from ``a`` and the others
    from ``b``: through one of them a move becomes two, each driving only some joints
    (the wrist folded first, then the arm swung), a classic way around the robot itself."""
    n = len(a)
    if n > MAX_CORNER_JOINTS:
        return np.empty((0, n))
    masks = ((np.arange(1, (1 << n) - 1)[:, None] >> np.arange(n)) & 1).astype(bool)
    return np.where(masks, b, a)


#: Joints up to which a move's corners (2^n - 2 of them) are tried as vias.
MAX_CORNER_JOINTS = 7


def _detour(model: RobotModel, a: np.ndarray, b: np.ndarray, constraints: Constraints,
            pool: np.ndarray, speeds: np.ndarray, tries: int, batch: int) -> np.ndarray | None:
    """Via configurations ``(m, n)`` whose moves ``a -> v_1 -> ... -> b`` are all allowed,
    or None: a lazy roadmap (Bohlin and Kavraki 2000) over ``a``, ``b``, the move's allowed
    :func:`corners` and the ``tries`` configurations of ``pool`` cheapest for the move,
    each joined to its :data:`NEIGHBOURS` nearest in move time.  The quickest path is
    found first and only its moves checked (``batch`` at most per call); a refused move
    leaves the roadmap and the next quickest path is tried, for :data:`ROUNDS` rounds."""
    c = corners(a, b)
    if len(c):
        c = c[allowed_moves(constraints.check(model, c), len(c))]
    if len(pool):
        cost = move_times(a[None], pool, speeds)[0] + move_times(pool, b[None], speeds)[:, 0]
        pool = pool[np.argsort(cost, kind="stable")[:tries]]
    nodes = np.concatenate([a[None], b[None], c, pool])
    P = len(nodes)
    if P <= 2:
        return None
    W = move_times(nodes, nodes, speeds)
    k = min(NEIGHBOURS, P - 1)
    near = np.argpartition(W + np.diag(np.full(P, np.inf)), k - 1, axis=1)[:, :k]
    i, j = np.repeat(np.arange(P), k), near.ravel()
    i, j = np.minimum(i, j), np.maximum(i, j)
    keep = ~((i == 0) & (j == 1))  # the refused move itself
    edges = np.unique(np.stack([i[keep], j[keep]], axis=1), axis=0)
    alive = np.ones(len(edges), dtype=bool)
    checked = np.zeros(len(edges), dtype=bool)
    for _ in range(ROUNDS):
        e = edges[alive]
        g = csr_matrix((W[e[:, 0], e[:, 1]] + 1e-12, (e[:, 0], e[:, 1])), shape=(P, P))
        dist, pred = dijkstra(g, directed=False, indices=0, return_predecessors=True)
        if not np.isfinite(dist[1]):
            return None
        path = [1]
        while path[-1] != 0:
            path.append(int(pred[path[-1]]))
        path = path[::-1]
        on = [int(np.flatnonzero((edges[:, 0] == min(u, v)) & (edges[:, 1] == max(u, v)))[0])
              for u, v in zip(path[:-1], path[1:])]
        todo = [x for x in on if not checked[x]][:batch]
        if not todo:
            return nodes[path[1:-1]]
        heads, tails = nodes[edges[todo, 0]], nodes[edges[todo, 1]]
        ok = allowed_moves(constraints.check_moves(model, heads, tails), len(todo))
        checked[todo] = True
        alive[np.asarray(todo)[~ok]] = False
    return None


#: Roadmap neighbours per node, and the rounds of path checks, of a move's detour.
NEIGHBOURS = 8
ROUNDS = 40


def route_through(model: RobotModel, q: np.ndarray, constraints: Constraints,
                  pool: np.ndarray, *, speeds: np.ndarray | None = None,
                  start: np.ndarray | None = None, tries: int = 400,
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
            v = _detour(model, a, b, constraints, pool, speeds, tries, batch)
            if v is None:
                blocked.append(len(rows))
                reasons.append(_reason(checks, i))
            else:
                rows.extend(v)
                measure.extend([False] * len(v))
        rows.append(b)
        measure.append(True)
    return Route(np.array(rows).reshape(-1, q.shape[1]), np.array(measure, dtype=bool),
                 tuple(blocked), tuple(reasons), tuple(checks))
