"""The cell options of ``plan``, ``check`` and ``compensate``: what the robot must not hit.

:func:`add_cell_options` registers ``--cell``, ``--floor``/``--no-floor``,
``--package-dir``, ``--srdf``, ``--tool-geometry``, ``--link-radius`` and ``--clearance``;
:class:`CellOptions` checks them and builds the :class:`poecal.CellCollision` of a model
(its URDF's collision geometry, else capsules, said so).  The environment
(``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH``) is read here and only here.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass

import poecal
from poecal.cli import arguments, plans
from poecal.cli.options import positive
from poecal.errors import DataError

__all__ = ["add_cell_options", "CellOptions", "DEFAULT_LINK_RADIUS"]

#: The capsules' radius for a model without collision geometry and no ``--link-radius`` (m).
DEFAULT_LINK_RADIUS = 0.05


def add_cell_options(p: argparse.ArgumentParser) -> None:
    """The cell options (the floor: the cell's, else the base plane)."""
    p.add_argument("--cell", metavar="CELL.yaml",
                   help="the floor and obstacles to keep clear of (docs/formats/cell.md)")
    p.add_argument("--floor", type=arguments.number(), metavar="Z",
                   help="the floor's height in the base frame, m (replaces the cell's; "
                        "default: the cell's, else the base plane z = 0)")
    p.add_argument("--no-floor", action="store_true", help="no floor (wall or ceiling mount)")
    p.add_argument("--package-dir", action="append", default=[], metavar="NAME=DIR",
                   help="where package://NAME/ of the URDF's meshes is (repeatable; before "
                        "ROS_PACKAGE_PATH and AMENT_PREFIX_PATH)")
    p.add_argument("--srdf", metavar="FILE",
                   help="an SRDF whose disable_collisions pairs are never checked")
    p.add_argument("--tool-geometry", metavar="TOOL.yaml",
                   help="shapes in the tool frame (a cell file's obstacles: nest, gripper)")
    p.add_argument("--link-radius", type=arguments.number(), metavar="M",
                   help="capsules of radius M m along the links instead of the URDF's "
                        f"geometry (default {DEFAULT_LINK_RADIUS:g} for a model without any)")
    p.add_argument("--clearance", type=arguments.number(), default=0.02, metavar="M",
                   help="distance kept from the cell and between links, m (default 0.02)")


@dataclass(frozen=True)
class CellOptions:
    """The cell options, checked (SI)."""

    cell: str | None = None
    floor: float | None = None
    no_floor: bool = False
    package_dirs: tuple[str, ...] = ()
    srdf: str | None = None
    tool_geometry: str | None = None
    link_radius: float | None = None
    clearance: float = 0.02

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> CellOptions:
        if args.no_floor and args.floor is not None:
            raise DataError("give --floor Z or --no-floor, not both", where="--no-floor")
        if args.link_radius is not None:
            positive(args.link_radius, "--link-radius")
        if not 0 <= args.clearance <= 1:
            raise DataError(f"must be 0 to 1 m, got {args.clearance:g}", where="--clearance")
        try:
            dirs = poecal.io.parse_package_dirs(args.package_dir)
        except ValueError as e:
            raise DataError(str(e), where="--package-dir") from None
        for name, folder in dirs.items():
            if not folder.is_dir():
                what = "is not a folder" if folder.exists() else "does not exist"
                raise DataError(f"{name}={folder}: {folder} {what}", where="--package-dir")
        return cls(args.cell, args.floor, args.no_floor, tuple(args.package_dir), args.srdf,
                   args.tool_geometry, args.link_radius, args.clearance)

    def record(self) -> dict:
        """The cell options as given, for the plan JSON's ``options``."""
        return {"cell": self.cell, "floor": self.floor, "no_floor": self.no_floor,
                "package_dirs": list(self.package_dirs), "srdf": self.srdf,
                "tool_geometry": self.tool_geometry, "link_radius": self.link_radius,
                "clearance": self.clearance}

    @property
    def given(self) -> bool:
        """Whether any cell option was given (check and compensate check only then)."""
        return any((self.cell, self.floor is not None, self.no_floor, self.package_dirs,
                    self.srdf, self.tool_geometry, self.link_radius is not None))

    def loaded_cell(self):
        """The ``--cell`` file read (a :class:`poecal.geometry.Cell`), or None."""
        return None if self.cell is None else poecal.io.load_cell(self.cell)

    def constraint(self, model: poecal.RobotModel, loaded=None
                   ) -> tuple[poecal.CellCollision, str]:
        """The constraint and a line saying which geometry and floor it uses (``loaded``:
        the ``--cell`` file already read by :meth:`loaded_cell`)."""
        robot, note = None, ""
        if self.link_radius is None:
            try:
                robot = poecal.io.model_collision_geometry(
                    model, package_dirs=poecal.io.parse_package_dirs(self.package_dirs),
                    environ=os.environ)
            except poecal.ModelError as e:
                if "has no collision geometry" not in e.message:
                    raise
            if robot is not None and not robot.links:
                robot = None
            if robot is None:
                note = " (the model has no collision geometry)"
        cell = loaded if loaded is not None or self.cell is None else self.loaded_cell()
        tool = ()
        if self.tool_geometry is not None:
            t = poecal.io.load_cell(self.tool_geometry)
            if t.floor is not None:
                raise DataError("tool geometry has no floor: give only obstacles",
                                source=self.tool_geometry, where="floor")
            tool = t.obstacles
        skip = () if self.srdf is None else poecal.io.srdf_disabled_pairs(self.srdf)
        floor = None if self.no_floor else ("cell" if self.floor is None else self.floor)
        with plans.option_errors():
            made = poecal.cell_collision(model, robot, cell=cell, floor=floor, tool=tool,
                                         link_radius=self.link_radius or DEFAULT_LINK_RADIUS,
                                         skip=skip, clearance=self.clearance)
        where = f"cell {self.cell}: " if self.cell else ""
        return made, f"collision checks: {where}{made.described}{note}"


def removed_line(stages) -> str:
    """How many candidates each constraint removed, from a plan's stages."""
    parts = [f"{before - after} by {name}" for (_, _, before), (name, _, after)
             in zip(stages, stages[1:]) if name != "pool"]
    return "candidates removed: " + ", ".join(parts)


def failures(checks, rows: int) -> list[list[str]]:
    """Per row, what failed: ``"cell: forearm_link and floor"`` for each failing check."""
    out: list[list[str]] = [[] for _ in range(rows)]
    for c in checks:
        for r in (int(i) for i in (~c.passed).nonzero()[0]):
            out[r].append(f"{c.name}: {c.detail[r]}" if c.detail is not None else c.name)
    return out


def move_warning(moves, n_moves: int, label=lambda m: f"{m + 1} -> {m + 2}") -> str | None:
    """A warning naming how many moves collide and the first one, or None."""
    bad = [(m, f) for m, f in enumerate(failures(moves, n_moves)) if f]
    if not bad:
        return None
    m, what = bad[0]
    return (f"{len(bad)} of {n_moves} moves between consecutive configurations collide "
            f"(the first, configurations {label(m)}: {what[0]}); do not drive them as they "
            "are: reorder or add via configurations")


def blocked_warning(plan) -> str | None:
    """A warning naming how many moves of a plan's route still collide (no via repaired
    them) and the first, or None; rows are the plan file's, counted from 1."""
    route = plan.route
    if not route.blocked:
        return None
    row, why = route.blocked[0], route.reasons[0]
    into = "from --start into row 1" if row == 0 else f"rows {row} -> {row + 1}"
    moves = len(route.q) - (plan.start is None)
    return (f"{len(route.blocked)} of {moves} moves still collide "
            f"after the via configurations (the first, {into}: {why}); do not drive "
            "them as they are")


def output_warnings(options: CellOptions, model: poecal.RobotModel, q, lines,
                    output: str) -> list[str]:
    """With cell options given: warnings naming how many of the configurations ``q`` (CSV
    ``lines``) written to ``output`` and of the moves between them collide, and the first."""
    if not options.given or not len(q):
        return []
    collision, _ = options.constraint(model)
    out = []
    bad = [(r, f) for r, f in enumerate(failures(collision.check(model, q), len(q))) if f]
    if bad:
        out.append(f"{output}: {len(bad)} of {len(q)} configurations collide (the first, "
                   f"line {lines[bad[0][0]]}: {bad[0][1][0]})")
    if len(q) > 1:
        moves = collision.check_moves(model, q[:-1], q[1:])
        text = move_warning(moves, len(q) - 1,
                            lambda m: f"on lines {lines[m]} -> {lines[m + 1]}")
        out += [f"{output}: {text}"] if text else []
    return out
