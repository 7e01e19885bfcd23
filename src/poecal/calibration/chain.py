"""Per-evaluation chain data shared by every parameter block.

One :class:`ChainState` holds, for a batch of ``N`` configurations, the joint
exponentials ``E_i = exp([A_i] x_i)`` (eq 19), their prefix products
``P_i = E_1 ... E_i`` and the world-frame tool pose ``T = base P_n M``.  The
parameter blocks of :mod:`poecal.calibration.parameters` read their Jacobian
columns from it, so the chain is evaluated once per iteration, not once per block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.kinematics.fk import _prefixes, joint_exponentials
from poecal.kinematics.model import RobotModel

__all__ = ["ChainState", "chain_state", "cross_columns"]


def cross_columns(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``w_j x x`` for column stacks ``w`` of shape ``(N, 3, g)`` and points ``x`` ``(N, 3)``.

    Written out per component: ``np.cross`` with an ``axis`` argument spends
    most of its time moving axes for arrays this small.
    """
    x0, x1, x2 = x[..., 0, None], x[..., 1, None], x[..., 2, None]
    w0, w1, w2 = w[..., 0, :], w[..., 1, :], w[..., 2, :]
    out = np.empty(np.broadcast_shapes(w.shape, x.shape[:-1] + (3, 1)))
    tmp = np.empty(out.shape[:-2] + out.shape[-1:])
    np.multiply(w1, x2, out=out[..., 0, :])
    out[..., 0, :] -= np.multiply(w2, x1, out=tmp)
    np.multiply(w2, x0, out=out[..., 1, :])
    out[..., 1, :] -= np.multiply(w0, x2, out=tmp)
    np.multiply(w0, x1, out=out[..., 2, :])
    out[..., 2, :] -= np.multiply(w1, x0, out=tmp)
    return out


@dataclass(frozen=True, eq=False)
class ChainState:
    """Chain quantities at ``N`` configurations (see module docstring).

    Attributes
    ----------
    model : RobotModel
    q : ndarray, shape (N, n)
    E : ndarray, shape (N, n, 4, 4)
        ``exp([A_i](q_i + o_i))``.
    prefix : list of ndarray, length n + 1
        ``prefix[k] = base @ E_1 ... E_k`` in the world frame, shape (N, 4, 4);
        ``prefix[0] = base``.
    T : ndarray, shape (N, 4, 4)
        World-frame tool pose ``base f(q)``.
    """

    model: RobotModel
    q: np.ndarray
    E: np.ndarray
    prefix: list[np.ndarray]
    T: np.ndarray

    def ad_prefix(self, k: int, xi: np.ndarray) -> np.ndarray:
        """``Ad_{prefix[k]} xi`` for constant twists ``xi`` of shape (6,) or (6, g).

        Returns shape (N, 6) or (N, 6, g).
        """
        if xi.ndim == 1:
            return _ad_columns(self.prefix[k], xi[:, None])[..., 0]
        return _ad_columns(self.prefix[k], xi)

    def adjoint_tool(self) -> np.ndarray:
        """``Ad_T`` (eq 8) of the world tool poses, ``(N, 6, 6)``."""
        R = self.T[..., :3, :3]
        out = np.zeros(R.shape[:-2] + (6, 6))
        out[..., :3, :3] = R
        out[..., 3:, 3:] = R
        out[..., 3:, :3] = -cross_columns(R, self.T[..., :3, 3])  # [p] R
        return out

    def ad_tool(self, xi: np.ndarray) -> np.ndarray:
        """``Ad_T xi`` for tool-frame twists ``xi`` of shape (6, g) -> (N, 6, g)."""
        return _ad_columns(self.T, xi)


def _ad_columns(T: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``Ad_T G`` for poses ``(N, 4, 4)`` and constant twist columns ``(6, g)`` (eq 8)."""
    R = T[..., :3, :3]
    Rw = R @ G[:3]
    Rv = R @ G[3:]
    return np.concatenate([Rw, Rv - cross_columns(Rw, T[..., :3, 3])], axis=-2)


def chain_state(model: RobotModel, q: np.ndarray) -> ChainState:
    """Evaluate the chain once at configurations ``q`` of shape ``(N, n)``."""
    E = joint_exponentials(model, q)
    P = _prefixes(E)
    base = model.base
    prefix = [np.broadcast_to(base, q.shape[:-1] + (4, 4))] + [base @ p for p in P]
    T = prefix[-1] @ model.home
    return ChainState(model=model, q=q, E=E, prefix=prefix, T=T)
