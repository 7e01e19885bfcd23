"""Choosing ``n`` of the candidates of a :class:`~poecal.calibration.planning.design.DesignSpace`.

The exchange is DETMAX (Mitchell, Technometrics 16, 1974): a sequential D-optimal
start (a tiny ridge while ``M`` is singular), then excursions -- add the best ``d``
candidates one at a time, then delete the ``d`` points whose removal hurts least
(or delete first, then add) -- kept when they improve the criterion; after a failed
excursion ``d`` grows, up to ``max_depth``.  ``I`` and ``O3`` start from the
D-optimal design.  A design holds distinct configurations, optionally at least
``min_distance`` apart (Euclidean, revolute joints, rad).
"""

from __future__ import annotations

import numpy as np

from poecal.calibration.planning.design import (
    CRITERIA,
    DesignSpace,
    spd_inverse,
    update_objectives,
)
from poecal.errors import DataError
from poecal.numbers import short

__all__ = ["exchange"]


def _add(space: DesignSpace, design: np.ndarray, criterion: str, min_distance: float,
         ridge: float) -> np.ndarray | None:
    """``design`` and its best allowed candidate (while ``M`` is singular: the best for
    ``log det(M + ridge I)``, the sequential D-optimal start); None if none is allowed."""
    ok = np.ones(len(space.q), dtype=bool)
    ok[design] = False
    if min_distance > 0 and len(design):
        d = space.q[:, None, space.revolute] - space.q[design][None, :, space.revolute]
        ok &= np.all(np.linalg.norm(d, axis=-1) >= min_distance, axis=1)
    cand = np.flatnonzero(ok)
    if not cand.size:
        return None
    M = space.information(design)
    if spd_inverse(M) is None:
        M, criterion = M + ridge * np.eye(space.rank), "D"
    return np.append(design, cand[int(np.argmin(update_objectives(space, M, cand, criterion)))])


def _drop(space: DesignSpace, design: np.ndarray, criterion: str) -> np.ndarray | None:
    scores = update_objectives(space, space.information(design), design, criterion, -1)
    return np.delete(design, int(np.argmin(scores))) if np.isfinite(scores).any() else None


def _excursions(space: DesignSpace, design: np.ndarray, criterion: str, min_distance: float,
                ridge: float, max_depth: int) -> tuple[np.ndarray, int]:
    best = space.objective(space.information(design), criterion)
    depth, accepted = 1, 0
    for _ in range(500):  # a bound; each accepted excursion improves the criterion
        if depth > max_depth:
            break
        improved = False
        for up in (True, False):  # up to n + depth and back, or down to n - depth and back
            trial: np.ndarray | None = design
            for adding in [up] * depth + [not up] * depth:
                trial = (_add(space, trial, criterion, min_distance, ridge) if adding
                         else _drop(space, trial, criterion))
                if trial is None:
                    break
            if trial is None or spd_inverse(space.information(trial)) is None:
                continue
            f = space.objective(space.information(trial), criterion)
            if f < best - 1e-9 * abs(best):
                design, best, improved = trial, f, True
                break
        depth = 1 if improved else depth + 1
        accepted += improved
    return design, accepted


def exchange(space: DesignSpace, n: int, criterion: str = "I", *, min_distance: float = 0.0,
             max_depth: int = 4) -> tuple[np.ndarray, int]:
    """DETMAX (module docstring): ``n`` candidate indices, sorted, and the number of
    excursions that improved the design."""
    if criterion not in CRITERIA:
        raise DataError(f"unknown criterion {criterion!r}; choose {', '.join(CRITERIA)}",
                        where="criterion")
    ridge = 1e-8 * np.trace(space.information(np.arange(len(space.q)))) / len(space.q)
    design = np.zeros(0, dtype=int)
    while len(design) < n:
        design = _add(space, design, "D", min_distance, ridge)
        if design is None:
            raise DataError(f"fewer than {n} of the {len(space.q)} candidates are at least "
                            f"{short(min_distance, 'deg', 6)} deg apart", where="min_distance")
    if spd_inverse(space.information(design)) is None:
        reached = np.linalg.matrix_rank(space.information(design), hermitian=True)
        raise DataError(f"{n} configurations determine only {reached} of the {space.rank} "
                        "identifiable parameters; plan more", where="n")
    accepted = 0
    for crit in ("D",) + ((criterion,) if criterion in ("I", "O3") else ()):
        design, k = _excursions(space, design, crit, min_distance, ridge, max_depth)
        accepted += k
    return np.sort(design), accepted
