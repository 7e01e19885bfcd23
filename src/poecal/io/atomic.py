"""Safe file output: atomic for regular files, streamed for FIFOs and terminals.

**Regular files** are written to a temp file in the same folder
(``.NAME.XXXXXXXX.tmp``, NAME cut to its first 32 characters so that any name the
file system accepts can be written), fsynced, then renamed over the path with ``os.replace``:
a reader never sees a half-written file, and a failed write leaves whatever was
at the path before untouched (and no temp file behind).

**Special files** are never replaced, renamed over or unlinked.  A FIFO (named
pipe) or a character device (``/dev/null``, ``/dev/stdout``, a terminal) that
already exists at the path is opened for writing and written as a stream (a FIFO
waits for its reader, as a shell redirection does); the magic descriptor paths
``/dev/stdout``, ``/dev/stderr``, ``/dev/fd/N`` and ``/proc/self/fd/N`` are
always streams (appended to), whatever they point at.  Any other kind (a socket,
a block device) is refused with an :class:`OutputError`.

**Inputs**: an output that resolves to one of the command's inputs is refused
before anything is opened, so ``poecal calibrate model.yaml -o model.yaml`` cannot
destroy its own input.

**Journal** (:func:`recording`): just before a rename, the writer reports the
identity ``(st_dev, st_ino, st_size, st_mtime_ns)`` (:func:`file_id`) of the file
about to appear at the path to the active journal, so a caller interrupted at any
moment (even between the rename and the return) knows the file may be in place,
and can later remove it only if the path still holds *that* file -- never a file
another process wrote there since.  The identity is taken from the writer's own
descriptor after its last byte and fsync: it is the identity the file has at the
path once renamed (neither the rename nor the chmod changes its size or mtime),
and unlike a ``stat`` of the path after the rename it cannot pick up a file that
another process renamed there in between.  Size and mtime are part of it because
an inode number alone is reused: after run A replaces run B's file, B's freed
inode can be the very inode of A's next file at that path.  A stream reports
``None`` once its first bytes are out (an interrupted stream was cut short, not
left unwritten).

**Checks before the write** (:func:`verifying`): inside the block, every write
first hands the bytes it is about to write to a check (a model writer parses them
back), so a file that could not be read back is never written -- and an output
is never reopened to check it (a FIFO or device cannot be read back).
:func:`capturing` collects the bytes instead of writing them (for standard
output, which the caller writes itself).

**Folder locks** (:func:`lock_folders`): an exclusive advisory ``flock`` on each
output folder, so two processes that write the same outputs write them one set
after the other instead of interleaved (where ``flock`` is unavailable, no lock).
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
import signal
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from poecal.errors import OutputError
from poecal.io.source import printable
from poecal.kinematics.checks import require_path

__all__ = ["atomic_write_text", "atomic_write_bytes", "check_output_path", "input_at",
           "is_stream", "check_writable", "recording", "verifying", "capturing", "file_id",
           "FileId",
           "lock_folders", "write_all"]

PathLike = str | os.PathLike

#: Paths that name a file descriptor of this process, whatever it points at.
_FD_PATH = re.compile(r"^/(dev/(stdout|stderr|fd/\d+)|proc/(self|\d+)/fd/\d+)$")

_JOURNAL: contextvars.ContextVar[Callable[[Path, FileId | None], None] | None] = \
    contextvars.ContextVar("poecal_atomic_journal", default=None)
_CHECK: contextvars.ContextVar[Callable[[Path, bytes], None] | None] = \
    contextvars.ContextVar("poecal_atomic_check", default=None)
_CAPTURE: contextvars.ContextVar[list[bytes] | None] = \
    contextvars.ContextVar("poecal_atomic_capture", default=None)
#: How much of the output's name a temp or probe file keeps (``.NAME.XXXXXXXX.tmp``).
_NAME_KEPT = 32


#: A file's identity: ``(st_dev, st_ino, st_size, st_mtime_ns)``.
FileId = tuple[int, int, int, int]


def _identity(st: os.stat_result) -> FileId:
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


def file_id(path: PathLike) -> FileId | None:
    """``(st_dev, st_ino, st_size, st_mtime_ns)`` of the file at ``path`` (not following
    a final symlink), or None if there is none: equal only for the very file a write
    put there, not for a later file that reuses its inode number."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return _identity(st)


