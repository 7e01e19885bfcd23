"""Inputs read once: :class:`Source`, the bytes of an input file already read.

A pipe (``<(cat data.csv)``, a named FIFO, stdin) can be read only once, and a
file may change between two reads.  So the command line reads each input file
once, into a :class:`Source` (its bytes, its SHA-256), and hands that object to
the loaders in place of the path: it is a path-like whose ``os.fspath`` is the
name the user gave, so every message still names the user's file, and
:func:`read_bytes` (used by every loader) returns the bytes it carries instead
of opening the path again.  ``Source.read("-")`` reads standard input, named
``<stdin>`` in messages.

A file name that is not valid UTF-8 is written by :func:`printable` (of
:mod:`poecal.errors`, exported here too): each undecodable byte as ``\\xNN``.
"""

from __future__ import annotations

import errno
import hashlib
import os
import stat
import sys
from pathlib import Path

from poecal.errors import PoecalError, printable

__all__ = ["Source", "STDIN", "read_bytes", "printable"]

#: The name standard input has in messages (``-`` on the command line).
STDIN = "<stdin>"


class Source(os.PathLike):
    """An input file's name (``os.fspath``) and the bytes read from it, once.

    ``regular``: whether it was a regular file (then ``resolved`` is its absolute
    path with symlinks followed; for a pipe or stdin, the name as given).
    """

    __slots__ = ("name", "data", "regular", "resolved", "_sha256")

    def __init__(self, name: str, data: bytes, *, regular: bool = False,
                 resolved: str | None = None):
        self.name = name
        self.data: bytes | None = bytes(data)
        self.regular = regular
        self.resolved = resolved if resolved is not None else name
        self._sha256: str | None = None

    def __fspath__(self) -> str:
        return self.name

    def __str__(self) -> str:
        return self.name

    def __repr__(self) -> str:
        size = "released" if self.data is None else f"{len(self.data)} bytes"
        return f"Source({self.name!r}, {size})"

    @property
    def sha256(self) -> str:
        """SHA-256 (hex) of the bytes read."""
        if self._sha256 is None:
            self._sha256 = hashlib.sha256(self.data).hexdigest()  # type: ignore[arg-type]
        return self._sha256

    def release(self) -> None:
        """Keep the name and the SHA-256, free the bytes (once every loader has run)."""
        self.sha256  # noqa: B018 - computed while the bytes are here
        self.data = None

    @classmethod
    def read(cls, path: str | os.PathLike) -> Source:
        """Read ``path`` (``"-"``: standard input) once; ``OSError`` as ``open`` raises it."""
        if isinstance(path, Source):
            return path
        name = os.fspath(path)
        if name == "-":
            return cls(STDIN, sys.stdin.buffer.read())
        with open(name, "rb") as f:
            regular = stat.S_ISREG(os.fstat(f.fileno()).st_mode)
            data = f.read()
        resolved = os.fspath(Path(name).resolve()) if regular else os.path.abspath(name)
        return cls(name, data, regular=regular, resolved=resolved)


def read_bytes(path: str | os.PathLike, error: type[PoecalError], *,
               what: str = "a file") -> bytes:
    """The bytes of ``path`` (a :class:`Source`'s own bytes, without reopening); a
    missing, looping, unreadable file is ``error`` naming it, in one line."""
    if isinstance(path, Source):
        if path.data is None:
            raise RuntimeError(f"{path.name}: the bytes were released; read it again")
        return path.data
    source = os.fspath(path)
    try:
        with open(source, "rb") as f:
            return f.read()
    except FileNotFoundError:
        raise error("file not found", source=source) from None
    except IsADirectoryError:
        raise error(f"is a folder, expected {what}", source=source) from None
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise error("symbolic link loop: the link points (through other links) back to "
                        "itself", source=source) from None
        raise error(f"cannot read: {e.strerror or e}", source=source) from None
