"""Denavit-Hartenberg tables: conversion to POE, direct DH kinematics, a table file.

The other direction, POE -> a DH table (standard, modified or with Hayati rows), is
:mod:`poecal.io.dh_export`.

Conventions
-----------
Row ``i`` has parameters ``a_i, alpha_i, d_i, theta_offset_i`` (metres, radians).
For a revolute row the joint reading ``q_i`` enters as ``theta_i = q_i +
theta_offset_i``; for a prismatic row as ``d_i + q_i`` (``theta_i = theta_offset_i``
is fixed).  The link transform is

* ``standard`` (Denavit-Hartenberg, as in Corke's toolbox):
  ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, and for a row with ``beta`` (the
  Hayati-Mooring modification for nearly parallel consecutive axes)
  ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)`` (its ``d_i`` is 0 when
  poecal writes it);
* ``modified`` (Craig): ``A_i = Rx(alpha_i) Tx(a_i) Rz(theta_i) Tz(d_i)``;

and ``T_base_tool(q) = base A_1(q_1) ... A_n(q_n) tool``, where ``base`` is DH
frame 0 in the robot base frame and ``tool`` the tool (flange) frame in the last
DH frame (both default to the identity).

Conversion to POE: at ``q = 0`` joint ``i`` moves about (along) the z axis of the
frame it acts in (frame ``i-1`` for standard DH, frame ``i-1`` followed by
``Rx(alpha_i) Tx(a_i)`` for modified DH), so with ``J_i`` that frame's pose at
``q = 0``, ``S_i = Ad_{J_i} (0, 0, 1, 0, 0, 0)`` (revolute) or
``Ad_{J_i} (0, 0, 0, 0, 0, 1)`` (prismatic), and ``M = base A_1(0) ... A_n(0) tool``.
The ``theta_offset``/``d`` values are folded into the zero configuration, so the
POE joint offsets are all zero and the model's measurement-frame ``base`` is the
identity.

DH table file
-------------
YAML (or ``.json``) with this schema::

    dh: 1
    name: PUMA 560                       # optional (default: the file name)
    convention: standard                 # standard | modified (Craig)
    units: {length: m, angle: rad}       # optional; length m | mm, angle rad | deg
    rows:
      - {name: j1, a: 0.0, alpha: 90, d: 0.0, theta_offset: 0, limits: [-160, 160]}
      - {name: j2, a: 431.8, alpha: 0, d: 0.0}
      - {name: j3, type: prismatic, a: 0, alpha: 0, d: 100, theta_offset: 0,
         limits: [0, 200]}
    base: {position: [0, 0, 0], rpy: [0, 0, 0]}  # optional, DH frame 0 in robot base
    tool: {position: [0, 0, 0.107]}              # optional, tool in last DH frame
    markers: {smr1: [0.05, 0, 0.05]}             # optional, tool frame (as poecal files)

Row keys: ``a``, ``alpha``, ``d`` required; ``name`` (default ``j<i>``), ``type``
(``revolute`` default, or ``prismatic``), ``theta_offset`` (default 0), ``limits``
(of the reading: angle units for revolute rows, length units for prismatic rows),
``beta`` (standard convention only: the Hayati rotation about ``y``, angle unit),
``max_speed`` (the joint's speed limit, positive: angle or length unit per second, as
``max_speed`` of the poecal model file; omit when unknown).
``a``, ``d``, positions in the length unit; ``alpha``, ``theta_offset``, ``beta``,
``rpy`` and revolute limits in the angle unit.  Poses take ``position`` plus one of
``quaternion`` (x, y, z, w), ``rpy`` or ``matrix`` exactly as in the poecal model
file.  Unknown keys are errors, and so are the checks of the poecal model file
(duplicate keys, numbers beyond 1e9, joint names a measurement file would misread:
:mod:`poecal.io.model_file`).  Joint names (``name``, default ``j<i>``) must be unique:
``rows[1].name: duplicate joint name 'j1' (also rows[0], which is unnamed: j1)``.
:func:`poecal.load_any_model` also reads these files (it recognizes the ``dh: 1`` key).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError, ModelError
from poecal.io._schema import (
    Reader,
    Units,
    markers_from_spec,
    markers_to_spec,
    max_speed_from_spec,
    pose_to_spec,
    read_document,
    write_document,
)
from poecal.io.names import joint_name_problem
from poecal.kinematics.checks import require_path
from poecal.kinematics.model import Joint, Marker, RobotModel
from poecal.lie import se3

__all__ = [
    "DHRow",
    "DHTable",
    "dh_link_transform",
    "dh_forward_kinematics",
    "dh_to_model",
    "load_dh",
    "dump_dh",
    "table_from_dict",
    "table_to_dict",
]

Convention = Literal["standard", "modified"]
_CONVENTIONS = ("standard", "modified")
_ROW_KEYS = ("name", "type", "a", "alpha", "d", "theta_offset", "limits", "beta",
             "max_speed")
_TOP_KEYS = ("dh", "name", "convention", "units", "rows", "base", "tool", "markers")


@dataclass(frozen=True)
class DHRow:
    """One DH row (metres, radians); see the module docstring for the convention."""

    a: float
    alpha: float
    d: float
    theta_offset: float = 0.0
    type: Literal["revolute", "prismatic"] = "revolute"
    name: str | None = None
    limits: tuple[float, float] | None = None
    beta: float | None = None  #: Hayati rotation about y (standard convention), rad
    max_speed: float | None = None  #: the joint's speed limit, rad/s (m/s prismatic)

    def __post_init__(self) -> None:
        if self.type not in ("revolute", "prismatic"):
            raise ModelError(f"unknown DH row type {self.type!r}; expected revolute or prismatic")
        for k in ("a", "alpha", "d", "theta_offset") + (("beta",) if self.beta is not None
                                                         else ()):
            v = float(getattr(self, k))
            if not np.isfinite(v):
                raise ModelError(f"DH parameter {k} is not finite")
            object.__setattr__(self, k, v)


@dataclass(frozen=True, eq=False)
class DHTable:
    """A DH or modified-DH table with optional base and tool transforms.

    Attributes
    ----------
    rows : tuple of DHRow
    convention : {"standard", "modified"}
    base : ndarray, shape (4, 4)
        DH frame 0 in the robot base frame.
    tool : ndarray, shape (4, 4)
        Tool frame in the last DH frame.
    name : str
    markers : tuple of Marker
        Tool-frame points, passed on to the POE model.
    """

    rows: tuple[DHRow, ...]
    convention: Convention = "standard"
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = "robot"
    markers: tuple[Marker, ...] = ()

    def __post_init__(self) -> None:
        if self.convention not in _CONVENTIONS:
            raise ModelError(f"unknown DH convention {self.convention!r}; expected standard "
                             "or modified")
        rows = tuple(self.rows)
        if not rows:
            raise ModelError("a DH table needs at least one row")
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "markers", tuple(self.markers))
        for k in ("base", "tool"):
            T = np.array(getattr(self, k), dtype=float)
            if T.shape != (4, 4):
                raise ModelError(f"DH {k} must be a 4x4 pose, got shape {T.shape}")
            T.setflags(write=False)
            object.__setattr__(self, k, T)
        if self.convention != "standard" and any(r.beta is not None for r in rows):
            raise ModelError("a Hayati row (beta) needs the standard convention")

    @property
    def n_joints(self) -> int:
        return len(self.rows)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(r.name or f"j{i + 1}" for i, r in enumerate(self.rows))

    def to_model(self, name: str | None = None) -> RobotModel:
        """The equivalent POE :class:`RobotModel` (see :func:`dh_to_model`)."""
        return dh_to_model(self, name=name)

    @classmethod
    def from_arrays(cls, *, a: ArrayLike, alpha: ArrayLike, d: ArrayLike,
                    theta_offset: ArrayLike | None = None, types: Sequence[str] | None = None,
                    names: Sequence[str] | None = None,
                    limits: Sequence[tuple[float, float] | None] | None = None,
                    **kw: Any) -> DHTable:
        """A table from per-row parameter arrays (metres, radians)."""
        a, alpha, d = (np.asarray(x, float).ravel() for x in (a, alpha, d))
        n = len(a)
        th = np.zeros(n) if theta_offset is None else np.asarray(theta_offset, float).ravel()
        if not (len(alpha) == len(d) == len(th) == n):
            raise ModelError("DH parameter arrays must all have the same length")
        types = types or ["revolute"] * n
        names = names or [None] * n
        limits = limits or [None] * n
        rows = tuple(DHRow(a[i], alpha[i], d[i], th[i], types[i], names[i], limits[i])
                     for i in range(n))
        return cls(rows, **kw)


# -- direct DH kinematics ---------------------------------------------------------------
def dh_link_transform(row: DHRow, q: ArrayLike, convention: Convention) -> np.ndarray:
    """The link transform ``A_i(q)`` as one closed-form matrix, shape ``q.shape + (4, 4)``.

    Standard: ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (then ``Ry(beta)`` for a Hayati row);
    modified: ``Rx(alpha) Tx(a) Rz(theta) Tz(d)``.
    """
    q = np.asarray(q, float)
    if row.type == "revolute":
        theta, d = q + row.theta_offset, np.full_like(q, row.d)
    else:
        theta, d = np.full_like(q, row.theta_offset), q + row.d
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(row.alpha), np.sin(row.alpha)
    a = row.a
    A = np.zeros(q.shape + (4, 4))
    if convention == "standard":
        A[..., 0, :] = np.stack([ct, -st * ca, st * sa, a * ct], axis=-1)
        A[..., 1, :] = np.stack([st, ct * ca, -ct * sa, a * st], axis=-1)
        A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = sa, ca, d
    elif convention == "modified":
        A[..., 0, 0], A[..., 0, 1], A[..., 0, 3] = ct, -st, a
        A[..., 1, :] = np.stack([st * ca, ct * ca, np.full_like(q, -sa), -sa * d], axis=-1)
        A[..., 2, :] = np.stack([st * sa, ct * sa, np.full_like(q, ca), ca * d], axis=-1)
    else:
        raise ModelError(f"unknown DH convention {convention!r}")
    A[..., 3, 3] = 1.0
    if row.beta is not None:
        cb, sb = np.cos(row.beta), np.sin(row.beta)
        A = A @ np.array([[cb, 0, sb, 0], [0, 1, 0, 0], [-sb, 0, cb, 0], [0, 0, 0, 1.0]])
    return A


def dh_forward_kinematics(table: DHTable, q: ArrayLike) -> np.ndarray:
    """``base A_1(q_1) ... A_n(q_n) tool`` by plain matrix products, shape ``(..., 4, 4)``.

    Independent of the POE code; used to check :func:`dh_to_model`.

    Parameters
    ----------
    q : array_like, shape (..., n)
    """
    q = np.asarray(q, float)
    if q.ndim == 0 or q.shape[-1] != table.n_joints:
        raise DataError(f"expected {table.n_joints} joint values, got shape {q.shape}")
    T = np.broadcast_to(table.base, q.shape[:-1] + (4, 4))
    for i, row in enumerate(table.rows):
        T = T @ dh_link_transform(row, q[..., i], table.convention)
    return T @ table.tool


def _tx_rx(a: float, alpha: float) -> np.ndarray:
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array([[1, 0, 0, a], [0, ca, -sa, 0], [0, sa, ca, 0], [0, 0, 0, 1]], float)


def dh_to_model(table: DHTable, *, name: str | None = None) -> RobotModel:
    """The POE model of a DH table (eq 10 with ``M = base A_1(0) ... A_n(0) tool``).

    Returns a model with zero joint offsets and identity measurement-frame base whose
    :func:`poecal.forward_kinematics` equals :func:`dh_forward_kinematics`.
    """
    T = np.array(table.base)
    joints = []
    z_rot = np.array([0, 0, 1, 0, 0, 0], float)
    z_lin = np.array([0, 0, 0, 0, 0, 1], float)
    for i, row in enumerate(table.rows):
        J = T if table.convention == "standard" else T @ _tx_rx(row.a, row.alpha)
        S = se3.adjoint(J) @ (z_rot if row.type == "revolute" else z_lin)
        jname = table.joint_names[i]
        if row.type == "revolute":
            S[3:] -= S[:3] * (S[:3] @ S[3:])  # clear round-off pitch (|w.v| ~ 1e-17)
        joints.append(Joint(jname, row.type, S, 0.0, row.limits, row.max_speed))
        T = T @ dh_link_transform(row, 0.0, table.convention)
    return RobotModel(tuple(joints), T @ table.tool, name=name or table.name,
                      markers=table.markers)


# -- file format ------------------------------------------------------------------------
def load_dh(path: str | os.PathLike) -> DHTable:
    """Read a DH table file (schema in the module docstring)."""
    return table_from_dict(read_document(path), source=os.fspath(path),
                           default_name=Path(path).stem)


def dump_dh(table: DHTable, path: str | os.PathLike, *, units: Mapping[str, str] | None = None,
            inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write a DH table file atomically (JSON if ``.json``, else YAML)."""
    require_path(path)
    return write_document(table_to_dict(table, units=units), path, inputs=inputs)


