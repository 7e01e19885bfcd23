"""What every command shares: the console, the inputs read once, the outputs checked first.

A command runs inside :func:`session`:

* **Outputs first.**  Every output is checked before any input is read or any work
  starts (:meth:`Outputs.add`): a known model format, not an input, the folder
  exists and is writable, not a socket or block device.
* **Inputs read once.**  Each input file is read once, into a
  :class:`poecal.io.Source` (its bytes and their SHA-256), and the loaders get that
  object instead of the path: a pipe (``<(cat data.csv)``, a FIFO) works, the
  summary's ``sha256`` is that of the bytes that were parsed, and messages still
  name the user's file; once loaded, the bytes are freed and the SHA-256 kept.  ``-``
  is standard input (``<stdin>`` in messages); only one input can be ``-``.
* **``-`` as an output** is standard output: the file is written in full, then
  copied to stdout; a model goes out as YAML (a poecal model, or the kind ``--to``
  names); the lines a command prints then go to stderr.  Only one output can be ``-``.
* **Cleanup.**  If the command fails, is interrupted (Ctrl-C) or terminated
  (SIGTERM), :class:`Outputs` removes the files this run created, and only those:
  each atomic write reports the ``(st_dev, st_ino)`` of its file *before* the rename
  (:func:`poecal.io.atomic.recording`), so a file just renamed into place is known,
  and a path is unlinked only if it still holds that very file -- never a file
  another run wrote there since.  Files that existed before are replaced
  atomically, never removed; the error line says what was removed and what had
  already been replaced.  A folder the run created (``demo -o DIR``) is removed if
  it is left empty.
* **Concurrent runs.**  From its first write to its end, a run holds an exclusive
  ``flock`` on each output folder (:func:`poecal.io.atomic.lock_folders`), so two
  runs writing the same ``-o``, ``--json`` and ``--report`` write their sets one
  after the other, never interleaved.  At the end the run checks that each path
  still holds the file it wrote, and warns naming those that do not (a writer that
  does not take the lock).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import poecal
from poecal import report
from poecal.cli.options import ModelSource
from poecal.errors import DataError, ModelError, OutputError, PoecalError, one_line
from poecal.io import Source, atomic
from poecal.io.source import read_bytes
from poecal.models import is_builtin, output_format
from poecal.report import InputRecord

__all__ = ["Console", "Outputs", "Inputs", "session", "input_record", "warn", "read_input",
           "cleanup_note", "model_path", "STDIO", "OUTPUT_OPTIONS"]

#: The file name that means standard output (outputs) or standard input (inputs).
STDIO = "-"
#: The options that name an output file (a ``-`` among them sends the printed lines to stderr).
OUTPUT_OPTIONS = ("output", "json", "report", "truth")
_NOTE = "poecal_outputs"


def warn(message: str) -> None:
    """``poecal: warning: message`` on stderr (shown with ``--quiet`` too), one line."""
    print(f"poecal: warning: {one_line(message)}", file=sys.stderr)


def model_path(path: str | os.PathLike) -> str | os.PathLike:
    """The name that decides a model output's format: ``-`` (stdout) writes YAML."""
    return "stdout.yaml" if os.fspath(path) == STDIO else path


def cleanup_note(exc: BaseException) -> str | None:
    """What the cleanup after ``exc`` removed or kept, if it touched anything."""
    return getattr(exc, _NOTE, None)


@dataclass(frozen=True)
class Console:
    """Terminal output of a command: lines on stdout (stderr when an output is ``-``),
    a progress bar on stderr."""

    quiet: bool = False
    to_stderr: bool = False

    @classmethod
    def from_args(cls, args) -> Console:
        taken = any(getattr(args, k, None) == STDIO for k in OUTPUT_OPTIONS)
        return cls(bool(getattr(args, "quiet", False)), taken)

    def echo(self, *lines: str) -> None:
        """Print unless ``--quiet``."""
        if not self.quiet:
            for line in lines:
                print(line, file=sys.stderr if self.to_stderr else sys.stdout)

    @contextlib.contextmanager
    def progress(self, total: int, desc: str) -> Iterator[Callable]:
        """A ``callback`` for :func:`poecal.calibrate` driving a tqdm bar on stderr;
        silent with ``--quiet`` or when stderr is not a terminal."""
        from tqdm import tqdm

        bar = tqdm(total=total, desc=desc, unit="it", file=sys.stderr, leave=False,
                   disable=self.quiet or not sys.stderr.isatty())

        def callback(it) -> None:
            bar.update(1)
            bar.set_postfix(cost=f"{it.cost:.3g}", refresh=False)

        try:
            yield callback
        finally:
            bar.close()


