"""3-vectors on axis 0: one cross product for single vectors and batch-last arrays.

Batch-last code (:mod:`poecal.kinematics.batch`) keeps the 3 components on the first
axis and the configurations last, so ``cross`` works over axis 0 with the other
axes broadcast; for a single vector ``(3,)`` it is ~15x faster than ``np.cross``,
whose axis handling costs microseconds per call.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["cross", "perpendicular_basis"]


def cross(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """``a x b`` over axis 0 (length 3), the other axes broadcast: shape ``(3, ...)``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def perpendicular_basis(w: ArrayLike, ref: ArrayLike | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``a, b`` with ``(a, b, w)`` right-handed and orthonormal, for unit ``w``.

    ``a = w x e / |w x e|`` with ``e`` the coordinate axis least aligned with ``ref``
    (default ``w``), ``b = w x a``.  A basis built for a slightly moved axis with
    ``ref`` = the original axis therefore changes continuously with it.  One axis
    ``(3,)``, not batched (callers loop over joints).
    """
    w = np.asarray(w, dtype=float)
    e = np.eye(3)[int(np.argmin(np.abs(w if ref is None else np.asarray(ref, float))))]
    a = cross(w, e)
    a /= np.sqrt(a @ a)
    return a, cross(w, a)
