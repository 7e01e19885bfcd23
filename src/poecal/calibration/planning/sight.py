"""The tracker must see each reflector: its acceptance angle and the line of sight.

Two constraints on the configurations measured (not on the moves between them: the
tracker reads the reflectors where the robot stops; a tracker that follows the
reflector during a move would need :meth:`Constraint.check_moves` too, not done):

* :class:`TrackerAcceptance` (``"acceptance"``): a reflector accepts the beam only
  within an angle of its axis (a standard 1.5" SMR about ±30°,
  :data:`ACCEPTANCE_DEG`).  The marker's ``normal`` (unit, tool frame; the model file's
  ``markers.NAME.normal``) turned into the measurement frame by the forward kinematics,
  ``n = R(q) normal`` with ``(R(q), x(q)) = base f(q)`` (eq 10), must make an angle of at
  most :attr:`Tracker.acceptance_angle` with the direction from the marker
  ``x(q) marker`` to the tracker ``t``: ``arccos(n . (t - x) / |t - x|) <= acceptance``.
  Markers without a normal are not checked; the check's description says how many.
* :class:`TrackerSight` (``"sight"``): the beam, the segment from the tracker to each
  measured marker, must not pass through any link's geometry
  (:class:`~poecal.geometry.robot.RobotGeometry`: a URDF's ``<collision>`` elements or
  capsules, with the tool's shapes) nor any obstacle of the cell, and neither end may be
  below the cell's floor.  The beam is a capsule of :data:`BEAM_RADIUS` around the segment
  less its last :data:`END_MARGIN` at the reflector: the beam ends on the surface of the
  reflector's ball (19.05 mm radius for a 1.5" SMR), which sits in a nest on the tool, so
  the beam's last millimetres touch the tool by design.  The marker is fixed to the tool
  (the last link) and the beam is checked against that link like any other: a beam
  through the wrist to a reflector on its far side is blocked by the wrist.  Whatever
  comes within :data:`END_MARGIN` of the reflector's centre touches the reflector itself:
  the collision constraint's business (the tool's geometry), not the beam's.

Everything is placed in the measurement frame (the link frames of
:func:`~poecal.geometry.robot.link_frames` moved by the model's ``base``, a ``base``
cell's solids likewise); the queries are coal's (``collide`` of the beam's capsule with
each solid), asked only where the axis-aligned bounds of beam and solid overlap
(:mod:`poecal.geometry.bounds`, all configurations at once).  :attr:`Check.detail`
names the first blocking solid: ``"beam to smr2 blocked by forearm_link"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from poecal.calibration.planning.constraints import ACCEPTANCE_DEG, Check, Constraint, Tracker
from poecal.errors import DataError
from poecal.geometry.bounds import bounds, corners, overlap
from poecal.geometry.cell import Cell
from poecal.geometry.collision import coal_geometry
from poecal.geometry.robot import RobotGeometry, link_frames
from poecal.geometry.shapes import axis_pose
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.model import RobotModel
from poecal.numbers import short

__all__ = ["TrackerAcceptance", "TrackerSight", "sight_constraints", "ACCEPTANCE_DEG",
           "END_MARGIN", "BEAM_RADIUS"]

#: The beam's end at the reflector not checked (m): the 1.5" SMR's radius (19.05 mm) and
#: a few millimetres of its nest.
END_MARGIN = 0.025
#: The beam's radius (m): a tracker's beam is a few millimetres across.
BEAM_RADIUS = 0.002


def _points_and_labels(points: np.ndarray, labels: Sequence[str]) -> tuple[np.ndarray,
                                                                            tuple[str, ...]]:
    p = np.array(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or not len(p):
        raise DataError(f"expected (k, 3) points in the tool frame, got shape {p.shape}",
                        where="points")
    labels = tuple(labels) or tuple(f"point {i}" for i in range(len(p)))
    if len(labels) != len(p):
        raise DataError(f"{len(labels)} labels for {len(p)} points", where="labels")
    return p, labels


@dataclass(frozen=True, eq=False)
class TrackerAcceptance(Constraint):
    """Every measured marker with a normal faces the ``tracker`` within its
    :attr:`~Tracker.acceptance_angle` (module docstring).

    ``points`` ``(k, 3)`` and ``normals`` ``(k, 3)`` (unit; rows of NaN: no normal, not
    checked) in the tool frame, ``labels`` the markers' names for the details.
    """

    tracker: Tracker
    points: np.ndarray
    normals: np.ndarray
    labels: tuple[str, ...] = ()
    name: ClassVar[str] = "acceptance"

    def __post_init__(self) -> None:
        p, labels = _points_and_labels(self.points, self.labels)
        n = np.array(self.normals, dtype=float)
        if n.shape != p.shape:
            raise DataError(f"expected {len(p)} normals (k, 3), got shape {n.shape}",
                            where="normals")
        known = ~np.isnan(n).any(axis=1)
        n[known] /= np.linalg.norm(n[known], axis=1, keepdims=True)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "normals", n)
        object.__setattr__(self, "labels", labels)

    @property
    def description(self) -> str:
        deg = short(self.tracker.acceptance_angle, "deg", 6)
        none = int(np.isnan(self.normals).any(axis=1).sum())
        return (f"with every reflector facing the tracker within {deg} deg"
                + (f" ({none} of {len(self.points)} markers without a normal, not checked)"
                   if none else ""))

    def angles(self, model: RobotModel, q: np.ndarray) -> np.ndarray:
        """``(C, k)``: each marker's angle (rad) between its normal and the direction to
        the tracker at ``q`` ``(C, n)`` (NaN without a normal)."""
        T = forward_kinematics(model, np.atleast_2d(q), frame="world")
        R, t = T[:, :3, :3], T[:, :3, 3]
        x = np.einsum("cij,kj->cki", R, self.points) + t[:, None]
        n = np.einsum("cij,kj->cki", R, self.normals)
        d = np.asarray(self.tracker.position, float) - x
        cos = np.einsum("cki,cki->ck", n, d) / np.maximum(np.linalg.norm(d, axis=-1), 1e-12)
        return np.arccos(np.clip(cos, -1.0, 1.0))

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        a = self.angles(model, q)
        over = np.nan_to_num(a, nan=0.0) > self.tracker.acceptance_angle * (1 + 1e-12)
        detail = np.full(len(a), "", dtype=object)
        for c in np.flatnonzero(over.any(axis=1)):
            k = int(np.argmax(over[c]))
            detail[c] = (f"{self.labels[k]} faces {short(a[c, k], 'deg', 3)} deg away from "
                         "the tracker")
        return (Check(self.name, self.description, ~over.any(axis=1), detail.astype(str)),)


@dataclass(frozen=True, eq=False)
class TrackerSight(Constraint):
    """The beam from the ``tracker`` to every measured marker clear of the ``robot``'s
    links and of the ``cell`` (module docstring); ``points`` ``(k, 3)`` in the tool frame,
    named ``labels``.  ``robot`` is posed in the base frame (e.g.
    :func:`poecal.io.model_collision_geometry`, :func:`~poecal.geometry.capsule_geometry`,
    with :meth:`~poecal.geometry.RobotGeometry.with_tool`); either may be None."""

    tracker: Tracker
    points: np.ndarray
    labels: tuple[str, ...] = ()
    robot: RobotGeometry | None = None
    cell: Cell | None = None
    end_margin: float = END_MARGIN
    beam_radius: float = BEAM_RADIUS
    _solids: tuple = field(init=False, repr=False)
    name: ClassVar[str] = "sight"

    def __post_init__(self) -> None:
        p, labels = _points_and_labels(self.points, self.labels)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "labels", labels)
        if not 0.0 <= float(self.end_margin) <= 1.0:
            raise DataError(f"must be 0 to 1 m, got {self.end_margin!r}", where="end_margin")
        if not 0.0 < float(self.beam_radius) <= 0.1:
            raise DataError(f"must be above 0 and at most 0.1 m, got {self.beam_radius!r}",
                            where="beam_radius")
        links = self.robot.links if self.robot is not None else ()
        # per link: its shapes' coal geometry with their poses in the link frame, and the
        # corners of their bounds; per obstacle the same, posed in the cell's frame
        link_solids = [([(coal_geometry(s), s.pose) for s in lk.shapes],
                        np.concatenate([corners(s) for s in lk.shapes]))
                       for lk in links if lk.shapes]
        link_names = [lk.name for lk in links if lk.shapes]
        cell = self.cell
        obstacles = [] if cell is None else [(coal_geometry(s), s.pose, corners(s))
                                             for s in cell.obstacles]
        object.__setattr__(self, "_solids", (link_names, link_solids, obstacles))

    @property
    def description(self) -> str:
        what = ([f"{self.robot.source or 'link geometry'}"] if self.robot is not None else [])
        if self.cell is not None:
            what.append(f"the cell ({self.cell.described})")
        return (f"with the beam to every point clear of {' and '.join(what) or 'nothing'} "
                f"(but its last {short(float(self.end_margin), 'mm')} mm)")

    def _beams(self, model: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The beams' ends in the measurement frame: the tracker ``(3,)`` and, per
        configuration and point, the end ``(C, k, 3)`` :attr:`end_margin` short of it."""
        t = np.asarray(self.tracker.position, float)
        x = np.einsum("cij,kj->cki", (T := forward_kinematics(model, q, frame="world"))[
            :, :3, :3], self.points) + T[:, None, :3, 3]
        d = x - t
        L = np.linalg.norm(d, axis=-1, keepdims=True)
        u = d / np.maximum(L, 1e-12)
        return t, t + u * np.maximum(L - float(self.end_margin), 0.0)

    def _floor(self, model: RobotModel, t: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """``(C, k)``: a beam with an end below the cell's floor."""
        cell = self.cell
        if cell is None or cell.floor is None:
            return np.zeros(ends.shape[:2], bool)
        pts = np.concatenate([np.broadcast_to(t, ends.shape)[..., None, :], ends[..., None, :]],
                             axis=-2)
        if cell.frame == "base":  # the points in the base frame
            B = np.linalg.inv(model.base)
            pts = pts @ B[:3, :3].T + B[:3, 3]
        return (pts[..., 2] < cell.floor).any(axis=-1)

    def blockers(self, model: RobotModel, q: np.ndarray) -> np.ndarray:
        """``(C, k)``: what blocks each beam at ``q`` ``(C, n)`` (a link's or obstacle's
        name, ``"floor"``; ``""`` where the beam is clear)."""
        q = np.atleast_2d(np.asarray(q, float))
        t, ends = self._beams(model, q)
        out = np.full(ends.shape[:2], "", dtype=object)
        out[self._floor(model, t, ends)] = "floor"
        names, link_solids, obstacles = self._solids
        cell = self.cell
        base = np.asarray(model.base, float)
        frames = (base @ link_frames(self.robot, model, q) if link_solids
                  else np.zeros((len(q), 0, 4, 4)))
        world = base if cell is not None and cell.frame == "base" else np.eye(4)
        r = float(self.beam_radius)
        lo = np.minimum(t, ends) - r
        hi = np.maximum(t, ends) + r
        solids = []  # (name, [(geometry, pose (C, 4, 4) or (4, 4))], bounds (C,1,3) each)
        for i, (geoms, pts) in enumerate(link_solids):
            blo, bhi = bounds(pts, frames[:, i])
            solids.append((names[i], [(g, frames[:, i] @ P) for g, P in geoms],
                           blo[:, None], bhi[:, None]))
        for name, (g, P, c) in zip(() if cell is None else cell.names, obstacles):
            moved = c @ world[:3, :3].T + world[:3, 3]
            solids.append((name, [(g, np.broadcast_to(world @ P, (len(q), 4, 4)))],
                           moved.min(axis=0), moved.max(axis=0)))
        if not solids:
            return out.astype(str)
        import coal  # importable: coal_geometry made the solids

        request = coal.CollisionRequest()
        L = np.linalg.norm(ends - t, axis=-1)
        for name, geoms, blo, bhi in solids:
            near = overlap(lo, hi, blo, bhi, 0.0) & (out == "") & (L > 0)
            for c, k in zip(*np.nonzero(near)):
                beam = coal.Capsule(r, float(L[c, k]))
                Tb = _transform(coal, axis_pose((t + ends[c, k]) / 2, ends[c, k] - t))
                for g, P in geoms:
                    if coal.collide(beam, Tb, g, _transform(coal, P[c]), request,
                                    coal.CollisionResult()):
                        out[c, k] = name
                        break
        return out.astype(str)

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        b = self.blockers(model, q)
        detail = np.full(len(b), "", dtype=object)
        for c in np.flatnonzero((b != "").any(axis=1)):
            k = int(np.argmax(b[c] != ""))
            detail[c] = f"beam to {self.labels[k]} blocked by {b[c, k]}"
        return (Check(self.name, self.description, (b == "").all(axis=1), detail.astype(str)),)


def _transform(coal, T: np.ndarray):
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def sight_constraints(model: RobotModel, tracker: Tracker, idx: np.ndarray,
                      points: np.ndarray, *, robot: RobotGeometry | None = None,
                      cell: Cell | None = None) -> list[Constraint]:
    """The tracker's constraints on the measured points of indices ``idx`` (``-1``, or
    none: the tool point), tool-frame ``points`` ``(k, 3)``: :class:`TrackerAcceptance`
    when one of them has a normal, :class:`TrackerSight` when a ``robot`` or a ``cell``
    is given."""
    idx = np.asarray(idx, dtype=int).reshape(-1)
    labels = (tuple(model.marker_names[i] if i >= 0 else "the tool point" for i in idx)
              if idx.size else ("the tool point",))
    normals = np.full((len(points), 3), np.nan)
    for row, i in enumerate(idx):
        if i >= 0 and model.markers[i].normal is not None:
            normals[row] = model.markers[i].normal
    out: list[Constraint] = []
    if not np.isnan(normals).all():
        out.append(TrackerAcceptance(tracker, points, normals, labels))
    if robot is not None or cell is not None:
        out.append(TrackerSight(tracker, points, labels, robot, cell))
    return out
