"""An opt-in compiled backend (numba) for one configuration per call.

The numpy path of :mod:`poecal.kinematics.single` costs ~9-13 µs per FK call, most of
it numpy's fixed per-call overhead (a numpy FK cannot go below ~4 µs).  A user who
loops over configurations (or compensates joint targets one at a time in a
controller) can ask for the same chain compiled to machine code::

    from poecal.kinematics import compiled_chain
    chain = compiled_chain(model, backend="numba")   # built once per model
    T = chain.pose(q)                                # (4, 4), base frame
    T_world = chain.pose(q, world=True)              # model.base @ f(q)
    J, T = chain.jacobian_and_pose(q)                # (6, n) space Jacobian (eq 12), pose
    J = chain.jacobian(q)

This is pinocchio's model/data split: :class:`NumbaChain` holds the model's
constants (read-only, the same exponential coefficients as the numpy paths,
:func:`poecal.kinematics.batch.exp_constants`), and each call returns new arrays
(no shared output buffer whose contents depend on the last call; pass ``out=`` to
reuse your own).  The results equal the numpy single path's to round-off
(``1e-12``, tested on every built-in robot and on prismatic and helical joints).

Nothing of this is used unless asked for: poecal's CLI, its demo and the public
functions (:func:`~poecal.kinematics.fk.forward_kinematics`, ...) never import
numba.  Requirements and costs:

* numba (``pip install "poecal[fast]"``); without it :func:`numba_chain` raises an
  :class:`ImportError` saying so.
* The kernel is compiled with ``cache=True``: the first :func:`numba_chain` on a
  machine pays a one-time compile (about a second here, ~1.2 s from a fresh process
  to a built chain), later processes load it from numba's cache (~0.7 s, mostly
  importing numba) (``__pycache__`` beside this file, or numba's per-user cache
  folder when the package folder is not writable; ``NUMBA_CACHE_DIR`` chooses
  another).  When no folder is writable the kernel is compiled in memory, every
  process anew, without a warning.  The compile happens when the first chain is
  built, never inside a call.
* Only geometric models (no joint errors) are compiled: a model with joint errors
  is a :class:`~poecal.errors.ModelError`.
* ``q`` of another length is a :class:`~poecal.errors.DataError`; a ``q`` that is
  not numbers is a :class:`~poecal.errors.DataError` too.  NaN joint values give
  NaN results, as on the numpy paths.  An ``out=`` that is not a writable float64
  array of the result's shape is a ``TypeError``.
"""

from __future__ import annotations

import math
import threading
import warnings
from dataclasses import dataclass

import numpy as np

from poecal.errors import DataError, ModelError
from poecal.kinematics.batch import exp_constants
from poecal.kinematics.cache import per_model
from poecal.kinematics.checks import require_model
from poecal.kinematics.model import RobotModel

__all__ = ["NumbaChain", "numba_chain", "INSTALL_HINT"]

INSTALL_HINT = 'the numba backend needs numba: pip install "poecal[fast]" (or pip install numba)'

_NO_JACOBIAN = np.empty((6, 0))  # "no Jacobian": nothing is ever written to it


def _evaluate(q, C, world, T, J):  # pragma: no cover - runs compiled (numba.njit)
    """The chain at one configuration: ``T`` (4, 4) and, when ``J`` has ``n`` columns,
    the space Jacobian ``J`` (6, n).

    ``C`` packs the model's constants: ``offsets (n)``, ``rates (n)``, the
    coefficients ``K (n, 12, 5)`` of ``[theta, sin, 1 - cos, theta - sin, 1]``
    (:func:`~poecal.kinematics.batch.exp_constants`), ``home (12)``, ``base (12)``
    (both the affine 3 x 4 parts, row-major) and the screws ``(n, 6)``.
    """
    n = q.shape[0]
    k0 = 2 * n
    h0 = k0 + 60 * n
    b0 = h0 + 12
    s0 = b0 + 12
    A = np.empty(12)  # the running product E_1 ... E_i (3 x 4, row-major)
    E = np.empty(12)
    B = np.empty(12)
    for k in range(12):
        A[k] = C[b0 + k] if world else (1.0 if k == 0 or k == 5 or k == 10 else 0.0)
    jac = J.shape[1] == n
    for i in range(n):
        if jac:  # column i: Ad_A S_i (eq 12), A the prefix before joint i
            s = s0 + 6 * i
            for r in range(3):
                J[r, i] = A[4 * r] * C[s] + A[4 * r + 1] * C[s + 1] + A[4 * r + 2] * C[s + 2]
            for r in range(3):
                B[r] = (A[4 * r] * C[s + 3] + A[4 * r + 1] * C[s + 4]
                        + A[4 * r + 2] * C[s + 5])
            J[3, i] = B[0] + A[7] * J[2, i] - A[11] * J[1, i]
            J[4, i] = B[1] + A[11] * J[0, i] - A[3] * J[2, i]
            J[5, i] = B[2] + A[3] * J[1, i] - A[7] * J[0, i]
        theta = (q[i] + C[i]) * C[n + i]
        sn = math.sin(theta)
        c1 = 1.0 - math.cos(theta)
        ts = theta - sn
        base = k0 + 60 * i
        for k in range(12):
            o = base + 5 * k
            E[k] = C[o] * theta + C[o + 1] * sn + C[o + 2] * c1 + C[o + 3] * ts + C[o + 4]
        for r in range(3):  # B = A @ E (affine 3 x 4)
            a0, a1, a2 = A[4 * r], A[4 * r + 1], A[4 * r + 2]
            for c in range(4):
                B[4 * r + c] = a0 * E[c] + a1 * E[4 + c] + a2 * E[8 + c]
            B[4 * r + 3] += A[4 * r + 3]
        for k in range(12):
            A[k] = B[k]
    for r in range(3):  # T = A @ home
        a0, a1, a2 = A[4 * r], A[4 * r + 1], A[4 * r + 2]
        for c in range(4):
            T[r, c] = a0 * C[h0 + c] + a1 * C[h0 + 4 + c] + a2 * C[h0 + 8 + c]
        T[r, 3] += A[4 * r + 3]
    T[3, 0] = 0.0
    T[3, 1] = 0.0
    T[3, 2] = 0.0
    T[3, 3] = 1.0


