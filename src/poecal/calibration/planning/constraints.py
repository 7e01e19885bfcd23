"""What a plan must respect: pluggable checks on candidate configurations and on moves.

A :class:`Constraint` has a ``name`` and answers two questions on a batch, each with
one :class:`Check` per reason it tests (a name, what passing means in words, a mask):

* ``check(model, q)``: which of the configurations ``q`` ``(C, n)`` it allows;
* ``check_moves(model, q_from, q_to)``: which of the moves ``q_from[i] -> q_to[i]``
  (each ``(M, n)``; the straight line in joint space) it allows.  The default: nothing
  to check, ``()``.

A verdict on one row depends on that row alone, so the planner may ask about any
subset.  Today's constraints look at configurations only: :class:`JointLimits` (the
ranges are a box, which holds the straight line between two of its points),
:class:`TrackerRange` and :class:`TrackerCone` (the instrument sees the configurations
measured, not the moves).  The floor and obstacles of the cell and self-collision
plug in here the same way (:class:`~poecal.calibration.planning.collision.CellCollision`),
checking moves too (sampled along the line); its :attr:`Check.detail` names what
collides; the tracker's line of sight is to come.  :class:`Condition`
makes a constraint of a function.  :class:`Constraints` applies a sequence of them,
each to the candidates the ones before it left, and counts what each reason removes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from poecal.errors import DataError
from poecal.kinematics.checks import type_error
from poecal.kinematics.fk import marker_positions
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import joint_ranges
from poecal.kinematics.values import MAX_COORDINATE
from poecal.numbers import short

__all__ = ["Check", "Constraint", "Constraints", "JointLimits", "Tracker", "TrackerRange",
           "TrackerCone", "Condition", "Stages"]

#: A standard 1.5" SMR's acceptance half angle (degrees): the default of
#: :attr:`Tracker.acceptance_angle` (:mod:`~poecal.calibration.planning.sight`).
ACCEPTANCE_DEG = 30.0

#: ``(constraint, description, candidates remaining)`` per constraint, in the order applied.
Stages = tuple[tuple[str, str, int], ...]


@dataclass(frozen=True, eq=False)
class Check:
    """One reason's verdict on a batch of configurations (or of moves).

    Attributes
    ----------
    name : str
        The reason, e.g. ``"range"``; errors about it name it in ``where``.
    description : str
        What passing means, e.g. ``"with every point 1.5-6 m from the tracker"``.
    passed : ndarray of bool, shape (C,)
        Which rows pass.
    detail : ndarray of str, shape (C,), or None
        What failed in each row that failed (``""`` where it passed), e.g. which link
        meets which obstacle; None when the name says it all.
    """

    name: str
    description: str
    passed: np.ndarray
    detail: np.ndarray | None = None

    def __post_init__(self) -> None:
        passed = np.asarray(self.passed)
        if passed.dtype != bool or passed.ndim != 1:
            raise TypeError(f"check {self.name!r}: expected a 1-D boolean mask, got "
                            f"{passed.dtype} of shape {passed.shape}")
        object.__setattr__(self, "passed", passed)
        if self.detail is not None:
            detail = np.asarray(self.detail, dtype=str)
            if detail.shape != passed.shape:
                raise TypeError(f"check {self.name!r}: {detail.size} details for "
                                f"{passed.size} rows")
            object.__setattr__(self, "detail", detail)


@runtime_checkable
class Constraint(Protocol):
    """A check on candidate configurations and on the moves between them (module
    docstring); subclass it to inherit :meth:`check_moves`'s default."""

    name: str

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        """One :class:`Check` per reason on the configurations ``q`` ``(C, n)``."""
        ...

    def check_moves(self, model: RobotModel, q_from: np.ndarray,
                    q_to: np.ndarray) -> tuple[Check, ...]:
        """One :class:`Check` per reason on the moves ``q_from -> q_to`` (each ``(M, n)``);
        ``()``: nothing to check."""
        return ()


