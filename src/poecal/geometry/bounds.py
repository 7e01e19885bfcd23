"""Axis-aligned bounding boxes of shapes, batched over placements: the cheap first test.

A box that holds a solid in its own frame is given by its 8 corners (:func:`corners`);
moved by a transform, the corners' smallest and largest coordinates bound the moved
solid (loosely: the moved box is turned).  Two solids whose bounds, widened by a
clearance, do not overlap are farther apart than the clearance, so the exact query
(:mod:`poecal.geometry.collision`) is asked only of the pairs whose bounds overlap.
"""

from __future__ import annotations

import numpy as np

from poecal.geometry.shapes import Box, Capsule, Cylinder, Mesh, Shape, Sphere

__all__ = ["corners", "bounds", "overlap"]


def corners(shape: Shape) -> np.ndarray:
    """The 8 corners of a box holding ``shape``, in the shape's parent frame (its pose
    applied): ``(8, 3)``."""
    if isinstance(shape, Mesh):
        lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
    else:
        if isinstance(shape, Box):
            half = np.asarray(shape.size) / 2
        elif isinstance(shape, Sphere):
            half = np.full(3, shape.radius)
        elif isinstance(shape, Cylinder):
            half = np.array([shape.radius, shape.radius, shape.length / 2])
        elif isinstance(shape, Capsule):
            half = np.array([shape.radius, shape.radius, shape.length / 2 + shape.radius])
        else:
            raise TypeError(f"not a shape: {type(shape).__name__}")
        lo, hi = -half, half
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                  for z in (lo[2], hi[2])])
    return c @ shape.pose[:3, :3].T + shape.pose[:3, 3]


def bounds(points: np.ndarray, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lower and upper corners ``(N, 3)`` of the box holding ``points`` ``(K, 3)`` moved
    by each of ``frames`` ``(N, 4, 4)``."""
    moved = np.einsum("nij,kj->nki", frames[:, :3, :3], points) + frames[:, None, :3, 3]
    return moved.min(axis=1), moved.max(axis=1)


def overlap(lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray,
            margin: float) -> np.ndarray:
    """Whether boxes ``a`` and ``b`` (``(..., 3)`` corners) come within ``margin`` of each
    other, per leading index."""
    return np.all((lo_a <= hi_b + margin) & (lo_b <= hi_a + margin), axis=-1)