def table_from_dict(doc: Any, *, source: str = "<dh>", default_name: str = "robot") -> DHTable:
    """Build a :class:`DHTable` from a parsed ``dh: 1`` document."""
    r = Reader(source)
    d = r.mapping(doc, None)
    r.keys(d, None, required=("dh", "convention", "rows"), optional=_TOP_KEYS)
    if d["dh"] != 1 or isinstance(d["dh"], bool):
        raise r.error(f"unsupported DH format version {d['dh']!r}; this poecal reads 1", "dh")
    if d["convention"] not in _CONVENTIONS:
        raise r.error(f"unknown convention {d['convention']!r}; expected standard or modified "
                      "(Craig)", "convention")
    units = r.units(d.get("units"))
    if not isinstance(d["rows"], list) or not d["rows"]:
        raise r.error("expected a non-empty list of rows", "rows")
    rows = []
    for i, spec in enumerate(d["rows"]):
        w = f"rows[{i}]"
        s = r.mapping(spec, w)
        r.keys(s, w, required=("a", "alpha", "d"), optional=_ROW_KEYS)
        jtype = s.get("type", "revolute")
        if jtype not in ("revolute", "prismatic"):
            raise r.error(f"unknown row type {jtype!r}; expected revolute or prismatic",
                          f"{w}.type")
        name = r.string(s["name"], f"{w}.name") if "name" in s else None
        scale = functools.partial(units.to_si, prismatic=jtype == "prismatic")
        lim = r.limits(s["limits"], f"{w}.limits", scale) if "limits" in s else None
        rows.append(DHRow(
            a=float(units.to_length(r.number(s["a"], f"{w}.a"))),
            alpha=units.to_angle(r.number(s["alpha"], f"{w}.alpha")),
            d=float(units.to_length(r.number(s["d"], f"{w}.d"))),
            theta_offset=units.to_angle(r.number(s.get("theta_offset", 0.0),
                                                 f"{w}.theta_offset")),
            type=jtype, name=name, limits=lim,
            beta=units.to_angle(r.number(s["beta"], f"{w}.beta")) if "beta" in s else None,
            max_speed=max_speed_from_spec(r, s, f"{w}.max_speed", scale)))
    names = [rw.name or f"j{i + 1}" for i, rw in enumerate(rows)]  # DHTable.joint_names
    for i, n in enumerate(names):
        w = f"rows[{i}].name"
        if names.index(n) != i:
            k = names.index(n)
            also = f"rows[{k}]" + ("" if rows[k].name else f", which is unnamed: j{k + 1}")
            raise r.error(f"duplicate joint name {n!r} (also {also})", w)
        problem = joint_name_problem(n, i)
        if problem:
            raise r.error(problem, w)
    base = r.pose(d["base"], "base", units) if "base" in d else np.eye(4)
    tool = r.pose(d["tool"], "tool", units) if "tool" in d else np.eye(4)
    markers = markers_from_spec(r, d.get("markers"), units)
    name = r.string(d["name"], "name") if "name" in d else default_name
    if d["convention"] != "standard" and any(rw.beta is not None for rw in rows):
        raise r.error("beta (a Hayati row) needs convention: standard", "rows")
    return DHTable(tuple(rows), d["convention"], base, tool, name, markers)


