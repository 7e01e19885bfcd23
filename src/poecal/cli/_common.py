"""Shared plumbing of the commands: model and data loading, safe outputs, progress, warnings.

The CLI is a thin shell over the public API: every command reads its input
through :mod:`poecal.io`, calls :mod:`poecal`, and writes through :class:`Outputs`,
which checks every output path before any work starts (not an input, folder
exists and is writable) and, if the command fails or is interrupted, removes
the files it had already created -- so an error never leaves partial output.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import os
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import poecal
from poecal import io as pio
from poecal.errors import DataError, ModelError, OutputError

__all__ = ["pio", "BUILTIN_PREFIX", "load_model_arg", "dump_model_arg", "Outputs", "sha256",
           "progress", "collect_warnings", "echo", "add_common", "add_model_args",
           "add_weights_args", "weights_from_args"]

BUILTIN_PREFIX = "builtin:"
MODEL_EXTENSIONS = (".yaml", ".yml", ".json", ".urdf")


def echo(args: argparse.Namespace, *lines: str) -> None:
    """Print to stdout unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="print nothing but warnings and errors; no progress bar")


def add_model_args(p: argparse.ArgumentParser, name: str = "model") -> None:
    p.add_argument(name, metavar=name.upper(),
                   help="robot model: a poecal .yaml/.json file (or a DH table file), a .urdf "
                        "file, or a built-in robot 'builtin:NAME' "
                        f"({', '.join(poecal.robots.names())})")
    p.add_argument("--base-link", help="URDF: first link of the chain (default: the root)")
    p.add_argument("--tip-link", help="URDF: last link of the chain (default: the only leaf)")
    p.add_argument("--marker-links", metavar="A,B,C",
                   help="URDF: links rigidly attached to the tip link that are tracker markers "
                        "(their names are the marker names of the data)")


def add_weights_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sigma-position-um", type=float, default=10.0, metavar="UM",
                   help="a priori position standard deviation for rows without a "
                        "sigma_position column, micrometres (default 10)")
    p.add_argument("--sigma-rotation-urad", type=float, default=100.0, metavar="URAD",
                   help="a priori rotation standard deviation for rows without a "
                        "sigma_rotation column, microradians (default 100)")


def weights_from_args(args: argparse.Namespace) -> poecal.Weights:
    for name in ("sigma_position_um", "sigma_rotation_urad"):
        v = getattr(args, name)
        if not (v > 0 and v < float("inf")):
            raise DataError(f"must be a positive number, got {v}",
                            where="--" + name.replace("_", "-"))
    return poecal.Weights(position_m=args.sigma_position_um * 1e-6,
                          rotation_rad=args.sigma_rotation_urad * 1e-6)


def is_builtin(spec: str) -> bool:
    return spec.lower().startswith(BUILTIN_PREFIX)


def load_model_arg(spec: str, base_link: str | None = None, tip_link: str | None = None,
                   marker_links: str | None = None) -> poecal.RobotModel:
    """A model from ``builtin:NAME``, a URDF, or a poecal YAML/JSON (or DH table) file.

    For a URDF, ``marker_links`` (comma-separated) names links fixed to the tip
    link; each becomes a marker at its position in the tool frame.
    """
    if is_builtin(spec):
        return poecal.robots.load(spec[len(BUILTIN_PREFIX):])
    path = Path(spec)
    if not path.exists():
        raise ModelError("file not found (for a built-in robot write builtin:NAME, one of "
                         f"{', '.join(poecal.robots.names())})", source=spec)
    if path.suffix.lower() == ".urdf":
        model = pio.load_urdf(path, base_link, tip_link)
        if not marker_links:
            return model
        markers = []
        for name in (n.strip() for n in marker_links.split(",") if n.strip()):
            via = pio.load_urdf(path, base_link, name)
            if via.joint_names != model.joint_names:
                raise ModelError(f"link {name!r} is not rigidly attached to the tip link "
                                 "(its chain has other joints)", source=spec,
                                 where="--marker-links")
            T = poecal.se3.inverse(model.home) @ via.home
            markers.append(poecal.Marker(name, T[:3, 3]))
        return model.replace(markers=tuple(markers))
    if path.suffix.lower() not in MODEL_EXTENSIONS:
        raise ModelError(f"unknown model file type {path.suffix!r}; expected "
                         f"{', '.join(MODEL_EXTENSIONS)} or builtin:NAME", source=spec)
    return pio.load_model(path)


def model_output_kind(path: str | os.PathLike) -> str:
    ext = Path(path).suffix.lower()
    if ext == ".urdf":
        return "urdf"
    if ext in (".yaml", ".yml", ".json"):
        return "model"
    raise OutputError(f"unknown model file type {ext!r}; expected .yaml, .yml, .json or .urdf",
                      source=os.fspath(path))


def dump_model_arg(model: poecal.RobotModel, path: str | os.PathLike, inputs=()) -> None:
    if model_output_kind(path) == "urdf":
        pio.dump_urdf(model, path, inputs=inputs)
    else:
        pio.dump_model(model, path, inputs=inputs)


def sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def input_record(role: str, spec: str) -> dict:
    """``{"role", "path", "sha256"}`` of an input (built-ins have no file)."""
    if is_builtin(spec):
        return {"role": role, "path": spec, "sha256": None}
    return {"role": role, "path": os.fspath(Path(spec).resolve()), "sha256": sha256(spec)}


class Outputs:
    """The outputs of one command: checked up front, removed again on failure.

    Use as a context manager; :meth:`add` each output path before the work starts,
    then write through the ``write_*`` methods.  If the block raises (an error or
    Ctrl-C), every file this command created is removed; files that existed
    before are only ever replaced atomically, so they keep their old content
    unless their write completed.
    """

    def __init__(self, inputs: list[str | None]):
        self.inputs = [p for p in inputs if p and not is_builtin(p)]
        self._planned: dict[Path, bool] = {}
        self._written: list[Path] = []

    def add(self, path: str | os.PathLike | None) -> Path | None:
        if path is None:
            return None
        out = pio.check_output_path(path, self.inputs)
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

    def record(self, path: str | os.PathLike) -> None:
        self._written.append(Path(path).expanduser().resolve())

    def write_text(self, path, text: str) -> None:
        pio.atomic_write_text(path, text, inputs=self.inputs)
        self.record(path)

    def write_bytes(self, path, data: bytes) -> None:
        pio.atomic_write_bytes(path, data, inputs=self.inputs)
        self.record(path)

    def write_model(self, model: poecal.RobotModel, path) -> None:
        dump_model_arg(model, path, inputs=self.inputs)
        self.record(path)

    def write_measurements(self, meas: poecal.Measurements, model: poecal.RobotModel,
                           path) -> None:
        pio.dump_measurements(meas, model, path, inputs=self.inputs)
        self.record(path)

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
def progress(args: argparse.Namespace, total: int, desc: str) -> Iterator[Callable]:
    """A ``callback`` for :func:`poecal.calibrate` that drives a tqdm bar on stderr.

    Silent with ``--quiet`` or when stderr is not a terminal.
    """
    from tqdm import tqdm

    disable = getattr(args, "quiet", False) or not sys.stderr.isatty()
    bar = tqdm(total=total, desc=desc, unit="it", file=sys.stderr, disable=disable, leave=False)

    def callback(it) -> None:
        bar.update(1)
        bar.set_postfix(cost=f"{it.cost:.3g}", refresh=False)

    try:
        yield callback
    finally:
        bar.close()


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
                    print(f"poecal: warning: {msg}", file=sys.stderr)
