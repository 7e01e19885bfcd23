"""Where a measurement plan may go: joint ranges, the tracker's reach, candidate configurations.

The constraints a tracker campaign has, applied to candidate configurations before
:mod:`poecal.calibration.planning` chooses among them: a margin inside each joint's
range (:func:`joint_bounds`; revolute joints without limits span ``±pi``, prismatic
ones must have limits), and every measured point (the markers, or the tool point of
pose data) within the tracker's range and line-of-sight cone (:class:`Tracker`).
:func:`planned_measurements` turns a plan into the measurements it will give, as
the nominal model predicts them, for :func:`~poecal.calibration.analysis.analyze`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.measurements import Measurements
from poecal.calibration.residuals import marker_points
from poecal.errors import DataError, ModelError
from poecal.kinematics.checks import require_model, require_names
from poecal.kinematics.fk import check_joints, forward_kinematics, marker_positions
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import joint_ranges
from poecal.kinematics.values import MAX_COORDINATE
from poecal.numbers import short

__all__ = ["Tracker", "Stages", "measured_points", "planned_measurements", "joint_bounds",
           "candidate_configurations"]

#: ``(constraint, description, candidates remaining)`` per constraint, in the order applied.
Stages = tuple[tuple[str, str, int], ...]


@dataclass(frozen=True)
class Tracker:
    """Where the instrument stands and what it sees, in the measurement frame.

    Every measured point must lie ``range_m[0]`` to ``range_m[1]`` (m) from
    ``position`` (m) and, with ``cone_axis``, within ``cone_half_angle`` (rad) of
    that viewing direction.
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    range_m: tuple[float, float] = (0.0, float("inf"))
    cone_axis: tuple[float, float, float] | None = None
    cone_half_angle: float = np.pi

    def __post_init__(self) -> None:
        for name, size in (("position", 3), ("range_m", 2), ("cone_axis", 3),
                           ("cone_half_angle", 0)):
            v = getattr(self, name)
            if v is None:
                continue
            try:
                a = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise TypeError(f"Tracker.{name}: expected numbers, got {v!r}") from None
            if a.shape != ((size,) if size else ()):
                raise DataError(f"expected {size or 1} numbers, got shape {a.shape}",
                                where=name.removesuffix("_m").removesuffix("_axis"))
            # the range may be open (MAX = inf); every other value is a finite coordinate
            ok = np.abs(a[:1] if name == "range_m" else a) <= MAX_COORDINATE
            if not ok.all():
                raise DataError(f"expected finite numbers within ±{MAX_COORDINATE:g}, got "
                                f"{a.tolist()}", where=name.removesuffix("_m")
                                .removesuffix("_axis").removesuffix("_half_angle"))
        lo, hi = self.range_m
        if not 0 <= lo < hi:
            raise DataError(f"expected 0 <= MIN < MAX, got {lo:g}, {hi:g}", where="range")
        if self.cone_axis is not None and not np.linalg.norm(self.cone_axis) > 0:
            raise DataError("the viewing direction has zero length", where="cone")
        if not 0 < self.cone_half_angle <= np.pi:
            raise DataError("the half angle must be above 0 and at most 180 degrees, got "
                            f"{short(self.cone_half_angle, 'deg', 6)}", where="cone")

    def checks(self, points: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
        """``(constraint, description, mask (C,))`` for points ``(C, k, 3)``: all k pass."""
        d = points - np.asarray(self.position, float)
        dist = np.linalg.norm(d, axis=-1)
        lo, hi = self.range_m
        out = [("range", f"with every point {lo:g}-{hi:g} m from the tracker",
                np.all((dist >= lo) & (dist <= hi), axis=-1))]
        if self.cone_axis is not None:
            u = np.asarray(self.cone_axis, float) / np.linalg.norm(self.cone_axis)
            inside = (d @ u) >= np.cos(self.cone_half_angle) * np.maximum(dist, 1e-12)
            out.append(("cone", f"with every point within {short(self.cone_half_angle, 'deg', 6)} "
                        "deg of its line of sight", np.all(inside, axis=-1)))
        return out


def measured_points(model: RobotModel, kind: str | None, markers) -> tuple[str, np.ndarray]:
    """The data kind (default: positions if the model has markers) and the measured
    points' indices (``[]`` for poses; ``[-1]``: the tool origin of a model without
    markers); ``markers`` are names, default all of the model's."""
    markers = require_names(markers)
    kind = kind or ("position" if model.markers else "pose")
    if kind not in ("pose", "position"):
        raise DataError(f"kind must be 'pose' or 'position', got {kind!r}", where="kind")
    if kind == "pose":
        if markers:
            raise DataError("markers go with position data, not poses", where="markers")
        return kind, np.zeros(0, dtype=int)
    names = list(markers or model.marker_names)
    for m in names:
        if m not in model.marker_names:
            raise DataError(f"the model has no marker {m!r} (it has "
                            f"{', '.join(model.marker_names) or 'none'})", where="markers")
    return kind, np.array([model.marker_names.index(m) for m in names] or [-1], dtype=int)


def _tool_points(model: RobotModel, idx: np.ndarray) -> np.ndarray:
    """Tool-frame points ``(k, 3)`` of point indices (``-1``, or none: the tool origin)."""
    return marker_points(model, idx if idx.size else np.array([-1])).T


def planned_measurements(model: RobotModel, q: np.ndarray, kind: str | None = None,
                         markers=None) -> Measurements:
    """The measurements a plan ``q`` ``(N, n)`` gives, as the nominal ``model`` predicts.

    ``kind`` defaults to ``"position"`` when the model has markers (every
    configuration measures ``markers``, default all of the model's, one row each),
    else ``"pose"``.  What :func:`~poecal.calibration.analysis.analyze` needs of a plan.
    """
    require_model(model)
    q = check_joints(model, q)
    if q.ndim > 2:
        raise DataError(f"expected an (N, {model.n_joints}) table of joint values (or one "
                        f"configuration), got shape {q.shape}", where="q")
    q = np.atleast_2d(q)
    kind, idx = measured_points(model, kind, markers)
    if kind == "pose":
        return Measurements.from_poses(q, forward_kinematics(model, q, frame="world"))
    x = marker_positions(model, q, _tool_points(model, idx), frame="world").reshape(-1, 3)
    return Measurements.from_positions(np.repeat(q, idx.size, axis=0), x, np.tile(idx, len(q)))


def joint_bounds(model: RobotModel, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Joint ranges less ``margin`` (fraction of each range at each end, ``0 <= margin <
    0.5``; :func:`poecal.kinematics.sampling.joint_ranges`); revolute joints without
    limits span ``±pi``, prismatic ones need limits."""
    if not 0 <= margin < 0.5:
        raise DataError(f"must be at least 0 and below 0.5, got {margin:g}", where="margin")
    for i, j in enumerate(model.joints):
        if j.limits is None and j.type == "prismatic":
            raise ModelError(f"prismatic joint {j.name!r} has no limits: give its limits in "
                             "the model to plan within them", where=f"joints[{i}] ({j.name})")
    return joint_ranges(model, margin)


def candidate_configurations(model: RobotModel, n: int, rng: np.random.Generator, *,
                             margin: float = 0.05, tracker: Tracker | None = None,
                             kind: str | None = None, markers=None,
                             given: np.ndarray | None = None) -> tuple[np.ndarray, Stages]:
    """Candidates ``(C, n_joints)`` and ``(constraint, description, remaining)`` per stage.

    ``given`` candidates are filtered; else batches of ``n`` uniform draws within the
    limits less ``margin`` (at most 10) are filtered until ``n`` survive.  The counts
    are totals over the batches (``"drawn"`` can be a multiple of ``n``); when more
    than ``n`` survive, a last stage ``("pool", ..., n)`` says that the first ``n`` are
    kept, so the last count is always the number of candidates returned.
    """
    _, idx = measured_points(model, kind, markers)
    lo, hi = joint_bounds(model, margin)
    kept: list[np.ndarray] = []
    counts = np.zeros(4, dtype=int)
    for _ in range(1 if given is not None else 10):
        q = np.asarray(given, float) if given is not None else rng.uniform(lo, hi, (n, len(lo)))
        ok = np.all((q >= lo) & (q <= hi), axis=1)
        stages = [("n_candidates", "drawn", len(q)) if given is None else
                  ("candidates", "given", len(q)),
                  ("margin", "within the joint limits less the margin", int(ok.sum()))]
        for name, what, mask in tracker.checks(marker_positions(
                model, q, _tool_points(model, idx), frame="world")) if tracker else ():
            ok &= mask
            stages.append((name, what, int(ok.sum())))
        counts[: len(stages)] += [c for _, _, c in stages]
        kept.append(q[ok])
        if sum(map(len, kept)) >= n:
            break
    q = np.concatenate(kept)
    out = tuple((a, b, int(c)) for (a, b, _), c in zip(stages, counts))
    if given is None and len(q) > n:  # the last batch overshot: the first n are the pool
        q = q[:n]
        out += (("pool", "kept (the pool size)", n),)
    return q, out
