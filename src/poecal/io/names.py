"""The names a model gives its joints and markers, checked against the measurement files.

A measurement file (:mod:`poecal.io.measurements_csv`) finds a joint's column by the
joint's name, and the position, quaternion, marker, station, sigma, time and sequence
columns by theirs (:data:`poecal.io.csv_columns.RESERVED_NAMES`; case, units and
``-``/space ignored), and marker cells are compared stripped of spaces.  So every model
reader (poecal files, DH tables, URDF) refuses, naming the file and the joint:

* a joint name the reader takes for another column (``x``, ``qx``, ``marker``,
  ``name``, ``t``, ``index``, ``X [mm]``, ...): ``simulate`` would write a header that
  cannot be read back;
* a joint name with leading or trailing spaces;
* a joint named ``qk`` that is not joint ``k`` (``q1`` for the second joint): a file
  with ``q1..qn`` columns would give its values to the wrong joint;

and (:func:`poecal.io._schema.marker_name_problem`) a marker name with leading or
trailing spaces (``" smr2"``), which no marker cell of a measurement file can match.
"""

from __future__ import annotations

import re

from poecal.io.csv_columns import RESERVED_NAMES, normalize_name

__all__ = ["joint_name_problem"]

_Q = re.compile(r"q(\d+)")


def joint_name_problem(name: str, index: int) -> str | None:
    """What is wrong with ``name`` for joint ``index`` (0-based), or None."""
    if name != name.strip():
        return (f"joint name {name!r} has leading or trailing spaces, which a measurement "
                f"file's header cells never have (they are read stripped); name it "
                f"{name.strip()!r}")
    key = normalize_name(name)
    if key in RESERVED_NAMES:
        return (f"joint name {name!r} is also a measurement-file column name ({key!r}); "
                f"a CSV could not tell the two apart: rename the joint, e.g. "
                f"{name.strip() + '_joint'!r}")
    m = _Q.fullmatch(key)
    if m and int(m.group(1)) != index + 1:
        return (f"joint {index + 1} is named {name!r}, but a measurement file's q1..qn "
                f"columns give {m.group(0)!r} to joint {int(m.group(1))}: rename the joint, "
                f"e.g. {name.strip() + '_joint'!r}")
    return None

