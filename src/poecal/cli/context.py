"""What every command shares: the console, the inputs read once, the outputs checked first.

A command runs inside :func:`session`:

* **Outputs first.**  Every output is checked before any input is read or any work
  starts (:meth:`Outputs.add`): a known model format, not an input, the folder
  exists and is writable, not a socket or block device.
* **Inputs through references.**  Once the models are read, the files they refer to
  (a model file's ``urdf.file``: the URDF a drop-in ``.urdf`` output is made from;
  the mesh files that URDF names by a path) are inputs too
  (:func:`referenced_inputs`): an output that is one of them is refused before any
  work, naming the output's option and the input (``convert cal.yaml ur10.urdf``
  cannot replace the nominal ``ur10.urdf``).  A ``.urdf`` output that the drop-in
  writer could not make from the model's URDF (:func:`poecal.io.dropin_problem`: a
  UTF-16 source, an ``<origin>`` from an entity, ...) is refused then too, not after
  the fit.
* **Inputs read once.**  Each input file is read once, into a
  :class:`poecal.io.Source` (its bytes and their SHA-256), and the loaders get that
  object instead of the path: a pipe (``<(cat data.csv)``, a FIFO) works, the
  summary's ``sha256`` is that of the bytes that were parsed, and messages still
  name the user's file; once loaded, the bytes are freed and the SHA-256 kept.  ``-``
  is standard input (``<stdin>`` in messages); only one input can be ``-``.
* **``-`` as an output** is standard output: the file is made in memory (and
  checked, as a file would be), then written to stdout in full (short writes to a
  pipe are continued; a reader that stops reading ends the run with status 141,
  silently); a model goes out as YAML (a poecal model, or the kind ``--to`` names);
  the lines a command prints then go to stderr, and name it ``standard output``.
  Only one output can be ``-``.
* **Cleanup.**  If the command fails, is interrupted (Ctrl-C) or terminated
  (SIGTERM), :class:`Outputs` removes the files this run created, and only those:
  each atomic write reports the identity ``(st_dev, st_ino, st_size, st_mtime_ns)``
  of its file *before* the rename (:func:`poecal.io.atomic.recording`), so a file
  just renamed into place is known, and a path is unlinked only if it still holds
  that very file -- never a file another run wrote there since, even one that
  reuses the inode number of this run's replaced file.  Files that existed before are replaced
  atomically, never removed; the error line says what was removed and what had
  already been replaced, what another process replaced since (left alone), and
  which stream (standard output, a FIFO) was cut short; paths as the user gave
  them.  A folder the run created (``demo -o DIR``) is removed if it is left empty.
  A signal that comes once the session has put all its outputs in place removes
  nothing, and the message names them (:mod:`poecal.cli.outputs`).
* **Concurrent runs.**  From its first write to its end, a run holds an exclusive
  ``flock`` on each output folder (:func:`poecal.io.atomic.lock_folders`), so two
  runs writing the same ``-o``, ``--json`` and ``--report`` write their sets one
  after the other, never interleaved.  At the end the run checks that each path
  still holds the file it wrote, and warns naming those that do not (a writer that
  does not take the lock).
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import poecal
from poecal.cli.camera import CameraOptions
from poecal.cli.options import ModelSource
from poecal.cli.outputs import STDIO, Outputs, cleanup_note, committed, option_of, shown, warn
from poecal.errors import DataError, ModelError, OutputError, PoecalError
from poecal.io import Source, mesh_files, printable, read_bytes
from poecal.models import is_builtin, output_format
from poecal.report import InputRecord

__all__ = ["Console", "Outputs", "Inputs", "session", "input_record", "warn", "read_input",
           "referenced_inputs",
           "cleanup_note", "committed", "shown", "model_path", "STDIO", "OUTPUT_OPTIONS"]

#: The options that name an output file (a ``-`` among them sends the printed lines to stderr).
OUTPUT_OPTIONS = ("output", "json", "report", "truth")


def model_path(path: str | os.PathLike) -> str | os.PathLike:
    """The name that decides a model output's format: ``-`` (stdout) writes YAML."""
    return "stdout.yaml" if os.fspath(path) == STDIO else path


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
        """Print unless ``--quiet``; a file name that is not UTF-8 as ``\\xNN``
        (:func:`~poecal.io.source.printable`), whatever the terminal's encoding."""
        if not self.quiet:
            for line in lines:
                print(printable(line), file=sys.stderr if self.to_stderr else sys.stdout)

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
    of the bytes read (a :class:`~poecal.io.Source`), else of the file.  A name that is
    not UTF-8 is recorded :func:`~poecal.io.source.printable` (``donn\\xe9es.csv``)."""
    if is_builtin(spec):
        return {"role": role, "path": os.fspath(spec), "sha256": None}
    src = Source.read(spec)
    return {"role": role, "path": printable(src.resolved), "sha256": src.sha256}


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
    """What a command read: the model and, as asked, measurements or joint readings
    (and the ``--target`` file's target, given the camera options).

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
    target: poecal.Target | None = None
    files: dict[str, str | os.PathLike] = field(default_factory=dict)
    sources: dict[str, str | os.PathLike] = field(default_factory=dict)

    def records(self) -> list[InputRecord]:
        """Each input file's role, path and SHA-256 (for the summary)."""
        return [input_record(role, spec) for role, spec in self.files.items()]


def _data_or_joints(path: str | os.PathLike, model: poecal.RobotModel,
                    load: Callable[..., poecal.Measurements]
                    ) -> tuple[poecal.Measurements | None, np.ndarray | None]:
    """``path`` read as measurements, or else as joint readings only (a plan).  If it is
    neither: the joints reader's error when the header is a joints-only header (that
    reader got past line 1, so the file has no measurement columns), else the
    measurement reader's."""
    try:
        return load(path), None
    except DataError as first:
        try:
            return None, poecal.load_joints(path, model)
        except DataError as second:
            if second.where not in (None, "line 1"):
                raise
            raise first from None


def _is_its_urdf(spec: str | os.PathLike, model: poecal.RobotModel) -> bool:
    """Whether the model was read from its URDF itself (``spec`` is that file)."""
    u = model.urdf
    if u is None or u.path is None or os.fspath(spec) == STDIO or is_builtin(spec):
        return False
    try:
        return os.path.samefile(spec, u.path)
    except (OSError, ValueError, TypeError):
        return False


def referenced_inputs(spec: str | os.PathLike, model: poecal.RobotModel
                      ) -> dict[str, str]:
    """The files ``model`` (read from ``spec``) refers to, each with how it is referred
    to: the URDF of its ``urdf.file`` (a drop-in URDF output is that file edited; any
    output over it would also break the model file's reference), and the mesh files
    that URDF names by a path (:func:`poecal.io.urdf_tree.mesh_files`: a drop-in URDF
    points at them too).  A model read from the URDF itself adds only the meshes (the
    URDF is a direct input); a model refers to no other file."""
    u = model.urdf
    if u is None:
        return {}
    direct = _is_its_urdf(spec, model)
    named = ("the model from standard input" if os.fspath(spec) == STDIO
             else f"the model {os.fspath(spec)!r}")
    found: dict[str, str] = {}
    if u.path is not None and not direct:
        found[u.path] = f"the URDF {named} refers to (urdf.file)"
    data = u.text
    if data is None and u.path is not None:
        with contextlib.suppress(OSError):
            data = Path(u.path).read_bytes()
    urdf = os.fspath(spec) if direct else u.path or "the model's URDF"
    for mesh in mesh_files(data or b"", None if u.path is None else os.path.dirname(u.path)):
        found.setdefault(mesh, f"a mesh the URDF {urdf!r} refers to")
    return found


def _check_dropin(spec: str | os.PathLike, model: poecal.RobotModel,
                  outputs: Iterable[str | None]) -> None:
    """A ``.urdf`` output of a model read from a URDF is that URDF edited: what the
    writer cannot edit (:func:`poecal.io.dropin_problem`) is refused now, before any
    work, not after the fit; the URDF named as given when it is the model ``spec``."""
    named = os.fspath(spec) if _is_its_urdf(spec, model) else None
    for path in outputs:
        if path is None or model.urdf is None:
            continue
        try:
            urdf = output_format(model_path(path)) == "urdf"
        except PoecalError:  # the writer's format check says it, in its place
            continue
        problem = urdf and poecal.io.dropin_problem(model, named)
        if problem:
            raise OutputError(problem, source=shown(path),
                              where=option_of(path))


def _read_all(files: Mapping[str, str]) -> dict[str, str | os.PathLike]:
    """Each input read once (models' failures as ModelError, the rest DataError)."""
    stdin = [role for role, spec in files.items() if os.fspath(spec) == STDIO]
    if len(stdin) > 1:
        raise DataError(f"'-' (standard input) is given for {' and '.join(stdin)}; only one "
                        "input can be read from standard input", source=STDIO)
    return {role: read_input(spec, ModelError if role in ("model", "nominal") else DataError)
            for role, spec in files.items()}


def _with_camera(model: poecal.RobotModel, read: Mapping[str, str | os.PathLike],
                 camera: CameraOptions | None
                 ) -> tuple[poecal.RobotModel, poecal.Target | None,
                            Callable[..., poecal.Measurements]]:
    """The model with the ``--camera`` file's camera, the ``--target``, and the
    measurement loader that knows the target and the ``--setup``."""
    if camera is None:
        return model, None, functools.partial(poecal.load_measurements, model=model)
    if "camera" in read:
        model = model.replace(camera=poecal.load_camera(read["camera"]))
    target = poecal.load_target(read["target"]) if "target" in read else None
    return model, target, functools.partial(poecal.load_measurements, model=model,
                                            target=target, setup=camera.setup)


@contextlib.contextmanager
def session(source: ModelSource, *, data: str | None = None, holdout: str | None = None,
            joints: str | None = None, targets: str | None = None,
            nominal: ModelSource | None = None, outputs: Iterable[str | None] = (),
            model_outputs: Iterable[str | None] = (), data_or_joints: str | None = None,
            others: Mapping[str, str] | None = None, camera: CameraOptions | None = None
            ) -> Iterator[tuple[Inputs, Outputs]]:
    """Check the outputs, read the inputs (each once), yield both; clean up the outputs
    on failure.

    ``data_or_joints``: a measurement file (into ``data``) or else a joints-only file
    (into ``joints``); if it is neither, the measurement file's error.  ``others``:
    more input files by role, read once into ``Inputs.sources`` for the command's own
    loader.  ``camera``: the image-point options; their camera file becomes the model's
    camera and their target the data's (:mod:`poecal.cli.camera`).  Warnings raised
    inside (while reading or working) are printed as ``poecal: warning: ...`` when the
    block ends.
    """
    files = {"model": source.spec, "nominal": nominal.spec if nominal else None,
             "data": data if data_or_joints is None else data_or_joints,
             "holdout": holdout, "joints": joints, "targets": targets, **(others or {}),
             **(camera.files if camera is not None else {})}
    files = {k: v for k, v in files.items() if v is not None}
    with Outputs(files.values()) as out, collect_warnings():
        for path in model_outputs:
            out.add(path, model=True)
        for path in outputs:
            out.add(path)
        read = _read_all(files)
        model = ModelSource(read["model"], source.base_link, source.tip_link,  # type: ignore
                            source.marker_links).load()
        out.add_inputs(referenced_inputs(source.spec, model))  # before any data is read
        _check_dropin(source.spec, model, model_outputs)
        model, target, load = _with_camera(model, read, camera)
        read_data = None if data is None else load(read["data"])
        read_joints = None if joints is None else poecal.load_joints(read["joints"], model)
        if data_or_joints is not None:
            read_data, read_joints = _data_or_joints(read["data"], model, load)
            if read_data is None:  # recorded as what it turned out to be
                read = {("joints" if k == "data" else k): v for k, v in read.items()}
        read_holdout = None if holdout is None else load(read["holdout"])
        read_targets = None if targets is None else poecal.load_targets(read["targets"], model)
        nominal_model = None
        if nominal is not None:
            nominal_model = ModelSource(read["nominal"], nominal.base_link,  # type: ignore
                                        nominal.tip_link, nominal.marker_links).load()
            out.add_inputs(referenced_inputs(nominal.spec, nominal_model))
        inputs = Inputs(
            model=model,
            data=read_data,
            holdout=read_holdout,
            joints=read_joints,
            targets=read_targets,
            nominal=nominal_model,
            target=target,
            files={k: v for k, v in read.items() if k not in (others or {})},
            sources={k: read[k] for k in (others or {})})
        for v in inputs.files.values():  # loaded: keep the SHA-256, not the bytes
            if isinstance(v, Source):
                v.release()
        yield inputs, out
