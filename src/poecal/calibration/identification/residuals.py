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

from poecal.calibration.identification.parameters import Block, JointOffsets, RawScrews
from poecal.calibration.identification.rows import RowMap, fill_prefix_columns, row_maps
from poecal.calibration.measurements import (
    MAX_COORDINATE,
    MIN_SIGMA,
    Measurements,
    finite_errors,
    takes_measurements,
)
from poecal.data.kinds.position import marker_points
from poecal.errors import DataError, ModelError
from poecal.kinematics.checks import require_real, require_type
from poecal.kinematics.data import Buffers, ChainState, chain_state, scratch
from poecal.kinematics.fk import check_joints
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = [
    "require_sigmas",
    "Sigmas",
    "MeasurementErrors",
    "pose_error_twist",
    "identification_jacobian",
    "Residuals",
    "residuals",
    "residual_blocks",
    "residual_system",
    "rows_per_measurement",
    "row_sigmas",
    "measurement_errors",
    "unscaled_residuals",
    "ERROR_CHUNK",
    "errors_from_residuals",
    "marker_points",
    "measurement_state",
]


_UNITS = {"position_m": "m or rad", "rotation_rad": "m or rad", "pixel": "px"}


@dataclass(frozen=True)
class Sigmas:
    """Default measurement standard deviations (1 sigma per axis).

    ``position_m`` (10 µm) and ``rotation_rad`` (0.1 mrad) are a good laser
    tracker's; ``pixel`` (0.2 px) a sub-pixel corner detector's, for image points
    (:mod:`poecal.data.kinds.pixel`); per-row ``sigma_*`` columns of the data override
    them.  Residuals are divided by them, so they weigh position against rotation.  Each must be
    from ``MIN_SIGMA`` to ``MAX_COORDINATE`` (1e-9 to 1e6, the range of the sigma
    columns of a measurement file), else a DataError.

    ``joint`` (errors in variables): the standard deviation of each joint
    reading (rad; m for prismatic joints), one number for all joints or one per
    joint; None (default) treats the readings as exact.  With it, the joint
    corrections ``delta`` of every measurement are nuisance parameters with
    prior ``N(0, diag(joint^2))``, eliminated in closed form: for the linearized
    problem, ``min_delta |r + B delta|^2 + |delta|^2 = r^T (I + B B^T)^-1 r`` with
    ``B = dr/dq diag(joint)`` (Schur complement / Woodbury), so each
    measurement's scaled residual and Jacobian rows are whitened by the Cholesky
    factor of ``I + B B^T`` (total least squares in its weighted form).  Rows of
    several markers at one configuration are whitened each on its own (their
    shared joint noise is not correlated across rows).
    """

    position_m: float = 10e-6
    rotation_rad: float = 1e-4
    joint: float | tuple[float, ...] | None = None
    pixel: float = 0.2

    def __post_init__(self) -> None:
        for name in ("position_m", "rotation_rad", "pixel"):  # the range of the sigma columns
            v = require_real(getattr(self, name), f"Sigmas.{name}")
            if not MIN_SIGMA <= v <= MAX_COORDINATE:  # False for NaN too
                raise DataError(f"Sigmas.{name} must be from {MIN_SIGMA:g} to "
                                f"{MAX_COORDINATE:g} ({_UNITS[name]}), got {v:g}")
            object.__setattr__(self, name, float(v))
        j = self.joint
        if j is None:
            return
        try:
            arr = np.asarray(j, dtype=float)
        except (TypeError, ValueError):
            raise DataError(f"joint sigmas must be numbers, got {j!r}") from None
        if arr.ndim > 1 or arr.size == 0:
            raise DataError(f"joint sigmas: expected one number or one per joint, got {j!r}")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise DataError(f"joint sigmas must be finite and >= 0, got {arr.tolist()}")
        # hashable, so that results keyed on the sigmas can be cached
        object.__setattr__(self, "joint", float(arr) if arr.ndim == 0
                           else tuple(float(x) for x in arr))

    def joint_sigmas(self, n: int) -> np.ndarray | None:
        """Per-joint reading sigmas ``(n,)``, or None when the readings are exact."""
        if self.joint is None:
            return None
        arr = np.asarray(self.joint, dtype=float)
        if arr.ndim == 1 and arr.size != n:
            raise DataError(f"joint sigmas: expected 1 or {n} values, got {arr.size}")
        return np.array(np.broadcast_to(arr, (n,)))