def read_input(spec: str | os.PathLike | None, error: type[PoecalError] = DataError,
               what: str = "a file") -> str | os.PathLike | Source | None:
    """``spec`` read once into a :class:`~poecal.io.Source` (``-``: stdin); a built-in
    name, None, or a missing file as given (its loader says so in its own words); any
    other failure (folder, symbolic link loop, permission) is ``error``."""
    if spec is None or isinstance(spec, Source) or is_builtin(spec):
        return spec
    try:
        return Source.read(spec)
    except FileNotFoundError:
        return spec
    except OSError:
        read_bytes(spec, error, what=what)  # raises the one-line error
        raise


def input_record(role: str, spec: str | os.PathLike) -> InputRecord:
    """``{"role", "path", "sha256"}`` of an input (built-ins have no file); the SHA-256
    of the bytes read (a :class:`~poecal.io.Source`), else of the file."""
    if is_builtin(spec):
        return {"role": role, "path": os.fspath(spec), "sha256": None}
    src = Source.read(spec)
    return {"role": role, "path": src.resolved, "sha256": src.sha256}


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
        self._planned: dict[Path, bool] = {}  # path -> existed before (or is a stream)
        self._mine: dict[Path, tuple[int, int]] = {}  # path -> the file this run put there
        self._streams: list[str] = []
        self._stdout = False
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
        out = atomic.check_output_path(path, self.inputs)
        if out in self._planned:
            raise OutputError("the same file is given for two outputs", source=os.fspath(path))
        if atomic.is_stream(out):  # a FIFO or device: written as a stream, never removed
            self._planned[out] = True
            return out
        atomic.check_writable(out, os.fspath(path))  # now, not after the work
        self._planned[out] = out.exists()
        return out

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
        self._folders += missing  # deepest first
        return folder

    def _journal(self, path: Path, ident: tuple[int, int]) -> None:
        self._mine[Path(path)] = ident

    def write(self, path: str | os.PathLike, writer: Callable[..., object], *,
              suffix: str = ".yaml") -> object:
        """``writer(path, inputs=...)`` (an atomic ``poecal.io`` writer), recorded; returns
        what the writer returns.  ``-``: written to a temp file named ``stdout<suffix>``
        (the name a writer takes its format from), then copied to standard output."""
        if os.fspath(path) == STDIO:
            return self._to_stdout(writer, suffix)
        if not self._locked:
            self._locked = True
            folders = {p.parent for p in self._planned if not atomic.is_stream(p)}
            self._lock.enter_context(atomic.lock_folders(folders))
        with atomic.recording(self._journal):
            result = writer(path, inputs=self.inputs)
        if atomic.is_stream(path):
            self._streams.append(os.fspath(path))
        return result

    def _to_stdout(self, writer: Callable[..., object], suffix: str) -> object:
        with tempfile.TemporaryDirectory(prefix="poecal-stdout-") as tmp, \
                atomic.recording(lambda p, ident: None):
            path = Path(tmp) / f"stdout{suffix}"
            result = writer(path, inputs=self.inputs)
            data = path.read_bytes()
        sys.stdout.flush()
        buffer = getattr(sys.stdout, "buffer", None)
        if buffer is not None:
            buffer.write(data)
        else:
            sys.stdout.write(data.decode("utf-8"))
        sys.stdout.flush()
        self._streams.append("standard output")
        return result

    def write_text(self, path: str | os.PathLike, text: str) -> None:
        self.write(path, lambda p, inputs: poecal.io.atomic_write_text(p, text, inputs=inputs),
                   suffix=".txt")

    def write_model(self, model: poecal.RobotModel, path: str | os.PathLike, *,
                    to: str = "auto", note: str = "") -> None:
        self.write(path, lambda p, inputs: poecal.dump_any_model(model, p, to=to, inputs=inputs,
                                                                 note=note))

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
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                changed = [os.fspath(p) for p, ident in self._mine.items()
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
        removed, kept = [], []
        for p, ident in self._mine.items():
            if atomic.file_id(p) != ident:  # not renamed into place, or another run's now
                continue
            if self._planned.get(p, False):
                kept.append(os.fspath(p))
                continue
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(os.fspath(p))
        for folder in self._folders:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty
                removed.append(f"the folder {os.fspath(folder)}")
        parts = []
        if removed:
            parts.append(f"removed {', '.join(removed)}")
        if kept:
            parts.append(f"already replaced (kept): {', '.join(kept)}")
        if self._streams:
            parts.append(f"already written to {', '.join(self._streams)}")
        return "; ".join(parts) or None


@contextlib.contextmanager
def collect_warnings() -> Iterator[None]:
    """Print warnings raised inside (e.g. "looks like degrees") as ``poecal: warning: ...``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            seen = set()
            for w in caught:
                msg = str(w.message)
                if msg not in seen and not issubclass(w.category, DeprecationWarning):
                    seen.add(msg)
                    warn(msg)


@dataclass(frozen=True, eq=False)
class Inputs:
    """What a command read: the model and, as asked, measurements or joint readings.

    ``files``: each input's role and what was read (a :class:`~poecal.io.Source`, or
    a built-in name); ``sources``: the extra inputs of :func:`session`'s ``others``,
    read once, to hand to a loader.
    """

    model: poecal.RobotModel
    data: poecal.Measurements | None = None
    holdout: poecal.Measurements | None = None
    joints: np.ndarray | None = None
    targets: poecal.io.Targets | None = None
    nominal: poecal.RobotModel | None = None
    files: dict[str, str | os.PathLike] = field(default_factory=dict)
    sources: dict[str, str | os.PathLike] = field(default_factory=dict)

    def records(self) -> list[InputRecord]:
        """Each input file's role, path and SHA-256 (for the summary)."""
        return [input_record(role, spec) for role, spec in self.files.items()]


