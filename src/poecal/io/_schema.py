"""What the file formats share: checked reading of YAML/JSON fields, units, markers, text.

Every failure of a document field is a :class:`poecal.errors.ModelError` naming the
file (``source``), the field (``where``, e.g. ``joints[2].axis``) and the problem.
Shared by :mod:`poecal.io.model_file` and :mod:`poecal.io.dh` (fields, units,
markers, documents) and :mod:`poecal.io.measurements_csv` (:func:`read_text`).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from poecal.errors import ModelError, PoecalError
from poecal.io._parse import parse_json, parse_yaml, yaml_dumper
from poecal.io.atomic import atomic_write_text
from poecal.io.source import read_bytes
from poecal.kinematics.model import Marker
from poecal.kinematics.values import MAX_COORDINATE
from poecal.lie import so3

LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
UNIT_TOL = 1e-6
#: The largest magnitude of any number written in a model document (a model file, a DH
#: table, a URDF; in the document's own unit, before any conversion to SI): larger
#: values cannot describe a robot, and squaring them in the kinematics would overflow.
#: Joint limits are held to :data:`~poecal.kinematics.values.MAX_COORDINATE` (SI) too.
MAX_MODEL_NUMBER = 1e9


@dataclass(frozen=True)
class Units:
    """Scale factors from file units to SI: ``si = file_value * length``."""

    length_name: str = "m"
    angle_name: str = "rad"

    @property
    def length(self) -> float:
        return LENGTH_UNITS[self.length_name]

    @property
    def angle(self) -> float:
        return ANGLE_UNITS[self.angle_name]

    def from_angle(self, x: float) -> float:
        return float(np.rad2deg(x)) if self.angle_name == "deg" else float(x)

    def to_angle(self, x: float) -> float:
        return float(np.deg2rad(x)) if self.angle_name == "deg" else float(x)

    def from_length(self, x):
        return np.asarray(x, float) * 1e3 if self.length_name == "mm" else np.asarray(x, float)

    def to_length(self, x):
        # Division by 1000 is correctly rounded (175 mm -> 0.175 exactly, not 0.17500000000000002).
        return np.asarray(x, float) / 1e3 if self.length_name == "mm" else np.asarray(x, float)

    def to_si(self, x: float, *, prismatic: bool) -> float:
        """A joint value (offset, limit) from the file: length for prismatic, else angle."""
        return float(self.to_length(x)) if prismatic else self.to_angle(x)

    def from_si(self, x: float, *, prismatic: bool) -> float:
        """A joint value for the file: length for prismatic joints, else angle."""
        return float(self.from_length(x)) if prismatic else self.from_angle(x)

    @property
    def is_si(self) -> bool:
        return self.length_name == "m" and self.angle_name == "rad"

    def as_dict(self) -> dict[str, str]:
        return {"length": self.length_name, "angle": self.angle_name}


class Reader:
    """Field checks bound to one source file (for messages)."""

    def __init__(self, source: str):
        self.source = source

    def error(self, message: str, where: str | None) -> ModelError:
        return ModelError(message, source=self.source, where=where)

    # -- structure -----------------------------------------------------------------
    def mapping(self, value: Any, where: str | None) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.error(f"expected a mapping of keys to values, got {_kind(value)}", where)
        return value

    def keys(self, d: Mapping[str, Any], where: str | None, *, required: Iterable[str] = (),
             optional: Iterable[str] = ()) -> None:
        required = list(required)
        allowed = list(dict.fromkeys(required + list(optional)))  # each key once, in order
        for k in d:
            if k not in allowed:
                hint = _closest(str(k), allowed)
                raise self.error(f"unknown key {k!r}{hint}; allowed keys: {', '.join(allowed)}",
                                 _join(where, str(k)))
        for k in required:
            if k not in d:
                raise self.error(f"missing required key {k!r}", _join(where, k))

    def string(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(f"expected a non-empty string, got {_kind(value)}", where)
        return value

    # -- numbers -------------------------------------------------------------------
    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f"expected a number, got {_kind(value)}{_number_hint(value)}",
                             where)
        try:
            x = float(value)
        except OverflowError:  # an integer of hundreds of digits
            x = MAX_MODEL_NUMBER * (2 if value > 0 else -2)
        if not math.isfinite(x):
            raise self.error(f"must be finite, got {_short(value)}", where)
        if abs(x) > MAX_MODEL_NUMBER:
            raise self.error(f"{_short(value)} is too large to be a physical value (a model "
                             f"takes numbers up to {MAX_MODEL_NUMBER:g} in magnitude)", where)
        return x

    def vector(self, value: Any, n: int, where: str) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.error(f"expected a list of {n} numbers, got {_kind(value)}", where)
        return np.array([self.number(v, f"{where}[{i}]") for i, v in enumerate(value)])

    def matrix(self, value: Any, shape: tuple[int, int], where: str) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != shape[0]:
            raise self.error(f"expected {shape[0]} rows of {shape[1]} numbers, got "
                             f"{_kind(value)}", where)
        return np.array([self.vector(r, shape[1], f"{where}[{i}]") for i, r in enumerate(value)])

    def unit_vector(self, value: Any, where: str) -> np.ndarray:
        v = self.vector(value, 3, where)
        n = float(np.linalg.norm(v))
        if n < 1e-12:
            raise self.error("axis has zero length", where)
        if abs(n - 1.0) > UNIT_TOL:
            u = v / n
            raise self.error(f"axis must be a unit vector within {UNIT_TOL:g}, |axis| = {n:.9g}; "
                             f"normalize it: [{', '.join(repr(round(float(x), 12)) for x in u)}]",
                             where)
        return v

    def limits(self, value: Any, where: str, scale) -> tuple[float, float]:
        lo, hi = self.vector(value, 2, where)
        if lo > hi:
            raise self.error(f"lower limit {lo:g} is above upper limit {hi:g}", where)
        lo, hi = scale(lo), scale(hi)
        if max(abs(lo), abs(hi)) > MAX_COORDINATE:
            raise self.error(f"a joint limit beyond {MAX_COORDINATE:g} (rad or m) is no robot's; "
                             "leave the limits out for an unlimited joint", where)
        return lo, hi

    # -- units and poses -----------------------------------------------------------
    def units(self, value: Any, where: str = "units") -> Units:
        if value is None:
            return Units()
        d = self.mapping(value, where)
        self.keys(d, where, optional=("length", "angle"))
        length = d.get("length", "m")
        angle = d.get("angle", "rad")
        if length not in LENGTH_UNITS:
            raise self.error(f"unknown length unit {length!r}; use one of "
                             f"{', '.join(LENGTH_UNITS)}", f"{where}.length")
        if angle not in ANGLE_UNITS:
            raise self.error(f"unknown angle unit {angle!r}; use one of "
                             f"{', '.join(ANGLE_UNITS)}", f"{where}.angle")
        return Units(length, angle)

    def pose(self, value: Any, where: str, units: Units) -> np.ndarray:
        """``{position, quaternion | rpy | matrix}`` -> 4x4 (rotation optional = identity)."""
        d = self.mapping(value, where)
        self.keys(d, where, required=("position",), optional=("quaternion", "rpy", "matrix"))
        rot_keys = [k for k in ("quaternion", "rpy", "matrix") if k in d]
        if len(rot_keys) > 1:
            raise self.error(f"give one of quaternion, rpy or matrix, not {' and '.join(rot_keys)}",
                             where)
        T = np.eye(4)
        T[:3, 3] = units.to_length(self.vector(d["position"], 3, f"{where}.position"))
        if "quaternion" in d:
            w = f"{where}.quaternion"
            q = self.vector(d["quaternion"], 4, w)
            n = float(np.linalg.norm(q))
            if abs(n - 1.0) > UNIT_TOL:
                raise self.error(f"quaternion [x, y, z, w] must have norm 1 within {UNIT_TOL:g}, "
                                 f"got {n:.9g}", w)
            T[:3, :3] = so3.from_quaternion_xyzw(q)
        elif "rpy" in d:
            rpy = self.vector(d["rpy"], 3, f"{where}.rpy")
            T[:3, :3] = so3.from_rpy_radians([units.to_angle(a) for a in rpy])
        elif "matrix" in d:
            w = f"{where}.matrix"
            R = self.matrix(d["matrix"], (3, 3), w)
            err = float(np.abs(R.T @ R - np.eye(3)).max())
            if err > UNIT_TOL:
                raise self.error(f"rotation matrix is not orthonormal (max |R^T R - I| = "
                                 f"{err:.3g})", w)
            if np.linalg.det(R) < 0:
                raise self.error("rotation matrix has determinant -1 (a reflection)", w)
            T[:3, :3] = R
        return T


def markers_from_spec(r: Reader, spec: Any, units: Units) -> tuple[Marker, ...]:
    """``markers:`` of a model or DH file: ``name: [x, y, z]`` or ``name: {position, fixed,
    normal}`` (``normal`` a direction in the tool frame, not all zero, normalized here)."""
    if spec is None:
        return ()
    d = r.mapping(spec, "markers")
    out = []
    for name, val in d.items():
        where = f"markers.{name}"
        problem = marker_name_problem(str(name))
        if problem:
            raise r.error(problem, where)
        if isinstance(val, Mapping):
            r.keys(val, where, required=("position",), optional=("fixed", "normal"))
            pos = r.vector(val["position"], 3, f"{where}.position")
            fixed = val.get("fixed", False)
            if not isinstance(fixed, bool):
                raise r.error(f"expected true or false, got {fixed!r}", f"{where}.fixed")
            normal = r.vector(val["normal"], 3, f"{where}.normal") if "normal" in val else None
            if normal is not None and not np.linalg.norm(normal) > 1e-12:
                raise r.error("the normal has zero length: give the direction the marker "
                              "faces", f"{where}.normal")
        else:
            pos, fixed, normal = r.vector(val, 3, where), False, None
        out.append(Marker(str(name), units.to_length(pos), fixed, normal))
    return tuple(out)


def max_speed_from_spec(r: Reader, d: Mapping, where: str,
                        scale: Callable[[float], float]) -> float | None:
    """``max_speed`` of a joint spec: positive, in the joint's unit per second; None if absent."""
    if "max_speed" not in d:
        return None
    v = float(scale(r.number(d["max_speed"], where)))
    if not v > 0:
        raise r.error(f"must be positive (leave max_speed out when unknown), got "
                      f"{d['max_speed']!r}", where)
    return v


