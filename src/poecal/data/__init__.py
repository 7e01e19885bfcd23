"""The data a calibration works on, below the file formats and the calibration.

:mod:`poecal.data.measurements`: :class:`Measurements` (joint readings with measured
tool poses or marker positions) and their checks; :mod:`poecal.data.kinds`: the
measurement kinds, one module each (residual rows, their Jacobian map, CSV columns).
:mod:`poecal.io` reads and writes them, :mod:`poecal.calibration` fits models to them;
neither is imported here.
"""

from poecal.data.measurements import MIN_SIGMA, Measurements, require_measurements

__all__ = ["Measurements", "MIN_SIGMA", "require_measurements"]
