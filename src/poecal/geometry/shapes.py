"""Solid shapes for collision checks: boxes, spheres, cylinders, capsules and meshes.

Metres and radians.  Every shape carries ``pose``, the 4x4 transform of its own frame in
its parent frame (a link frame, the cell's frame): a box is centred on its frame with its
edges along the frame's axes, a sphere is centred on it, a cylinder and a capsule run
along the frame's z axis, centred (the capsule's ``length`` is that of its axis segment,
the hemispherical caps come on top), and a mesh's vertices are written in its frame.
The shapes are frozen dataclasses; ``placed(T)`` returns the same solid under another
parent transform (``T @ pose``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import ModelError
from poecal.kinematics.values import MAX_COORDINATE

__all__ = ["Box", "Sphere", "Cylinder", "Capsule", "Mesh", "Halfspace", "Shape", "kind",
           "pose_matrix", "axis_pose"]


def pose_matrix(T: ArrayLike | None, what: str = "pose") -> np.ndarray:
    """``T`` as a checked, read-only 4x4 rigid transform (None: the identity)."""
    if T is None:
        out = np.eye(4)
    else:
        out = np.array(T, dtype=float)
        if out.shape != (4, 4):
            raise ModelError(f"{what} must be a 4x4 matrix, got shape {out.shape}")
        if not np.all(np.isfinite(out)) or np.abs(out[:3, 3]).max() > MAX_COORDINATE:
            raise ModelError(f"{what} has a non-finite entry or a translation beyond "
                             f"{MAX_COORDINATE:g} m")
        R = out[:3, :3]
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0 \
                or np.abs(out[3] - [0, 0, 0, 1]).max() > 0:
            raise ModelError(f"{what} is not a rigid transform (rotation not orthonormal, or "
                             "bottom row not 0 0 0 1)")
    out.flags.writeable = False
    return out


def axis_pose(center: ArrayLike, axis: ArrayLike) -> np.ndarray:
    """The pose whose origin is ``center`` and whose z axis is the direction ``axis`` (any
    length but zero): the frame of a cylinder or capsule given by centre and axis."""
    z = np.asarray(axis, float)
    n = float(np.linalg.norm(z))
    if not n > 0.0:
        raise ModelError("an axis of zero length has no direction")
    z = z / n
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = center
    return T


def _positive(value: float, what: str) -> float:
    x = float(value)
    if not (0.0 < x <= MAX_COORDINATE):
        raise ModelError(f"{what} must be a positive length up to {MAX_COORDINATE:g} m, got {x!r}")
    return x


class _Placed:
    """What every shape shares: the pose and :meth:`placed`."""

    pose: np.ndarray

    def placed(self, T: ArrayLike):
        """The same solid with its frame moved by ``T``: pose ``T @ pose``."""
        return replace(self, pose=np.asarray(T, float) @ self.pose)


@dataclass(frozen=True, eq=False)
class Box(_Placed):
    """A box of edge lengths ``size`` (x, y, z), centred on its frame."""

    size: tuple[float, float, float]
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        s = tuple(_positive(v, "a box size") for v in np.asarray(self.size, float).ravel())
        if len(s) != 3:
            raise ModelError(f"a box size has 3 edge lengths, got {len(s)}")
        object.__setattr__(self, "size", s)
        object.__setattr__(self, "pose", pose_matrix(self.pose))


@dataclass(frozen=True, eq=False)
class Sphere(_Placed):
    """A sphere of ``radius``, centred on its frame."""

    radius: float
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive(self.radius, "a sphere radius"))
        object.__setattr__(self, "pose", pose_matrix(self.pose))


@dataclass(frozen=True, eq=False)
class Cylinder(_Placed):
    """A solid cylinder of ``radius`` and ``length`` along its frame's z axis, centred."""

    radius: float
    length: float
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive(self.radius, "a cylinder radius"))
        object.__setattr__(self, "length", _positive(self.length, "a cylinder length"))
        object.__setattr__(self, "pose", pose_matrix(self.pose))


@dataclass(frozen=True, eq=False)
class Capsule(_Placed):
    """The points within ``radius`` of the segment of ``length`` along its frame's z axis,
    centred (total extent ``length + 2 radius``; ``length`` 0 is a sphere)."""

    radius: float
    length: float
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive(self.radius, "a capsule radius"))
        length = float(self.length)
        if not (0.0 <= length <= MAX_COORDINATE):
            raise ModelError(f"a capsule length must be 0 or positive, got {length!r}")
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "pose", pose_matrix(self.pose))


@dataclass(frozen=True, eq=False)
class Mesh(_Placed):
    """A triangle mesh: ``vertices`` (V, 3) in its frame, ``faces`` (F, 3) vertex indices;
    ``source`` names where it was read from (a file, a URI), for messages."""

    vertices: np.ndarray
    faces: np.ndarray
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    source: str = ""

    def __post_init__(self):
        v = np.array(self.vertices, dtype=float)
        f = np.array(self.faces)
        label = f" ({self.source})" if self.source else ""
        if v.ndim != 2 or v.shape[1] != 3 or not len(v):
            raise ModelError(f"mesh vertices must be a non-empty (V, 3) array{label}, got "
                             f"shape {v.shape}")
        if not np.all(np.isfinite(v)) or np.abs(v).max() > MAX_COORDINATE:
            raise ModelError(f"mesh vertices must be finite and within {MAX_COORDINATE:g} m"
                             f"{label}")
        if f.ndim != 2 or f.shape[1] != 3 or not len(f) or not np.issubdtype(f.dtype,
                                                                               np.integer):
            raise ModelError(f"mesh faces must be a non-empty (F, 3) integer array{label}, "
                             f"got shape {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise ModelError(f"mesh faces index vertices outside 0..{len(v) - 1}{label}")
        v.flags.writeable = False
        f = f.astype(np.int64)
        f.flags.writeable = False
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "pose", pose_matrix(self.pose))



@dataclass(frozen=True, eq=False)
class Halfspace:
    """The solid below a plane (a floor): the points ``x`` with ``normal . x <= offset``,
    in the parent frame; ``normal`` is a unit vector pointing out of the solid (up)."""

    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    offset: float = 0.0

    def __post_init__(self):
        n = np.asarray(self.normal, float).ravel()
        norm = float(np.linalg.norm(n)) if n.size == 3 else 0.0
        if not norm > 0.0 or not np.isfinite(norm):
            raise ModelError(f"a half-space normal is 3 finite numbers, not zero, got {n}")
        d = float(self.offset)
        if not abs(d) <= MAX_COORDINATE:
            raise ModelError(f"a half-space offset is within {MAX_COORDINATE:g} m, got {d!r}")
        object.__setattr__(self, "normal", tuple(float(x) for x in n / norm))
        object.__setattr__(self, "offset", d / norm)

    def placed(self, T: ArrayLike) -> Halfspace:
        """The same solid seen from a frame in which its frame has pose ``T``."""
        T = np.asarray(T, float)
        n = T[:3, :3] @ np.asarray(self.normal)
        return Halfspace(tuple(n), self.offset + float(n @ T[:3, 3]))


#: Any solid of this module.
Shape = Box | Sphere | Cylinder | Capsule | Mesh


def kind(shape: Shape) -> str:
    """``"box"``, ``"sphere"``, ``"cylinder"``, ``"capsule"`` or ``"mesh"``."""
    return type(shape).__name__.lower()
