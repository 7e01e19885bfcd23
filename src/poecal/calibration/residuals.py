"""Errors between model and measurements, and the identification Jacobian.

Two error forms are provided:

* :func:`pose_error_twist` -- the paper's ``y = log(T_a T_n^{-1})`` (section 3.1),
  and :func:`identification_jacobian` -- its matrix ``A`` of eq 21-24 over all
  ``7n + 6`` parameters ``(dx_i, dA_i, dGamma)`` of eq 18.
* :func:`residuals` -- what the solvers minimize: per pose the rotation error
  ``log(R_model R_meas^T)`` and the position error ``p_model - p_meas`` (per
  marker, the position error alone), each divided by its standard deviation,
  with the exact derivative with respect to any set of parameter blocks.  The
  two forms agree to first order (``y`` expressed at the tool point); this one
  reports in metres and radians and weighs them meaningfully.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.chain import ChainState, chain_state, cross_bl, cross_bl_p
from poecal.calibration.measurements import Measurements
from poecal.calibration.parameters import Block
from poecal.kinematics.fk import _prefixes, check_joints, joint_exponentials
from poecal.kinematics.model import RobotModel
from poecal.lie import _numerics as _nm
from poecal.lie import se3, so3

__all__ = [
    "Weights",
    "pose_error_twist",
    "identification_jacobian",
    "Residuals",
    "residuals",
    "residual_blocks",
    "measurement_errors",
    "errors_from_residuals",
    "marker_points",
]


@dataclass(frozen=True)
class Weights:
    """Default measurement standard deviations.

    ``position_m`` (10 µm) and ``rotation_rad`` (0.1 mrad) are a good laser
    tracker's; per-row ``sigma_*`` columns of the data override them.
    """

    position_m: float = 10e-6
    rotation_rad: float = 1e-4


def pose_error_twist(T_meas: np.ndarray, T_model: np.ndarray) -> np.ndarray:
    """The paper's error ``y = log(T_a T_n^{-1})`` (section 3.1), shape ``(..., 6)``."""
    return se3.log(np.asarray(T_meas) @ se3.inverse(T_model))


def identification_jacobian(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """The paper's ``A = [r_1 .. r_n | Q_1 .. Q_n | Q_M]`` of eq 21-24, ``(..., 6, 7n+6)``.

    Columns are ordered as ``p`` of eq 18: ``dx_1..dx_n``, then ``(dw_i, dv_i)``
    per joint, then ``(dw_M, dv_M) = dGamma`` with ``M = exp(Gamma)``.  Rows are the
    base-frame twist ``df f^{-1}`` (the model's ``base`` is not applied).
    """
    q = check_joints(model, q)
    n = model.n_joints
    E = joint_exponentials(model, q)
    P = [np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4))] + _prefixes(E)
    t = q + model.offsets
    S = model.screws
    out = np.empty(q.shape[:-1] + (6, 7 * n + 6))
    for k in range(n):
        Ad = se3.adjoint(P[k])
        out[..., :, k] = Ad @ S[k]  # eq 21
        Q = t[..., k, None, None] * se3.left_jacobian(S[k] * t[..., k, None])
        out[..., :, n + 6 * k : n + 6 * k + 6] = Ad @ Q  # eq 22
    gamma = se3.log(model.home)
    out[..., :, 7 * n :] = se3.adjoint(P[n]) @ se3.left_jacobian(gamma)  # eq 23
    return out


@dataclass(frozen=True, eq=False)
class Residuals:
    """Scaled residual vector and Jacobian of one evaluation.

    Attributes
    ----------
    r : ndarray, shape (m_rows,)
        ``(model - measured) / sigma``, rows grouped per measurement.
    J : ndarray, shape (m_rows, p) or None
        ``dr / dp`` for the concatenated blocks.
    rows_per_measurement : int
        6 for pose data (rotation x3, position x3), 3 for positions.
    """

    r: np.ndarray
    J: np.ndarray | None
    rows_per_measurement: int

    @property
    def cost(self) -> float:
        return 0.5 * float(self.r @ self.r)


def row_sigmas(meas: Measurements, weights: Weights | None) -> tuple[np.ndarray, np.ndarray]:
    m = len(meas)
    if weights is None:  # unscaled errors
        return np.ones(m), np.ones(m)
    sp = meas.sigma_position if meas.sigma_position is not None else np.full(m, weights.position_m)
    sr = meas.sigma_rotation if meas.sigma_rotation is not None else np.full(m,
                                                                             weights.rotation_rad)
    return sp, sr


def marker_points(model: RobotModel, marker: np.ndarray) -> np.ndarray:
    """Tool-frame point of each row's marker index, batch-last ``(3, N)`` (origin for ``-1``)."""
    pts = np.zeros((3, len(marker)))
    if model.markers:
        mp = model.marker_positions
        has = marker >= 0
        pts[:, has] = mp[marker[has]].T
    return pts


