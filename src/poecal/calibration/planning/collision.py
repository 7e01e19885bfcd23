"""The cell and the robot itself as a plan's constraint: :class:`CellCollision`.

The robot's links (:class:`~poecal.geometry.robot.RobotGeometry`: a URDF's ``<collision>``
elements, or capsules along the links of a model without them, plus any tool shapes) are
checked, with a ``clearance``, against

* ``"cell"``: the obstacles and the floor (the half-space ``z <= floor`` of the base frame,
  or any :class:`~poecal.geometry.shapes.Halfspace`: a world cell's floor under a tilted
  or wall-mounted base; the default floor is the base plane ``z = 0``).  The links that
  sit on the floor are exempt from it (not from the obstacles): those closer to it than
  the clearance at ``q = 0`` and at each of :data:`SIT_DRAWS` random configurations
  within the limits (seed 0): no configuration lifts them off it (a shoulder turning on
  the base plane, the upper arm of a robot whose base frame is at its shoulder); links
  fixed to the base are never checked against the cell
  (:class:`~poecal.geometry.collision.CollisionScene`);
* ``"self"``: each other, every two links that are not adjacent in the chain, less the
  ``skip`` pairs (an SRDF's ``disable_collisions``) and the pairs already closer than the
  clearance at ``q = 0`` (they touch by design).

A move ``q_a -> q_b`` is the straight line in joint space, checked at
``k = ceil(max(max_rev |dq| / step_rad, max_pris |dq| / step_m))`` equal steps (both
ends included; :data:`STEP_RAD` 2 degrees, :data:`STEP_M` 1 cm by default).  Every batch
asks the forward kinematics once (:func:`~poecal.geometry.robot.link_frames` over all its
configurations, or all the samples of all its moves); the queries are coal's.
:attr:`Check.detail` names the first pair found, ``"forearm_link and floor"`` (for a move,
with where along it: ``"forearm_link and floor at 40% of the move"``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from poecal.calibration.planning.constraints import Check, Constraint
from poecal.errors import DataError
from poecal.geometry.cell import Cell
from poecal.geometry.collision import CoalShapes, CollisionCheck, CollisionScene
from poecal.geometry.robot import RobotGeometry, capsule_geometry, link_frames
from poecal.geometry.shapes import Halfspace, Shape
from poecal.kinematics import checks
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations

__all__ = ["CellCollision", "cell_collision", "STEP_RAD", "STEP_M", "DEFAULT_CLEARANCE",
           "move_samples"]

#: The largest step of a revolute joint between two checked points of a move (rad).
STEP_RAD = float(np.deg2rad(2.0))
#: The largest step of a prismatic joint between two checked points of a move (m).
STEP_M = 0.01
#: Random configurations (seed 0) at which a link must touch the floor to sit on it.
SIT_DRAWS = 64
#: The clearance kept from every obstacle, the floor and between links (m).
DEFAULT_CLEARANCE = 0.02


def move_samples(model: RobotModel, q_from: np.ndarray, q_to: np.ndarray,
                 step_rad: float = STEP_RAD, step_m: float = STEP_M
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points checked along each move (module docstring): ``(S, n)`` configurations,
    the move ``(S,)`` each belongs to and its fraction ``t`` ``(S,)`` of the move."""
    dq = np.abs(np.asarray(q_to, float) - np.asarray(q_from, float))
    steps = np.where(model.prismatic, dq / step_m, dq / step_rad).max(axis=1, initial=0.0)
    k = np.maximum(np.ceil(steps - 1e-9), 1).astype(int)
    move = np.repeat(np.arange(len(dq)), k + 1)
    t = np.concatenate([np.arange(m + 1) / m for m in k]) if len(k) else np.zeros(0)
    q = q_from[move] + t[:, None] * (q_to[move] - q_from[move])
    return q, move, t


def _all_pairs(names: Sequence[str]) -> tuple[tuple[str, str], ...]:
    return tuple((a, b) for i, a in enumerate(names) for b in names[i + 1:])


