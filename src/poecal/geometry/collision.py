"""Collision queries over configurations: the robot's links against the cell and each other.

A :class:`CollisionScene` holds the robot's link shapes (:class:`~poecal.geometry.robot.
RobotGeometry`), the obstacles and the floor (a :class:`~poecal.geometry.shapes.Halfspace`),
all in the robot's base frame, and the pairs it checks:

- every link that moves (``joint >= 0``) against every obstacle and the floor (a link
  fixed to the base never moves: where it stands is the cell's business, not a plan's);
- every two links that are not adjacent (:meth:`RobotGeometry.self_pairs`), less a skip
  set of link-name pairs (an SRDF's ``disable_collisions``, pairs that touch at ``q = 0``:
  :meth:`CollisionScene.touching_pairs`).

The queries are coal's (the FCL extension pinocchio uses): meshes as ``BVHModelOBBRSS``,
boxes, spheres, cylinders, capsules and half-spaces as coal's primitives.
:meth:`CollisionScene.check` says per configuration whether a pair is closer than a
clearance (coal's ``security_margin``: two solids closer than it collide) and names it;
:meth:`CollisionScene.distances` gives every pair's distance (the smallest over the two
links' shapes; zero or negative where they touch or overlap).  ``check`` asks coal only
of the pairs whose bounding boxes come within the clearance, found for all configurations
at once with numpy (:mod:`poecal.geometry.bounds`).  Both take the link frames
of many configurations at once, ``(N, L, 4, 4)`` (:func:`~poecal.geometry.robot.
link_frames`), and loop over them inside: coal answers one pair at one placement per call.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import ModelError, PoecalError
from poecal.geometry.bounds import bounds, corners, overlap
from poecal.geometry.robot import RobotGeometry
from poecal.geometry.shapes import Box, Capsule, Cylinder, Halfspace, Mesh, Shape, Sphere

__all__ = ["Hit", "CollisionCheck", "CollisionScene", "CoalShapes", "coal_geometry"]

INSTALL_HINT = "pip install 'poecal[cell]' (coal and trimesh)"


def _coal():
    try:
        import coal
    except ImportError:
        raise PoecalError(f"collision checks need the coal package: {INSTALL_HINT}") from None
    return coal


def coal_geometry(shape: Shape | Halfspace):
    """The coal collision geometry of ``shape`` in its own frame (the pose not applied; a
    half-space is in its parent frame)."""
    coal = _coal()
    if isinstance(shape, Box):
        return coal.Box(*shape.size)
    if isinstance(shape, Sphere):
        return coal.Sphere(shape.radius)
    if isinstance(shape, Cylinder):
        return coal.Cylinder(shape.radius, shape.length)
    if isinstance(shape, Capsule):
        return coal.Capsule(shape.radius, shape.length)
    if isinstance(shape, Halfspace):
        return coal.Halfspace(np.array(shape.normal), shape.offset)
    if isinstance(shape, Mesh):
        bvh = coal.BVHModelOBBRSS()
        bvh.beginModel(len(shape.faces), len(shape.vertices))
        bvh.addVertices(np.ascontiguousarray(shape.vertices, dtype=float))
        bvh.addTriangles(np.ascontiguousarray(shape.faces, dtype=np.int64))
        bvh.endModel()
        return bvh
    raise TypeError(f"not a shape: {type(shape).__name__}")


def _hull(mesh_geometry):
    """The convex hull of a mesh's coal BVH (qhull, in coal), or None where qhull cannot
    make one (a flat or degenerate mesh): the mesh alone is then checked."""
    try:
        mesh_geometry.buildConvexHull(True, "Qt")
        return mesh_geometry.convex
    except Exception:  # noqa: BLE001 - coal's qhull errors are C++ exceptions of any kind
        return None


class CoalShapes:
    """The coal geometry of shapes, built once per shape (by identity) and shared by the
    scenes made with it: a primitive's coal primitive, a mesh's BVH and its convex hull.

    A mesh read from a URDF made for display can hold 50,000 triangles; its BVH takes a
    tenth of a second to build, and a query between two such meshes a few milliseconds.
    The hull contains the mesh, so a pair whose hulls are farther apart than the
    clearance is clear without asking the meshes (about 10 µs); only pairs whose hulls
    come that close are asked of the meshes, so every answer is the meshes'."""

    def __init__(self) -> None:
        self._built: dict[int, tuple] = {}

    def get(self, shape: Shape | Halfspace) -> tuple[object, object | None]:
        """``(geometry, hull)`` of ``shape`` (hull None but for a mesh)."""
        hit = self._built.get(id(shape))
        if hit is None or hit[0] is not shape:  # the shape kept alive: its id stays its own
            geometry = coal_geometry(shape)
            hit = (shape, geometry, _hull(geometry) if isinstance(shape, Mesh) else None)
            self._built[id(shape)] = hit
        return hit[1], hit[2]


