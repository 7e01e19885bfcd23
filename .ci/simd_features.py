"""Print the SIMD features numpy dispatches to on this CPU beyond its compiled baseline.

`.ci/run` passes them to NPY_DISABLE_CPU_FEATURES for a second run of the numeric tests, so two
SIMD code paths (the CPU's best and the baseline) are exercised on every machine: a test that
compares floats from two code paths with ``==`` fails here, not on a newcomer's machine.
"""

from __future__ import annotations

try:  # numpy >= 2
    from numpy._core import _multiarray_umath as umath
except ImportError:  # numpy 1.x
    from numpy.core import _multiarray_umath as umath

present = [name for name in umath.__cpu_dispatch__ if umath.__cpu_features__.get(name)]
print(" ".join(present))