@dataclass(frozen=True, eq=False)
class CellCollision(Constraint):
    """The robot clear of the cell and of itself by ``clearance`` (module docstring); made
    by :func:`cell_collision`, which finds the floor-exempt links and touching pairs.

    ``robot`` in the base frame; ``obstacles`` (named ``obstacle_names``) posed in the base
    frame; ``floor`` the floor's z in the base frame, or the solid below it as a
    :class:`~poecal.geometry.shapes.Halfspace` (None: none); ``skip`` link pairs
    never checked against each other; ``floor_exempt`` links not checked against the
    floor; ``shapes`` the coal geometry already built for these shapes
    (:class:`~poecal.geometry.collision.CoalShapes`, shared with another constraint on the
    same robot; default: built here).
    """

    robot: RobotGeometry
    obstacles: tuple[Shape, ...] = ()
    obstacle_names: tuple[str, ...] | None = None
    floor: float | Halfspace | None = 0.0
    clearance: float = DEFAULT_CLEARANCE
    skip: tuple[tuple[str, str], ...] = ()
    floor_exempt: tuple[str, ...] = ()
    step_rad: float = STEP_RAD
    step_m: float = STEP_M
    shapes: CoalShapes | None = field(default=None, repr=False)
    _scenes: tuple = field(init=False, repr=False)
    name: ClassVar[str] = "collision"

    def __post_init__(self) -> None:
        object.__setattr__(self, "clearance", checks.require_number(
            self.clearance, "clearance", 0.0, 1.0, unit="m") + 0.0)  # -0 is 0
        if self.floor is not None and not isinstance(self.floor, Halfspace):
            object.__setattr__(self, "floor", checks.require_number(
                self.floor, "floor", unit="m") + 0.0)
        if not (self.step_rad > 0 and self.step_m > 0):
            raise DataError("the steps along a move must be positive", where="step")
        names = self.robot.names
        everything = _all_pairs(names)
        shapes = self.shapes if self.shapes is not None else CoalShapes()
        object.__setattr__(self, "shapes", shapes)
        world = CollisionScene(self.robot, self.obstacles, obstacle_names=self.obstacle_names,
                               skip=everything, shapes=shapes)
        on_floor = [i for i, n in enumerate(names) if n not in self.floor_exempt]
        floor = None
        if self.floor is not None and on_floor:
            sub = RobotGeometry(tuple(self.robot.links[i] for i in on_floor))
            solid = (self.floor if isinstance(self.floor, Halfspace)
                     else Halfspace(offset=self.floor))
            floor = (CollisionScene(sub, floor=solid, skip=_all_pairs(sub.names),
                                    shapes=shapes), np.array(on_floor))
        own = CollisionScene(self.robot, skip=self.skip, shapes=shapes)
        object.__setattr__(self, "_scenes", (world, floor, own))

    @property
    def described(self) -> str:
        """The geometry, floor and clearance in words, for the plan's text."""
        f = self.floor
        if isinstance(f, Halfspace) and np.allclose(f.normal, (0.0, 0.0, 1.0), atol=1e-9):
            f = f.offset
        floor = ("no floor" if f is None else
                 (f"floor at z = {f:g} m of the base frame" if not isinstance(f, Halfspace)
                  else "floor n.x <= {:g} m, n = ({:.3g}, {:.3g}, {:.3g}) in the base "
                  "frame".format(f.offset, *f.normal))
                 + (f" ({', '.join(self.floor_exempt)} exempt: on it at q = 0)"
                    if self.floor_exempt else ""))
        n = len(self.obstacles)
        return (f"{self.robot.source or 'link geometry'} ({len(self.robot.links)} links), "
                f"{floor}, {n} obstacle{'s' if n != 1 else ''}, clearance "
                f"{self.clearance:g} m")

    def _checks(self, model: RobotModel, q: np.ndarray) -> tuple[CollisionCheck, ...]:
        """The cell (obstacles, floor) and self checks at ``q``, one FK for all."""
        world, floor, own = self._scenes
        F = link_frames(self.robot, model, q)
        c = self.clearance
        out = [world.check(F, c)]
        if floor is not None:
            out.append(floor[0].check(F[:, floor[1]], c))
        return tuple(out) + (own.check(F, c),)

    @staticmethod
    def _verdict(parts: Iterable[CollisionCheck], rows: int) -> tuple[np.ndarray, np.ndarray]:
        passed = np.ones(rows, bool)
        detail = np.full(rows, "", dtype=object)
        for part in parts:
            for r in np.flatnonzero(part.colliding & passed):
                detail[r] = str(part.first(r))
            passed &= ~part.colliding
        return passed, detail.astype(str)

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        q = np.atleast_2d(np.asarray(q, float))
        if not len(q):
            return (Check("cell", self._cell_words, np.ones(0, bool), np.zeros(0, str)),
                    Check("self", self._self_words, np.ones(0, bool), np.zeros(0, str)))
        *cell, own = self._checks(model, q)
        return (Check("cell", self._cell_words, *self._verdict(cell, len(q))),
                Check("self", self._self_words, *self._verdict((own,), len(q))))

    def check_moves(self, model: RobotModel, q_from: np.ndarray,
                    q_to: np.ndarray) -> tuple[Check, ...]:
        q_from, q_to = np.atleast_2d(q_from), np.atleast_2d(q_to)
        M = len(q_from)
        if not M:
            return self.check(model, q_from)
        q, move, t = move_samples(model, q_from, q_to, self.step_rad, self.step_m)
        *cell, own = self._checks(model, q)
        out = []
        for name, words, parts in (("cell", self._cell_words, cell),
                                   ("self", self._self_words, (own,))):
            ok, detail = self._verdict(parts, len(q))
            passed = np.ones(M, bool)
            first = np.full(M, "", dtype=object)
            for s in np.flatnonzero(~ok)[::-1]:  # the first sample of each move wins
                passed[move[s]] = False
                first[move[s]] = f"{detail[s]} at {100 * t[s]:.0f}% of the move"
            out.append(Check(name, words + " along the move", passed, first.astype(str)))
        return tuple(out)

    @property
    def _cell_words(self) -> str:
        return f"clear of the floor and obstacles by {self.clearance:g} m"

    @property
    def _self_words(self) -> str:
        return f"clear of its own links by {self.clearance:g} m"