def residual_blocks(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...] = (),
                    weights: Weights | None = Weights(), *, jacobian: bool = True,
                    state: ChainState | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Batch-last form of :func:`residuals`: ``r`` ``(rpm, N)`` and ``J`` ``(rpm, p, N)``.

    ``rpm`` is 6 for poses (rotation x3, position x3) and 3 for positions.  The
    solvers fold ``J`` straight into ``J^T J`` without reordering it.
    """
    st = chain_state(model, meas.q) if state is None else state
    sp, sr = row_sigmas(meas, weights)
    N = len(meas)
    T = st.T
    R = T[:, :3]
    if meas.kind == "pose":
        Rm = meas.poses[:, :3, :3]
        err = np.einsum("ikn,njk->nij", R, Rm)  # R_model R_meas^T, (N, 3, 3)
        rot = so3.log(err).T  # (3, N)
        x = T[:, 3]
        r = np.concatenate([rot / sr, (x - meas.poses[:, :3, 3].T) / sp])
        rpm = 6
    else:
        pts = marker_points(st.model, meas.marker)
        x = np.einsum("ikn,kn->in", R, pts) + T[:, 3]
        r = (x - meas.positions.T) / sp
        rpm = 3
    if not jacobian:
        return r, None
    P = sum(b.size for b in blocks)
    J = np.empty((rpm, P, N))
    isp = 1.0 / sp
    if meas.kind == "pose":
        isr = 1.0 / sr
        # J_l^{-1}(phi) w = w - (phi x w)/2 + D(|phi|) phi x (phi x w)  (eq 6), per column
        D = _nm.inv_coeff(np.einsum("in,in->n", rot, rot))
    # Twist columns of all blocks first, then one pass maps them to rows.
    tws, tw_cols, col = [], [], 0
    for b in blocks:
        tw = b.twist_columns(st)
        sl = slice(col, col + b.size)
        col += b.size
        if tw is None:
            direct = b.marker_columns(st, meas.marker) * isp
            if meas.kind == "pose":
                J[:3, sl] = 0.0
                J[3:, sl] = direct
            else:
                J[:, sl] = direct
            continue
        tws.append(tw)
        tw_cols.append(np.arange(sl.start, sl.stop))
    if tws:
        tw = tws[0] if len(tws) == 1 else np.concatenate(tws, axis=1)
        idx = np.concatenate(tw_cols)
        contiguous = idx[0] == 0 and idx[-1] == idx.size - 1
        where = slice(0, idx.size) if contiguous else idx
        w, v = tw[:3], tw[3:]
        dpos = v + cross_bl(w, x)
        if meas.kind == "pose":
            c1 = cross_bl_p(rot, w)  # phi x w
            c2 = cross_bl_p(rot, c1)  # phi x (phi x w)
            J[:3, where] = (w - 0.5 * c1 + D * c2) * isr
            J[3:, where] = dpos * isp
        else:
            J[:, where] = dpos * isp
    return r, J


def residuals(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...] = (),
              weights: Weights | None = Weights(), *, jacobian: bool = True,
              state: ChainState | None = None) -> Residuals:
    """Scaled residuals of ``model`` on ``meas`` and their Jacobian over ``blocks``.

    Pose rows: ``log(R_model R_meas^T) / sigma_rot`` and ``(p_model - p_meas) /
    sigma_pos``; position rows ``(x_model - x_meas) / sigma_pos``.  The Jacobian is
    exact: a world twist ``(w, v)`` of the tool moves a point ``x`` by ``w x x + v``
    and the rotation error by ``J_l^{-1}(err) w``.  ``weights=None`` gives
    unscaled errors (metres, radians), ignoring any per-row sigmas.  Rows are
    grouped per measurement: ``r`` has shape ``(N * rpm,)``, ``J`` ``(N * rpm, p)``.
    """
    r, J = residual_blocks(model, meas, blocks, weights, jacobian=jacobian, state=state)
    rpm = r.shape[0]
    Jr = None if J is None else np.ascontiguousarray(J.transpose(2, 0, 1)).reshape(-1, J.shape[1])
    return Residuals(np.ascontiguousarray(r.T).reshape(-1), Jr, rpm)


def errors_from_residuals(r: np.ndarray, meas: Measurements,
                          weights: Weights | None = None) -> dict[str, np.ndarray]:
    """Per-measurement error sizes from residuals ``r`` (rows grouped per measurement).

    ``r`` scaled with ``weights`` (as :func:`residuals` makes it) is scaled back,
    so the result is in metres and radians; ``weights=None`` for unscaled ``r``.
    """
    sp, sr = row_sigmas(meas, weights)
    e = r.reshape(len(meas), 6 if meas.kind == "pose" else 3)
    if meas.kind == "pose":
        return {"position": np.linalg.norm(e[:, 3:], axis=1) * sp,
                "rotation": np.linalg.norm(e[:, :3], axis=1) * sr}
    return {"position": np.linalg.norm(e, axis=1) * sp}


def measurement_errors(model: RobotModel, meas: Measurements) -> dict[str, np.ndarray]:
    """Unscaled per-measurement errors: ``position`` (m) and, for poses, ``rotation`` (rad)."""
    return errors_from_residuals(residuals(model, meas, (), None, jacobian=False).r, meas)
