"""Coefficient functions of the closed-form exp/log on SO(3) and SE(3).

This module owns every small-angle and near-pi branch (STYLE.md, convention 6).
Every other module calls these functions instead of writing ``sin(t)/t`` itself
(:mod:`poecal.lie.so3`, :mod:`poecal.lie.se3`, and the batch-last residual Jacobian in
:mod:`poecal.calibration.identification.residuals`).

Each coefficient is an even function of the angle ``t`` and is evaluated from the
squared angle ``t2 = t**2``.  Below ``_SERIES_T2`` a Taylor series is used; above,
the closed form.  At the switch (t = 0.3 rad) the closed forms lose at most
~2e-12 relative to cancellation and the series' truncation error is below 1e-16.
"""

from __future__ import annotations

from math import factorial

import numpy as np

_SERIES_T2 = 0.09  # (0.3 rad)**2
_TERMS = 7


def _series(t2: np.ndarray, coeffs: list[float]) -> np.ndarray:
    out = np.zeros_like(t2)
    for c in reversed(coeffs):
        out = out * t2 + c
    return out


def _split(t2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t2 = np.asarray(t2, dtype=float)
    small = t2 < _SERIES_T2
    # A safe angle for the closed form where the series is used, so no 0/0 warnings.
    t = np.sqrt(np.where(small, 1.0, t2))
    return t2, small, t


_SINC = [(-1) ** k / factorial(2 * k + 1) for k in range(_TERMS)]
_COSC = [(-1) ** k / factorial(2 * k + 2) for k in range(_TERMS)]
_SINC3 = [(-1) ** k / factorial(2 * k + 3) for k in range(_TERMS)]
_C2 = [(-1) ** k / factorial(2 * k + 4) for k in range(_TERMS)]
_C3 = [(-1) ** k * (k + 1) / factorial(2 * k + 5) for k in range(_TERMS)]
# |B_2n| / (2n)! for n = 1..7 (Bernoulli numbers), the series of D below.
_BERN = [1 / 6, 1 / 30, 1 / 42, 1 / 30, 5 / 66, 691 / 2730, 7 / 6]
_D = [_BERN[n - 1] / factorial(2 * n) for n in range(1, _TERMS + 1)]


def sinc(t2: np.ndarray) -> np.ndarray:
    """``sin(t)/t`` as a function of ``t2 = t**2`` (eq 3, first coefficient)."""
    t2, small, t = _split(t2)
    return np.where(small, _series(t2, _SINC), np.sin(t) / t)


def cosc(t2: np.ndarray) -> np.ndarray:
    """``(1 - cos t)/t**2`` (eq 3 second coefficient, eq 4 first)."""
    t2, small, t = _split(t2)
    return np.where(small, _series(t2, _COSC), (1.0 - np.cos(t)) / (t * t))


def sinc3(t2: np.ndarray) -> np.ndarray:
    """``(t - sin t)/t**3`` (eq 4, second coefficient)."""
    t2, small, t = _split(t2)
    return np.where(small, _series(t2, _SINC3), (t - np.sin(t)) / (t * t * t))


def q_block_wwv(t2: np.ndarray) -> np.ndarray:
    """``(t**2 + 2 cos t - 2) / (2 t**4)``: in the SE(3) left Jacobian's ``Q`` block, the
    coefficient of ``[w]^2 [v] + [v] [w]^2 - 3 [w] [v] [w]``."""
    t2, small, t = _split(t2)
    tt = np.where(small, 1.0, t2)  # t2 where the closed form is used; no 0/0 elsewhere
    closed = (tt + 2.0 * np.cos(t) - 2.0) / (2.0 * tt * tt)
    return np.where(small, _series(t2, _C2), closed)


def q_block_wvww(t2: np.ndarray) -> np.ndarray:
    """``(2t - 3 sin t + t cos t) / (2 t**5)``: in the SE(3) left Jacobian's ``Q`` block, the
    coefficient of ``[w] [v] [w]^2 + [w]^2 [v] [w]``."""
    t2, small, t = _split(t2)
    tt = np.where(small, 1.0, t2)
    closed = (2.0 * t - 3.0 * np.sin(t) + t * np.cos(t)) / (2.0 * tt * tt * t)
    return np.where(small, _series(t2, _C3), closed)


def left_jacobian_inverse_w2(t2: np.ndarray) -> np.ndarray:
    """``(1 - t sin t / (2 (1 - cos t))) / t**2``, the ``[w]^2`` coefficient of eq 6.

    Eq 6 writes it as ``(2 sin t - t (1 + cos t)) / (2 t**2 sin t)``; the two are
    equal, but this form has no ``sin t`` in a denominator and so stays finite at
    ``t = pi`` (value ``1/pi**2``), where eq 6 is 0/0.
    """
    t2, small, t = _split(t2)
    half = 0.5 * t
    # t sin t / (2 (1 - cos t)) == (t/2) cot(t/2), finite for t in (0, 2 pi).
    closed = (1.0 - half * np.cos(half) / np.sin(half)) / np.where(small, 1.0, t2)
    return np.where(small, _series(t2, _D), closed)
