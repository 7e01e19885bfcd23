"""A CSV file as a table of stripped cells with line numbers, and checked numbers from it.

The text layer of :mod:`poecal.io.measurements_csv`: header and delimiter detection,
comments, line numbers for messages, and each cell as a finite number or a
:class:`~poecal.errors.DataError` naming the file, the line and the column.

Text
----
Rows are split as Python's :mod:`csv` module splits them (``"`` quotes a cell, ``""``
inside quotes is one quote); every cell is stripped of surrounding white space.  A
row must end on its own line: a quote that opens a cell and is not closed on that
line is an error naming the line and column where it opens (and not the line where
the cell would end), and so is a cell of more than 131,072 characters.  Blank rows
(white space and delimiters only) and rows whose first cell starts with ``#`` are
skipped; line numbers count every line of the file.

Numbers
-------
A number cell is a plain ASCII decimal number: an optional sign ``+``/``-``,
digits ``0-9`` with an optional decimal point (``1``, ``1.5``, ``1.``, ``.5``) and an
optional exponent ``e``/``E`` with an optional sign and digits (``1.5e-3``, ``2E+05``).
Nothing else: no digit group separators (``1_000``, ``1,000``, ``1 000``), no other
digits (Arabic-Indic ``١٢``, full-width ``１２``), no ``0x`` or ``,`` decimals.
``nan``, ``inf``, ``infinity`` (any case, signed) and numbers too large for a double
(``1e999``) are refused as "NaN or infinity"; numbers too small for one read as 0.

Speed
-----
:meth:`Table.load` reads the data rows in bulk (:func:`numpy.loadtxt` over the
whole block, one pass) when the rows hold no quote and no ``#``; the cell-by-cell
reading above is the reference, used for every other file and to locate any
problem, so both give the same numbers (bit for bit) and the same messages.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import warnings
from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from poecal.errors import DataError
from poecal.io._schema import read_text

__all__ = ["Table", "read_table", "cell_float", "check_widths", "is_number", "csv_text",
           "NUMBER"]

#: A plain decimal number (the whole stripped cell).
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NON_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
_CHUNK = 1 << 20  # characters of text split into lines at a time


class Table:
    """The header and data rows of a CSV file.

    ``lines`` are the rows' 1-based line numbers, ``rows`` their stripped cells.  After
    :meth:`load`, ``block`` is every cell as a float (text columns as codes into
    ``labels``), or None when the file is read cell by cell.
    """

    def __init__(self, source: str, header: list[str], header_line: int, text: str,
                 start: int, delimiter: str):
        self.source, self.header, self.header_line = source, header, header_line
        self._text, self._start, self._delimiter = text, start, delimiter
        self._rows: list[list[str]] | None = None
        self._lines: Sequence[int] | None = None
        self.block: np.ndarray | None = None
        self.labels: dict[int, list[str]] = {}

    @property
    def rows(self) -> list[list[str]]:
        if self._rows is None:
            self._rows, lines = _data_rows(self)
            if self._lines is None:
                self._lines = lines
        return self._rows

    @property
    def lines(self) -> Sequence[int]:
        if self._lines is None:
            self.rows  # noqa: B018 - reads the rows
        return self._lines

    def __len__(self) -> int:
        return len(self.lines)

    def load(self, text_columns: Iterable[int] = ()) -> None:
        """Read the data rows (numbers in bulk when the file allows it, ``text_columns``
        as labels) and check that every row has as many cells as the header."""
        if self._rows is None and self.block is None:
            _bulk(self, sorted(set(text_columns)))
        if self.block is None:
            check_widths(self)

    def keep(self, mask: np.ndarray) -> None:
        """Keep only the data rows where ``mask`` is true (after :meth:`load`)."""
        idx = np.flatnonzero(mask)
        lines = self.lines
        if self.block is not None:
            self.block = self.block[idx]
        if self._rows is not None:
            self._rows = [self._rows[i] for i in idx.tolist()]
        self._lines = [lines[i] for i in idx.tolist()]


def _delimiter(text: str) -> str:
    """``,`` unless the header line has none and uses ``;`` or tabs (spreadsheet exports)."""
    for line in _lines(text, 0):
        if line.strip() and not line.lstrip().startswith("#"):
            if "," not in line:
                for d in (";", "\t"):
                    if d in line:
                        return d
            break
    return ","


def _lines(text: str, start: int, end: int | None = None) -> Iterator[str]:
    """The lines of ``text[start:end]`` without their ``\\n`` (a few at a time)."""
    end = len(text) if end is None else end
    while start < end:
        stop = text.find("\n", min(start + _CHUNK, end))
        stop = end if stop < 0 or stop > end else stop
        lines = text[start:stop].split("\n")
        if stop == end and text.endswith("\n", start, stop):
            lines.pop()  # the end of the last line, not a line
        yield from lines
        start = stop + 1


def _rows(t: Table, start: int, first_line: int) -> Iterator[tuple[int, list[str]]]:
    """``(line, stripped cells)`` of each row of the text from offset ``start`` (line
    ``first_line``), blank and comment rows left out; a broken row is a DataError."""
    reader = csv.reader(_lines(t._text, start), delimiter=t._delimiter)
    line = first_line
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            raise _broken(t, start, line, first_line, str(e)) from None
        end = first_line - 1 + reader.line_num
        if end != line:
            raise _broken(t, start, line, first_line, None, end)
        if cells and any(c.strip() for c in cells) and not cells[0].lstrip().startswith("#"):
            yield line, [c.strip() for c in cells]
        line = end + 1


def _broken(t: Table, start: int, line: int, first_line: int, problem: str | None,
            end: int | None = None) -> DataError:
    """The error of a row that starts on ``line`` and cannot be read: an unclosed
    quote, a cell over the csv module's size limit, or what the csv module says."""
    text = next(_lines(t._text, _offset(t._text, start, line - first_line)), "")
    column, quoted = _open_cell(text, t._delimiter)
    header = t.header if line > t.header_line else None
    name = f" ({header[column]!r})" if header and column < len(header) else ""
    where = f"line {line}"
    limit = csv.field_size_limit()
    if quoted is not None:
        last = t._text.count("\n", 0, len(t._text.rstrip("\n"))) + 1
        runs = (f"it grows past {limit:,} characters" if problem and "limit" in problem else
                f"it runs on to line {end}" + (", the end of the file" if end == last else ""))
        return DataError(f"column {column + 1}{name}: the quote (\") that opens this cell is "
                         f"not closed on its line ({runs}); remove the stray quote or close "
                         "it", source=t.source, where=where)
    if problem and "limit" in problem:
        long = next((k for k, c in enumerate(text.split(t._delimiter)) if len(c) > limit),
                    column)
        name = f" ({header[long]!r})" if header and long < len(header) else ""
        return DataError(f"column {long + 1}{name}: a cell of more than {limit:,} characters",
                         source=t.source, where=where)
    if problem is None:
        problem = f"the row runs on to line {end}"
    return DataError(f"unreadable CSV row: {problem}", source=t.source, where=where)