@contextlib.contextmanager
def recording(journal: Callable[[Path, FileId | None], None]) -> Iterator[None]:
    """Inside the block, every atomic write calls ``journal(path, identity)`` (the
    :func:`file_id` the file will have there) just before its rename puts that file at
    ``path``; a stream calls
    ``journal(path, None)`` once its first bytes are written."""
    token = _JOURNAL.set(journal)
    try:
        yield
    finally:
        _JOURNAL.reset(token)


@contextlib.contextmanager
def verifying(check: Callable[[Path, bytes], None]) -> Iterator[None]:
    """Inside the block, every write calls ``check(path, data)`` with the bytes it is
    about to write, after the path's checks and before anything is opened; an
    exception from ``check`` stops the write (nothing written, nothing replaced)."""
    token = _CHECK.set(check)
    try:
        yield
    finally:
        _CHECK.reset(token)


@contextlib.contextmanager
def capturing() -> Iterator[list[bytes]]:
    """Inside the block, writes are not made: each one's bytes (after the check of
    :func:`verifying`) are appended to the list yielded; the path is not checked."""
    got: list[bytes] = []
    token = _CAPTURE.set(got)
    try:
        yield got
    finally:
        _CAPTURE.reset(token)


def _folder(path: PathLike) -> str:
    """An output's folder as the user named it (``out`` for ``out/x.yaml``, ``.``)."""
    return os.path.dirname(os.path.expanduser(os.fspath(path))) or "."


def _temp_prefix(out: Path) -> str:
    return f".{out.name[:_NAME_KEPT]}."


def write_all(fd: int, data: bytes, started: Callable[[], None] | None = None) -> None:
    """Write all of ``data`` to ``fd``, looping on short writes (a pipe takes 64 KiB at
    a time); ``started()`` after the first bytes are out.  ``OSError`` (a reader that
    closed: ``BrokenPipeError``) propagates."""
    view = memoryview(data)
    first = True
    while view:
        n = os.write(fd, view)
        view = view[n:]
        if first and n and started is not None:
            first = False
            started()


def _kind(mode: int) -> str:
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISBLK(mode):
        return "a block device"
    return "a special file"