def cell_collision(model: RobotModel, robot: RobotGeometry | None = None, *,
                   cell: Cell | None = None, floor: float | Halfspace | None | str = "cell",
                   link_radius: float | None = None, tool: Sequence[Shape] = (),
                   skip: Iterable[tuple[str, str]] = (),
                   clearance: float = DEFAULT_CLEARANCE) -> CellCollision:
    """The :class:`CellCollision` of ``model`` in ``cell``.

    ``robot`` is the link geometry (:func:`poecal.io.model_collision_geometry`); without
    it, capsules of ``link_radius`` (:func:`~poecal.geometry.capsule_geometry`).  ``tool``
    shapes are posed in the tool frame (a link ``tool``).  ``floor``: ``"cell"`` takes the
    cell's floor (the base plane ``z = 0`` without a cell; a world cell's moved into the
    base frame), a number is the floor's z in the base frame, None is no floor.
    ``skip``: link pairs never checked (an SRDF's; pairs naming links without geometry
    are left out).  Pairs closer than ``clearance``
    at ``q = 0`` are skipped too, and the links that sit on the floor are exempt from it
    (module docstring).
    """
    if robot is None:
        if link_radius is None:
            raise DataError("give the robot's link geometry or a link radius",
                            where="link_radius")
        # capsule_geometry refuses a radius of 0 (a ModelError, as any bad shape)
        r = checks.require_number(link_radius, "link_radius", 0.0, unit="m")
        robot = capsule_geometry(model, r)
    if tool:
        robot = robot.with_tool(model, tuple(tool))
    obstacles: tuple[Shape, ...] = ()
    names, solid = None, None
    if cell is not None:
        obstacles, solid = cell.in_base(model.base)
        names = cell.names
    if floor == "cell":
        floor = 0.0 if cell is None else solid
    skip = tuple((a, b) for a, b in skip if a in robot.names and b in robot.names)
    probe = CellCollision(robot, floor=floor, clearance=clearance, skip=skip)  # the shapes
    c = probe.clearance
    # q = 0, then SIT_DRAWS random configurations (seed 0): one FK for both questions
    q = np.vstack([np.zeros((1, model.n_joints)),
                   random_configurations(model, SIT_DRAWS, np.random.default_rng(0))])
    F = link_frames(robot, model, q)
    touching = probe._scenes[2].touching_pairs(F[0], c)
    exempt: tuple[str, ...] = ()
    if probe._scenes[1] is not None:
        scene, idx = probe._scenes[1]
        sits = np.ones(len(idx), bool)
        for hit in scene.check(F[:, idx], c, all_hits=True).hits:
            on = {h.first for h in hit}
            sits &= np.array([n in on for n in scene.robot.names])
        exempt = tuple(n for n, s in zip(scene.robot.names, sits) if s)
    return CellCollision(robot, obstacles, names, floor, c, skip + touching, exempt,
                         shapes=probe.shapes)
