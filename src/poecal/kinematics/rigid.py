"""Whether a batch of 4x4 matrices are rigid transforms: the check of IK targets.

A target pose whose rotation block is zero, scaled, sheared or a reflection is not a
pose any robot can take: :func:`inverse_kinematics` would chase a ``so3.log`` of a
non-rotation and could report it "reached".  The rule, stated once:

* the rotation block ``R`` is orthonormal, ``max |R^T R - I| <= RIGID_TOL``, with
  ``|det R - 1| <= DET_TOL`` (no reflection; ``DET_TOL = 3 RIGID_TOL`` bounds how far
  from 1 the determinant of a matrix orthonormal within ``RIGID_TOL`` can be, so it
  refuses nothing the first test takes but a reflection);
* the bottom row is ``[0, 0, 0, 1]`` within :data:`BOTTOM_TOL`.

:data:`RIGID_TOL` is the tolerance model files allow their rotation matrices
(:mod:`poecal.io._schema`), so a pose that passes there passes here.  The rows that
pass are re-orthonormalized (:func:`rigid_rows`) unless they already are to
round-off, so round-off in a table does not leak into the rotation error.
"""

from __future__ import annotations

import numpy as np

from poecal.lie import so3

__all__ = ["RIGID_TOL", "DET_TOL", "BOTTOM_TOL", "first_non_rigid", "rigid_rows"]

#: Largest ``|R^T R - I|`` entry and ``|det R - 1|`` of a rotation block taken.
RIGID_TOL = 1e-6
#: Largest ``|det R - 1|`` taken: ``det(I + E) ~ 1 + tr(E) / 2`` for ``R^T R = I + E``.
DET_TOL = 3 * RIGID_TOL
#: Largest deviation of the bottom row from ``[0, 0, 0, 1]`` taken.
BOTTOM_TOL = 1e-12
_ROUND_OFF = 1e-14


def _deviations(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row: ``max |R^T R - I|``, ``det R``, ``max |bottom row - [0, 0, 0, 1]|``."""
    R = T[:, :3, :3]
    ortho = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    bottom = np.abs(T[:, 3, :] - [0.0, 0.0, 0.0, 1.0]).max(axis=1)
    return ortho, np.linalg.det(R), bottom


def first_non_rigid(T: np.ndarray) -> tuple[int, str] | None:
    """``(row, problem)`` of the first matrix of the finite ``(N, 4, 4)`` batch ``T``
    that is not a rigid transform (the rule in the module docstring), or None.

    >>> first_non_rigid(np.eye(4)[None]) is None
    True
    >>> first_non_rigid(np.stack([np.eye(4), np.diag([2.0, 1, 1, 1])]))[0]
    1
    """
    ortho, det, bottom = _deviations(T)
    bad_r = ~((ortho <= RIGID_TOL) & (np.abs(det - 1.0) <= DET_TOL))
    bad_b = ~(bottom <= BOTTOM_TOL)
    bad = np.flatnonzero(bad_r | bad_b)
    if bad.size == 0:
        return None
    i = int(bad[0])
    if bad_r[i]:
        kind = "a reflection, not a rotation" if det[i] < 0 else "not a rotation"
        return i, (f"the rotation block is {kind} (max |R^T R - I| = "
                   f"{ortho[i]:.3g}, det R = {det[i]:.3g}; a rotation has max |R^T R - I| <= "
                   f"{RIGID_TOL:g} and |det R - 1| <= {DET_TOL:g})")
    row = ", ".join(f"{x:g}" for x in T[i, 3])
    return i, f"the bottom row is [{row}], expected [0, 0, 0, 1]"


def rigid_rows(T: np.ndarray) -> np.ndarray:
    """``T`` (checked by :func:`first_non_rigid`) with each rotation block that is not
    orthonormal to round-off replaced by the nearest rotation, and the bottom row
    exact; a new array, rows already exact kept bit for bit."""
    out = np.array(T, dtype=float)
    ortho, _, _ = _deviations(out)
    fix = np.flatnonzero(ortho > _ROUND_OFF)
    if fix.size:
        out[fix, :3, :3] = so3.project_to_so3(out[fix, :3, :3])
    out[:, 3, :] = [0.0, 0.0, 0.0, 1.0]
    return out
