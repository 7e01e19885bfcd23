"""The outputs of one command: checked first, written safely, cleaned up truthfully.

See :mod:`poecal.cli.context` (the **Outputs first**, **``-`` as an output**,
**Cleanup** and **Concurrent runs** paragraphs) for what a command can rely on.
Messages name each file as the user gave it (``removed out.yaml``), never its
resolved absolute path.  What a cleanup says, in the order given:

* ``removed A, B`` -- files this run created, still its own;
* ``already replaced (kept): C`` -- files that existed before and that this run
  had already replaced (atomically, so they hold this run's complete output);
* ``replaced by another process since this run wrote it (left alone): D``;
* ``already written to standard output`` / ``to the FIFO F``: a stream written in
  full; ``the output to standard output was cut short`` / ``to the FIFO F``: a
  stream interrupted after some of its bytes were sent;
* nothing (``no output was written``) only when none of these happened.

An output that is one of the run's inputs -- one it names (:class:`Outputs`), or one a
model it read refers to (:meth:`Outputs.add_inputs`: the URDF a drop-in URDF is made
from) -- is refused before any work, naming the output, the option that names it
(:func:`options_named`) and the input.

A run stopped (Ctrl-C, SIGTERM) *after* its session has put every output in place
removes nothing: :func:`committed` names those outputs, and the message says
``... after the outputs were written: A, B``.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import stat
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path

import poecal
from poecal import report
from poecal.errors import OutputError, PoecalError, warning_line
from poecal.io import atomic
from poecal.models import is_builtin, output_format

__all__ = ["Outputs", "warn", "cleanup_note", "committed", "shown", "written", "options_named",
           "option_of", "STDIO"]

#: The file name that means standard output (outputs) or standard input (inputs).
STDIO = "-"
_NOTE = "poecal_outputs"
#: Where the sessions of a run record the outputs they completed (see :func:`committed`).
_COMMITTED: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar(
    "poecal_committed", default=None)
#: The option that names each output, by the output as given (see :func:`options_named`).
_OPTIONS: contextvars.ContextVar[Mapping[str, str] | None] = contextvars.ContextVar(
    "poecal_output_options", default=None)


def warn(message: str) -> None:
    """``poecal: warning: message`` on stderr (shown with ``--quiet`` too), one line."""
    print(warning_line(message), file=sys.stderr)


def shown(path: str | os.PathLike) -> str:
    """An output's name in a message: ``-`` is ``standard output``."""
    return "standard output" if os.fspath(path) == STDIO else os.fspath(path)


def written(outputs: Iterable[tuple[str | os.PathLike | None, str]]) -> str:
    """The line that lists every output a run wrote: ``wrote cal.yaml (calibrated model),
    s.json (JSON summary)``; ``outputs`` is ``(path or None if not asked for, what)``."""
    return "wrote " + ", ".join(f"{shown(p)} ({what})" for p, what in outputs if p is not None)


def cleanup_note(exc: BaseException) -> str | None:
    """What the cleanup after ``exc`` removed or kept, if it touched anything."""
    return getattr(exc, _NOTE, None)


@contextlib.contextmanager
def committed() -> Iterator[list[str]]:
    """A list that, inside the block, holds the outputs (as the user named them) of the
    last session whose outputs were all in place when its block ended (empty while a
    session is open): what a run stopped after its work can say it wrote."""
    done: list[str] = []
    token = _COMMITTED.set(done)
    try:
        yield done
    finally:
        _COMMITTED.reset(token)


@contextlib.contextmanager
def options_named(options: Mapping[str, str]) -> Iterator[None]:
    """Inside the block, an output given as a key of ``options`` (its path as given) is
    named in a refusal by that option (``-o/--output``, ``OUT``): the command line knows
    its options, :class:`Outputs` only the paths."""
    token = _OPTIONS.set(dict(options))
    try:
        yield
    finally:
        _OPTIONS.reset(token)


def option_of(path: str | os.PathLike) -> str | None:
    """The option that names the output ``path`` (as given), inside :func:`options_named`."""
    return (_OPTIONS.get() or {}).get(os.fspath(path))


def _stream_label(path: Path, name: str) -> str:
    with contextlib.suppress(OSError):
        if stat.S_ISFIFO(os.lstat(path).st_mode):  # /dev/stdout (a link) keeps its name
            return f"the FIFO {name}"
    return name