@dataclass(frozen=True)
class JointLimits(Constraint):
    """Every joint ``margin`` (a fraction of its range, at each end) inside its limits
    (:func:`~poecal.kinematics.sampling.joint_ranges`: ``±pi`` rad, ``±0.5`` m without
    limits); no move between two allowed configurations leaves them."""

    margin: float = 0.0
    name: ClassVar[str] = "margin"

    def __post_init__(self) -> None:
        if not 0 <= self.margin < 0.5:
            raise DataError(f"must be at least 0 and below 0.5, got {self.margin:g}",
                            where="margin")

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        lo, hi = joint_ranges(model, self.margin)
        return (Check(self.name, "within the joint limits less the margin",
                      np.all((q >= lo) & (q <= hi), axis=1)),)


@dataclass(frozen=True)
class Tracker:
    """Where the instrument stands and what it sees, in the measurement frame.

    Every measured point must lie ``range_m[0]`` to ``range_m[1]`` (m) from
    ``position`` (m) and, with ``cone_axis``, within ``cone_half_angle`` (rad) of
    that viewing direction; every reflector with a normal must face it within
    ``acceptance_angle`` (rad, :mod:`~poecal.calibration.planning.sight`).
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    range_m: tuple[float, float] = (0.0, float("inf"))
    cone_axis: tuple[float, float, float] | None = None
    cone_half_angle: float = np.pi
    acceptance_angle: float = float(np.deg2rad(ACCEPTANCE_DEG))

    def __post_init__(self) -> None:
        for name, size in (("position", 3), ("range_m", 2), ("cone_axis", 3),
                           ("cone_half_angle", 0), ("acceptance_angle", 0)):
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
                                .removesuffix("_axis").removesuffix("_half_angle")
                                .removesuffix("_angle"))
        lo, hi = self.range_m
        if not 0 <= lo < hi:
            raise DataError(f"expected 0 <= MIN < MAX, got {lo:g}, {hi:g}", where="range")
        if self.cone_axis is not None and not np.linalg.norm(self.cone_axis) > 0:
            raise DataError("the viewing direction has zero length", where="cone")
        if not 0 < self.cone_half_angle <= np.pi:
            raise DataError("the half angle must be above 0 and at most 180 degrees, got "
                            f"{short(self.cone_half_angle, 'deg', 6)}", where="cone")
        if not 0 < self.acceptance_angle <= np.pi:
            raise DataError("the acceptance angle must be above 0 and at most 180 degrees, "
                            f"got {short(self.acceptance_angle, 'deg', 6)}", where="acceptance")

    def range_check(self, points: np.ndarray) -> Check:
        """``"range"`` on points ``(C, k, 3)``: all ``k`` within ``range_m``."""
        dist = np.linalg.norm(points - np.asarray(self.position, float), axis=-1)
        lo, hi = self.range_m
        return Check("range", f"with every point {lo:g}-{hi:g} m from the tracker",
                     np.all((dist >= lo) & (dist <= hi), axis=-1))

    def cone_check(self, points: np.ndarray) -> Check:
        """``"cone"`` on points ``(C, k, 3)``: all ``k`` within ``cone_half_angle`` of
        ``cone_axis`` (which must be set)."""
        if self.cone_axis is None:
            raise DataError("the tracker has no viewing direction (cone_axis)", where="cone")
        d = points - np.asarray(self.position, float)
        u = np.asarray(self.cone_axis, float) / np.linalg.norm(self.cone_axis)
        inside = (d @ u) >= np.cos(self.cone_half_angle) * np.maximum(
            np.linalg.norm(d, axis=-1), 1e-12)
        return Check("cone", f"with every point within {short(self.cone_half_angle, 'deg', 6)} "
                     "deg of its line of sight", np.all(inside, axis=-1))

    def checks(self, points: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
        """``(constraint, description, mask (C,))`` for points ``(C, k, 3)``: all k pass."""
        out = [self.range_check(points)]
        if self.cone_axis is not None:
            out.append(self.cone_check(points))
        return [(c.name, c.description, c.passed) for c in out]


def _tool_frame_points(points: np.ndarray) -> np.ndarray:
    """``points`` as a float ``(k, 3)`` array (the measured points in the tool frame)."""
    p = np.array(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or not len(p):
        raise DataError(f"expected (k, 3) points in the tool frame, got shape {p.shape}",
                        where="points")
    return p


@dataclass(frozen=True, eq=False)
class TrackerRange(Constraint):
    """Every measured point (``points`` ``(k, 3)`` in the tool frame) within the
    ``tracker``'s range."""

    tracker: Tracker
    points: np.ndarray
    name: ClassVar[str] = "range"

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", _tool_frame_points(self.points))

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        return (self.tracker.range_check(marker_positions(model, q, self.points,
                                                          frame="world")),)