def is_stream(path: PathLike) -> bool:
    """Whether ``path`` is written as a stream: an existing FIFO or character device, or
    a descriptor path such as ``/dev/stdout``.  Raises :class:`OutputError` for an
    existing special file of another kind (socket, block device)."""
    p = os.path.expanduser(os.fspath(path))
    if _FD_PATH.match(os.path.abspath(p)):
        return True
    try:
        mode = os.stat(p).st_mode
    except OSError:
        return False
    if stat.S_ISFIFO(mode) or stat.S_ISCHR(mode):
        return True
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return False
    raise OutputError(f"is {_kind(mode)}; poecal writes regular files, FIFOs and character "
                      "devices", source=os.fspath(path))


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back (delivered at the end of the block) where possible."""
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None:  # pragma: no cover - not POSIX
        yield
        return
    old = mask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        mask(signal.SIG_SETMASK, old)


def _same_file(a: Path, b: Path) -> bool:
    if a == b:
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def input_at(out: Path, inputs: Iterable[PathLike | None]) -> PathLike | None:
    """The first of ``inputs`` that the resolved output ``out`` is (the same path after
    symlinks, or the same device and inode: a hard link), or None."""
    for inp in inputs:
        if inp is not None and _same_file(out, Path(inp).expanduser().resolve()):
            return inp
    return None


def check_output_path(path: PathLike, inputs: Iterable[PathLike | None] = ()) -> Path:
    """The resolved output path, or an :class:`OutputError` if it cannot be written safely.

    Refuses a path that resolves (symlinks followed, hard links detected) to any of
    ``inputs``, a path that is a folder, a socket or a block device, and a path whose
    folder does not exist.  A stream (:func:`is_stream`) is returned as given, not
    resolved (``/dev/stdout`` must stay that, not become where it points now).
    """
    require_path(path, "path")
    if is_stream(path):
        return Path(os.path.expanduser(os.fspath(path)))
    out = Path(path).expanduser().resolve()
    inp = input_at(out, inputs)
    if inp is not None:
        raise OutputError(f"refusing to overwrite the input file {os.fspath(inp)!r}; "
                          "choose a different output path", source=os.fspath(path))
    if out.is_dir():
        raise OutputError("output path is a folder, expected a file name", source=os.fspath(path))
    if not out.parent.is_dir():
        raise OutputError(f"output folder {_folder(path)!r} does not exist",
                          source=os.fspath(path))
    return out


def check_writable(out: Path, source: str) -> None:
    """Create and remove a probe file beside ``out``: an :class:`OutputError` now if the
    folder cannot be written, not after the work (an interrupt leaves no probe)."""
    try:
        with _signals_held():
            fd, probe = tempfile.mkstemp(dir=out.parent, prefix=_temp_prefix(out),
                                         suffix=".probe")
            os.close(fd)
            os.unlink(probe)
    except OSError as e:
        raise OutputError(f"cannot write in folder {_folder(source)!r}: "
                          f"{e.strerror or e}", source=source) from None


def _write_stream(out: Path, data: bytes, source: str) -> Path:
    """Open the existing special file (or descriptor path) and write ``data`` to it."""
    try:
        fd = os.open(out, os.O_WRONLY | os.O_APPEND | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise OutputError(f"cannot write: {e.strerror or e}", source=source) from None
    journal = _JOURNAL.get()
    try:
        write_all(fd, data, None if journal is None else lambda: journal(out, None))
    except OSError as e:
        raise OutputError(f"cannot write: {e.strerror or e}", source=source) from None
    finally:
        os.close(fd)
    return out


def atomic_write_bytes(path: PathLike, data: bytes, *, inputs: Iterable[PathLike] = ()) -> Path:
    """Write ``data`` to ``path`` atomically (a stream for a FIFO or device); returns
    the resolved path.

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
        Output is an input, a socket, folder missing or not writable, disk full, ...
        The previous content of ``path`` (if any) is unchanged and no temp file is left.
    """
    check, captured = _CHECK.get(), _CAPTURE.get()
    if captured is not None:
        if check is not None:
            check(Path(path), data)
        captured.append(data)
        return Path(path)
    out = check_output_path(path, inputs)
    if check is not None:  # before anything is opened: a failed check writes nothing
        check(Path(path), data)
    if is_stream(out):
        return _write_stream(out, data, os.fspath(path))
    tmp = None
    try:
        with _signals_held():  # an interrupt comes once tmp is known, so it is removed
            try:
                fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=_temp_prefix(out),
                                           suffix=".tmp")
            except OSError as e:
                raise OutputError(f"cannot write in folder {_folder(path)!r}: "
                                  f"{e.strerror or e}", source=os.fspath(path)) from None
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
            ident = os.fstat(f.fileno())  # after the last byte: the file's identity
        # mkstemp creates 0600; give the file the mode a plain open() would.
        try:
            mode = os.stat(out).st_mode & 0o777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        journal = _JOURNAL.get()
        if journal is not None:  # before the rename: an interrupt may come right after it
            journal(out, _identity(ident))
        os.replace(tmp, out)
    except BaseException as e:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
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
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`); a lone
    surrogate (a byte of a file name that is not UTF-8) is written
    :func:`~poecal.io.source.printable` (``\\xe9``), never an encoding error."""
    return atomic_write_bytes(path, printable(text).encode(encoding), inputs=inputs)


@contextlib.contextmanager
def lock_folders(folders: Iterable[PathLike]) -> Iterator[None]:
    """Hold an exclusive advisory lock (``flock``) on each folder, taken in sorted
    order (no deadlock between two holders), waiting for another holder to finish.
    Without ``fcntl`` (Windows) or on a folder that cannot be opened: no lock."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    fds: list[int] = []
    try:
        for folder in sorted({os.fspath(f) for f in folders}):
            try:
                fd = os.open(folder, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
            except OSError:
                continue
            fds.append(fd)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except OSError:
                pass
        yield
    finally:
        for fd in fds:
            os.close(fd)  # releases the lock
