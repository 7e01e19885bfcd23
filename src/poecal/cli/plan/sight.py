"""The tracker's sight options of ``poecal plan``: ``--acceptance-deg``, ``--line-of-sight``.

:func:`add_sight` registers them; :class:`SightOptions` checks them and gives
:func:`poecal.plan_configurations` its ``tracker`` (with the reflectors' acceptance
angle) and ``robot`` (the link geometry the beam must clear), with the lines saying what
is checked.  The tracker exists with ``--range`` or ``--cone`` (as before) and, for a
model whose markers have normals, with ``--tracker`` or ``--acceptance-deg`` alone.

The link geometry and the cell are those the collision checks use (``plan``'s cell
options: the URDF's ``<collision>`` elements with ``--package-dir``, or capsules, and
``--tool-geometry``; ``--cell``), so the beam and the collision checks see one robot.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

import numpy as np

import poecal
from poecal.cli import arguments
from poecal.errors import DataError

__all__ = ["add_sight", "SightOptions", "ACCEPTANCE_DEG"]

#: The default acceptance half angle (degrees): a standard 1.5" SMR's.
ACCEPTANCE_DEG = 30.0


def add_sight(p: argparse.ArgumentParser) -> None:
    """``--acceptance-deg`` and ``--line-of-sight/--no-line-of-sight``."""
    p.add_argument("--acceptance-deg", type=arguments.number(), metavar="DEG",
                   help="every measured marker with a normal (the model's markers.NAME."
                        "normal) faces the tracker within DEG degrees, above 0 and at most "
                        f"180 (default {ACCEPTANCE_DEG:g}: a 1.5\" SMR)")
    p.add_argument("--line-of-sight", action=argparse.BooleanOptionalAction, default=None,
                   help="the beam from the tracker to every measured point clear of the "
                        "robot's collision geometry (default: on with a tracker and a URDF "
                        "model with <collision> elements)")


@dataclass(frozen=True)
class SightOptions:
    """The sight options, checked (degrees as given)."""

    acceptance_deg: float | None = None
    line_of_sight: bool | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> SightOptions:
        a = args.acceptance_deg
        if a is not None and not 0 < a <= 180:
            raise DataError(f"must be above 0 and at most 180 degrees, got {a:g}",
                            where="--acceptance-deg")
        return cls(a, args.line_of_sight)

    def record(self) -> dict:
        """The options as given, for the JSON's ``options``."""
        return dataclasses.asdict(self)

    def tracker(self, tracker: poecal.Tracker | None, position: tuple[float, ...] | None,
                model: poecal.RobotModel, markers: tuple[str, ...]
                ) -> tuple[poecal.Tracker | None, list[str]]:
        """``tracker`` (the plan's, from ``--range``/``--cone``, or None) with the
        acceptance angle, made at ``position`` for measured markers with normals, and a
        line when a tracker's markers have none."""
        names = list(markers or model.marker_names)
        known = [m.name for m in model.markers if m.name in names and m.normal is not None]
        if tracker is None and known and (position is not None or self.acceptance_deg):
            tracker = poecal.Tracker(position=position or (0.0, 0.0, 0.0))
        if tracker is None:
            return None, []
        deg = ACCEPTANCE_DEG if self.acceptance_deg is None else self.acceptance_deg
        out = dataclasses.replace(tracker, acceptance_angle=float(np.deg2rad(deg)))
        said = [] if known or not names else [
            "acceptance angle: not checked (no measured marker has a normal: give "
            "markers.NAME.normal in the model)"]
        return out, said

    def robot(self, tracker: poecal.Tracker | None, geometry, cell, capsules_asked: bool
              ) -> tuple[object | None, list[str]]:
        """The link ``geometry`` the beam must clear (None: the line of sight not checked)
        and a line saying which, with ``cell``'s obstacles.  Capsules made because the
        model has no collision geometry are not checked against by default (they stand
        for the robot only roughly); ``--link-radius`` (``capsules_asked``) or
        ``--line-of-sight`` asks for them."""
        explicit = self.line_of_sight is True
        if self.line_of_sight is False:
            return None, []
        if tracker is None:
            if explicit:
                raise DataError("needs a tracker: give --tracker X,Y,Z with --range, --cone "
                                "or markers with normals", where="--line-of-sight")
            return None, []
        if geometry.source.startswith("capsules") and not capsules_asked:
            why = "the model has no collision geometry"
            if explicit:
                raise DataError(f"the robot's geometry: {why}; give --link-radius M to check "
                                "the beam against capsules", where="--line-of-sight")
            return None, [f"line of sight: not checked ({why}; --link-radius M checks the "
                          "beam against capsules)"]
        where = " and the cell's obstacles" if cell is not None and cell.obstacles else ""
        return geometry, [f"line of sight: the beam to every measured point clear of the "
                          f"{geometry.source} ({len(geometry.links)} links){where}"]

    def kwargs(self, tracker: poecal.Tracker | None, position: tuple[float, ...] | None,
               model: poecal.RobotModel, markers: tuple[str, ...], geometry, cell,
               capsules_asked: bool = False) -> tuple[dict, list[str]]:
        """``tracker``, ``robot`` and ``cell`` of :func:`poecal.plan_configurations` (the
        robot's link ``geometry`` and the ``cell`` the collision checks use), and the lines
        saying what the tracker's sight checks."""
        tracker, said = self.tracker(tracker, position, model, markers)
        robot, more = self.robot(tracker, geometry, cell, capsules_asked)
        return {"tracker": tracker, "robot": robot,
                "cell": cell if robot is not None else None}, said + more