def marker_name_problem(name: str) -> str | None:
    """What is wrong with a marker ``name`` (spaces at its ends, which the stripped marker
    cells of a measurement file never match), or None."""
    if name != name.strip() or not name:
        return (f"marker name {name!r} has leading or trailing spaces, which a measurement "
                f"file's marker cells never have (they are read stripped); name it "
                f"{name.strip()!r}" if name.strip() else "a marker name must not be empty")
    return None


def markers_to_spec(markers: Iterable[Marker], units: Units) -> dict[str, Any]:
    """The ``markers:`` mapping of :func:`markers_from_spec` (``fixed`` written only if true,
    ``normal`` only if known)."""
    out: dict[str, Any] = {}
    for m in markers:
        spec: dict[str, Any] = {"position": floats(units.from_length(m.position))}
        if m.fixed:
            spec["fixed"] = True
        if m.normal is not None:
            spec["normal"] = floats(m.normal)
        out[m.name] = spec if len(spec) > 1 else spec["position"]
    return out


def pose_to_spec(T: np.ndarray, units: Units) -> dict[str, Any]:
    """A pose as ``{position, matrix}`` (the matrix keeps every bit; quaternions do not)."""
    T = np.asarray(T, float)
    out: dict[str, Any] = {"position": floats(units.from_length(T[:3, 3]))}
    if not np.array_equal(T[:3, :3], np.eye(3)):
        out["matrix"] = [floats(r) for r in T[:3, :3]]
    return out