def require_sigmas(obj: object, arg: str = "sigmas") -> Sigmas:
    """``obj`` if it is :class:`Sigmas`, else a TypeError.  None in particular: inside
    poecal ``sigmas=None`` means unscaled errors, as if every sigma were 1 m and 1 rad,
    which a public function taking the instrument's noise must never assume silently."""
    return require_type(obj, Sigmas, arg, "Sigmas",
                        "the default is poecal.Sigmas() (10 µm, 100 µrad); give your "
                        "instrument's as poecal.Sigmas(position_m=..., rotation_rad=...)")


@dataclass(frozen=True, eq=False)
class MeasurementErrors:
    """Error size of every measurement, unscaled.

    Attributes
    ----------
    position : ndarray, shape (m,)
        ``|p_model - p_measured|`` (m).
    rotation : ndarray, shape (m,), or None
        Angle of ``R_model R_measured^T`` (rad); pose data only.
    quantity : {"length", "pixel"}
        What ``position`` measures: metres, or for image points the reprojection
        error in pixels (:attr:`~poecal.data.kinds.base.MeasurementKind.error_quantity`).
    """

    position: np.ndarray
    rotation: np.ndarray | None = None
    quantity: str = "length"


def pose_error_twist(T_meas: np.ndarray, T_model: np.ndarray) -> np.ndarray:
    """The paper's error ``y = log(T_a T_n^{-1})`` (section 3.1), shape ``(..., 6)``."""
    return se3.log(np.asarray(T_meas) @ se3.inverse(T_model))


def identification_jacobian(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """The paper's ``A = [r_1 .. r_n | Q_1 .. Q_n | Q_M]`` of eq 21-24, ``(..., 6, 7n+6)``.

    Columns are ordered as ``p`` of eq 18: ``dx_1..dx_n`` (eq 21, the
    :class:`JointOffsets` columns), then ``(dw_i, dv_i)`` per joint (eq 22, the
    :class:`RawScrews` columns), then ``(dw_M, dv_M) = dGamma`` with ``M = exp(Gamma)``
    (eq 23: ``Ad_{E_1 ... E_n} J_l(Gamma)``).  Rows are the base-frame twist
    ``df f^{-1}`` (the model's ``base`` is not applied).
    """
    q = check_joints(model, q)
    n = model.n_joints
    bare = model.replace(base=np.eye(4))
    st = chain_state(bare, q.reshape(-1, n))
    A = np.concatenate([
        JointOffsets.build(bare).twist_columns(st),
        RawScrews.build(bare).twist_columns(st),
        st.ad_prefix(n, se3.left_jacobian(se3.log(model.home))),
    ], axis=1)
    return np.moveaxis(A, -1, 0).reshape(q.shape[:-1] + (6, 7 * n + 6))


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


def rows_per_measurement(meas: Measurements) -> int:
    """Residual rows of one measurement: 6 for a pose (rotation, position), 3 for a point
    (:attr:`~poecal.data.kinds.base.MeasurementKind.rows`)."""
    return meas.measurement_kind.rows


def row_sigmas(meas: Measurements, sigmas: Sigmas | None) -> tuple[np.ndarray, np.ndarray]:
    """Per-row position and rotation sigmas: the data's own, else ``sigmas``; 1 if None."""
    m = len(meas)
    if sigmas is None:  # unscaled errors
        return np.ones(m), np.ones(m)
    kind = meas.measurement_kind  # which fields and defaults: pixels' are px
    sp, sr = (getattr(meas, f) for f in kind.sigma_fields)
    dp, dr = (getattr(sigmas, f) for f in kind.sigma_defaults)
    return (np.full(m, dp) if sp is None else sp, np.full(m, dr) if sr is None else sr)


def measurement_state(model: RobotModel, meas: Measurements,
                      work: Buffers | None = None) -> ChainState:
    """The chain at ``meas``' configurations, each in the frame of its own station.

    A station of ``meas`` that ``model`` has no pose for is a :class:`DataError`
    naming the data file.  ``work``: see :func:`~poecal.kinematics.data.chain_state`.
    """
    if meas.station is None:
        return chain_state(model, meas.q, work=work)
    try:
        return chain_state(model, meas.q, station=meas.station,
                           station_names=meas.station_names, work=work)
    except ModelError as e:
        raise DataError(e.message, source=meas.source) from None


def residual_system(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...] = (),
                    sigmas: Sigmas | None = Sigmas(), *, state: ChainState | None = None,
                    work: Buffers | None = None) -> np.ndarray:
    """``[J | r]`` of :func:`residual_blocks` as one array ``A`` ``(p + 1, k, N)``.

    ``A[:p]`` is the Jacobian parameter-first (``A[c, i, n]`` the derivative of row
    ``i`` of measurement ``n`` by parameter ``c``), ``A[p]`` the scaled residual:
    contiguous, so the Gram matrix of all rows is one product of
    ``A.reshape(p + 1, -1)`` with its transpose
    (:func:`~poecal.calibration.identification.svd.gram_system`).  Blocks with
    :meth:`~poecal.calibration.identification.parameters.Block.prefix_terms` get their columns
    as one BLAS product each from the row maps of the chain's poses
    (:mod:`poecal.calibration.identification.rows`); others through their twist columns.  With
    ``work`` (:class:`~poecal.kinematics.data.Buffers` kept between calls) the large
    arrays, ``A`` included, are reused from the previous call.
    """
    st = measurement_state(model, meas, work) if state is None else state
    sp, sr = row_sigmas(meas, sigmas)
    kind = meas.measurement_kind
    p = sum(b.size for b in blocks)
    A = scratch(work, "system", (p + 1, kind.rows, len(meas)))
    rows = kind.residual(st, meas, sp, sr, A[p])
    joint_sigma = None if sigmas is None else sigmas.joint_sigmas(st.model.n_joints)
    terms = [b.prefix_terms(st.model) for b in blocks]
    keys = sorted({key for t in terms if t is not None for _, _, combo in t
                   for _, key in combo}, key=str)
    maps = row_maps(st, rows, keys, work) if keys else None
    index = {key: i for i, key in enumerate(keys)}
    col = 0
    for b, t in zip(blocks, terms):
        out = A[col:col + b.size]
        col += b.size
        if t is not None:
            fill_prefix_columns(out, maps, index, t, work)
            continue
        tw = b.twist_columns(st)
        if tw is not None:
            out[...] = rows.map(tw).transpose(1, 0, 2)
            continue
        direct = b.row_columns(rows)
        if direct is not None:
            out[...] = direct
            continue
        kind.place_point_columns(out, b.marker_columns(st, meas.marker) * rows.inv_sp)
    if joint_sigma is not None:
        r, J = _whiten(st, rows, joint_sigma, A[p], A[:p].transpose(1, 0, 2))
        A[p] = r
        A[:p] = J.transpose(1, 0, 2)
    return A


