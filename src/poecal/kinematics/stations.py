"""Instrument stations: the places a tracker stood while measuring one robot.

A laser tracker often cannot see the whole workspace from one place, so it is
moved between readings.  Each placement (a *station*) measures in its own frame.
A station's ``pose`` is that frame in the measurement frame, the frame the
model's ``base`` refers to, so a reading taken from station ``s`` is predicted by
``inverse(pose_s) @ base @ f(q)`` (``@ marker`` for a point).  A model with no
stations, or data without a station column, use the measurement frame itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import ModelError
from poecal.kinematics.joint_errors import frozen_array
from poecal.kinematics.rigid import BOTTOM_TOL, RIGID_TOL
from poecal.lie import so3

__all__ = ["Station", "rigid_pose"]


def rigid_pose(T: ArrayLike, what: str) -> np.ndarray:
    """``T`` as a read-only ``(4, 4)`` rigid transform, or a :class:`ModelError` naming ``what``.

    Rotations orthonormal to :data:`~poecal.kinematics.rigid.RIGID_TOL` (1e-6, the
    rule of IK targets too) are accepted and re-orthonormalized (round-off in a file
    must not leak into exp/log identities); those orthonormal to round-off are kept
    bit-exact.
    """
    T = frozen_array(T, (4, 4), what)
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > RIGID_TOL or np.linalg.det(R) < 0:
        raise ModelError("rotation part is not orthonormal with det +1", where=what)
    if np.abs(T[3] - [0, 0, 0, 1]).max() > BOTTOM_TOL:
        raise ModelError("last row must be [0, 0, 0, 1]", where=what)
    out = np.array(T)
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-14:
        out[:3, :3] = so3.project_to_so3(R)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Station:
    """One instrument station: its label and its frame in the measurement frame (metres).

    ``pose`` maps station coordinates to measurement-frame coordinates:
    ``p_measurement = pose @ p_station``.
    """

    name: str
    pose: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ModelError(f"a station needs a non-empty name, got {self.name!r}")
        object.__setattr__(self, "pose", rigid_pose(self.pose, f"station {self.name!r}"))
