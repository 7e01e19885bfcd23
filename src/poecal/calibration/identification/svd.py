"""The rank-revealing scaled SVD behind identifiability, solver steps and covariance.

Everything is computed on the identification Jacobian whose rows are scaled by
the measurement standard deviations and whose columns are scaled to unit norm
(so radians and metres compare, and the rank decision does not depend on units),
from the Gram matrix of ``[J | r]`` (so the Jacobian of a large data set is never
held whole).  The pseudo-inverse truncated at the rank is what the solvers use,
so a direction reported as unidentifiable (:mod:`poecal.calibration.identifiability.analysis`) is
exactly a direction the solvers never move.  Also here: the observability indices
O1-O5 of the singular values and the null directions in words.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Relative singular-value threshold of the identifiable subspace.
DEFAULT_RTOL = 1e-6

__all__ = [
    "ScaledSVD",
    "scaled_svd",
    "svd_from_gram",
    "svd_from_gram_columns",
    "free_covariance",
    "full_rank_columns",
    "gram",
    "gram_batch_last",
    "gram_system",
    "DEFAULT_RTOL",
    "observability_indices",
    "describe_null_space",
    "null_pivots",
    "NullDirection",
]


@dataclass(frozen=True, eq=False)
class ScaledSVD:
    """SVD of a column-scaled Jacobian ``J D = U S V^T`` truncated at ``rank``.

    Attributes
    ----------
    col_scale : ndarray, shape (p,)
        ``D`` (diagonal): 1 / column norm, 0 for all-zero columns.
    s : ndarray, shape (min(m, p),)
        Singular values of ``J D``, descending.
    U, Vt : ndarray
        Thin SVD factors (``U`` is None when computed from the Gram matrix).
    Utr : ndarray or None
        ``U^T r`` for the ``r`` given to :func:`scaled_svd`.
    rank : int
        Number of singular values above ``rtol * s[0]``.
    """

    col_scale: np.ndarray
    s: np.ndarray
    U: np.ndarray | None
    Vt: np.ndarray
    rank: int
    rtol: float
    Utr: np.ndarray | None = None

    @property
    def n_parameters(self) -> int:
        return int(self.col_scale.size)

    @property
    def condition_number(self) -> float:
        """``s_1 / s_rank`` over the identifiable subspace (inf if rank 0)."""
        return float(self.s[0] / self.s[self.rank - 1]) if self.rank else float("inf")

    def solve(self, r: np.ndarray | None = None, damping: float = 0.0) -> np.ndarray:
        """Minimum-norm ``dp`` minimizing ``|J dp + r|`` (Gauss-Newton step ``-J^+ r``).

        ``r`` defaults to the residual given to :func:`scaled_svd`.  With
        ``damping > 0`` the Levenberg-Marquardt step in the scaled variables:
        singular values ``s / (s^2 + damping)``.
        """
        k = self.rank
        s = self.s[:k]
        f = s / (s * s + damping) if damping else 1.0 / s
        if r is None:
            if self.Utr is None:
                raise ValueError("no residual: pass r here or to scaled_svd")
            Utr = self.Utr[:k]
        else:
            if self.U is None:
                raise ValueError("U was not formed: pass r when factoring instead")
            Utr = self.U[:, :k].T @ r
        z = f * Utr
        return -self.col_scale * (self.Vt[:k].T @ z)

    def covariance(self) -> np.ndarray:
        """``(J^T J)^+`` over the identifiable subspace, in the original parameters."""
        k = self.rank
        W = self.Vt[:k].T / self.s[:k]
        return (self.col_scale[:, None] * W) @ (W.T * self.col_scale[None, :])

    def null_basis(self) -> np.ndarray:
        """Orthonormal basis of unidentifiable scaled directions, shape ``(p, p - rank)``."""
        return self.Vt[self.rank:].T



def svd_from_gram(Gaug: np.ndarray, rtol: float = DEFAULT_RTOL) -> ScaledSVD:
    """:func:`scaled_svd` of ``J`` from the Gram matrix of ``A = [J | r]`` alone.

    ``Gaug = A^T A`` (``(p+1) x (p+1)``) is accumulated chunk by chunk, so the
    Jacobian of a large data set is never held whole; with columns scaled to
    unit norm (``D``), ``D J^T J D = V S^2 V^T`` gives the singular values and
    right vectors, and ``U^T r = S^{-1} V^T D J^T r``.  Forming ``J^T J`` squares
    the condition number: singular values are resolved to about ``1e-7 s_1``,
    which is why the default ``rtol`` is 1e-6 (a direction 10^6 times weaker
    than the best one is unidentifiable in practice anyway).
    """
    p = Gaug.shape[0] - 1
    G = Gaug[:p, :p]
    norms = np.sqrt(np.maximum(np.diag(G), 0.0))
    D = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
    lam, V = np.linalg.eigh(G * np.outer(D, D))
    order = np.argsort(lam)[::-1]
    lam, V = lam[order], V[:, order]
    s = np.sqrt(np.maximum(lam, 0.0))
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    g = V.T @ (D * Gaug[:p, p])
    Utr = np.where(s > 0, g / np.where(s > 0, s, 1.0), 0.0)
    return ScaledSVD(col_scale=D, s=s, U=None, Vt=V.T, rank=rank, rtol=rtol, Utr=Utr)


def svd_from_gram_columns(Gaug: np.ndarray, columns: np.ndarray,
                          rtol: float = DEFAULT_RTOL) -> ScaledSVD:
    """:func:`svd_from_gram` of the parameters selected by the boolean mask ``columns``."""
    keep = np.append(np.flatnonzero(columns), Gaug.shape[0] - 1)  # and the residual column
    return svd_from_gram(Gaug[np.ix_(keep, keep)], rtol)


def free_covariance(Gaug: np.ndarray, free: np.ndarray, rtol: float = DEFAULT_RTOL
                    ) -> np.ndarray:
    """``(J^T J)^+`` over the parameters in the mask ``free``, zero rows/columns elsewhere.

    The covariance of a fit that solved for the ``free`` parameters and held the
    others at their starting value (which therefore have none), ``(p, p)``.
    """
    cov = np.zeros((free.size, free.size))
    if free.any():
        cov[np.ix_(free, free)] = svd_from_gram_columns(Gaug, free, rtol).covariance()
    return cov


def full_rank_columns(Gaug: np.ndarray, free: np.ndarray, priority: np.ndarray,
                      rtol: float = DEFAULT_RTOL) -> tuple[ScaledSVD, np.ndarray]:
    """Hold parameters until the rest have full rank: ``(svd of the rest, new free mask)``.

    Starting from the mask ``free``, one parameter per unidentifiable direction of
    the remaining columns (the :func:`null_pivots`, higher ``priority`` held first)
    is removed, repeatedly, until the remaining columns are of full rank.  Pure:
    ``free`` is not modified.  The rank of the returned SVD is 0 if no parameter
    is identifiable.
    """
    free = np.array(free, dtype=bool)
    while True:
        svd = svd_from_gram_columns(Gaug, free, rtol)
        if svd.rank == 0 or svd.rank == int(free.sum()):
            return svd, free
        idx = np.flatnonzero(free)
        free[idx[null_pivots(svd, priority[free])]] = False


def gram(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``A^T A`` for ``A = [J | r]``, shape ``(p+1, p+1)``."""
    A = np.column_stack([J, r])
    return A.T @ A


