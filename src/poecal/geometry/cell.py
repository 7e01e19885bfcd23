"""The robot's cell: a floor and the obstacles around the robot, in one frame.

What :func:`poecal.io.cell.load_cell` reads from a ``CELL.yaml`` (docs/formats/cell.md, "The
cell file").  ``frame`` is ``"base"`` (the robot's base frame) or ``"world"`` (the
measurement frame, where the model's ``base`` pose puts the robot); :meth:`Cell.in_base`
gives the same solids in the base frame, which is where the collision queries
(:mod:`poecal.geometry.collision`) work.
"""

from __future__ import annotations

from dataclasses import dataclass

from numpy.typing import ArrayLike

from poecal.errors import ModelError
from poecal.geometry.shapes import Halfspace, Shape, pose_matrix
from poecal.lie import se3

__all__ = ["Cell", "FRAMES"]

FRAMES = ("base", "world")


@dataclass(frozen=True, eq=False)
class Cell:
    """``obstacles`` (shapes posed in ``frame``) with their ``names`` (``obstacles[0]``, ...
    unless given), the ``floor`` height (z in ``frame``; None: no floor) and ``source`` (the
    file, for messages)."""

    frame: str = "base"
    floor: float | None = None
    obstacles: tuple[Shape, ...] = ()
    names: tuple[str, ...] | None = None
    source: str = ""

    def __post_init__(self):
        if self.frame not in FRAMES:
            raise ModelError(f"a cell's frame is one of {', '.join(FRAMES)}, got {self.frame!r}")
        obstacles = tuple(self.obstacles)
        names = (tuple(self.names) if self.names is not None
                 else tuple(f"obstacles[{i}]" for i in range(len(obstacles))))
        if len(names) != len(obstacles):
            raise ModelError(f"{len(names)} names for {len(obstacles)} obstacles")
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "names", names)
        if self.floor is not None:
            object.__setattr__(self, "floor", float(Halfspace(offset=self.floor).offset))

    def floor_solid(self) -> Halfspace | None:
        """The solid below the floor, in :attr:`frame` (None without a floor)."""
        return None if self.floor is None else Halfspace((0.0, 0.0, 1.0), self.floor)

    def in_base(self, base: ArrayLike | None = None) -> tuple[tuple[Shape, ...],
                                                              Halfspace | None]:
        """The obstacles and the floor solid in the robot's base frame: as they are for a
        cell in the base frame; for a ``world`` cell, moved by ``inverse(base)``, with
        ``base`` the robot base's pose in the world (the model's ``base``, required)."""
        floor = self.floor_solid()
        if self.frame == "base":
            return self.obstacles, floor
        if base is None:
            raise ModelError("a cell in the world frame needs the robot's base pose in the "
                             "world (the model's base) to be placed")
        T = se3.inverse(pose_matrix(base, "the base pose"))
        return (tuple(s.placed(T) for s in self.obstacles),
                None if floor is None else floor.placed(T))

    @property
    def described(self) -> str:
        """One line for the output: ``floor at z = 0 m (base frame), 3 obstacles``."""
        floor = "no floor" if self.floor is None else \
            f"floor at z = {self.floor:g} m ({self.frame} frame)"
        n = len(self.obstacles)
        return f"{floor}, {n} obstacle{'s' if n != 1 else ''}"
