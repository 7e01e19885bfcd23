"""Full pose measurements: a tool pose per reading, six residual rows (rotation, position).

Rows per measurement: ``log(R_model R_meas^T) / sigma_rot`` (3) and
``(p_model - p_meas) / sigma_pos`` (3).  A world twist ``(w, v)`` of the tool moves
the rotation error ``phi`` by ``J_l^{-1}(phi) w`` (eq 6) and the tool point by
``w x p + v``.  In a file: ``x, y, z`` and the quaternion ``qx, qy, qz, qw``, with
optional ``sigma_position`` and ``sigma_rotation``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from poecal.data.kinds.base import (
    POINT,
    CsvColumn,
    MeasurementFields,
    MeasurementKind,
    RowMap,
    as_numbers,
    check_magnitude,
    point_pose_maps,
    point_twist_rows,
)
from poecal.errors import DataError
from poecal.lie import numerics, so3
from poecal.lie.vectors import cross

if TYPE_CHECKING:
    from poecal.kinematics.data import ChainState

__all__ = ["POSE", "PoseKind", "QUATERNION", "rotation_errors"]

#: The quaternion columns of a pose (x, y, z, w order; no unit).
QUATERNION = ("qx", "qy", "qz", "qw")

_COLUMNS = (
    *(CsvColumn(p, "length", True, f"coordinate {p!r}") for p in POINT),
    *(CsvColumn(c, None, True, f"quaternion component {c!r}") for c in QUATERNION),
    CsvColumn("sigma_position", "length", False, "sigma_position"),
    CsvColumn("sigma_rotation", "angle", False, "sigma_rotation",
              misplaced="sigma_rotation needs pose data (qx, qy, qz, qw columns)"),
)


@dataclass(frozen=True)
class PoseKind(MeasurementKind):
    """Measured tool poses (:attr:`Measurements.poses`)."""

    def check_fields(self, meas: MeasurementFields, m: int) -> None:
        if meas.poses is None or np.shape(meas.poses) != (m, 4, 4):
            raise DataError("pose data need poses of shape (m, 4, 4)", source=meas.source)
        poses = as_numbers(meas.poses, "poses")
        check_magnitude(meas, poses.reshape(m, 16), "pose entry", "entry")
        object.__setattr__(meas, "poses", poses)

    def residual(self, st: ChainState, meas: MeasurementFields, sp: np.ndarray, sr: np.ndarray,
                 out: np.ndarray) -> RowMap:
        T = st.T
        rot = so3.log(rotation_errors(T[:, :3], meas.poses)).T  # (3, N)
        x = T[:, 3]
        np.divide(rot, sr, out=out[:3])
        np.divide(x - meas.poses[:, :3, 3].T, sp, out=out[3:])
        return RowMap(self, x, rot, 1.0 / sp, 1.0 / sr)

    def twist_rows(self, rows: RowMap, tw: np.ndarray) -> np.ndarray:
        # The rotation error moves by J_l^{-1}(phi) w = w - (phi x w)/2
        # + D(|phi|) phi x (phi x w)  (eq 6), per column.
        w = tw[:3]
        rot = rows.rot
        D = numerics.left_jacobian_inverse_w2(np.einsum("in,in->n", rot, rot))
        c1 = cross(rot[:, None], w)
        c2 = cross(rot[:, None], c1)
        return np.concatenate([(w - 0.5 * c1 + D * c2) * rows.inv_sr,
                               point_twist_rows(rows, tw)])

    def pose_maps(self, rows: RowMap, P: np.ndarray, out: np.ndarray, tmp: np.ndarray,
                  u: np.ndarray, fresh: bool) -> None:
        # position rows as for a point; rotation rows J_l^{-1}(phi) R w (over sigma_rot)
        point_pose_maps(rows, P, out[:, :, 3:], tmp, u)
        R = P[:, :, :3]
        Jr = rotation_rows(rows)  # (J_l^{-1} R)[i, j] = sum_l Jr[i, l] R[l, j]
        for i in range(3):
            o = np.multiply(R[:, 0], Jr[i, 0], out=out[:, :3, i])
            o += np.multiply(R[:, 1], Jr[i, 1], out=tmp)
            o += np.multiply(R[:, 2], Jr[i, 2], out=tmp)
        if fresh:  # the v-columns of the rotation rows: zero, and never written again
            out[:, 3:, :3] = 0.0

    def place_point_columns(self, out: np.ndarray, direct: np.ndarray) -> None:
        out[:, :3] = 0.0
        out[:, 3:] = direct.transpose(1, 0, 2)

    def error_sizes(self, e: np.ndarray, sp: np.ndarray, sr: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray | None]:
        return np.linalg.norm(e[:, 3:], axis=1) * sp, np.linalg.norm(e[:, :3], axis=1) * sr


def rotation_errors(R: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """``R_model R_meas^T`` ``(N, 3, 3)`` of batch-last ``R`` ``(3, 3, N)`` and ``poses``
    ``(N, 4, 4)``: nine three-term sums over contiguous rows (an einsum of the two
    layouts is four times slower)."""
    Rm = poses[:, :3, :3].transpose(1, 2, 0)  # [j, k, n]
    out = np.empty((R.shape[-1], 3, 3))
    for i in range(3):
        for j in range(3):
            out[:, i, j] = R[i, 0] * Rm[j, 0] + R[i, 1] * Rm[j, 1] + R[i, 2] * Rm[j, 2]
    return out


def rotation_rows(rows: RowMap) -> np.ndarray:
    """``J_l^{-1}(phi) / sigma_rot`` as ``(3, 3, N)`` (eq 6):
    ``I - [phi]/2 + D [phi]^2`` with ``[phi]^2 = phi phi^T - |phi|^2 I``."""
    phi = rows.rot
    t2 = np.einsum("in,in->n", phi, phi)
    D = numerics.left_jacobian_inverse_w2(t2)
    out = np.einsum("in,jn->ijn", phi, phi) * D
    diag = 1.0 - D * t2
    for i in range(3):
        out[i, i] += diag
    h0, h1, h2 = 0.5 * phi
    out[0, 1] += h2
    out[0, 2] -= h1
    out[1, 0] -= h2
    out[1, 2] += h0
    out[2, 0] += h1
    out[2, 1] -= h0
    out *= rows.inv_sr
    return out


#: The pose kind.
POSE = PoseKind("pose", rows=6, csv_columns=_COLUMNS,
                csv_selects=QUATERNION)
