"""The one door for every model source and destination: built-ins, URDF, poecal files, DH tables.

A model is named by a string, as on the command line:

* ``builtin:NAME`` -- a built-in robot of :mod:`poecal.robots` (``builtin:ur10``);
* ``*.urdf`` -- the chain ``base_link`` -> ``tip_link`` of a URDF, with
  ``marker_links`` (links fixed to the tip) as tracker markers;
* ``*.yaml``, ``*.yml``, ``*.json`` -- a poecal model file (``poecal: 1``) or a DH
  table file (``dh: 1``), told apart by their content.

:func:`load_any_model` reads any of them and :func:`dump_any_model` writes a model
as a poecal file, a URDF or a modified-DH table.  This module sits above
:mod:`poecal.io` and :mod:`poecal.robots` (``builtin:`` needs the built-ins, which
themselves are read by :mod:`poecal.io`); the CLI and the Python API both use it.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Literal

from poecal import io, robots
from poecal.errors import ModelError, OutputError
from poecal.kinematics.model import RobotModel

__all__ = ["BUILTIN_PREFIX", "MODEL_EXTENSIONS", "is_builtin", "load_any_model",
           "dump_any_model", "output_format", "OutputFormat"]

BUILTIN_PREFIX = "builtin:"
MODEL_EXTENSIONS = (".yaml", ".yml", ".json", ".urdf")
_DH_SUFFIXES = (".dh.yaml", ".dh.yml", ".dh.json")

#: What :func:`dump_any_model` writes: a poecal model file, a URDF or a modified-DH table.
OutputFormat = Literal["model", "urdf", "dh"]


def is_builtin(source: str | os.PathLike) -> bool:
    """True for ``builtin:NAME`` (any case)."""
    return isinstance(source, str) and source.lower().startswith(BUILTIN_PREFIX)


def load_any_model(source: str | os.PathLike, *, base_link: str | None = None,
                   tip_link: str | None = None,
                   marker_links: Sequence[str] = ()) -> RobotModel:
    """A model from ``builtin:NAME``, a URDF, or a poecal YAML/JSON or DH table file.

    Parameters
    ----------
    source : str or path-like
    base_link, tip_link, marker_links :
        URDF only: the ends of the chain and the links fixed to the tip that are
        tracker markers (see :func:`poecal.io.load_urdf`).

    Raises
    ------
    ModelError
        Missing file (with a hint for built-ins), unknown extension, or any
        problem of the file itself.
    """
    if is_builtin(source):
        return robots.load(str(source)[len(BUILTIN_PREFIX):])
    path = Path(source)
    if not path.exists():
        raise ModelError("file not found (for a built-in robot write builtin:NAME, one of "
                         f"{', '.join(robots.names())})", source=os.fspath(source))
    ext = path.suffix.lower()
    if ext == ".urdf":
        return io.load_urdf(path, base_link, tip_link, marker_links=marker_links)
    if ext not in MODEL_EXTENSIONS:
        raise ModelError(f"unknown model file type {path.suffix!r}; expected "
                         f"{', '.join(MODEL_EXTENSIONS)} or builtin:NAME",
                         source=os.fspath(source))
    doc = io.read_document(path)
    if io.is_dh_document(doc):
        return io.table_from_dict(doc, source=os.fspath(path),
                                  default_name=path.stem).to_model()
    return io.model_from_dict(doc, source=os.fspath(path), default_name=path.stem)


def output_format(path: str | os.PathLike, to: str = "auto") -> OutputFormat:
    """The format :func:`dump_any_model` writes to ``path``.

    ``to="auto"``: from the name -- ``.urdf`` a URDF, ``.dh.yaml``/``.dh.yml``/
    ``.dh.json`` a DH table, ``.yaml``/``.yml``/``.json`` a poecal model file.
    ``to="model"``: a poecal model file (a URDF for ``.urdf``); ``to="dh"``: a DH
    table (YAML or JSON only).
    """
    name = os.fspath(path).lower()
    ext = Path(name).suffix
    if ext not in MODEL_EXTENSIONS:
        raise OutputError(f"unknown model file type {ext!r}; expected .yaml, .yml, .json or "
                          ".urdf", source=os.fspath(path))
    if to == "auto":
        return "urdf" if ext == ".urdf" else "dh" if name.endswith(_DH_SUFFIXES) else "model"
    if to == "model":
        return "urdf" if ext == ".urdf" else "model"
    if to != "dh":
        raise OutputError(f"unknown output kind {to!r}; expected auto, model or dh",
                          source=os.fspath(path))
    if ext == ".urdf":
        raise OutputError("a DH table is YAML or JSON, not a URDF; name the output .dh.yaml "
                          "or .json", source=os.fspath(path))
    return "dh"


def dump_any_model(model: RobotModel, path: str | os.PathLike, *, to: str = "auto",
                   inputs: Iterable[str | os.PathLike] = (), note: str = "") -> Path:
    """Write ``model`` to ``path`` atomically in the format of :func:`output_format`.

    A DH table (:func:`poecal.io.model_to_dh`, modified DH with base and tool
    frames) is checked against the model's FK before it is written.  A model read
    from a URDF is written as that URDF with the calibrated chain
    (:func:`poecal.io.dump_urdf`; ``note`` goes into its header comment).
    ``inputs``: files the model came from; overwriting one is refused.
    """
    fmt = output_format(path, to)
    if fmt == "urdf":
        return io.dump_urdf(model, path, inputs=inputs, note=note)
    if fmt == "dh":
        return io.dump_dh(io.model_to_dh(model), path, inputs=inputs)
    return io.dump_model(model, path, inputs=inputs)
