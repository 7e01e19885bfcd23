"""The order to drive a plan in: the least total move time.

A move from configuration ``a`` to ``b`` takes ``max_i |b_i - a_i| / vmax_i`` (every
joint at its speed limit, the slowest joint setting the time; synchronous
point-to-point motion without the ramps): :func:`move_times`.  The speeds are the
model's (:attr:`RobotModel.max_speeds`, from a URDF's ``<limit velocity>`` or a model
file's ``max_speed``) or given (:func:`joint_speeds`).

:func:`drive_order` orders the configurations as an open path (the robot does not
return to where it started), from a start configuration (the robot's current one)
when given: exact (Held-Karp dynamic programming over subsets) up to
:data:`EXACT_UP_TO` configurations, else the nearest-neighbour path from the start (or
from every configuration, without one) improved by 2-opt (reverse a stretch) and
Or-opt (move a stretch of 1 to 3 elsewhere, either way round) until neither shortens
it.  Deterministic: ties go to the lowest index.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics.model import RobotModel

__all__ = ["joint_speeds", "move_times", "path_time", "drive_order", "middle_turn",
           "turn_variants", "EXACT_UP_TO"]

#: Up to this many configurations the order is the exact optimum (Held-Karp).
EXACT_UP_TO = 9


def joint_speeds(model: RobotModel, speeds: ArrayLike | None = None) -> np.ndarray:
    """The joints' speed limits ``(n,)`` (rad/s; m/s prismatic): ``speeds`` (one value
    for every joint, or one per joint) if given, else the model's.  A DataError names
    ``--joint-speed-deg-s`` when a joint's speed is known from neither."""
    n = model.n_joints
    if speeds is None:
        v = model.max_speeds
        unknown = [name for name, x in zip(model.joint_names, v) if np.isnan(x)]
        if unknown:
            raise DataError(f"the model has no speed limit for joint{'s' * (len(unknown) > 1)} "
                            f"{', '.join(unknown)}; give the joint speeds "
                            "(--joint-speed-deg-s V or one value per joint)",
                            where="joint_speeds")
        return v
    v = np.asarray(speeds, dtype=float).reshape(-1)
    if v.size == 1:
        v = np.full(n, v[0])
    if v.size != n:
        raise DataError(f"expected 1 or {n} joint speeds, got {v.size}", where="joint_speeds")
    if not np.all(np.isfinite(v) & (v > 0)):
        raise DataError(f"joint speeds must be positive and finite, got {v.tolist()}",
                        where="joint_speeds")
    return v


