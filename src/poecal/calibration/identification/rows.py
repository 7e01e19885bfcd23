"""Scaled residual rows of world tool twists: the row map behind the identification Jacobian.

A world twist ``(w, v)`` of the tool moves a point ``x`` by ``w x x + v`` and the
rotation error ``phi`` by ``J_l^{-1}(phi) w`` (eq 6); divided by the row sigmas
this is a linear map ``L`` (per measurement) from twists to residual rows
(:class:`~poecal.data.kinds.base.RowMap`, its math in the measurement kind's module,
:mod:`poecal.data.kinds`).  Most parameter blocks' columns are ``Ad_P G`` for a pose ``P``
of the chain (a prefix ``base E_1 ... E_k``, the tool pose, the world frame) and a
constant ``(6, g)`` generator ``G`` (:meth:`~poecal.calibration.identification.parameters.Block.
prefix_terms`); for them the rows are ``(L Ad_P) G``, so :func:`row_maps` forms the
``6 x k`` map ``L Ad_P`` of every pose once per configuration and each block's
columns are then one BLAS product (:func:`fill_prefix_columns`).  All arrays are
batch-last (:mod:`poecal.kinematics.batch`).
"""

from __future__ import annotations

import numpy as np

from poecal.data.kinds.base import RowMap
from poecal.kinematics.data import Buffers, ChainState, scratch

__all__ = ["RowMap", "row_maps", "fill_prefix_columns", "PoseKey"]

#: A pose of the chain: a prefix index ``k`` (``st.prefix[k]``), ``"tool"`` or ``"world"``.
PoseKey = int | str


def _pose(st: ChainState, key: PoseKey) -> np.ndarray:
    if key == "tool":
        return st.T
    if key == "world":
        N = st.n_configurations
        P = np.zeros((3, 4, N))
        P[[0, 1, 2], [0, 1, 2]] = 1.0
        return P
    return st.prefix[key]


def row_maps(st: ChainState, rows: RowMap, keys: list[PoseKey],
             work: Buffers | None = None) -> np.ndarray:
    """``(L Ad_P)^T`` of the poses ``keys``, shape ``(K, 6, k, N)``.

    Entry ``[m, j, i, n]`` is the derivative of residual row ``i`` of measurement
    ``n`` with respect to component ``j`` of a twist ``(w, v)`` given in the frame
    of pose ``keys[m]``, so the rows of columns ``Ad_P G`` are ``G^T`` times it; the
    measurement kind writes them (:meth:`~poecal.data.kinds.base.MeasurementKind.
    pose_maps`).  With ``u = p - x``: position rows ``[u] R w + R v`` (over
    ``sigma_pos``), pose data's rotation rows ``J_l^{-1}(phi) R w`` (over ``sigma_rot``).
    """
    K, N, k = len(keys), st.n_configurations, rows.rows
    P = np.stack([_pose(st, key) for key in keys], out=scratch(work, "poses", (K, 3, 4, N)))
    fresh = work is None or ("maps", (K, 6, k, N)) not in work
    out = scratch(work, "maps", (K, 6, k, N))
    rows.kind.pose_maps(rows, P, out, scratch(work, "tmp", (K, 3, N)),
                        scratch(work, "u", (K, 3, N)), fresh)
    return out


def fill_prefix_columns(out: np.ndarray, maps: np.ndarray, index: dict[PoseKey, int],
                        terms, work: Buffers | None = None) -> None:
    """Write the rows of ``sum_c coef_c Ad_{P_c} G`` into ``out`` ``(g_total, k, N)``.

    ``terms``: ``(start, G, ((coef, key), ...))`` per group of columns starting at
    ``start`` (:meth:`~poecal.calibration.identification.parameters.Block.prefix_terms`).
    """
    k, N = maps.shape[2], maps.shape[3]
    for start, G, combo in terms:
        (c0, key0), *rest = combo
        g = G.shape[1]
        at = sorted((index[key], c) for c, key in combo)
        lo = at[0][0]
        if rest and [i for i, _ in at] == list(range(lo, lo + len(at))):
            # Poses next to each other in ``maps`` (a joint's two prefixes): one product
            # of [c_1 G^T, c_2 G^T, ...] with their maps stacked, no combined map.
            GG = np.hstack([c * G.T for _, c in at])
            np.matmul(GG, maps[lo:lo + len(at)].reshape(6 * len(at), k * N),
                      out=out[start:start + g].reshape(g, k * N))
            continue
        M = maps[index[key0]]
        if rest or c0 != 1.0:
            M = np.multiply(M, c0, out=scratch(work, "combo", M.shape))
            for c, key in rest:
                if c == -1.0:
                    M -= maps[index[key]]
                else:
                    M += maps[index[key]] if c == 1.0 else c * maps[index[key]]
        np.matmul(G.T, M.reshape(6, k * N), out=out[start:start + g].reshape(g, k * N))