def floats(a) -> list[float]:
    """Plain Python floats (``+ 0.0`` turns ``-0.0`` into ``0.0`` for tidier files)."""
    return [float(x) + 0.0 for x in np.asarray(a, float).ravel()]


def _kind(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, bool):
        return f"the boolean {value}"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} items"
    if isinstance(value, Mapping):
        return "a mapping"
    return f"{value!r}"


def _short(value: Any) -> str:
    """A number for a message: a huge integer by its digit count, not its digits."""
    if isinstance(value, int) and abs(value).bit_length() > 64:
        return f"an integer of {len(str(abs(value)))} digits"
    return repr(float(value)) if isinstance(value, float) else repr(value)


def _number_hint(value: Any) -> str:
    """For a number written as text (in quotes): say so."""
    try:
        x = float(value) if isinstance(value, str) and "_" not in value else None
    except ValueError:
        return ""
    if x is None or not math.isfinite(x):
        return ""
    return " (a number in quotes is text; remove the quotes)"


def _join(where: str | None, key: str) -> str:
    return f"{where}.{key}" if where else key


def _closest(key: str, allowed: list[str]) -> str:
    import difflib

    m = difflib.get_close_matches(key, allowed, n=1)
    return f" (did you mean {m[0]!r}?)" if m else ""


