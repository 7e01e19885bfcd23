"""poecal's own exceptions, all in one place.

Every error that bad input can cause is a :class:`PoecalError`; its message is
one line naming the file, the row or field, and the problem, so the CLI can print
it as is and exit with status 2.  File names and fields are written with their
control characters escaped (:func:`one_line`: a newline in a file name is ``\\n``),
so a message never spans two lines.  A file name that is not UTF-8 (Latin-1 bytes,
``b'donn\\xe9es.csv'``) reaches Python as a ``str`` with surrogate escapes
(``os.fsdecode``), which no UTF-8 file can hold: :func:`printable` (and
:func:`one_line`) write each such byte as ``\\xNN`` (``donn\\xe9es.csv``), the form
every name takes in a message and in a written file (URDF comments, the JSON summary,
the HTML report).

Warnings (the input is read, but looks suspicious: :class:`poecal.io.JointLimitWarning`,
:class:`poecal.io.UnitsWarning`, :class:`poecal.io.ExportWarning`, ...) are printed in
one form everywhere, :func:`warning_line` (``poecal: warning: ...``, one line, no
source line of poecal's): by the command line, and by a script that calls poecal's
functions inside :func:`one_line_warnings` (the examples do).

:class:`Terminated` is what the command line raises on SIGTERM: a
``KeyboardInterrupt``, so every cleanup that runs on Ctrl-C runs on SIGTERM too.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import warnings
from collections.abc import Iterator
from typing import TextIO

__all__ = [
    "PoecalError",
    "ModelError",
    "DataError",
    "IdentifiabilityError",
    "OutputError",
    "Terminated",
    "one_line",
    "printable",
    "warning_line",
    "one_line_warnings",
]


#: A lone surrogate: a byte ``os.fsdecode`` could not decode (U+DC80..U+DCFF), or another.
_SURROGATE = re.compile("[\ud800-\udfff]")


def _escaped(m: re.Match) -> str:
    c = ord(m.group())
    return f"\\x{c - 0xDC00:02x}" if 0xDC80 <= c <= 0xDCFF else f"\\u{c:04x}"


def printable(text: str | os.PathLike) -> str:
    """``text`` (a path, a message) that any UTF-8 file can hold: a byte of a file name
    that is not UTF-8 (a surrogate escape) as ``\\xNN``, any other lone surrogate as
    ``\\uXXXX``; other text unchanged."""
    s = os.fspath(text)
    if s.isascii():  # the common case, and a whole JSON summary: no scan of megabytes
        return s
    return _SURROGATE.sub(_escaped, s) if _SURROGATE.search(s) else s


def _escape(c: str) -> str:
    o = ord(c)
    if 0xDC80 <= o <= 0xDCFF:  # a byte of a file name that is not UTF-8 (os.fsdecode)
        return f"\\x{o - 0xDC00:02x}"
    return repr(c)[1:-1]


def one_line(text: object) -> str:
    """``text`` with every control character (newline, tab, escape, ...) written as its
    Python escape (``\\n``, ``\\t``, ``\\x1b``), so it prints as one line; a byte of a
    file name that is not UTF-8 as ``\\xNN`` (``donn\\xe9es.csv``), the byte itself."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(c if c.isprintable() or c == " " else _escape(c) for c in s)


def warning_line(message: object) -> str:
    """A warning as poecal prints it: ``poecal: warning: message``, on one line."""
    return f"poecal: warning: {one_line(message)}"


@contextlib.contextmanager
def one_line_warnings() -> Iterator[None]:
    """Inside the block, warnings print as :func:`warning_line` on stderr as they happen
    (instead of Python's ``file:line: Category: message`` and the source line);
    which are shown (Python's filters: each once per place by default) is unchanged.

    >>> with poecal.one_line_warnings():  # doctest: +SKIP
    ...     meas = poecal.load_measurements("data.csv", model)
    """
    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        print(warning_line(message), file=sys.stderr if file is None else file)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


class PoecalError(ValueError):
    """Base class: invalid input or a request that cannot be carried out.

    Parameters
    ----------
    message : str
        What is wrong and, where it helps, how to fix it.
    source : str, optional
        The file (or other source) the problem is in.
    where : str, optional
        The row, field or joint, e.g. ``"row 12"`` or ``"joints[2].axis"``.
    """

    def __init__(self, message: str, *, source: str | None = None, where: str | None = None):
        self.message = message
        self.source = source
        self.where = where
        super().__init__(self._format())

    def _format(self) -> str:
        parts = [one_line(p) for p in (self.source, self.where) if p]
        prefix = ": ".join(parts)
        return f"{prefix}: {self.message}" if prefix else self.message


class ModelError(PoecalError):
    """A robot model (file or constructor arguments) is malformed."""


class DataError(PoecalError):
    """A measurement or joint file is malformed, or inconsistent with the model."""


class IdentifiabilityError(PoecalError):
    """The data cannot determine what was asked (too few measurements, rank 0, ...)."""


class OutputError(PoecalError):
    """An output cannot be written safely (same path as an input, read-only folder, ...)."""


class Terminated(KeyboardInterrupt):
    """The process was asked to stop (SIGTERM: ``timeout``, a cancelled CI job).

    Raised by the command line's signal handler; a ``KeyboardInterrupt`` so that
    everything that cleans up after Ctrl-C cleans up after SIGTERM as well.  The
    command line then exits with status 143 (128 + 15).
    """