def _data_or_joints(path: str | os.PathLike, model: poecal.RobotModel
                    ) -> tuple[poecal.Measurements | None, np.ndarray | None]:
    """``path`` read as measurements, or else as joint readings only (a plan)."""
    try:
        return poecal.load_measurements(path, model), None
    except DataError as first:
        try:
            return None, poecal.load_joints(path, model)
        except DataError:
            raise first from None


def _read_all(files: Mapping[str, str]) -> dict[str, str | os.PathLike]:
    """Each input read once (models' failures as ModelError, the rest DataError)."""
    stdin = [role for role, spec in files.items() if os.fspath(spec) == STDIO]
    if len(stdin) > 1:
        raise DataError(f"'-' (standard input) is given for {' and '.join(stdin)}; only one "
                        "input can be read from standard input", source=STDIO)
    return {role: read_input(spec, ModelError if role in ("model", "nominal") else DataError)
            for role, spec in files.items()}


@contextlib.contextmanager
def session(source: ModelSource, *, data: str | None = None, holdout: str | None = None,
            joints: str | None = None, targets: str | None = None,
            nominal: ModelSource | None = None, outputs: Iterable[str | None] = (),
            model_outputs: Iterable[str | None] = (), data_or_joints: str | None = None,
            others: Mapping[str, str] | None = None
            ) -> Iterator[tuple[Inputs, Outputs]]:
    """Check the outputs, read the inputs (each once), yield both; clean up the outputs
    on failure.

    ``data_or_joints``: a measurement file (into ``data``) or else a joints-only file
    (into ``joints``); if it is neither, the measurement file's error.  ``others``:
    more input files by role, read once into ``Inputs.sources`` for the command's own
    loader.  Warnings raised inside (while reading or working) are printed as
    ``poecal: warning: ...`` when the block ends.
    """
    files = {"model": source.spec, "nominal": nominal.spec if nominal else None,
             "data": data if data_or_joints is None else data_or_joints,
             "holdout": holdout, "joints": joints, "targets": targets, **(others or {})}
    files = {k: v for k, v in files.items() if v is not None}
    with Outputs(files.values()) as out, collect_warnings():
        for path in model_outputs:
            out.add(path, model=True)
        for path in outputs:
            out.add(path)
        read = _read_all(files)
        model = ModelSource(read["model"], source.base_link, source.tip_link,  # type: ignore
                            source.marker_links).load()
        read_data = None if data is None else poecal.load_measurements(read["data"], model)
        read_joints = None if joints is None else poecal.load_joints(read["joints"], model)
        if data_or_joints is not None:
            read_data, read_joints = _data_or_joints(read["data"], model)
            if read_data is None:  # recorded as what it turned out to be
                read = {("joints" if k == "data" else k): v for k, v in read.items()}
        inputs = Inputs(
            model=model,
            data=read_data,
            holdout=None if holdout is None else poecal.load_measurements(read["holdout"],
                                                                          model),
            joints=read_joints,
            targets=None if targets is None else poecal.load_targets(read["targets"], model),
            nominal=None if nominal is None else ModelSource(
                read["nominal"], nominal.base_link, nominal.tip_link,  # type: ignore
                nominal.marker_links).load(),
            files={k: v for k, v in read.items() if k not in (others or {})},
            sources={k: read[k] for k in (others or {})})
        for v in inputs.files.values():  # loaded: keep the SHA-256, not the bytes
            if isinstance(v, Source):
                v.release()
        yield inputs, out