def table_to_dict(table: DHTable, *, units: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The table as a plain dict of the ``dh: 1`` schema."""
    u = Reader("<units>").units(dict(units)) if units is not None else Units()
    out: dict[str, Any] = {"dh": 1, "name": table.name, "convention": table.convention}
    if not u.is_si:
        out["units"] = u.as_dict()
    rows = []
    for row in table.rows:
        spec: dict[str, Any] = {}
        if row.name:
            spec["name"] = row.name
        if row.type != "revolute":
            spec["type"] = row.type
        spec["a"] = float(u.from_length(row.a))
        spec["alpha"] = u.from_angle(row.alpha)
        spec["d"] = float(u.from_length(row.d))
        spec["theta_offset"] = u.from_angle(row.theta_offset)
        if row.beta is not None:
            spec["beta"] = u.from_angle(row.beta)
        if row.limits is not None:
            spec["limits"] = [u.from_si(x, prismatic=row.type == "prismatic")
                              for x in row.limits]
        if row.max_speed is not None:
            spec["max_speed"] = u.from_si(row.max_speed, prismatic=row.type == "prismatic")
        rows.append(spec)
    out["rows"] = rows
    if not np.array_equal(table.base, np.eye(4)):
        out["base"] = pose_to_spec(table.base, u)
    if not np.array_equal(table.tool, np.eye(4)):
        out["tool"] = pose_to_spec(table.tool, u)
    if table.markers:
        out["markers"] = markers_to_spec(table.markers, u)
    return out