def _offset(text: str, start: int, lines: int) -> int:
    """Offset of the line ``lines`` lines after offset ``start``."""
    for _ in range(lines):
        k = text.find("\n", start)
        if k < 0:
            return len(text)
        start = k + 1
    return start


def _open_cell(line: str, delimiter: str) -> tuple[int, int | None]:
    """``(column, position)`` of the quoted cell left open at the end of ``line`` as the
    csv module reads it (position None, column of the last cell: no cell is open)."""
    column, at_start, quoted, opened, i = 0, True, False, None, 0
    while i < len(line):
        ch = line[i]
        if quoted:
            if ch == '"':
                if line[i + 1:i + 2] == '"':
                    i += 1
                else:
                    quoted, opened = False, None
        elif ch == delimiter:
            column, at_start = column + 1, True
            i += 1
            continue
        elif ch == '"' and at_start:
            quoted, opened = True, i
        at_start = False
        i += 1
    return column, opened if quoted else None


def read_table(path: str | os.PathLike) -> Table:
    """Read a CSV file (``,``, or ``;``/tab when the header has no comma; ``#`` comments).

    The data rows are read when they are first used, or by :meth:`Table.load`."""
    source = os.fspath(path)
    text = read_text(path, DataError, what="a CSV file", encoding="utf-8-sig")
    t = Table(source, [], 0, text, 0, _delimiter(text))
    found = next(_rows(t, 0, 1), None)
    if found is None:
        raise DataError("file is empty (expected a header row and data rows)", source=source)
    t.header_line, t.header = found
    t._start = _offset(text, 0, t.header_line)
    if all(is_number(c) for c in t.header):
        raise DataError("no header row: the first line holds numbers; add a header such as "
                        "q1,...,qn,x,y,z", source=source, where=f"line {t.header_line}")
    seen: dict[str, int] = {}
    for i, h in enumerate(t.header):
        if not h:
            raise DataError(f"column {i + 1} has an empty name", source=source,
                            where=f"line {t.header_line}")
        if h in seen:
            raise DataError(f"duplicated column {h!r} (columns {seen[h] + 1} and {i + 1})",
                            source=source, where=f"line {t.header_line}")
        seen[h] = i
    if not _bulk_ok(t):
        t.rows  # noqa: B018 - read now: comments, quotes, or no data rows
    return t


