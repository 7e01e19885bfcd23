"""A CSV file as a table of stripped cells with line numbers, and checked numbers from it.

The text layer of :mod:`poecal.io.measurements_csv`: header and delimiter detection,
comments, line numbers for messages, and each cell as a finite number or a
:class:`~poecal.errors.DataError` naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from poecal.errors import DataError
from poecal.io._schema import read_text

__all__ = ["Table", "read_table", "cell_float", "check_widths", "is_number", "csv_text"]


@dataclass
class Table:
    """The header and data rows of a CSV file; ``lines`` are their 1-based line numbers."""

    source: str
    header: list[str]
    header_line: int
    rows: list[list[str]]
    lines: list[int]


def _delimiter(text: str) -> str:
    """``,`` unless the header line has none and uses ``;`` or tabs (spreadsheet exports)."""
    for line in text.splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            if "," not in line:
                for d in (";", "\t"):
                    if d in line:
                        return d
            break
    return ","


def read_table(path: str | os.PathLike) -> Table:
    """Read a CSV file (``,``, or ``;``/tab when the header has no comma; ``#`` comments)."""
    source = os.fspath(path)
    text = read_text(path, DataError, what="a CSV file", encoding="utf-8-sig")
    reader = csv.reader(io.StringIO(text), delimiter=_delimiter(text))
    header, header_line, rows, lines = None, 0, [], []
    for cells in reader:
        if not cells or all(not c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
            continue
        cells = [c.strip() for c in cells]
        if header is None:
            header, header_line = cells, reader.line_num
        else:
            rows.append(cells)
            lines.append(reader.line_num)
    if header is None:
        raise DataError("file is empty (expected a header row and data rows)", source=source)
    if all(is_number(c) for c in header):
        raise DataError("no header row: the first line holds numbers; add a header such as "
                        "q1,...,qn,x,y,z", source=source, where=f"line {header_line}")
    seen: dict[str, int] = {}
    for i, h in enumerate(header):
        if not h:
            raise DataError(f"column {i + 1} has an empty name", source=source,
                            where=f"line {header_line}")
        if h in seen:
            raise DataError(f"duplicated column {h!r} (columns {seen[h] + 1} and {i + 1})",
                            source=source, where=f"line {header_line}")
        seen[h] = i
    if not rows:
        raise DataError("no data rows after the header", source=source)
    return Table(source, header, header_line, rows, lines)


def is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def cell_float(t: Table, r: int, c: int) -> float:
    """Cell ``(r, c)`` of the data rows as a finite float, or a DataError naming its line."""
    line = f"line {t.lines[r]}"
    s = t.rows[r][c]
    if s == "":
        raise DataError(f"empty cell in column {t.header[c]!r}", source=t.source, where=line)
    try:
        x = float(s)
    except ValueError:
        raise DataError(f"column {t.header[c]!r}: {s!r} is not a number", source=t.source,
                        where=line) from None
    if not math.isfinite(x):
        raise DataError(f"column {t.header[c]!r} is {s} (NaN or infinity)", source=t.source,
                        where=line)
    return x


def check_widths(t: Table) -> None:
    """Every data row has as many cells as the header."""
    for r, cells in enumerate(t.rows):
        if len(cells) != len(t.header):
            raise DataError(f"row has {len(cells)} cells, the header has {len(t.header)}",
                            source=t.source, where=f"line {t.lines[r]}")


def csv_text(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """CSV text (``,``, ``\\n`` line ends) of a header and rows; floats written with
    ``repr``, so they read back exactly."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([repr(float(x)) if isinstance(x, (float, np.floating)) else x for x in row])
    return buf.getvalue()
