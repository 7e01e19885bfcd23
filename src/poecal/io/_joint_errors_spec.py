"""The ``joint_errors:`` section of a poecal model file (schema and units in
:mod:`poecal.io.model_file`), read into and written from
:class:`~poecal.kinematics.joint_errors.JointErrors`."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from poecal.errors import ModelError
from poecal.io._schema import Reader, Units, floats
from poecal.kinematics.joint_errors import (
    LOAD_SOURCES,
    MAX_MASS_KG,
    STANDARD_GRAVITY,
    JointErrors,
    Load,
)
from poecal.kinematics.model import Joint

__all__ = ["joint_errors_from_spec", "joint_errors_to_spec"]

_KEYS = ("gravity", "load_source", "loads", "joints")
_LOAD_KEYS = ("name", "mass", "joint", "point")
_ENTRY_KEYS = ("compliance", "harmonics")
_WHERE = "joint_errors"


def _scale(units: Units, joint: Joint, *, to_si: bool):
    """A joint's own unit (like its offset): angle for rotations, length for prismatic."""
    f = units.to_si if to_si else units.from_si
    return functools.partial(f, prismatic=joint.type == "prismatic")


def joint_errors_from_spec(r: Reader, spec: Any, joints: Sequence[Joint],
                           units: Units) -> JointErrors:
    """The :class:`JointErrors` of a ``joint_errors:`` mapping for the chain ``joints``."""
    d = r.mapping(spec, _WHERE)
    r.keys(d, _WHERE, optional=_KEYS)
    names = [j.name for j in joints]
    gravity = (r.vector(d["gravity"], 3, f"{_WHERE}.gravity") if "gravity" in d
               else np.array([0.0, 0.0, -STANDARD_GRAVITY]))
    loads_doc = d.get("loads", [])
    if not isinstance(loads_doc, list):
        raise r.error("expected a list of loads {name, mass, joint, point}", f"{_WHERE}.loads")
    loads = tuple(_load_from_spec(r, ld, f"{_WHERE}.loads[{i}]", names, units)
                  for i, ld in enumerate(loads_doc))
    source = d.get("load_source", "user" if loads else "none")
    if source not in LOAD_SOURCES:
        raise r.error(f"expected one of {', '.join(LOAD_SOURCES)}, got {source!r}",
                      f"{_WHERE}.load_source")
    compliance, harmonics = np.zeros(len(names)), np.zeros((len(names), 4))
    entries = r.mapping(d["joints"], f"{_WHERE}.joints") if "joints" in d else {}
    for key, entry in entries.items():
        where = f"{_WHERE}.joints.{key}"
        if str(key) not in names:
            raise r.error(f"no joint named {str(key)!r} in the chain; its joints: "
                          f"{', '.join(names)}", where)
        k = names.index(str(key))
        e = r.mapping(entry, where)
        r.keys(e, where, optional=_ENTRY_KEYS)
        to_si = _scale(units, joints[k], to_si=True)
        if "compliance" in e:
            compliance[k] = to_si(r.number(e["compliance"], f"{where}.compliance"))
        if "harmonics" in e:
            h = e["harmonics"]
            if not isinstance(h, (list, tuple)) or len(h) not in (2, 4):
                raise r.error("expected a list of 2 numbers [a1, b1] or 4 [a1, b1, a2, b2]",
                              f"{where}.harmonics")
            harmonics[k, :len(h)] = [to_si(x) for x in r.vector(h, len(h), f"{where}.harmonics")]
    try:
        return JointErrors(compliance, harmonics, loads, gravity, source)
    except ModelError as e:  # should not happen after the checks above
        raise r.error(e.message, e.where or _WHERE) from None


def _load_from_spec(r: Reader, spec: Any, where: str, names: list[str], units: Units) -> Load:
    d = r.mapping(spec, where)
    r.keys(d, where, required=_LOAD_KEYS)
    name = r.string(d["name"], f"{where}.name")
    mass = r.number(d["mass"], f"{where}.mass")
    if not 0.0 < mass <= MAX_MASS_KG:
        raise r.error(f"mass must be positive and at most {MAX_MASS_KG:g} kg, got {mass:g}",
                      f"{where}.mass")
    joint = d["joint"]
    if not isinstance(joint, str) or joint not in names:
        raise r.error(f"expected the name of a joint of the chain ({', '.join(names)}), "
                      f"got {joint!r}", f"{where}.joint")
    point = units.to_length(r.vector(d["point"], 3, f"{where}.point"))
    return Load(name, mass, point, names.index(joint))


def joint_errors_to_spec(je: JointErrors, joints: Sequence[Joint], units: Units
                         ) -> dict[str, Any]:
    """The ``joint_errors:`` mapping of :func:`joint_errors_from_spec` (lossless in SI):
    gravity and load source always, loads if any, joints with a non-zero value only."""
    out: dict[str, Any] = {"gravity": floats(je.gravity), "load_source": je.load_source}
    if je.loads:
        out["loads"] = [{"name": ld.name, "mass": ld.mass_kg, "joint": joints[ld.joint].name,
                         "point": floats(units.from_length(ld.point))} for ld in je.loads]
    entries: dict[str, Any] = {}
    for k, j in enumerate(joints):
        to_file = _scale(units, j, to_si=False)
        entry: dict[str, Any] = {}
        if je.compliance[k] != 0.0:
            entry["compliance"] = to_file(je.compliance[k]) + 0.0
        h = je.harmonics[k]
        if np.any(h != 0.0):
            h = h if np.any(h[2:] != 0.0) else h[:2]
            entry["harmonics"] = [to_file(x) + 0.0 for x in h]
        if entry:
            entries[j.name] = entry
    if entries:
        out["joints"] = entries
    return out