@dataclass(frozen=True, eq=False)
class TrackerCone(Constraint):
    """Every measured point (``points`` ``(k, 3)`` in the tool frame) within the
    ``tracker``'s viewing cone."""

    tracker: Tracker
    points: np.ndarray
    name: ClassVar[str] = "cone"

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", _tool_frame_points(self.points))

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        return (self.tracker.cone_check(marker_positions(model, q, self.points,
                                                         frame="world")),)


@dataclass(frozen=True)
class Condition(Constraint):
    """A constraint from a function: ``allows(model, q)`` gives the ``(C,)`` mask of the
    configurations ``q`` ``(C, n)`` allowed (e.g. ``lambda m, q: q[:, 0] <= 0``)."""

    name: str
    description: str
    allows: Callable[[RobotModel, np.ndarray], np.ndarray]

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        return (Check(self.name, self.description, np.asarray(self.allows(model, q))),)


def _verdicts(constraint: Constraint, checks: object, rows: int) -> tuple[Check, ...]:
    """``checks`` if it is a tuple of :class:`Check` of ``rows`` rows each, else a TypeError."""
    if not (isinstance(checks, tuple) and all(isinstance(c, Check) for c in checks)):
        raise type_error(checks, f"{constraint.name}.check", "a tuple of Check")
    for c in checks:
        if len(c.passed) != rows:
            raise TypeError(f"{constraint.name}.check: {len(c.passed)} verdicts for {rows} rows")
    return checks


@dataclass(frozen=True)
class Constraints:
    """Constraints applied in order (module docstring): ``Constraints((a, b)) + (c,)``."""

    items: tuple[Constraint, ...] = ()

    def __post_init__(self) -> None:
        items = tuple(self.items)
        for i, c in enumerate(items):
            if not isinstance(c, Constraint):
                raise type_error(c, f"constraints[{i}]", "a Constraint (a name, check and "
                                 "check_moves)", "e.g. poecal.calibration.planning.Condition")
        object.__setattr__(self, "items", items)

    def __iter__(self) -> Iterator[Constraint]:
        return iter(self.items)

    def __len__(self) -> int:
        return len(self.items)

    def __add__(self, more: Iterable[Constraint]) -> Constraints:
        return Constraints(self.items + tuple(more))

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        """Every reason of every constraint on every configuration ``q`` ``(C, n)``."""
        return tuple(c for k in self.items for c in _verdicts(k, k.check(model, q), len(q)))

    def select(self, model: RobotModel, q: np.ndarray) -> tuple[np.ndarray, Stages]:
        """The mask ``(C,)`` of the configurations ``q`` that every constraint allows, each
        asked only about the ones the constraints before it left, and ``(reason,
        description, remaining)`` after each reason."""
        ok = np.ones(len(q), dtype=bool)
        stages = []
        for k in self.items:
            rows = np.flatnonzero(ok)
            for c in _verdicts(k, k.check(model, q[rows]), len(rows)):
                ok[rows] &= c.passed
                stages.append((c.name, c.description, int(ok.sum())))
        return ok, tuple(stages)

    def check_moves(self, model: RobotModel, q_from: np.ndarray,
                    q_to: np.ndarray) -> tuple[Check, ...]:
        """Every reason of every constraint on the moves ``q_from -> q_to`` (each ``(M, n)``);
        for a plan ``q``: ``check_moves(model, q[:-1], q[1:])``."""
        return tuple(c for k in self.items
                     for c in _verdicts(k, k.check_moves(model, q_from, q_to), len(q_from)))