def residual_blocks(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...] = (),
                    sigmas: Sigmas | None = Sigmas(), *, jacobian: bool = True,
                    state: ChainState | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Batch-last form of :func:`residuals`: ``r`` ``(k, N)`` and ``J`` ``(k, p, N)``.

    ``k`` is :func:`rows_per_measurement` (6 for poses: rotation x3, position x3;
    3 for positions).  ``J`` is a view of :func:`residual_system`'s array, which
    the solvers fold straight into ``J^T J``.
    """
    A = residual_system(model, meas, blocks if jacobian else (), sigmas, state=state)
    p = A.shape[0] - 1
    return A[p], (A[:p].transpose(1, 0, 2) if jacobian else None)


def _whiten(st: ChainState, rows: RowMap, joint_sigma: np.ndarray, r: np.ndarray,
            J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``L^-1 r`` and ``L^-1 J`` per measurement, ``L L^T = I + B B^T`` (see :class:`Sigmas`)."""
    k = J.shape[0]
    B = rows.map(st.joint_twists())
    B *= joint_sigma[None, :, None]
    C = np.einsum("inm,jnm->mij", B, B)
    C[:, range(k), range(k)] += 1.0
    L = np.linalg.cholesky(C)  # (N, k, k)
    A = np.concatenate([r.T[:, :, None], np.moveaxis(J, -1, 0)], axis=2)  # (N, k, 1 + p)
    W = np.linalg.solve(L, A)
    return np.ascontiguousarray(W[:, :, 0].T), np.ascontiguousarray(np.moveaxis(W[:, :, 1:], 0, -1))


