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
from poecal.kinematics.jacobian import adjoint_apply
from poecal.kinematics.model import RobotModel

__all__ = ["ChainState", "chain_state"]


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
        Tk = self.prefix[k]
        if xi.ndim == 1:
            return adjoint_apply(Tk, np.broadcast_to(xi, (Tk.shape[0], 6)))
        return adjoint_apply(Tk, xi)

    def ad_tool(self, xi: np.ndarray) -> np.ndarray:
        """``Ad_T xi`` for tool-frame twists ``xi`` of shape (6, g) -> (N, 6, g)."""
        return adjoint_apply(self.T, xi)


def chain_state(model: RobotModel, q: np.ndarray) -> ChainState:
    """Evaluate the chain once at configurations ``q`` of shape ``(N, n)``."""
    E = joint_exponentials(model, q)
    P = _prefixes(E)
    base = model.base
    prefix = [np.broadcast_to(base, q.shape[:-1] + (4, 4))] + [base @ p for p in P]
    T = prefix[-1] @ model.home
    return ChainState(model=model, q=q, E=E, prefix=prefix, T=T)