def middle_turn(model: RobotModel, q: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> np.ndarray:
    """``q`` ``(..., n)`` with every revolute joint at the angle a whole number of turns
    away that is nearest the middle of its range ``[lo, hi]`` (rad) and inside it: the same
    poses, but no move spins a joint a turn further than it must (a joint of a UR arm
    spans two turns, so a random configuration's 4.7 rad is also -1.6 rad)."""
    q = np.array(q, dtype=float)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    turn = 2 * np.pi
    for i, joint in enumerate(model.joints):
        if joint.type != "revolute" or not hi[i] - lo[i] >= turn:
            continue
        mid = 0.5 * (lo[i] + hi[i])
        x = q[..., i] - turn * np.round((q[..., i] - mid) / turn)
        x = np.where(x < lo[i], x + turn, np.where(x > hi[i], x - turn, x))
        q[..., i] = np.where((x >= lo[i]) & (x <= hi[i]), x, q[..., i])
    return q


def turn_variants(model: RobotModel, x: ArrayLike, lo: ArrayLike, hi: ArrayLike,
                  limit: int = 64) -> np.ndarray:
    """``(k, n)``: the configuration ``x`` ``(n,)`` first, then the same pose with revolute
    joints whole turns away inside their ranges ``[lo, hi]`` (at most ``limit`` in all,
    the fewest turned joints first): a UR arm's shoulder reaches 180 degrees back through
    "up" only as -180."""
    x = np.asarray(x, dtype=float)
    options = []
    for i, joint in enumerate(model.joints):
        alts = []
        if joint.type == "revolute":
            alts = [x[i] + k * 2 * np.pi for k in (-1, 1, -2, 2)
                    if lo[i] <= x[i] + k * 2 * np.pi <= hi[i]]
        options.append(alts)
    out = [x]
    for count in range(1, len(x) + 1):
        for combo in itertools.combinations(range(len(x)), count):
            if not all(options[i] for i in combo):
                continue
            for values in itertools.product(*(options[i] for i in combo)):
                v = x.copy()
                v[list(combo)] = values
                out.append(v)
                if len(out) >= limit:
                    return np.array(out)
    return np.array(out)


def move_times(a: ArrayLike, b: ArrayLike, speeds: np.ndarray) -> np.ndarray:
    """``max_i |b_i - a_i| / speeds_i`` (s) for every pair: ``a`` ``(m, n)``, ``b`` ``(k, n)``
    -> ``(m, k)``; for ``(n,)`` and ``(n,)``, a scalar array."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.max(np.abs(a[..., :, None, :] - b[..., None, :, :]) / speeds, axis=-1) \
        if a.ndim == 2 else np.max(np.abs(b - a) / speeds, axis=-1)


def path_time(q: ArrayLike, speeds: np.ndarray, start: ArrayLike | None = None) -> float:
    """Total move time (s) of driving ``q`` ``(N, n)`` in its order, from ``start``."""
    q = np.asarray(q, float)
    pts = q if start is None else np.vstack([np.asarray(start, float)[None], q])
    return float(np.sum(np.max(np.abs(np.diff(pts, axis=0)) / speeds, axis=1)))


def drive_order(q: ArrayLike, speeds: np.ndarray, start: ArrayLike | None = None, *,
                refused: np.ndarray | None = None, refused_start: np.ndarray | None = None
                ) -> np.ndarray:
    """The order ``(N,)`` of the rows of ``q`` ``(N, n)`` with the least total move time
    (module docstring), from ``start`` ``(n,)`` when given.

    ``refused`` ``(N, N)`` (bool) marks moves not to drive (``refused_start`` ``(N,)`` the
    moves from ``start``): each costs more than any path of allowed moves, so the order
    uses as few of them as it finds."""
    q = np.asarray(q, float)
    N = len(q)
    if N <= 1:
        return np.arange(N)
    D = move_times(q, q, speeds)
    s = None if start is None else move_times(np.asarray(start, float)[None], q, speeds)[0]
    if refused is not None or refused_start is not None:
        penalty = (float(D.max()) + (0.0 if s is None else float(s.max())) + 1.0) * (N + 1)
        if refused is not None:
            D = D + penalty * np.asarray(refused, dtype=bool)
        if s is not None and refused_start is not None:
            s = s + penalty * np.asarray(refused_start, dtype=bool)
    if N <= EXACT_UP_TO:
        return _held_karp(D, s)
    # a fixed head node N: the start (times s), or none (times 0: the path starts anywhere)
    Dh = np.zeros((N + 1, N + 1))
    Dh[:N, :N] = D
    if s is not None:
        Dh[N, :N] = Dh[:N, N] = s
    firsts = ([int(np.argmin(s))] if s is not None else
              range(N) if N <= 20 else np.linspace(0, N - 1, 10).astype(int).tolist())
    paths = [_improve([N, *_nearest(D, int(k))], Dh) for k in firsts]
    best = min(paths, key=lambda p: (_cost(p, Dh), p))
    return np.array(best[1:])


def _cost(path: list[int], D: np.ndarray) -> float:
    p = np.asarray(path)
    return float(D[p[:-1], p[1:]].sum())


def _held_karp(D: np.ndarray, s: np.ndarray | None) -> np.ndarray:
    """Exact least-time open path over all the nodes, from ``s``'s start when given:
    ``best[mask, j]`` is the least time visiting ``mask`` ending at ``j``."""
    N = len(D)
    full = (1 << N) - 1
    best = np.full((1 << N, N), np.inf)
    came = np.full((1 << N, N), -1, dtype=int)
    for j in range(N):
        best[1 << j, j] = 0.0 if s is None else s[j]
    bits = 1 << np.arange(N)
    for mask in range(1, full + 1):
        inside = (mask & bits) != 0
        if inside.sum() < 2:
            continue
        for j in np.flatnonzero(inside):
            prev = mask ^ (1 << j)
            cand = best[prev] + D[:, j]
            cand[~((prev & bits) != 0)] = np.inf
            k = int(np.argmin(cand))
            best[mask, j], came[mask, j] = cand[k], k
    j, mask, out = int(np.argmin(best[full])), full, []
    while j >= 0:
        out.append(j)
        mask, j = mask ^ (1 << j), int(came[mask, j])
    return np.array(out[::-1])


def _nearest(D: np.ndarray, first: int) -> list[int]:
    """The nearest-neighbour path from ``first``."""
    left = np.ones(len(D), dtype=bool)
    path = [first]
    left[first] = False
    while left.any():
        d = np.where(left, D[path[-1]], np.inf)
        path.append(int(np.argmin(d)))
        left[path[-1]] = False
    return path


def _improve(path: list[int], D: np.ndarray) -> list[int]:
    """2-opt and Or-opt moves on the open path from its fixed head ``path[0]`` until none
    shortens it (the best move of each stretch start, in index order; ``D`` symmetric)."""
    p = list(path)
    while _two_opt(p, D) or _or_opt(p, D):
        pass
    return p


_EPS = 1e-12


def _two_opt(p: list[int], D: np.ndarray) -> bool:
    """Reverse ``p[i..j]`` if that shortens the path; True if it did."""
    M = len(p)
    a = np.asarray(p)
    for i in range(1, M - 1):
        j = np.arange(i + 1, M)
        nxt = np.append(a[j[:-1] + 1], -1)
        has = nxt >= 0
        delta = D[a[i - 1], a[j]] - D[a[i - 1], a[i]]
        delta += np.where(has, D[a[i], nxt] - D[a[j], nxt], 0.0)
        k = int(np.argmin(delta))
        if delta[k] < -_EPS:
            p[i:j[k] + 1] = p[i:j[k] + 1][::-1]
            return True
    return False


def _or_opt(p: list[int], D: np.ndarray) -> bool:
    """Move a stretch of 1 to 3 elsewhere (either way round) if that shortens the path."""
    M = len(p)
    for length in (1, 2, 3):
        for i in range(1, M - length + 1):
            seg = p[i:i + length]
            rest = p[:i] + p[i + length:]
            b = p[i + length] if i + length < M else None
            gain = D[p[i - 1], seg[0]] + (0.0 if b is None else
                                          D[seg[-1], b] - D[p[i - 1], b])
            r = np.asarray(rest)
            c = r
            d = np.append(r[1:], -1)
            has = d >= 0
            old = np.where(has, D[c, d], 0.0)
            fwd = D[c, seg[0]] + np.where(has, D[seg[-1], d], 0.0) - old
            rev = D[c, seg[-1]] + np.where(has, D[seg[0], d], 0.0) - old
            fwd[i - 1] = np.inf  # back where it was
            if length == 1:
                rev[i - 1] = np.inf
            add = np.minimum(fwd, rev)
            k = int(np.argmin(add))
            if add[k] - gain < -_EPS:
                put = seg if fwd[k] <= rev[k] else seg[::-1]
                p[:] = rest[:k + 1] + put + rest[k + 1:]
                return True
    return False
