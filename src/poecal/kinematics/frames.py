"""Link frames on joint axes: the least motion that puts a frame's axis onto a joint's line."""

from __future__ import annotations

import numpy as np

from poecal.lie import so3
from poecal.lie.vectors import perpendicular_basis

__all__ = ["onto_axis"]


def onto_axis(N: np.ndarray, local: np.ndarray, w: np.ndarray,
              p: np.ndarray | None = None) -> np.ndarray:
    """Frame ``N`` (4x4) turned least so that its ``local`` direction becomes ``w``, then
    moved least so that its origin lies on the line through ``p`` along ``w``.

    The turn is about ``N local x w``; for opposite directions, a half turn about a
    perpendicular axis.  ``p=None`` (a prismatic joint, whose line is free) keeps the
    origin.  ``local`` and ``w`` are unit vectors, in ``N``'s and the world's axes.
    """
    w0 = N[:3, :3] @ local
    c = np.cross(w0, w)
    s, cos = float(np.linalg.norm(c)), float(np.clip(w0 @ w, -1.0, 1.0))
    if s > 1e-15:
        R = so3.exp(c / s * np.arctan2(s, cos))
    else:
        R = np.eye(3) if cos > 0 else so3.exp(np.pi * perpendicular_basis(w0)[0])
    C = np.eye(4)
    C[:3, :3] = R @ N[:3, :3]
    C[:3, 3] = N[:3, 3] if p is None else p + ((N[:3, 3] - p) @ w) * w
    return C
