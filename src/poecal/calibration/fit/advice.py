"""What the user of a calibration must know about it, in words: its warnings.

A fit that stopped short of its minimum, or whose variance factor says the a
priori sigmas are not the data's noise, still returns a model; these sentences
say so.  ``poecal calibrate`` prints each as ``poecal: warning: ...`` (also with
``--quiet``), the JSON summary holds them (``warnings``) and the report shows them.
They name the command-line options that fix them (``--max-iterations``,
``--sigma-position-um``, ``--sigma-rotation-urad``; in Python the ``calibrate``
arguments ``max_iterations`` and ``sigmas``).  A compliance that came out negative
(physically impossible) is one too, with its likely cause.
"""

from __future__ import annotations

import math

from poecal.calibration.fit.compliance_notes import negative_compliance_warnings
from poecal.numbers import short

__all__ = ["VARIANCE_FACTOR_RANGE", "fit_warnings", "variance_warning"]

#: Variance factors outside this range mean the a priori sigmas are off: a warning.
VARIANCE_FACTOR_RANGE = (0.25, 4.0)


def fit_warnings(result) -> list[str]:
    """Not converged; else a variance factor outside :data:`VARIANCE_FACTOR_RANGE` (the
    variance factor of a fit short of its minimum says nothing about the sigmas) and
    every compliance that came out negative, with its likely cause
    (:func:`~poecal.calibration.fit.compliance_notes.negative_compliance_warnings`).

    ``result``: a :class:`~poecal.calibration.fit.results.CalibrationResult` (which calls
    this for its ``warnings``; not imported here, so there is no import cycle).
    """
    if not result.converged:
        n = result.iterations
        return [f"the fit did not converge in {n} iteration{'s' if n != 1 else ''} "
                f"({result.message}): the calibrated model may be short of the best fit; "
                "raise --max-iterations, or look for gross errors in the data (a robust "
                "--loss)"]
    lo, hi = VARIANCE_FACTOR_RANGE
    out = [] if lo <= result.variance_factor <= hi else [variance_warning(result)]
    return out + negative_compliance_warnings(result)


def variance_warning(result) -> str:
    """The variance factor, how far the residuals are from the a priori sigmas, and the
    sigmas the data suggest (per component: position rows, rotation rows)."""
    vf = result.variance_factor
    meas = result.data.measurements
    fixes = []
    for key, column, option, unit, value in (
            ("position", "sigma_position", "--sigma-position-um", "um",
             result.sigmas.position_m),
            ("rotation", "sigma_rotation", "--sigma-rotation-urad", "urad",
             result.sigmas.rotation_rad)):
        c = result.variance_components.get(key)
        if c is None or not math.isfinite(c):
            continue
        f = math.sqrt(max(c, 0.0))
        if getattr(meas, column) is not None:
            fixes.append(f"the {column} column times {f:.3g}")
        else:
            fixes.append(f"{option} {short(value * f, unit)} (now {short(value, unit)})")
    return (f"the variance factor is {vf:.3g}, far from 1 (expected within "
            f"{VARIANCE_FACTOR_RANGE[0]:g} to {VARIANCE_FACTOR_RANGE[1]:g}): the residuals are "
            f"{math.sqrt(max(vf, 0.0)):.3g} times what the a priori sigmas predict, so the "
            "standard errors and predicted accuracies are off by that factor (outliers are "
            "judged against the a posteriori sigma); give the data's noise: about "
            + " and ".join(fixes))
