"""Scaled residual rows of world tool twists: the row map behind the identification Jacobian.

A world twist ``(w, v)`` of the tool moves a point ``x`` by ``w x x + v`` and the
rotation error ``phi`` by ``J_l^{-1}(phi) w`` (eq 6); divided by the row sigmas
this is a linear map ``L`` (per measurement) from twists to residual rows
(:class:`RowMap`).  Most parameter blocks' columns are ``Ad_P G`` for a pose ``P``
of the chain (a prefix ``base E_1 ... E_k``, the tool pose, the world frame) and a
constant ``(6, g)`` generator ``G`` (:meth:`~poecal.calibration.identification.parameters.Block.
prefix_terms`); for them the rows are ``(L Ad_P) G``, so :func:`row_maps` forms the
``6 x k`` map ``L Ad_P`` of every pose once per configuration and each block's
columns are then one BLAS product (:func:`fill_prefix_columns`).  All arrays are
batch-last (:mod:`poecal.kinematics.batch`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.kinematics.data import Buffers, ChainState, scratch
from poecal.lie import numerics
from poecal.lie.vectors import cross

__all__ = ["RowMap", "row_maps", "fill_prefix_columns", "PoseKey"]

#: A pose of the chain: a prefix index ``k`` (``st.prefix[k]``), ``"tool"`` or ``"world"``.
PoseKey = int | str


@dataclass(frozen=True, eq=False)
class RowMap:
    """Maps world tool twists to scaled residual rows (pose: rotation, position)."""

    kind: str
    x: np.ndarray  # (3, N) the model's point (tool origin or marker), world
    rot: np.ndarray | None  # (3, N) rotation error, pose data
    inv_sp: np.ndarray
    inv_sr: np.ndarray

    @property
    def rows(self) -> int:
        return 6 if self.kind == "pose" else 3

    def map(self, tw: np.ndarray) -> np.ndarray:
        """Rows ``(k, g, N)`` of twist columns ``(6, g, N)``."""
        w, v = tw[:3], tw[3:]
        # A world twist (w, v) of the tool moves a point x by w x x + v ...
        dpos = v + cross(w, self.x[:, None])
        if self.kind == "pose":
            # ... and the rotation error by J_l^{-1}(phi) w = w - (phi x w)/2
            # + D(|phi|) phi x (phi x w)  (eq 6), per column.
            rot = self.rot
            D = numerics.left_jacobian_inverse_w2(np.einsum("in,in->n", rot, rot))
            c1 = cross(rot[:, None], w)
            c2 = cross(rot[:, None], c1)
            return np.concatenate([(w - 0.5 * c1 + D * c2) * self.inv_sr,
                                   dpos * self.inv_sp])
        return dpos * self.inv_sp

    def rotation_rows(self) -> np.ndarray:
        """``J_l^{-1}(phi) / sigma_rot`` as ``(3, 3, N)`` (pose data):
        ``I - [phi]/2 + D [phi]^2`` with ``[phi]^2 = phi phi^T - |phi|^2 I``."""
        phi = self.rot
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
        out *= self.inv_sr
        return out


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
    of pose ``keys[m]``, so the rows of columns ``Ad_P G`` are ``G^T`` times it.
    With ``u = p - x``: position rows ``[u] R w + R v`` (over ``sigma_pos``),
    rotation rows ``J_l^{-1}(phi) R w`` (over ``sigma_rot``).
    """
    K, N, k = len(keys), st.n_configurations, rows.rows
    P = np.stack([_pose(st, key) for key in keys], out=scratch(work, "poses", (K, 3, 4, N)))
    R = P[:, :, :3]
    fresh = work is None or ("maps", (K, 6, k, N)) not in work
    out = scratch(work, "maps", (K, 6, k, N))
    pos = out[:, :, 3:] if k == 6 else out
    u = np.subtract(P[:, :, 3], rows.x, out=scratch(work, "u", (K, 3, N)))
    u *= rows.inv_sp
    tmp = scratch(work, "tmp", (K, 3, N))
    # ([u] R)[i, j] = (u x R[:, j])_i; temporaries in ``tmp`` (see ``scratch``)
    for i, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
        o = np.multiply(u[:, a, None], R[:, b], out=pos[:, :3, i])
        o -= np.multiply(u[:, b, None], R[:, a], out=tmp)
    np.multiply(R.transpose(0, 2, 1, 3), rows.inv_sp, out=pos[:, 3:])
    if k == 6:
        Jr = rows.rotation_rows()  # (J_l^{-1} R)[i, j] = sum_l Jr[i, l] R[l, j]
        for i in range(3):
            o = np.multiply(R[:, 0], Jr[i, 0], out=out[:, :3, i])
            o += np.multiply(R[:, 1], Jr[i, 1], out=tmp)
            o += np.multiply(R[:, 2], Jr[i, 2], out=tmp)
        if fresh:  # the v-columns of the rotation rows: zero, and never written again
            out[:, 3:, :3] = 0.0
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
