"""Atomic file output: a temp file in the same folder, fsync, then ``os.replace``.

A reader never sees a half-written file, and a failed write leaves whatever was
at the path before untouched (and no temp file behind).  An output that resolves
to one of the command's inputs is refused before anything is opened, so
``poecal calibrate model.yaml -o model.yaml`` cannot destroy its own input.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from poecal.errors import OutputError

__all__ = ["atomic_write_text", "atomic_write_bytes", "check_output_path"]

PathLike = str | os.PathLike


def _same_file(a: Path, b: Path) -> bool:
    if a == b:
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_output_path(path: PathLike, inputs: Iterable[PathLike] = ()) -> Path:
    """The resolved output path, or an :class:`OutputError` if it cannot be written safely.

    Refuses a path that resolves (symlinks followed, hard links detected) to any of
    ``inputs``, a path that is a folder, and a path whose folder does not exist.
    """
    out = Path(path).expanduser().resolve()
    for inp in inputs:
        if inp is None:
            continue
        if _same_file(out, Path(inp).expanduser().resolve()):
            raise OutputError(f"refusing to overwrite the input file {os.fspath(inp)!r}; "
                              "choose a different output path", source=os.fspath(path))
    if out.is_dir():
        raise OutputError("output path is a folder, expected a file name", source=os.fspath(path))
    if not out.parent.is_dir():
        raise OutputError(f"output folder {os.fspath(out.parent)!r} does not exist",
                          source=os.fspath(path))
    return out


def atomic_write_bytes(path: PathLike, data: bytes, *, inputs: Iterable[PathLike] = ()) -> Path:
    """Write ``data`` to ``path`` atomically; returns the resolved path.

    Parameters
    ----------
    path : path-like
        Output file.  Its folder must exist and be writable.
    data : bytes
    inputs : iterable of path-like
        Files this output was computed from; writing over one of them is refused.

    Raises
    ------
    OutputError
        Output is an input, folder missing or not writable, disk full, ...  The
        previous content of ``path`` (if any) is unchanged and no temp file is left.
    """
    out = check_output_path(path, inputs)
    try:
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    except OSError as e:
        raise OutputError(f"cannot write in folder {os.fspath(out.parent)!r}: "
                          f"{e.strerror or e}", source=os.fspath(path)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp creates 0600; give the file the mode a plain open() would.
        try:
            mode = os.stat(out).st_mode & 0o777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, out)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError):
            raise OutputError(f"cannot write: {e.strerror or e}", source=os.fspath(path)) from None
        raise
    try:  # make the rename durable; not possible on every platform
        dfd = os.open(out.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass
    return out


def atomic_write_text(path: PathLike, text: str, *, inputs: Iterable[PathLike] = (),
                      encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode(encoding), inputs=inputs)
