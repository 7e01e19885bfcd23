"""One configuration per call: FK and the space Jacobian without the batch machinery.

The batched kernels (:mod:`poecal.kinematics.batch`) pay a fixed ~40 µs of numpy
call overhead per call (blocks, batch-last layouts, joint-variable plumbing),
which is nothing per configuration on 100,000 configurations and everything on
one.  A :class:`CompiledChain` is built once per model (pinocchio's model/data
split: every per-model constant precomputed, read-only) and evaluates one
configuration with a fixed, short sequence of numpy calls:

* the exponentials of every joint (the batched path's coefficients of ``[theta,
  sin, 1 - cos, theta - sin, 1]``, eq 3 and Lemma 1, recombined for ``[theta,
  sin, cos, 1]``) as one matrix-vector product;
* the chain ``base E_1 ... E_n M`` as a balanced product tree (``log2(n + 2)``
  batched 4x4 products, padded with identities), and for the Jacobian the
  prefixes ``E_1 ... E_k`` by a Hillis-Steele scan (``log2(n + 1)`` products);
* the Jacobian columns ``Ad_{E_1 ... E_{i-1}} S_i`` (eq 12) from one batched
  3x3 product and one product with the Levi-Civita symbol (the cross products).

The results equal the batched path's to round-off.  Only geometric models
(no joint errors: compliance needs the gravity torques of the whole chain) are
compiled; :func:`compiled_chain` returns None for others and the public
functions take the batched path.

``compiled_chain(model, backend="numba")`` is the opt-in compiled version of the
same chain (:mod:`poecal.kinematics.accelerated`: ~1.3 µs per FK call instead of
~9-13 µs; needs numba, never imported otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.errors import PoecalError
from poecal.kinematics.accelerated import NumbaChain, numba_chain  # imports no numba
from poecal.kinematics.batch import exp_constants
from poecal.kinematics.cache import per_model
from poecal.kinematics.checks import require_model
from poecal.kinematics.model import RobotModel

__all__ = ["CompiledChain", "compiled_chain"]

_ONE = np.ones(1)
_ONE.setflags(write=False)
#: ``(a x b)_i = sum_jk eps_ijk a_j b_k`` as ``outer(a, b).reshape(9) @ _LEVI_CIVITA``.
_LEVI_CIVITA = np.zeros((9, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[3 * _j + _k, _i] = 1.0
    _LEVI_CIVITA[3 * _k + _j, _i] = -1.0
_LEVI_CIVITA.setflags(write=False)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class CompiledChain:
    """Per-model constants of the single-configuration path (read-only).

    Attributes
    ----------
    n : int
    offsets, rates : ndarray, shape (n,)
        Joint offsets and ``|omega|`` (1 for prismatic joints).
    K : ndarray, shape (12 n, 3 n + 1)
        The affine parts of all joints' exponentials, flattened, are ``K @ [theta,
        sin theta, cos theta, 1]`` (all joints' ``theta`` first, then all sines,
        all cosines): the batched path's ``[theta, sin, 1 - cos, theta - sin, 1]``
        coefficients recombined.
    tree_base, tree_bare : ndarray, shape (2^m, 4, 4)
        Product-tree templates ``[base, E_1 .. E_n, M, I ...]`` and
        ``[E_1 .. E_n, M, I ...]`` (the ``E_i`` rows are overwritten per call).
    scan : ndarray, shape (n + 1, 4, 4)
        Prefix-scan template ``[E_1 .. E_n, M]``.
    screw_wv : ndarray, shape (n, 3, 2)
        Each screw's ``omega`` and ``v`` as columns.
    """

    n: int
    offsets: np.ndarray
    rates: np.ndarray
    unit_rates: bool
    K: np.ndarray
    tree_base: np.ndarray
    tree_bare: np.ndarray
    scan: np.ndarray
    screw_wv: np.ndarray
    screw_0: np.ndarray

    @classmethod
    def build(cls, model: RobotModel) -> CompiledChain:
        n = model.n_joints
        Kb, r = exp_constants(model)  # (n, 12, 5): [theta, sin, 1 - cos, theta - sin, 1]
        K = np.zeros((12 * n, 3 * n + 1))
        for i in range(n):
            rows = slice(12 * i, 12 * i + 12)
            K[rows, i] = Kb[i, :, 0] + Kb[i, :, 3]  # theta
            K[rows, n + i] = -Kb[i, :, 3] + Kb[i, :, 1]  # sin
            K[rows, 2 * n + i] = -Kb[i, :, 2]  # cos
            K[rows, 3 * n] = Kb[i, :, 4] + Kb[i, :, 2]  # 1

        def tree(first: list[np.ndarray]) -> np.ndarray:
            size = 1 << int(np.ceil(np.log2(len(first) + n + 1)))
            T = np.tile(np.eye(4), (size, 1, 1))
            for i, P in enumerate(first):
                T[i] = P
            T[len(first) + n] = model.home
            return T

        S = model.screws
        scan = np.tile(np.eye(4), (n + 1, 1, 1))
        scan[n] = model.home
        return cls(n=n, offsets=_frozen(model.offsets), rates=_frozen(r),
                   unit_rates=bool(np.all(r == 1.0)), K=_frozen(K),
                   tree_base=_frozen(tree([model.base])), tree_bare=_frozen(tree([])),
                   scan=_frozen(scan),
                   screw_wv=_frozen(np.stack([S[:, :3], S[:, 3:]], axis=-1)),  # (n, 3, 2)
                   screw_0=_frozen(S[0]))

    # -- evaluation -------------------------------------------------------------------
    def exponentials(self, q: np.ndarray) -> np.ndarray:
        """Affine parts ``(n, 3, 4)`` of ``exp([S_i](q_i + o_i))``."""
        t = q + self.offsets
        theta = t if self.unit_rates else t * self.rates
        v = np.concatenate((theta, np.sin(theta), np.cos(theta), _ONE))
        return (self.K @ v).reshape(self.n, 3, 4)

    def pose(self, q: np.ndarray, world: bool = False) -> np.ndarray:
        """Tool pose ``f(q)`` (eq 10), ``base @ f(q)`` with ``world``; ``(4, 4)``."""
        X = np.array(self.tree_base if world else self.tree_bare)
        first = 1 if world else 0
        X[first:first + self.n, :3] = self.exponentials(q)
        while X.shape[0] > 1:
            X = X[0::2] @ X[1::2]
        return X[0]

    def jacobian_and_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(J_s, f)``: space Jacobian ``(6, n)`` (eq 12) and tool pose ``(4, 4)`` (base frame)."""
        n = self.n
        P = np.array(self.scan)
        P[:n, :3] = self.exponentials(q)
        d = 1
        while d <= n:  # Hillis-Steele: P[i] = E_1 ... E_{i+1} (P[n] = f(q), M included)
            P[d:] = P[:-d] @ P[d:]
            d *= 2
        J = np.empty((6, n))
        J[:, 0] = self.screw_0
        if n > 1:
            R, p = P[: n - 1, :3, :3], P[: n - 1, :3, 3]
            RS = R @ self.screw_wv[1:]  # (n - 1, 3, 2): R w and R v
            Rw = RS[:, :, 0]
            # v' = R v + p x R w; the cross product as one product with Levi-Civita
            v = (p[:, :, None] * Rw[:, None, :]).reshape(n - 1, 9) @ _LEVI_CIVITA
            v += RS[:, :, 1]
            J[:3, 1:] = Rw.T
            J[3:, 1:] = v.T
        return J, P[n]


BACKENDS = ("numpy", "numba")


def compiled_chain(model: RobotModel, backend: str = "numpy") -> CompiledChain | NumbaChain | None:
    """The model's compiled chain for one configuration per call (built once, cached
    per model).

    ``backend="numpy"`` (the default, what the public functions use): a
    :class:`CompiledChain`, or None when the model has joint errors (its chain needs
    the batched path).  ``backend="numba"`` (opt-in, ``pip install "poecal[fast]"``):
    a :class:`~poecal.kinematics.accelerated.NumbaChain` with the same ``pose`` and
    ``jacobian_and_pose`` (about ten times cheaper per call); an ``ImportError``
    without numba and a :class:`~poecal.errors.ModelError` for a model with joint
    errors (:mod:`poecal.kinematics.accelerated`).
    """
    require_model(model)
    if backend == "numpy":
        return _numpy_chain(model)
    if backend == "numba":
        return numba_chain(model)
    raise PoecalError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}",
                      where="backend")


@per_model
def _numpy_chain(model: RobotModel) -> CompiledChain | None:
    if not model.is_geometric:
        return None
    return CompiledChain.build(model)