def gram_batch_last(J: np.ndarray, r: np.ndarray, sqrt_w: np.ndarray) -> np.ndarray:
    """:func:`gram` of batch-last residual blocks: ``J`` ``(k, p, N)``, ``r`` ``(k, N)``,
    each measurement's rows weighted by ``sqrt_w`` ``(N,)``; one BLAS product per row."""
    G = np.zeros((J.shape[1] + 1,) * 2)
    for row in range(J.shape[0]):
        A = np.vstack([J[row], r[row][None]]) * sqrt_w
        G += A @ A.T
    return G


def gram_system(A: np.ndarray, sqrt_w: np.ndarray | None = None) -> np.ndarray:
    """:func:`gram` of a residual system ``A`` ``(p + 1, k, N)`` (``[J | r]`` parameter-first,
    :func:`~poecal.calibration.identification.residuals.residual_system`), each measurement
    weighted by
    ``sqrt_w`` ``(N,)`` (None: 1): one symmetric BLAS product over all rows.

    ``A`` is scaled in place by the weights."""
    if sqrt_w is not None:
        A *= sqrt_w
    B = A.reshape(A.shape[0], -1)
    return B @ B.T


def scaled_svd(J: np.ndarray, rtol: float = DEFAULT_RTOL,
               r: np.ndarray | None = None) -> ScaledSVD:
    """Column-scaled, rank-revealing SVD of ``J`` (rows already divided by sigma).

    The direct (LAPACK) factorization: the reference that :func:`svd_from_gram`,
    which the solvers use, is tested against.  With ``r`` given, ``U^T r`` is
    stored for :meth:`ScaledSVD.solve`.
    """
    norms = np.linalg.norm(J, axis=0)
    D = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
    U, s, Vt = np.linalg.svd(J * D, full_matrices=False)
    if Vt.shape[0] < J.shape[1]:  # fewer rows than parameters: complete V
        import scipy.linalg  # here: scipy.linalg alone takes ~0.2 s to import

        full = scipy.linalg.null_space(Vt)
        Vt = np.vstack([Vt, full.T])
        s = np.concatenate([s, np.zeros(J.shape[1] - s.size)])
        U = np.hstack([U, np.zeros((U.shape[0], J.shape[1] - U.shape[1]))])
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    Utr = None if r is None else U.T @ r
    return ScaledSVD(col_scale=D, s=s, U=U, Vt=Vt, rank=rank, rtol=rtol, Utr=Utr)