# -- documents --------------------------------------------------------------------------
def is_json(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() == ".json"


def read_text(path: str | os.PathLike, error: type[PoecalError], *, what: str = "a file",
              encoding: str = "utf-8") -> str:
    """The text of ``path`` (or of a :class:`poecal.io.source.Source`, read once, not
    reopened), newlines as ``\\n``; a missing, looping, unreadable or undecodable file is
    ``error`` naming it (undecodable: the line and column of the first bad byte)."""
    data = read_bytes(path, error, what=what)
    try:
        text = data.decode(encoding)
    except UnicodeDecodeError as e:
        start = e.start
        if encoding.lower().replace("_", "-") == "utf-8-sig":  # positions of the raw bytes
            try:
                data.decode("utf-8")
            except UnicodeDecodeError as raw:
                start = raw.start
        line = data.count(b"\n", 0, start) + 1
        column = start - (data.rfind(b"\n", 0, start) + 1) + 1
        raise error(f"not valid {encoding.upper().replace('-SIG', '')} text: byte "
                    f"0x{data[start]:02x} cannot be decoded (column {column}, byte "
                    f"{start + 1} of the file); save the file as UTF-8",
                    source=os.fspath(path), where=f"line {line}") from None
    return text.replace("\r\n", "\n").replace("\r", "\n")  # universal newlines


def read_document(path: str | os.PathLike) -> Any:
    """Parse a YAML (or ``.json``) file; every failure is a one-line ModelError.

    A UTF-8 byte order mark is ignored.  A key given twice in one mapping is an error
    (naming the key and its second line), so are integers too long to convert and
    nesting too deep to parse.  YAML reads exponents without a decimal point or sign
    (``89e-3``, ``1E5``, ``1.0e3``) as numbers, not text.
    """
    source = os.fspath(path)
    text = read_text(path, ModelError, what="a YAML or JSON file")
    text = text[1:] if text.startswith("\ufeff") else text
    if not text.strip():
        raise ModelError("file is empty", source=source)
    if is_json(path):
        return parse_json(text, source)
    return parse_yaml(text, source)


def write_document(data: Mapping[str, Any], path: str | os.PathLike, *,
                   inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write ``data`` as JSON (``.json``) or YAML (anything else), atomically.

    Floats are written with ``repr`` (shortest string that reads back to the same
    double), so SI values survive a round trip exactly.
    """
    import yaml

    if is_json(path):
        text = json.dumps(data, indent=2) + "\n"
    else:
        text = yaml.dump(dict(data), Dumper=yaml_dumper(), sort_keys=False,
                         default_flow_style=None, width=100, allow_unicode=False)
    return atomic_write_text(path, text, inputs=inputs)
