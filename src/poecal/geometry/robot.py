"""The robot's own solids: the shapes of each link, and where the links are at ``q``.

A :class:`LinkGeometry` is one rigid body of the arm: its name, the index ``joint`` of the
last chain joint that moves it (``-1``: fixed to the base), its frame at ``q = 0`` in the
base frame (``home``) and its shapes, each posed in that link frame.  At ``q`` the link
frame is ``E_1(q) ... E_k(q) home`` with ``k = joint + 1`` (the partial products of eq 10,
:func:`poecal.kinematics.fk.link_poses`): the same product of exponentials that places
the tool, so the link frames follow every calibrated screw.

Two links are *adjacent* when one joint of the chain separates them (their ``joint``
indices differ by at most one, or they are fixed to each other): they touch by design and
are never checked against each other (:meth:`RobotGeometry.self_pairs`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import ModelError
from poecal.geometry.shapes import Capsule, Shape, axis_pose, pose_matrix
from poecal.kinematics.fk import link_poses
from poecal.kinematics.model import RobotModel

__all__ = ["LinkGeometry", "RobotGeometry", "link_frames", "capsule_geometry"]


@dataclass(frozen=True, eq=False)
class LinkGeometry:
    """One link: ``name``, moved by chain joint ``joint`` (0-based; -1: fixed to the base),
    frame ``home`` at ``q = 0`` in the base frame, ``shapes`` posed in the link frame."""

    name: str
    joint: int
    home: np.ndarray
    shapes: tuple[Shape, ...]

    def __post_init__(self):
        if not isinstance(self.joint, (int, np.integer)) or self.joint < -1:
            raise ModelError(f"link {self.name!r}: joint must be -1 or a joint index, got "
                             f"{self.joint!r}")
        object.__setattr__(self, "joint", int(self.joint))
        object.__setattr__(self, "home", pose_matrix(self.home, f"link {self.name!r} home"))
        object.__setattr__(self, "shapes", tuple(self.shapes))


@dataclass(frozen=True, eq=False)
class RobotGeometry:
    """The links that have shapes, in chain order; ``source`` says where they came from
    (``"urdf collision"``, ``"capsules"``) for the output to name."""

    links: tuple[LinkGeometry, ...]
    source: str = ""

    def __post_init__(self):
        links = tuple(self.links)
        names = [lk.name for lk in links]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ModelError(f"link names given twice: {', '.join(twice)}")
        object.__setattr__(self, "links", links)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(lk.name for lk in self.links)

    @property
    def n_joints_needed(self) -> int:
        """The fewest chain joints a model needs to place these links."""
        return max((lk.joint for lk in self.links), default=-1) + 1

    def with_tool(self, model: RobotModel, shapes: Iterable[Shape], name: str = "tool"
                  ) -> RobotGeometry:
        """These links and one more, ``name``, holding ``shapes`` posed in the tool frame
        (a reflector nest, a camera, a gripper): moved by the last joint, at home ``M``."""
        tool = LinkGeometry(name, model.n_joints - 1, model.home, tuple(shapes))
        return RobotGeometry(self.links + (tool,), self.source)

    def self_pairs(self, skip: Iterable[tuple[str, str]] = ()) -> tuple[tuple[int, int], ...]:
        """Index pairs ``(i, j)``, ``i < j``, of links to check against each other: not
        adjacent (module docstring), and not named in ``skip`` (either order)."""
        names = self.names
        unknown = sorted({n for pair in skip for n in pair if n not in names})
        if unknown:
            raise ModelError(f"skipped pairs name links without geometry: {', '.join(unknown)}"
                             f"; links: {', '.join(names)}")
        skipped = {frozenset(p) for p in skip}
        out = []
        for i, a in enumerate(self.links):
            for j in range(i + 1, len(self.links)):
                b = self.links[j]
                if abs(a.joint - b.joint) >= 2 and frozenset((a.name, b.name)) not in skipped:
                    out.append((i, j))
        return tuple(out)


def link_frames(geometry: RobotGeometry, model: RobotModel, q: ArrayLike) -> np.ndarray:
    """The frame of every link of ``geometry`` at each configuration, in the base frame:
    ``(N, L, 4, 4)`` for ``q`` of shape ``(N, n)`` (or ``(n,)``, then ``N = 1``).

    ``E_1 ... E_k home`` with ``k`` the link's ``joint + 1`` (module docstring); the model's
    joint offsets (and joint errors) count, as in every forward kinematics.
    """
    if geometry.n_joints_needed > model.n_joints:
        raise ModelError(f"the link geometry needs {geometry.n_joints_needed} joints, the "
                         f"model {model.name!r} has {model.n_joints}")
    q = np.atleast_2d(np.asarray(q, float))
    partial = link_poses(model, q)  # (N, n, 4, 4)
    N = partial.shape[0]
    out = np.empty((N, len(geometry.links), 4, 4))
    for i, lk in enumerate(geometry.links):
        out[:, i] = lk.home if lk.joint < 0 else partial[:, lk.joint] @ lk.home
    return out


def _anchors(model: RobotModel) -> np.ndarray:
    """A point on each joint's axis at ``q = 0`` (the point nearest the previous one; the
    first nearest the base origin) and the tool origin last: ``(n + 1, 3)``."""
    points = []
    prev = np.zeros(3)
    for j in model.joints:
        w, v = j.screw[:3], j.screw[3:]
        if j.type == "prismatic":
            points.append(prev)  # the axis has a direction, no place: through the last
            continue
        foot = np.cross(w, v) / float(w @ w)  # the axis' point nearest the origin
        u = w / np.linalg.norm(w)
        prev = foot + u * float(u @ (prev - foot))
        points.append(prev)
    points.append(np.asarray(model.home[:3, 3], float))
    return np.array(points)


def capsule_geometry(model: RobotModel, radius: float) -> RobotGeometry:
    """Capsules of ``radius`` along the links of a model without link shapes (poecal YAML,
    DH): link ``i`` (moved by joint ``i``) is the segment from a point on joint ``i``'s axis
    to one on joint ``i + 1``'s (the last link to the tool origin), each point the nearest
    on its axis to the one before, at ``q = 0``; a zero-length link is a ball."""
    if not isinstance(radius, (int, float, np.floating)) or not radius > 0:
        raise ModelError(f"a link radius must be a positive number of metres, got {radius!r}")
    p = _anchors(model)
    links = []
    for i, joint in enumerate(model.joints):
        a, b = p[i], p[i + 1]
        d = b - a
        length = float(np.linalg.norm(d))
        pose = axis_pose((a + b) / 2, d if length > 1e-12 else [0.0, 0.0, 1.0])
        links.append(LinkGeometry(joint.name, i, np.eye(4),
                                  (Capsule(float(radius), length, pose),)))
    return RobotGeometry(tuple(links), source=f"capsules of radius {float(radius):g} m")
