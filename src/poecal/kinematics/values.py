"""The one rule for numbers poecal takes from a user: finite and at most 1e6 in size.

1e6 is a thousand kilometres, or a million radians: no robot's joint reading,
coordinate or pose entry, even in the wrong unit, and its squares stay far from
overflow.  Measurement files (:mod:`poecal.data.measurements`), joint tables
and IK targets (:mod:`poecal.kinematics.ik`) refuse the same values.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_COORDINATE", "first_bad_value"]

#: The largest magnitude of a coordinate poecal takes (SI): a joint reading (rad or m),
#: a position (m), a pose entry; and of what is given in them: a sigma, a joint limit.
MAX_COORDINATE = 1e6


def first_bad_value(a: np.ndarray) -> tuple[int, int, str] | None:
    """``(row, column, problem)`` of the first NaN, infinite or too large entry of the
    ``(N, k)`` table ``a``, or None if all are taken.

    >>> first_bad_value(np.array([[0.0, 1.0], [2.0, np.nan]]))
    (1, 1, 'NaN or infinite')
    >>> first_bad_value(np.array([[3e7]]))
    (0, 0, '3e+07, beyond ±1e+06')
    """
    ok = np.abs(a) <= MAX_COORDINATE  # False for NaN too
    if ok.all():
        return None
    i, j = (int(x[0]) for x in np.nonzero(~ok))
    v = a[i, j]
    problem = "NaN or infinite" if not np.isfinite(v) else f"{v:g}, beyond ±{MAX_COORDINATE:g}"
    return i, j, problem