class Outputs:
    """The outputs of one command: checked up front, removed again on failure.

    :meth:`add` each output path before the work starts, then write through the
    ``write_*`` methods.  If the block raises (an error, Ctrl-C, SIGTERM), every
    file this command created and that is still its own is removed (see the module
    docstring); files that existed before are only ever replaced atomically.
    """

    def __init__(self, inputs: Iterable[str | os.PathLike | None]):
        self.inputs = [os.fspath(p) for p in inputs
                       if p and not is_builtin(p) and os.fspath(p) != STDIO]
        self._why: dict[str, str] = {}  # input read through another one -> how
        self._planned: dict[Path, bool] = {}  # path -> existed before (or is a stream)
        self._names: dict[Path, str] = {}  # path -> the name the user gave
        self._mine: dict[Path, atomic.FileId] = {}  # path -> the file this run put there
        self._renamed: set[Path] = set()  # writes that returned: the file was in place
        self._sent: set[Path] = set()  # streams with bytes out
        self._streams: list[str] = []  # streams written in full
        self._stdout = False
        self._stdout_sent = False
        self._folders: list[Path] = []
        self._lock = contextlib.ExitStack()
        self._locked = False

    def add(self, path: str | os.PathLike | None, *, model: bool = False) -> Path | None:
        """Check that ``path`` can be written (and, with ``model``, names a model format)."""
        if path is None:
            return None
        if os.fspath(path) == STDIO:
            if self._stdout:
                raise OutputError("'-' (standard output) is given for two outputs; only one "
                                  "can go to standard output", source=STDIO)
            self._stdout = True
            return None
        if model:
            output_format(path)
        out = atomic.check_output_path(path)
        self._refuse_input(out, os.fspath(path), self.inputs, self._why)
        if out in self._planned:
            raise OutputError("the same file is given for two outputs", source=os.fspath(path))
        self._names[out] = os.fspath(path)
        if atomic.is_stream(out):  # a FIFO or device: written as a stream, never removed
            self._planned[out] = True
            return out
        atomic.check_writable(out, os.fspath(path))  # now, not after the work
        self._planned[out] = out.exists()
        return out

    def _refuse_input(self, out: Path, name: str, inputs: Iterable[str],
                      why: Mapping[str, str] | None = None) -> None:
        """An :class:`OutputError` if the output ``out`` (given as ``name``) is one of
        ``inputs``: named by its option, with ``why[input]`` saying how the run reads
        an input it was not given directly."""
        inp = atomic.input_at(out, inputs)
        if inp is None:
            return
        how = f", {why[inp]}" if why and inp in why else ""
        raise OutputError(f"refusing to overwrite the input file {os.fspath(inp)!r}{how}; "
                          "choose a different output path", source=name,
                          where=option_of(name))

    def add_inputs(self, more: Mapping[str, str]) -> None:
        """Files the run reads through its inputs (``path -> how``: the URDF a model file
        refers to) are inputs too: an output already added that is one of them is refused
        (before any work: call this once the models are read), and so is a later one."""
        more = {p: how for p, how in more.items() if p and os.fspath(p) not in self.inputs}
        for out in self._planned:
            if not atomic.is_stream(out):
                self._refuse_input(out, self._name(out), more, more)
        self.inputs += [os.fspath(p) for p in more]
        self._why.update(more)

    def make_folder(self, path: str | os.PathLike) -> Path:
        """Create the output folder ``path`` (and missing parents); removed again on
        failure if this run created it and it is empty."""
        if os.fspath(path) == STDIO:
            raise OutputError("is standard output; this command writes several files: give "
                              "a folder", source=STDIO)
        folder = Path(path)
        if folder.exists() and not folder.is_dir():
            raise OutputError("exists and is not a folder", source=os.fspath(path))
        missing = [p for p in (folder, *folder.parents) if not p.exists()]
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"cannot create the folder: {e.strerror or e}",
                              source=os.fspath(path)) from None
        self._folders += missing  # deepest first, as the user named them
        return folder

    def _name(self, path: Path) -> str:
        return self._names.get(path, os.fspath(path))

    def _journal(self, path: Path, ident: atomic.FileId | None) -> None:
        if ident is None:
            self._sent.add(Path(path))
        else:
            self._mine[Path(path)] = ident

    def write(self, path: str | os.PathLike, writer: Callable[..., object], *,
              suffix: str = ".yaml") -> object:
        """``writer(path, inputs=...)`` (an atomic ``poecal.io`` writer), recorded; returns
        what the writer returns.  ``-``: the writer's bytes are captured (under the name
        ``stdout<suffix>``, which a writer takes its format from) and written to standard
        output in full."""
        if os.fspath(path) == STDIO:
            return self._to_stdout(writer, suffix)
        if not self._locked:
            self._locked = True
            folders = {p.parent for p in self._planned if not atomic.is_stream(p)}
            self._lock.enter_context(atomic.lock_folders(folders))
        with atomic.recording(self._journal):
            result = writer(path, inputs=self.inputs)
        self._renamed.update(self._mine)
        if atomic.is_stream(path):
            out = Path(os.path.expanduser(os.fspath(path)))
            self._sent.discard(out)
            self._streams.append(_stream_label(out, os.fspath(path)))
        return result

    def _to_stdout(self, writer: Callable[..., object], suffix: str) -> object:
        name = f"stdout{suffix}"
        try:
            with atomic.capturing() as got:
                result = writer(Path(name), inputs=self.inputs)
        except PoecalError as e:  # name standard output, not the format's stand-in name
            if e.source != name:
                raise
            raise type(e)(e.message, source="standard output", where=e.where) from None
        data = b"".join(got)
        sys.stdout.flush()
        try:
            fd = sys.stdout.fileno()
        except (AttributeError, OSError, ValueError):  # a capture without a descriptor
            fd = None
        if fd is None:
            sys.stdout.write(data.decode("utf-8"))
            sys.stdout.flush()
        else:
            atomic.write_all(fd, data, lambda: setattr(self, "_stdout_sent", True))
        self._stdout_sent = False
        self._streams.append("standard output")
        return result

    def write_text(self, path: str | os.PathLike, text: str) -> None:
        self.write(path, lambda p, inputs: poecal.io.atomic_write_text(p, text, inputs=inputs),
                   suffix=".txt")

    def write_model(self, model: poecal.RobotModel, path: str | os.PathLike, *,
                    to: str = "auto", note: str = "", allow_beyond_reach: bool = False) -> None:
        self.write(path, lambda p, inputs: poecal.dump_any_model(
            model, p, to=to, inputs=inputs, note=note, allow_beyond_reach=allow_beyond_reach))

    def write_camera(self, model: poecal.RobotModel, path: str | os.PathLike) -> None:
        """The model's camera as a ROS camera_info YAML (:func:`poecal.dump_camera`)."""
        if model.camera is None:
            raise poecal.DataError("the model has no camera to write", where="--camera-out")
        self.write(path, lambda p, inputs: poecal.dump_camera(model.camera, p, inputs=inputs),
                   suffix=".yaml")

    def write_measurements(self, meas: poecal.Measurements, model: poecal.RobotModel,
                           path: str | os.PathLike) -> None:
        self.write(path, lambda p, inputs: poecal.dump_measurements(meas, model, p,
                                                                    inputs=inputs),
                   suffix=".csv")

    def write_reports(self, summary: Callable[[], dict], *, json_path: str | None,
                      html_path: str | None) -> None:
        """The JSON summary and/or the HTML report; ``summary()`` is built only if needed."""
        if json_path is None and html_path is None:
            return
        s = summary()
        if json_path is not None:
            self.write_text(json_path, report.json_text(s))
        if html_path is not None:
            self.write_text(html_path, report.render_html(s))

    def __enter__(self) -> Outputs:
        self._record([])
        return self

    @staticmethod
    def _record(names: list[str]) -> None:
        done = _COMMITTED.get()
        if done is not None:
            done[:] = names

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self._record([self._name(p) for p in self._mine] + self._streams)
                changed = [self._name(p) for p, ident in self._mine.items()
                           if atomic.file_id(p) != ident]
                if changed:
                    warn(f"{', '.join(changed)}: replaced by another process after this run "
                         "wrote it; these are not this run's outputs")
                return
            note = self._clean_up()
            if note and exc is not None:
                with contextlib.suppress(AttributeError, TypeError):
                    setattr(exc, _NOTE, note)
        finally:
            self._lock.close()

    def _clean_up(self) -> str | None:
        """Remove this run's new files (only if still its own) and empty new folders;
        what was removed and kept, in words (None if nothing was written)."""
        removed, kept, others = [], [], []
        for p, ident in self._mine.items():
            if atomic.file_id(p) != ident:  # not renamed into place, or another run's now
                if p in self._renamed:
                    others.append(self._name(p))
                continue
            if self._planned.get(p, False):
                kept.append(self._name(p))
                continue
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(self._name(p))
        for folder in self._folders:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty
                removed.append(f"the folder {os.fspath(folder)}")
        short = [_stream_label(p, self._names.get(p, os.fspath(p))) for p in self._sent]
        if self._stdout_sent:
            short.insert(0, "standard output")
        parts = []
        if removed:
            parts.append(f"removed {', '.join(removed)}")
        if kept:
            parts.append(f"already replaced (kept): {', '.join(kept)}")
        if others:
            parts.append("replaced by another process since this run wrote it (left alone): "
                         f"{', '.join(others)}")
        if self._streams:
            parts.append(f"already written to {', '.join(self._streams)}")
        if short:
            parts.append(f"the output to {', '.join(short)} was cut short")
        return "; ".join(parts) or None