def _transform(T: np.ndarray):
    return _coal().Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


@dataclass(frozen=True)
class Hit:
    """Two solids closer than the clearance in one configuration: the link (or obstacle)
    names, and the distance of the first two of their shapes found that close (0 or less
    where they touch or overlap)."""

    first: str
    second: str
    distance: float

    def __str__(self) -> str:
        return f"{self.first} and {self.second}"


@dataclass(frozen=True, eq=False)
class CollisionCheck:
    """Per configuration: ``colliding[c]`` (any pair closer than ``clearance``) and
    ``hits[c]`` (those pairs: the first found, or all of them with ``all_hits``)."""

    clearance: float
    colliding: np.ndarray
    hits: tuple[tuple[Hit, ...], ...]

    def first(self, c: int) -> Hit | None:
        """The first pair found colliding in configuration ``c``, or None."""
        return self.hits[c][0] if self.hits[c] else None


class CollisionScene:
    """The robot's links, the obstacles and the floor, in the base frame, and the pairs to
    check (module docstring).

    Parameters
    ----------
    robot : RobotGeometry
    obstacles : sequence of Shape
        Posed in the base frame.
    obstacle_names : sequence of str, optional
        For the hits (default ``obstacles[0]``, ``obstacles[1]``, ...).
    floor : Halfspace, optional
        The solid below the floor, in the base frame; None: no floor.
    skip : iterable of (str, str)
        Link pairs never checked against each other.
    shapes : CoalShapes, optional
        The coal geometry already built for these shapes (scenes of one robot share it);
        default: built here.
    """

    def __init__(self, robot: RobotGeometry, obstacles: Sequence[Shape] = (), *,
                 obstacle_names: Sequence[str] | None = None, floor: Halfspace | None = None,
                 skip: Iterable[tuple[str, str]] = (), shapes: CoalShapes | None = None):
        obstacles = tuple(obstacles)
        names = (tuple(obstacle_names) if obstacle_names is not None
                 else tuple(f"obstacles[{i}]" for i in range(len(obstacles))))
        if len(names) != len(obstacles):
            raise ModelError(f"{len(names)} obstacle names for {len(obstacles)} obstacles")
        self.robot = robot
        self.obstacles = obstacles
        self.obstacle_names = names
        self.floor = floor
        skip = tuple(tuple(p) for p in skip)
        self.skip = skip
        self.shapes = shapes = CoalShapes() if shapes is None else shapes
        # the coal geometry and hull of every link shape (link index, shape) and world solid
        self._link_geoms = [[(*shapes.get(s), s.pose) for s in lk.shapes]
                            for lk in robot.links]
        world = [(n, *shapes.get(s), _transform(s.pose)) for n, s in zip(names, obstacles)]
        if floor is not None:
            world.append(("floor", *shapes.get(floor), _transform(np.eye(4))))
        self._world = world
        moving = [i for i, lk in enumerate(robot.links) if lk.joint >= 0 and lk.shapes]
        self.world_pairs = tuple((i, w) for i in moving for w in range(len(world)))
        self.self_pairs = tuple((i, j) for i, j in robot.self_pairs(skip)
                                if robot.links[i].shapes and robot.links[j].shapes)
        # the bounding-box corners of each link (in its frame) and each obstacle
        self._link_corners = [np.concatenate([corners(s) for s in lk.shapes])
                              if lk.shapes else np.zeros((0, 3)) for lk in robot.links]
        self._world_bounds = [(c.min(axis=0), c.max(axis=0))
                              for c in (corners(s) for s in obstacles)]

    @property
    def pair_names(self) -> tuple[tuple[str, str], ...]:
        """The names of the pairs :meth:`distances` reports, in its column order: link
        against world solid first, then link against link."""
        links = self.robot.names
        return (tuple((links[i], self._world[w][0]) for i, w in self.world_pairs)
                + tuple((links[i], links[j]) for i, j in self.self_pairs))

    def _frames(self, frames: ArrayLike) -> np.ndarray:
        F = np.asarray(frames, float)
        if F.ndim == 3:
            F = F[None]
        if F.ndim != 4 or F.shape[1:] != (len(self.robot.links), 4, 4):
            raise ModelError(f"link frames must have shape (N, {len(self.robot.links)}, 4, 4),"
                             f" got {F.shape}")
        return F

    def _placed(self, F: np.ndarray) -> list[list]:
        """The coal transform of every link shape at the link frames ``F`` (L, 4, 4)."""
        return [[_transform(F[i] @ pose) for _, _, pose in shapes]
                for i, shapes in enumerate(self._link_geoms)]

    def _candidates(self, F: np.ndarray, clearance: float) -> np.ndarray:
        """``(N, P)``: the pairs (in :attr:`pair_names` order) whose bounding boxes come
        within ``clearance`` (:mod:`poecal.geometry.bounds`); the others are farther."""
        boxes = {}
        for i, pts in enumerate(self._link_corners):
            if len(pts):
                boxes[i] = bounds(pts, F[:, i])
        out = np.empty((len(F), len(self.world_pairs) + len(self.self_pairs)), bool)
        for p, (i, w) in enumerate(self.world_pairs):
            if w < len(self._world_bounds):
                out[:, p] = overlap(*boxes[i], *self._world_bounds[w], clearance)
            else:  # the floor: some corner of the link's box within clearance above it
                n = np.asarray(self.floor.normal)
                moved = np.einsum("nij,kj->nki", F[:, i, :3, :3], self._link_corners[i]) \
                    + F[:, i, None, :3, 3]
                out[:, p] = (moved @ n).min(axis=1) <= self.floor.offset + clearance
        for p, (i, j) in enumerate(self.self_pairs, start=len(self.world_pairs)):
            out[:, p] = overlap(*boxes[i], *boxes[j], clearance)
        return out

    def _pairs(self):
        """``(first name, second name, [(geometry, which transform), ...] per side)``."""
        links = self.robot.names
        for i, w in self.world_pairs:
            yield links[i], self._world[w][0], ("link", i), ("world", w)
        for i, j in self.self_pairs:
            yield links[i], links[j], ("link", i), ("link", j)

    def _sides(self, side, placed):
        """``[(geometry, hull or None, coal transform), ...]`` of one side of a pair."""
        kind, k = side
        if kind == "world":
            return [self._world[k][1:]]
        return [(g, h, placed[k][s]) for s, (g, h, _) in enumerate(self._link_geoms[k])]

    def check(self, frames: ArrayLike, clearance: float = 0.0, *,
              all_hits: bool = False) -> CollisionCheck:
        """Whether any checked pair is closer than ``clearance`` (metres, >= 0), per
        configuration of ``frames`` ``(N, L, 4, 4)``; the first pair found (or every pair,
        ``all_hits``) named in the result."""
        coal = _coal()
        clearance = float(clearance)
        if not clearance >= 0.0:
            raise ModelError(f"the clearance must be 0 or more metres, got {clearance!r}")
        F = self._frames(frames)
        request = coal.CollisionRequest()
        request.security_margin = clearance
        colliding = np.zeros(len(F), bool)
        hits = []
        pairs = list(self._pairs())
        near = self._candidates(F, clearance)
        for c in range(len(F)):
            placed = self._placed(F[c]) if near[c].any() else None
            found: list[Hit] = []
            for p in np.flatnonzero(near[c]):
                a_name, b_name, a, b = pairs[p]
                d = self._collide(coal, request, self._sides(a, placed), self._sides(b, placed))
                if d is not None:
                    found.append(Hit(a_name, b_name, d))
                    if not all_hits:
                        break
            colliding[c] = bool(found)
            hits.append(tuple(found))
        colliding.flags.writeable = False
        return CollisionCheck(clearance, colliding, tuple(hits))

    @staticmethod
    def _collide(coal, request, side_a, side_b) -> float | None:
        """The distance of the first shape pair closer than the request's margin, or None.

        A pair whose hulls are clear is clear (:class:`CoalShapes`).  Against a half-space
        (the floor) a mesh's hull is exact: the mesh's lowest point is one of its vertices,
        a vertex of the hull.  Two meshes are asked coal's distance query, which prunes by
        its bounding volumes' distances and is 10-30x faster on meshes of thousands of
        triangles than its collision query with a security margin (the same question).
        """
        margin = request.security_margin
        for ga, ha, ta in side_a:
            for gb, hb, tb in side_b:
                a, b = (ga if ha is None else ha), (gb if hb is None else hb)
                if (ha is not None or hb is not None) and not coal.collide(
                        a, ta, b, tb, request, coal.CollisionResult()):
                    continue
                if ha is not None and isinstance(gb, coal.Halfspace):
                    exact_a = ha  # its hull came within the margin: so does the mesh
                elif isinstance(ga, coal.BVHModelBase) and isinstance(gb, coal.BVHModelBase):
                    d = float(coal.distance(ga, ta, gb, tb, coal.DistanceRequest(),
                                            coal.DistanceResult()))
                    if d <= margin:
                        return d
                    continue
                elif coal.collide(ga, ta, gb, tb, request, coal.CollisionResult()):
                    exact_a = ga
                else:
                    continue
                return float(coal.distance(exact_a, ta, gb, tb, coal.DistanceRequest(),
                                           coal.DistanceResult()))
        return None

    def distances(self, frames: ArrayLike) -> np.ndarray:
        """The distance of every pair of :attr:`pair_names` at each configuration of
        ``frames`` ``(N, L, 4, 4)``: ``(N, P)`` metres, the smallest over the shapes of the
        two sides (zero or negative where they touch or overlap)."""
        coal = _coal()
        F = self._frames(frames)
        pairs = list(self._pairs())
        out = np.empty((len(F), len(pairs)))
        request = coal.DistanceRequest()
        for c in range(len(F)):
            placed = self._placed(F[c])
            for p, (_, _, a, b) in enumerate(pairs):
                best = np.inf
                for ga, _, ta in self._sides(a, placed):
                    for gb, _, tb in self._sides(b, placed):
                        result = coal.DistanceResult()
                        best = min(best, coal.distance(ga, ta, gb, tb, request, result))
                out[c, p] = best
        return out

    def touching_pairs(self, frames: ArrayLike, clearance: float = 0.0
                       ) -> tuple[tuple[str, str], ...]:
        """The link pairs closer than ``clearance`` in the configuration ``frames``
        ``(L, 4, 4)`` (e.g. at ``q = 0``): the pairs a skip set leaves out, since they
        touch by design."""
        links = self.robot.names
        only_self = CollisionScene(self.robot, skip=self.skip, shapes=self.shapes)
        hits = only_self.check(frames, clearance, all_hits=True).hits[0]
        return tuple((h.first, h.second) for h in hits if h.second in links)