def _bulk_ok(t: Table) -> bool:
    """Whether the data rows may be read in bulk: no quote, no ``#``, no ``\\r``."""
    text, s = t._text, t._start
    return all(text.find(ch, s) < 0 for ch in '"#\r') and _end(t) > s


def _end(t: Table) -> int:
    """End of the text without its trailing white space."""
    text, end = t._text, len(t._text)
    while end > t._start:  # a chunk at a time: no copy of the text
        tail = text[max(t._start, end - _CHUNK):end]
        kept = len(tail.rstrip())
        end -= len(tail) - kept
        if kept:
            break
    return end


def _data_rows(t: Table) -> tuple[list[list[str]], list[int]]:
    rows, lines = [], []
    for line, cells in _rows(t, t._start, t.header_line + 1):
        rows.append(cells)
        lines.append(line)
    if not rows:
        raise DataError("no data rows after the header", source=t.source)
    return rows, lines


def _bulk(t: Table, text_columns: list[int]) -> None:
    """Every cell of the data rows as a float, in one :func:`numpy.loadtxt` pass; the
    labels of ``text_columns`` coded in order of appearance.  Leaves ``t.block`` None
    when the file needs the cell-by-cell reading (quotes, comments, blank rows, a cell
    that is not a number, rows of another width)."""
    if not _bulk_ok(t):
        return
    start, end = t._start, _end(t)
    n = t._text.count("\n", start, end) + 1
    codes: dict[int, dict[str, int]] = {c: {} for c in text_columns}

    def coder(c: int):
        seen = codes[c]
        return lambda s: seen.setdefault(s, len(seen))

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            block = np.loadtxt(_lines(t._text, start, end), delimiter=t._delimiter,
                               comments=None, quotechar=None, ndmin=2, dtype=float,
                               converters={c: coder(c) for c in text_columns} or None)
    except (ValueError, TypeError):
        return
    if block.shape != (n, len(t.header)):
        return
    t.block, t._lines = block, range(t.header_line + 1, t.header_line + 1 + n)
    t.labels = {c: list(v) for c, v in codes.items()}


def is_number(s: str) -> bool:
    """Whether ``s`` is written as a number (:data:`NUMBER`, or NaN or infinity)."""
    return bool(NUMBER.fullmatch(s) or _NON_FINITE.fullmatch(s))


def cell_float(t: Table, r: int, c: int) -> float:
    """Cell ``(r, c)`` of the data rows as a finite float, or a DataError naming its line."""
    line = f"line {t.lines[r]}"
    s = t.rows[r][c]
    if s == "":
        raise DataError(f"empty cell in column {t.header[c]!r}", source=t.source, where=line)
    if not NUMBER.fullmatch(s):
        if _NON_FINITE.fullmatch(s):
            raise DataError(f"column {t.header[c]!r} is {s} (NaN or infinity)",
                            source=t.source, where=line)
        raise DataError(f"column {t.header[c]!r}: {s!r} is not a number{_hint(s)}",
                        source=t.source, where=line)
    x = float(s)
    if not math.isfinite(x):
        raise DataError(f"column {t.header[c]!r} is {s} (NaN or infinity)", source=t.source,
                        where=line)
    return x


def _hint(s: str) -> str:
    """Why a cell that Python's ``float`` would read is not a number here."""
    try:
        float(s)
    except ValueError:
        return ""
    return (" (write plain decimal numbers: digits 0-9, a '.', an optional sign and "
            "exponent such as -1.5e-3; no '_' and no other digits)")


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
