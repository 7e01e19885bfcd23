"""What every command shares: the console, the inputs read once, the outputs checked first.

A command runs inside :func:`session`: every output path is checked before any
work starts (not an input, folder exists and is writable, a known model format),
the inputs are loaded with their warnings printed as ``poecal: warning: ...``,
and if the command fails or is interrupted the files it had already created are
removed (:class:`Outputs`) -- so an error never leaves partial output.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import poecal
from poecal import report
from poecal.cli.options import ModelSource
from poecal.errors import DataError, OutputError
from poecal.models import is_builtin, output_format
from poecal.report import InputRecord

__all__ = ["Console", "Outputs", "Inputs", "session", "input_record", "warn"]


def warn(message: str) -> None:
    """``poecal: warning: message`` on stderr (shown with ``--quiet`` too)."""
    print(f"poecal: warning: {message}", file=sys.stderr)


@dataclass(frozen=True)
class Console:
    """Terminal output of a command: lines on stdout, a progress bar on stderr."""

    quiet: bool = False

    @classmethod
    def from_args(cls, args) -> Console:
        return cls(bool(getattr(args, "quiet", False)))

    def echo(self, *lines: str) -> None:
        """Print to stdout unless ``--quiet``."""
        if not self.quiet:
            for line in lines:
                print(line)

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


def _sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def input_record(role: str, spec: str) -> InputRecord:
    """``{"role", "path", "sha256"}`` of an input (built-ins have no file)."""
    if is_builtin(spec):
        return {"role": role, "path": spec, "sha256": None}
    return {"role": role, "path": os.fspath(Path(spec).resolve()), "sha256": _sha256(spec)}


class Outputs:
    """The outputs of one command: checked up front, removed again on failure.

    :meth:`add` each output path before the work starts, then write through the
    ``write_*`` methods.  If the block raises (an error or Ctrl-C), every file
    this command created is removed; files that existed before are only ever
    replaced atomically, so they keep their old content unless their write completed.
    """

    def __init__(self, inputs: Iterable[str | None]):
        self.inputs = [p for p in inputs if p and not is_builtin(p)]
        self._planned: dict[Path, bool] = {}
        self._written: list[Path] = []

    def add(self, path: str | os.PathLike | None, *, model: bool = False) -> Path | None:
        """Check that ``path`` can be written (and, with ``model``, names a model format)."""
        if path is None:
            return None
        if model:
            output_format(path)
        out = poecal.io.check_output_path(path, self.inputs)
        if out in self._planned:
            raise OutputError("the same file is given for two outputs", source=os.fspath(path))
        try:  # the folder must be writable: find out now, not after the work
            fd, probe = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".probe")
            os.close(fd)
            os.unlink(probe)
        except OSError as e:
            raise OutputError(f"cannot write in folder {os.fspath(out.parent)!r}: "
                              f"{e.strerror or e}", source=os.fspath(path)) from None
        self._planned[out] = out.exists()
        return out

    def write(self, path: str | os.PathLike, writer: Callable[..., object]) -> object:
        """``writer(path, inputs=...)`` (an atomic ``poecal.io`` writer), recorded; returns
        what the writer returns."""
        result = writer(path, inputs=self.inputs)
        self._written.append(Path(path).expanduser().resolve())
        return result

    def write_text(self, path: str | os.PathLike, text: str) -> None:
        self.write(path, lambda p, inputs: poecal.io.atomic_write_text(p, text, inputs=inputs))

    def write_model(self, model: poecal.RobotModel, path: str | os.PathLike, *,
                    to: str = "auto", note: str = "") -> None:
        self.write(path, lambda p, inputs: poecal.dump_any_model(model, p, to=to, inputs=inputs,
                                                                 note=note))

    def write_measurements(self, meas: poecal.Measurements, model: poecal.RobotModel,
                           path: str | os.PathLike) -> None:
        self.write(path, lambda p, inputs: poecal.dump_measurements(meas, model, p,
                                                                    inputs=inputs))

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
        if exc_type is None:
            return
        for p in self._written:
            if not self._planned.get(p, False):
                with contextlib.suppress(OSError):
                    p.unlink()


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
    """What a command read: the model and, as asked, measurements or joint readings."""

    model: poecal.RobotModel
    data: poecal.Measurements | None = None
    holdout: poecal.Measurements | None = None
    joints: np.ndarray | None = None
    targets: poecal.io.Targets | None = None
    nominal: poecal.RobotModel | None = None
    files: dict[str, str] = field(default_factory=dict)

    def records(self) -> list[InputRecord]:
        """Each input file's role, path and SHA-256 (for the summary)."""
        return [input_record(role, spec) for role, spec in self.files.items()]


def _data_or_joints(path: str, model: poecal.RobotModel
                    ) -> tuple[poecal.Measurements | None, np.ndarray | None]:
    """``path`` read as measurements, or else as joint readings only (a plan)."""
    try:
        return poecal.load_measurements(path, model), None
    except DataError as first:
        try:
            return None, poecal.load_joints(path, model)
        except DataError:
            raise first from None


@contextlib.contextmanager
def session(source: ModelSource, *, data: str | None = None, holdout: str | None = None,
            joints: str | None = None, targets: str | None = None,
            nominal: ModelSource | None = None, outputs: Iterable[str | None] = (),
            model_outputs: Iterable[str | None] = (), data_or_joints: str | None = None
            ) -> Iterator[tuple[Inputs, Outputs]]:
    """Check the outputs, read the inputs, yield both; clean up the outputs on failure.

    ``data_or_joints``: a measurement file (into ``data``) or else a joints-only file
    (into ``joints``); if it is neither, the measurement file's error.  Warnings
    raised inside (while reading or working) are printed as ``poecal: warning:
    ...`` when the block ends.
    """
    files = {"model": source.spec, "nominal": nominal.spec if nominal else None,
             "data": data if data_or_joints is None else data_or_joints,
             "holdout": holdout, "joints": joints, "targets": targets}
    files = {k: v for k, v in files.items() if v is not None}
    with Outputs(files.values()) as out, collect_warnings():
        for path in model_outputs:
            out.add(path, model=True)
        for path in outputs:
            out.add(path)
        model = source.load()
        read_data = None if data is None else poecal.load_measurements(data, model)
        read_joints = None if joints is None else poecal.load_joints(joints, model)
        if data_or_joints is not None:
            read_data, read_joints = _data_or_joints(data_or_joints, model)
            if read_data is None:  # recorded as what it turned out to be
                files = {("joints" if k == "data" else k): v for k, v in files.items()}
        inputs = Inputs(
            model=model,
            data=read_data,
            holdout=None if holdout is None else poecal.load_measurements(holdout, model),
            joints=read_joints,
            targets=None if targets is None else poecal.load_targets(targets, model),
            nominal=None if nominal is None else nominal.load(),
            files=files)
        yield inputs, out
