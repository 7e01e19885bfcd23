"""Per-evaluation chain data shared by every parameter block, batch-last.

One :class:`ChainState` holds, for a batch of ``N`` configurations, the world-
frame prefix poses ``base E_1 ... E_k`` (``E_i = exp([A_i] x_i)``, eq 19) and the
tool pose ``T = base f(q)``.  The parameter blocks of
:mod:`poecal.calibration.parameters` read their Jacobian columns from it, so the
chain is evaluated once per iteration, not once per block.

Layout: the batch axis is *last* -- poses are affine blocks ``(3, 4, N)`` (the
rows ``[R | p]``), twist columns ``(6, g, N)``.  Every elementwise operation then
runs over long contiguous rows of ``N`` values instead of tiny trailing axes,
which is what makes the identification Jacobian cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.kinematics.fk import _compose, _exp_blocks, check_joints
from poecal.kinematics.model import RobotModel

__all__ = ["ChainState", "chain_state", "cross_bl", "ad_columns_bl"]


def cross_bl(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``w x x`` on axis 0, batch-last: ``w`` ``(3, ..., N)``, ``x`` ``(3, N)`` broadcast."""
    xs = x.reshape((3,) + (1,) * (w.ndim - 2) + x.shape[-1:])
    return np.stack([w[1] * xs[2] - w[2] * xs[1], w[2] * xs[0] - w[0] * xs[2],
                     w[0] * xs[1] - w[1] * xs[0]])


def ad_columns_bl(A: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``Ad_X G`` (eq 8) for affine poses ``A`` ``(3, 4, N)`` and constant twists ``(6, g)``.

    Returns ``(6, g, N)``: ``(R w, R v + p x R w)`` per column.
    """
    Rt = A[:, :3].transpose(0, 2, 1)  # (3, N, 3): one BLAS product per output row
    RwRv = np.matmul(Rt, np.hstack([G[:3], G[3:]])).transpose(0, 2, 1)  # (3, 2g, N)
    g = G.shape[1]
    Rw = RwRv[:, :g]
    return np.concatenate([Rw, RwRv[:, g:] + cross_bl_p(A[:, 3], Rw)])


def cross_bl_p(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``p x w`` for points ``p`` ``(3, N)`` and columns ``w`` ``(3, g, N)``."""
    return -cross_bl(w, p)


@dataclass(frozen=True, eq=False)
class ChainState:
    """Chain quantities at ``N`` configurations (see module docstring).

    Attributes
    ----------
    model : RobotModel
    q : ndarray, shape (N, n)
    t : ndarray, shape (n, N)
        Joint variables ``q + offsets``, batch-last.
    prefix : list of ndarray, length n + 1
        ``prefix[k]`` = affine block ``(3, 4, N)`` of ``base E_1 ... E_k`` (world
        frame); ``prefix[0]`` is the base.
    T : ndarray, shape (3, 4, N)
        World-frame tool pose ``base f(q)``.
    """

    model: RobotModel
    q: np.ndarray
    t: np.ndarray
    prefix: list[np.ndarray]
    T: np.ndarray

    @property
    def n(self) -> int:
        return int(self.q.shape[0])

    def ad_prefix(self, k: int, G: np.ndarray) -> np.ndarray:
        """``Ad_{prefix[k]} G`` for constant twists ``(6,)`` -> ``(6, N)`` or ``(6, g)`` ->
        ``(6, g, N)``."""
        if G.ndim == 1:
            return ad_columns_bl(self.prefix[k], G[:, None])[:, 0]
        return ad_columns_bl(self.prefix[k], G)

    def adjoint_tool(self) -> np.ndarray:
        """``Ad_T`` (eq 8) of the world tool poses, ``(6, 6, N)``."""
        R = self.T[:, :3]
        out = np.zeros((6, 6, self.n))
        out[:3, :3] = R
        out[3:, 3:] = R
        out[3:, :3] = cross_bl_p(self.T[:, 3], R)  # [p] R
        return out

    def poses(self, k: int | None = None) -> np.ndarray:
        """``prefix[k]`` (or the tool pose) as ``(N, 4, 4)`` matrices."""
        A = self.T if k is None else self.prefix[k]
        out = np.zeros((self.n, 4, 4))
        out[:, :3, :] = np.moveaxis(A, -1, 0)
        out[:, 3, 3] = 1.0
        return out


def chain_state(model: RobotModel, q: np.ndarray) -> ChainState:
    """Evaluate the chain once at configurations ``q`` of shape ``(N, n)``."""
    q = check_joints(model, q)
    t = np.ascontiguousarray((q + model.offsets).T)
    N = q.shape[0]
    E = _exp_blocks(model, t)
    base = np.ascontiguousarray(np.broadcast_to(model.base[:3, :, None], (3, 4, N)))
    prefix = [base]
    for i in range(model.n_joints):
        prefix.append(_compose(prefix[-1], E[i]))
    P = prefix[-1]
    M = model.home
    T = np.ascontiguousarray(np.matmul(P[:, :3].transpose(0, 2, 1), M[:3]).transpose(0, 2, 1))
    T[:, 3] += P[:, 3]
    return ChainState(model=model, q=q, t=t, prefix=prefix, T=T)