def residuals(model: RobotModel, meas: Measurements, blocks: tuple[Block, ...] = (),
              sigmas: Sigmas | None = Sigmas(), *, jacobian: bool = True,
              state: ChainState | None = None) -> Residuals:
    """Scaled residuals of ``model`` on ``meas`` and their Jacobian over ``blocks``.

    Pose rows: ``log(R_model R_meas^T) / sigma_rot`` and ``(p_model - p_meas) /
    sigma_pos``; position rows ``(x_model - x_meas) / sigma_pos``.  The Jacobian is
    exact: a world twist ``(w, v)`` of the tool moves a point ``x`` by ``w x x + v``
    and the rotation error by ``J_l^{-1}(err) w``.  ``sigmas=None`` gives
    unscaled errors (metres, radians), ignoring any per-row sigmas.  Rows are
    grouped per measurement: ``r`` has shape ``(N * k,)``, ``J`` ``(N * k, p)``.
    """
    r, J = residual_blocks(model, meas, blocks, sigmas, jacobian=jacobian, state=state)
    Jr = None if J is None else np.ascontiguousarray(J.transpose(2, 0, 1)).reshape(-1, J.shape[1])
    return Residuals(np.ascontiguousarray(r.T).reshape(-1), Jr, r.shape[0])


def errors_from_residuals(r: np.ndarray, meas: Measurements,
                          sigmas: Sigmas | None = None) -> MeasurementErrors:
    """Per-measurement error sizes from residuals ``r`` (rows grouped per measurement).

    ``r`` scaled with ``sigmas`` (as :func:`residuals` makes it) is scaled back,
    so the result is in metres and radians; ``sigmas=None`` for unscaled ``r``.
    """
    sp, sr = row_sigmas(meas, sigmas)
    kind = meas.measurement_kind
    position, rotation = kind.error_sizes(r.reshape(len(meas), kind.rows), sp, sr)
    return MeasurementErrors(position=position, rotation=rotation, quantity=kind.error_quantity)


@takes_measurements
def measurement_errors(model: RobotModel, meas: Measurements) -> MeasurementErrors:
    """Unscaled per-measurement errors: position (m) and, for poses, rotation (rad).

    Evaluated in chunks of :data:`ERROR_CHUNK` measurements, so the chain of a large
    data set is never held whole.
    """
    return finite_errors(_chunked_errors(model, meas), meas, model)


#: Measurements per chain evaluation of :func:`measurement_errors`: bounds its memory
#: (the chain's prefixes take ~100 bytes per joint and measurement) and keeps it in cache.
ERROR_CHUNK = 1 << 12


@takes_measurements
def unscaled_residuals(model: RobotModel, meas: Measurements) -> np.ndarray:
    """Every measurement's residual rows, unscaled: model minus measured, ``(m, k)``.

    ``k`` is :func:`rows_per_measurement`; for image points ``(m, 2)``, the projected
    minus the measured pixel ``(u, v)`` in px (whose norm is the reprojection error of
    :func:`measurement_errors`).  The rows of :func:`residual_system` with
    ``sigmas=None``: no sigma, per-row or default, and no whitening by joint sigmas.
    Evaluated in chunks of :data:`ERROR_CHUNK` measurements; a prediction that does not
    exist (a point behind the camera) is NaN.
    """
    work = Buffers()  # the chunks' arrays, reused: each chunk's rows are copied out
    parts = []
    for i in range(0, max(len(meas), 1), ERROR_CHUNK):  # once if empty
        part = meas if len(meas) <= ERROR_CHUNK else meas.subset(slice(i, i + ERROR_CHUNK))
        parts.append(residual_system(model, part, (), None, work=work)[0].T.copy())
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def _chunked_errors(model: RobotModel, meas: Measurements) -> MeasurementErrors:
    work = Buffers()  # the chunks' arrays, reused from one chunk to the next
    parts = []
    for i in range(0, max(len(meas), 1), ERROR_CHUNK):  # once if empty
        part = meas if len(meas) <= ERROR_CHUNK else meas.subset(slice(i, i + ERROR_CHUNK))
        r = residual_system(model, part, (), None, work=work)[0]
        parts.append(errors_from_residuals(np.ascontiguousarray(r.T).reshape(-1), part))
    if len(parts) == 1:
        return parts[0]
    return MeasurementErrors(np.concatenate([e.position for e in parts]),
                             None if parts[0].rotation is None
                             else np.concatenate([e.rotation for e in parts]),
                             parts[0].quantity)
