"""The ``measure`` column of a joints or measurement CSV: which rows to measure.

A plan (``poecal plan``) marks each configuration ``1``, one to measure, or ``0``, a
via configuration the robot only passes through on its way (inserted where the
straight move between two measured configurations is not safe).  Readers of
configurations to measure -- :func:`poecal.io.load_joints` (``analyze`` of a plan),
:func:`poecal.io.load_measurements` (``calibrate``) and the joint log of
:func:`poecal.io.join_tracker` (``join``) -- drop the rows with ``0`` and say how many
with a :class:`ViaRowsWarning`.  The column is optional (every row is measured without
it); its cells are ``0`` or ``1`` (any other value, ``1.0`` included, is a one-line
:class:`~poecal.errors.DataError` naming the file, the line and the column), and
it has no unit.
"""

from __future__ import annotations

import warnings

import numpy as np

from poecal.errors import DataError
from poecal.io.csv_table import Table

__all__ = ["measure_flags", "ViaRowsWarning", "skip_vias", "MEASURE"]

#: The column's name (case and spaces ignored, as every column name).
MEASURE = "measure"


class ViaRowsWarning(UserWarning):
    """Rows with ``measure`` 0 (via configurations) were left out."""


def measure_flags(t: Table, c: int | None) -> np.ndarray | None:
    """The column ``c`` of ``t`` (after :meth:`Table.load`) as booleans, True where it is
    ``1`` (measure), False where ``0`` (a via); any other cell is a DataError naming the
    line.  ``c`` None: no column, None."""
    if c is None:
        return None
    cells = _cells(t, c)
    bad = [r for r, s in enumerate(cells) if s not in ("0", "1")]
    if bad:
        raise DataError(f"column {t.header[c]!r}: {cells[bad[0]]!r} is not 0 or 1 (1: a "
                        "configuration to measure, 0: a via configuration to pass through)",
                        source=t.source, where=f"line {t.lines[bad[0]]}")
    return np.array([s == "1" for s in cells], dtype=bool)


def skip_vias(t: Table, c: int | None) -> int:
    """Drop the rows of ``t`` whose column ``c`` is ``0`` (after :meth:`Table.load`);
    the count dropped, warned with :class:`ViaRowsWarning`.  ``c`` None: no column."""
    keep = measure_flags(t, c)
    if keep is None:
        return 0
    dropped = int((~keep).sum())
    if dropped == len(keep):
        raise DataError(f"every row has {t.header[c]} 0 (via configurations only): nothing "
                        "to measure", source=t.source)
    if dropped:
        lines = [t.lines[r] for r in np.flatnonzero(~keep)[:5].tolist()]
        more = f" and {dropped - 5} more" if dropped > 5 else ""
        warnings.warn(f"{t.source}: skipped {dropped} via row{'s' * (dropped > 1)} "
                      f"({t.header[c]} 0: line{'s' * (dropped > 1)} "
                      f"{', '.join(map(str, lines))}{more}); {int(keep.sum())} rows read",
                      ViaRowsWarning, stacklevel=3)
        t.keep(keep)
    return dropped


def _cells(t: Table, c: int) -> list[str]:
    """The column's cells as written (a text column of the bulk block: its labels)."""
    if t.block is not None and c in t.labels:
        labels = t.labels[c]
        return [labels[k].strip() for k in t.block[:, c].astype(np.intp).tolist()]
    return [cells[c] for cells in t.rows]