def observability_indices(s: np.ndarray, n_measurements: int) -> dict[str, float]:
    """Observability indices O1-O5 (Sun & Hollerbach) of the singular values ``s``.

    ``O1 = (s_1 ... s_L)^(1/L) / sqrt(m)`` with ``L`` the number of parameters
    and ``m`` the number of measurements; ``O2 = s_L / s_1``; ``O3 = s_L``;
    ``O4 = s_L^2 / s_1``; ``O5 = 1 / sum(1 / s_i)``.  Any index is 0 when a
    parameter is unidentifiable (``s_L = 0``).
    """
    s = np.asarray(s, dtype=float)
    L = s.size
    sL = float(s[-1]) if L else 0.0
    s1 = float(s[0]) if L else 0.0
    with np.errstate(divide="ignore"):
        logs = np.log(np.maximum(s, 1e-300))
    o1 = float(np.exp(logs.mean()) / np.sqrt(n_measurements)) if sL > 0 else 0.0
    return {
        "O1": o1,
        "O2": sL / s1 if s1 > 0 else 0.0,
        "O3": sL,
        "O4": sL * sL / s1 if s1 > 0 else 0.0,
        "O5": float(1.0 / np.sum(1.0 / s)) if sL > 0 else 0.0,
    }


@dataclass(frozen=True)
class NullDirection:
    """One unidentifiable direction: ``pivot`` cannot be told apart from ``partners``."""

    pivot: str
    partners: tuple[tuple[str, float], ...]

    def describe(self) -> str:
        if not self.partners:
            return f"{self.pivot}: not seen by the data (no measurement depends on it)"
        parts = ", ".join(f"{lab} ({c:+.2f})" for lab, c in self.partners)
        return f"{self.pivot}: cannot be separated from {parts}"


def null_pivots(svd: ScaledSVD, priority: np.ndarray | None = None) -> np.ndarray:
    """One parameter index per unidentifiable direction (QR with column pivoting).

    Holding these parameters fixed leaves a full-rank problem in the others;
    they are the parameters most involved in the null space, rows weighted by
    ``priority`` (higher: held first).
    """
    N = svd.null_basis()
    k = N.shape[1]
    if k == 0:
        return np.zeros(0, dtype=int)
    W = N if priority is None else N * np.asarray(priority, float)[:, None]
    import scipy.linalg  # here: scipy.linalg alone takes ~0.2 s to import

    _, _, piv = scipy.linalg.qr(W.T, pivoting=True, mode="economic")
    return np.sort(piv[:k])


def describe_null_space(svd: ScaledSVD, labels: tuple[str, ...], threshold: float = 0.05,
                        priority: np.ndarray | None = None) -> list[NullDirection]:
    """Unidentifiable directions in words.

    The null basis is brought to reduced echelon form by QR with column
    pivoting, so each direction has one pivot parameter with coefficient 1 and
    reads "pivot can be traded for this combination of others".  Coefficients
    are in the column-scaled variables (comparable across units).
    """
    N = svd.null_basis()
    if N.shape[1] == 0:
        return []
    piv = null_pivots(svd, priority)
    B = N @ np.linalg.inv(N[piv, :])  # identity at the pivot rows
    out = []
    for j, p in enumerate(piv):
        col = B[:, j]
        others = [(labels[i], float(-col[i])) for i in np.argsort(-np.abs(col))
                  if i != p and abs(col[i]) > threshold]
        out.append(NullDirection(labels[p], tuple(others[:6])))
    return out
