"""The one door for every model source and destination: built-ins, URDF, poecal files, DH tables.

A model is named by a string, as on the command line:

* ``builtin:NAME`` -- a built-in robot of :mod:`poecal.robots` (``builtin:ur10``);
* ``*.urdf`` -- the chain ``base_link`` -> ``tip_link`` of a URDF, with
  ``marker_links`` (links fixed to the tip) as tracker markers;
* ``*.yaml``, ``*.yml``, ``*.json`` -- a poecal model file (``poecal: 1``) or a DH
  table file (``dh: 1``), told apart by their content.

:func:`load_any_model` reads any of them and :func:`dump_any_model` writes a model
in any of :data:`FORMATS` -- a poecal file, a URDF, DH tables (standard, modified,
Hayati), controller offsets, a UR kinematics file -- and checks what it writes by FK
(a poecal file or URDF: its text parsed back in memory before it is written).
This module sits above :mod:`poecal.io`, :mod:`poecal.robots` (``builtin:`` needs the
built-ins, which themselves are read by :mod:`poecal.io`) and :mod:`poecal.exports`;
the CLI and the Python API both use it.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from poecal import exports, io, robots
from poecal.errors import ModelError, OutputError, PoecalError
from poecal.io import atomic
from poecal.kinematics.checks import require_model, require_path
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations
from poecal.lie import se3
from poecal.numbers import short_quantity

__all__ = ["BUILTIN_PREFIX", "MODEL_EXTENSIONS", "is_builtin", "load_any_model",
           "dump_any_model", "output_format", "OutputFormat", "FORMATS", "Written"]

#: A model source naming a built-in robot: ``builtin:NAME`` (:mod:`poecal.robots`).
BUILTIN_PREFIX = "builtin:"
#: The file extensions of a model file (and ``.xacro``, a URDF to expand; module docstring).
MODEL_EXTENSIONS = (".yaml", ".yml", ".json", ".urdf")

#: What :func:`dump_any_model` writes (``FORMATS`` says what each is).
OutputFormat = Literal["model", "urdf", "dh", "mdh", "hayati", "offsets", "ur-kinematics"]
#: Each :data:`OutputFormat` and what it writes.
FORMATS = {
    "model": "poecal model file",
    "urdf": "URDF",
    "dh": "standard DH table with base and tool frames",
    "mdh": "modified-DH (Craig) table with base and tool frames",
    "hayati": "standard DH table with Hayati rows for nearly parallel axes",
    "offsets": "joint offsets with base and tool frames for a controller",
    "ur-kinematics": "Universal Robots kinematics file (ur_description)",
}
_SUFFIXES = {".mdh": "mdh", ".dh": "dh", ".hayati": "hayati", ".offsets": "offsets"}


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
    read = isinstance(source, io.Source)  # already read (a pipe, stdin): do not reopen
    if not read and not path.exists() and not path.is_symlink():  # a loop: say so, below
        raise ModelError("file not found (for a built-in robot write builtin:NAME, one of "
                         f"{', '.join(robots.names())})", source=os.fspath(source))
    ext = path.suffix.lower()
    if read and not ext:  # stdin: a URDF if it is XML, else a YAML/JSON document
        xml = source.data.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"<")
        ext = ".urdf" if xml else ".yaml"
    if ext in (".urdf", ".xacro"):  # a .xacro is expanded, or refused saying how
        return io.load_urdf(source if read else path, base_link, tip_link,
                            marker_links=marker_links)
    if ext not in MODEL_EXTENSIONS:
        raise ModelError(f"unknown model file type {path.suffix!r}; expected "
                         f"{', '.join(MODEL_EXTENSIONS)} or builtin:NAME",
                         source=os.fspath(source))
    doc = io.read_document(source if read else path)
    if io.is_dh_document(doc):
        return io.table_from_dict(doc, source=os.fspath(path),
                                  default_name=path.stem).to_model()
    return io.model_from_dict(doc, source=os.fspath(path), default_name=path.stem)


def output_format(path: str | os.PathLike, to: str = "auto") -> OutputFormat:
    """The format :func:`dump_any_model` writes to ``path``.

    ``to="auto"``: from the name -- ``.urdf`` a URDF; ``NAME.dh.yaml``, ``.mdh.yaml``,
    ``.hayati.yaml``, ``.offsets.yaml`` (or ``.yml``/``.json``) those tables; any other
    ``.yaml``/``.yml``/``.json`` a poecal model file.  Otherwise one of :data:`FORMATS`
    (``model`` writes a URDF to a ``.urdf`` name; the others are YAML or JSON files,
    ``ur-kinematics`` YAML only).  A ``to`` that contradicts the name (``dh`` to a
    ``.urdf``, ``model`` to ``NAME.mdh.yaml``) is an OutputError, raised before any work.
    """
    name = os.fspath(path)
    ext = Path(name).suffix.lower()
    if ext not in MODEL_EXTENSIONS:
        raise OutputError(f"unknown model file type {ext!r}; expected .yaml, .yml, .json or "
                          ".urdf", source=name)
    inner = Path(Path(name).stem).suffix.lower()
    if to == "auto":
        return "urdf" if ext == ".urdf" else _SUFFIXES.get(inner, "model")  # type: ignore
    if inner in _SUFFIXES and to != _SUFFIXES[inner]:
        raise OutputError(f"output kind {to!r} (--to) contradicts the name, which says "
                          f"{_SUFFIXES[inner]} "
                          f"({FORMATS[_SUFFIXES[inner]]}); drop --to or rename the output",
                          source=name)
    if to == "model":
        return "urdf" if ext == ".urdf" else "model"
    if to not in FORMATS or to == "urdf":
        raise OutputError(f"unknown output kind {to!r}; expected auto, "
                          f"{', '.join(k for k in FORMATS if k != 'urdf')}", source=name)
    if ext == ".urdf":
        raise OutputError(f"a {FORMATS[to]} is YAML or JSON, not a URDF; name the output "
                          ".yaml or .json", source=name)
    if to == "ur-kinematics" and ext == ".json":
        raise OutputError("the UR kinematics file is YAML; name the output .yaml", source=name)
    return to  # type: ignore[return-value]


@dataclass(frozen=True)
class Written:
    """What :func:`dump_any_model` wrote and how well it reproduces the model.

    ``position_deviation_m``/``rotation_deviation_rad``: the worst FK difference
    between what the file describes and the model, at random configurations (for
    ``offsets``: of the restricted model the controller will run); ``notes``: what a
    user should know (the accuracy an offsets export keeps, a UR TCP to set).
    """

    path: Path
    format: str
    position_deviation_m: float
    rotation_deviation_rad: float
    notes: tuple[str, ...] = ()


def _q(model: RobotModel) -> np.ndarray:
    """64 seeded configurations within the joint limits, to judge a written file on."""
    return random_configurations(model, 64, np.random.default_rng(0))


def _geometric_part(model: RobotModel, path: str | os.PathLike, fmt: str) -> RobotModel:
    """``model`` without its joint errors, and a warning saying what that costs."""
    geo = model.replace(joint_errors=None)
    q = random_configurations(model, 256, np.random.default_rng(0))
    d = se3.distance(forward_kinematics(geo, q), forward_kinematics(model, q))[0]
    io.warn_joint_errors_dropped(
        model, f"a {FORMATS[fmt]}", target=os.fspath(path), stacklevel=4,
        cost=f"the geometric part alone is {short_quantity(np.sqrt(np.mean(d**2)), 'mm')} "
             f"RMS, {short_quantity(d.max(), 'mm')} max from the calibrated model over {len(q)} "
             "configurations within the joint limits (a poecal .yaml keeps them)")
    return geo


def dump_any_model(model: RobotModel, path: str | os.PathLike, *, to: str = "auto",
                   inputs: Iterable[str | os.PathLike] = (), note: str = "",
                   nominal: RobotModel | None = None,
                   configurations: np.ndarray | None = None,
                   allow_beyond_reach: bool = False) -> Written:
    """Write ``model`` to ``path`` atomically in the format of :func:`output_format`.

    Every file is checked by FK on write (:class:`Written` reports the worst
    deviation); a poecal file or URDF is parsed back from its text before it is
    written, never reopened (a FIFO or device output works), and one that would not
    read back (a value the format refuses) is an :class:`OutputError` with nothing
    written.  A model read from a URDF is written as that URDF with the
    calibrated chain (:func:`poecal.io.dump_urdf`; ``note`` goes into its header
    comment).  ``offsets`` needs ``nominal`` (the controller's model) and fits on
    ``configurations`` (default: random within the limits).  A DH or MDH table whose
    ``d`` or ``a`` exceed the robot's reach (nearly parallel axes: the DH singularity)
    is an :class:`OutputError` naming ``--to hayati``, nothing written; with
    ``allow_beyond_reach`` it is written with a warning (:class:`poecal.io.ExportWarning`).
    ``inputs``: files the model came from; overwriting one (or the URDF a model read
    from a URDF remembers, ``model.urdf.path``) is refused.  Formats other
    than the poecal file cannot carry joint errors (compliance, transmission error):
    the geometric part is written, with an :class:`poecal.io.ExportWarning` (and a
    note) giving how far it is from the full model; ``offsets`` are fitted to the
    full model.
    """
    require_path(path)
    require_model(model)
    fmt = output_format(path, to)
    if model.urdf is not None and model.urdf.path is not None:  # its source: an input too
        inputs = [*inputs, model.urdf.path]
    inputs = list(inputs)
    atomic.check_output_path(path, inputs)  # before any work: an input is never a target
    notes: list[str] = []
    if fmt not in ("model", "offsets") and not model.is_geometric:
        model = _geometric_part(model, path, fmt)  # warns what that costs
    if fmt in ("dh", "mdh", "hayati"):
        table = io.model_to_dh(model, convention={"dh": "standard", "mdh": "modified",
                                                  "hayati": "hayati"}[fmt])
        big = io.blown_up_joints(model, table) if fmt != "hayati" else []
        if big:
            far = f"{max(max(abs(r.d), abs(r.a)) for r in table.rows):.3g} m"
            if not allow_beyond_reach:
                raise OutputError(
                    f"the {'modified ' if fmt == 'mdh' else ''}DH parameters of "
                    f"{', '.join(big)} would be beyond the robot's reach (up to {far}): their "
                    "axes are nearly parallel, where DH is singular, and any rounding of such "
                    "a table (a controller's single precision, a printout) ruins it; write "
                    "--to hayati (NAME.hayati.yaml), which keeps them small, or "
                    "--allow-beyond-reach to write this table anyway (Python: to=\"hayati\", "
                    "allow_beyond_reach=True); nothing was written",
                    source=os.fspath(path))
            warnings.warn(io.ExportWarning(
                f"{os.fspath(path)}: DH parameters of {', '.join(big)} are beyond the robot's "
                f"reach (up to {far}): nearly parallel axes; written as asked "
                "(--allow-beyond-reach), exact only in double precision; --to hayati "
                "describes them with small numbers"), stacklevel=2)
        out = io.dump_dh(table, path, inputs=inputs)
        pos, rot = io.table_deviation(model, table)
    elif fmt == "offsets":
        if nominal is None:
            raise OutputError("an offsets export needs the controller's nominal model "
                              "(--nominal)", source=os.fspath(path))
        ex = exports.controller_offsets(model, nominal, configurations)
        out = exports.dump_offsets(ex, path, inputs=inputs)
        a = ex.accuracy  # the restricted model against the calibrated one, on the fit's q
        pos, rot = a["offsets"]["position_max_mm"] * 1e-3, a["offsets"]["rotation_max_mrad"] * 1e-3
        notes += _offsets_notes(a, given=configurations is not None)
    elif fmt == "ur-kinematics":
        out, uk = exports.dump_ur_kinematics(model, path, inputs=inputs)
        q = _q(model)
        d = se3.distance(uk.tool0(q) @ uk.tcp, forward_kinematics(model, q))
        pos, rot = float(d[0].max()), float(d[1].max())
        notes.append("set the TCP given in the file's header on the controller (the file "
                     "cannot move tool0 off the last axis)")
    else:
        found: list[np.ndarray] = []
        with atomic.verifying(lambda p, data: found.append(_read_back(model, path, fmt, data))):
            if fmt == "urdf":
                out = io.dump_urdf(model, path, inputs=inputs, note=note)
            else:
                out = io.dump_model(model, path, inputs=inputs)
        pos, rot = float(found[-1][0].max()), float(found[-1][1].max())
    return Written(Path(out), fmt, pos, rot, tuple(notes))


def _offsets_notes(a: dict, *, given: bool) -> list[str]:
    """What an offsets export's figures are: the approximation's error (not a failed
    check), and why its nominal figure differs from calibrate's."""
    o, nom = a["offsets"], a["nominal"]
    where = (f"the {a['configurations']} distinct configurations given" if given
             else f"{a['configurations']} random configurations within the limits")
    return [
        f"offsets + base + tool keep {a['kept_percent']:.3g}% of the correction: they reproduce "
        f"the calibrated model to within {o['position_max_mm']:.3g} mm, "
        f"{o['rotation_max_mrad']:.3g} mrad ({o['position_rms_mm']:.3g} mm RMS) over {where}, "
        "the approximation's error (what a controller's nominal kinematics with offsets "
        "cannot absorb), not a failed check",
        f"the nominal is {nom['position_rms_mm']:.3g} mm RMS from the calibrated model there: "
        "both figures are of the tool point against the calibrated model, where calibrate's "
        "'nominal' row is the nominal's error against the measurements (the tracker's "
        "reflectors, or the measured poses) at the measured configurations, so the two "
        "differ"]


def _read_back(model: RobotModel, path: str | os.PathLike, fmt: str,
               data: bytes) -> np.ndarray:
    """FK deviation (position, rotation per configuration) between the model and the
    bytes about to be written, parsed in memory: the output is never reopened (a FIFO,
    a device), and a model that does not read back is not written at all."""
    u = model.urdf
    try:
        if fmt == "urdf":
            back = io.load_urdf(data, *((u.base_link, u.tip_link) if u else ("base_link",
                                                                             "tool0")))
        else:
            back = load_any_model(io.Source(os.fspath(path), data))
    except PoecalError as e:  # a value the format refuses (absurdly large, not finite)
        where = f"{e.where}: " if e.where else ""
        raise OutputError(f"cannot write this model, it would not read back: {where}"
                          f"{e.message}; nothing was written (a file already there is "
                          "unchanged)", source=os.fspath(path)) from None
    return exports.pose_deviation(back, model, _q(model), "base" if fmt == "urdf" else "world")