_lock = threading.Lock()
_compiled: list = []


def _kernel():
    """The compiled :func:`_evaluate` (numba imported and the kernel compiled, or loaded
    from numba's cache, on the first call in a process)."""
    if _compiled:
        return _compiled[0]
    with _lock:
        if _compiled:
            return _compiled[0]
        try:
            import numba
        except ImportError as e:  # not installed, or a numba too old for this numpy
            why = "" if getattr(e, "name", None) == "numba" else f" ({e})"
            raise ImportError(INSTALL_HINT + why) from None
        t = numba.types
        ro = t.Array(t.float64, 1, "A", readonly=True)
        sig = t.void(ro, t.Array(t.float64, 1, "C", readonly=True), t.boolean,
                     t.float64[:, :], t.float64[:, :])
        with warnings.catch_warnings():
            # numba's own notices (e.g. about its cache) are not the user's business
            warnings.simplefilter("ignore", numba.NumbaWarning)
            try:
                fn = numba.njit(sig, cache=True, nogil=True)(_evaluate)
            except RuntimeError:  # no writable cache folder: compile in memory
                fn = numba.njit(sig, cache=False, nogil=True)(_evaluate)
        _compiled.append(fn)
        return fn


def _affine(T: np.ndarray) -> np.ndarray:
    return np.asarray(T, dtype=float)[:3].reshape(12)


@dataclass(frozen=True, eq=False)
class NumbaChain:
    """A geometric model's chain compiled with numba, for one configuration per call.

    Build it with :func:`numba_chain` (or ``compiled_chain(model, backend="numba")``).

    Attributes
    ----------
    n : int
        Number of joints.
    constants : ndarray, shape (68 n + 24,)
        The packed, read-only constants the kernel reads (see :func:`_evaluate`).
    """

    n: int
    joint_names: tuple[str, ...]
    constants: np.ndarray
    kernel: object

    def _q(self, q) -> np.ndarray:
        try:
            q = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise DataError("joint values must be numbers", where="q") from None
        if q.shape != (self.n,):
            raise DataError(f"expected {self.n} joint values ({', '.join(self.joint_names)}) "
                            f"as one configuration, got shape {q.shape}", where="q")
        return q

    def pose(self, q, world: bool = False, out: np.ndarray | None = None) -> np.ndarray:
        """Tool pose ``f(q)`` (eq 10), ``model.base @ f(q)`` with ``world``.

        Parameters
        ----------
        q : array_like, shape (n,)
        world : bool
        out : ndarray, shape (4, 4), optional
            Written and returned instead of a new array.

        Returns
        -------
        ndarray, shape (4, 4)
        """
        T = np.empty((4, 4)) if out is None else _out(out, (4, 4))
        self.kernel(self._q(q), self.constants, bool(world), T, _NO_JACOBIAN)
        return T

    def jacobian_and_pose(self, q, out: tuple[np.ndarray, np.ndarray] | None = None
                          ) -> tuple[np.ndarray, np.ndarray]:
        """``(J_s, f)``: space Jacobian ``(6, n)`` (eq 12) and tool pose ``(4, 4)``, both
        in the robot base frame; into ``out = (J, T)`` if given."""
        if out is None:
            J, T = np.empty((6, self.n)), np.empty((4, 4))
        else:
            J, T = _out(out[0], (6, self.n)), _out(out[1], (4, 4))
        self.kernel(self._q(q), self.constants, False, T, J)
        return J, T

    def jacobian(self, q) -> np.ndarray:
        """Space Jacobian ``(6, n)`` in the robot base frame (eq 12)."""
        return self.jacobian_and_pose(q)[0]


def _out(a, shape: tuple[int, int]) -> np.ndarray:
    if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape
            and a.flags.writeable):
        raise TypeError(f"out must be a writable float64 ndarray of shape {shape}")
    return a


def numba_chain(model: RobotModel) -> NumbaChain:
    """The model's :class:`NumbaChain` (built once, cached per model).

    Raises
    ------
    ImportError
        numba is not installed (``pip install "poecal[fast]"``).
    ModelError
        The model has joint errors (only geometric chains are compiled).
    """
    require_model(model)
    if not model.is_geometric:
        raise ModelError("the numba backend compiles geometric models only (this model has "
                         "joint errors); use forward_kinematics / jacobian_space",
                         where=model.name)
    return _build(model)


@per_model
def _build(model: RobotModel) -> NumbaChain:
    kernel = _kernel()
    K, r = exp_constants(model)
    C = np.concatenate([model.offsets, r, K.reshape(-1), _affine(model.home),
                        _affine(model.base), model.screws.reshape(-1)]).astype(float)
    C = np.ascontiguousarray(C)
    C.setflags(write=False)
    return NumbaChain(n=model.n_joints, joint_names=tuple(model.joint_names), constants=C,
                      kernel=kernel)
