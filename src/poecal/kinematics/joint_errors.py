"""Non-geometric joint errors: compliance under gravity and gear transmission error.

The paper's model (eq 10) is purely geometric.  On a real arm the joint angle
that the geometry sees is not the encoder reading plus a constant offset: the
joint bends under the gravity torque it carries and the gears add an error that
repeats with the joint's own angle.  poecal models both as a correction of the
joint variable,

    t_i = q_i + o_i + c_i tau_i(q) + a1_i sin q_i + b1_i cos q_i + a2_i sin 2 q_i + b2_i cos 2 q_i,

with ``q_i`` the reading, ``o_i`` the zero offset, ``c_i`` the joint compliance
(rad per N m; m per N for a prismatic joint), ``tau_i(q)`` the gravity torque
about joint ``i`` (N m; N for prismatic) and ``(a1, b1, a2, b2)`` the first and
second harmonics of the transmission error (rad; revolute and helical joints).
The harmonics are in the reading ``q_i``, so they stay independent of ``o_i``.

Gravity torques come from point loads (:class:`Load`): a mass riding on the
body moved by joint ``joint`` (and every joint before it), at a point given in
the robot base frame at home (``t = 0``).  With the gravity vector ``g`` (base
frame, m/s^2), a load's wrench is ``W = (c x F, F)``, ``F = m g``, ``c`` its
current position, and ``tau_i`` is the pairing ``xi_i . W`` of joint ``i``'s
current screw ``xi_i`` with the wrenches of all loads it carries (for a revolute
joint ``omega . ((c - p) x F)``).  Torques are evaluated at the geometric joint
variables ``q + o`` (first order: deflections are ~1e-4 rad).

This module only holds the data; :mod:`poecal.kinematics.joints` evaluates it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import ModelError

__all__ = ["Load", "JointErrors", "frozen_array", "STANDARD_GRAVITY", "LOAD_SOURCES",
           "HARMONIC_LABELS", "MAX_MASS_KG"]

STANDARD_GRAVITY = 9.80665  # m/s^2
LOAD_SOURCES = ("none", "urdf", "user", "unit")
MAX_MASS_KG = 1e6  # a heavier load is an error
MAX_LENGTH_M = 1e3  # a load point farther from the base is an error (units, typos)
MAX_GRAVITY = 1e3  # m/s^2
HARMONIC_LABELS = ("sin q", "cos q", "sin 2q", "cos 2q")


def frozen_array(a: ArrayLike, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``a`` as a read-only float array of ``shape`` with finite entries, or a ModelError
    naming ``what`` (the one check of the model's arrays; :mod:`poecal.kinematics.model`
    uses it too)."""
    try:
        arr = np.array(a, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"expected numbers, got {a!r}", where=what) from None
    if arr.shape != shape:
        raise ModelError(f"expected shape {shape}, got {arr.shape}", where=what)
    if not np.all(np.isfinite(arr)):
        raise ModelError("contains NaN or infinity", where=what)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Load:
    """A point mass carried by the chain.

    Attributes
    ----------
    name : str
    mass_kg : float
        Positive, kilograms (a unit load has mass 1).
    point : ndarray, shape (3,)
        Centre of mass in the robot base frame at home (``q + o = 0``), metres.
    joint : int
        0-based index of the joint whose body carries it: joints ``0 .. joint``
        move it and feel its weight.
    """

    name: str
    mass_kg: float
    point: np.ndarray
    joint: int

    def __post_init__(self) -> None:
        where = f"load {self.name!r}"
        try:
            m = float(self.mass_kg)
        except (TypeError, ValueError):
            raise ModelError(f"mass must be a number (kg), got {self.mass_kg!r}",
                             where=where) from None
        if not np.isfinite(m) or m <= 0 or m > MAX_MASS_KG:
            raise ModelError(f"mass must be positive and at most 1e6 kg, got "
                             f"{self.mass_kg!r}", where=where)
        object.__setattr__(self, "mass_kg", m)
        point = frozen_array(self.point, (3,), f"{where} point")
        if np.abs(point).max() > MAX_LENGTH_M:
            raise ModelError(f"point {point.tolist()} is more than {MAX_LENGTH_M:g} m from the "
                             "base: not a point of a robot (a unit mix-up?)", where=where)
        object.__setattr__(self, "point", point)
        if not isinstance(self.joint, (int, np.integer)) or isinstance(self.joint, bool):
            raise ModelError(f"joint must be an index, got {self.joint!r}", where=where)
        object.__setattr__(self, "joint", int(self.joint))


@dataclass(frozen=True, eq=False)
class JointErrors:
    """Compliance and transmission-error coefficients of every joint (module docstring).

    Attributes
    ----------
    compliance : ndarray, shape (n,)
        ``c_i``: rad per N m (m per N for prismatic joints).
    harmonics : ndarray, shape (n, 4)
        ``(a1, b1, a2, b2)`` per joint, rad (0 for prismatic joints).
    loads : tuple of Load
        The masses whose weight bends the joints.
    gravity : ndarray, shape (3,)
        Gravity in the robot base frame, m/s^2 (default ``(0, 0, -9.80665)``).
    load_source : {"none", "urdf", "user", "unit"}
        Where the loads came from: the URDF's ``<inertial>`` data, the user
        (``--payload`` or the model file), or the unit load at the wrist centre.
    """

    compliance: np.ndarray
    harmonics: np.ndarray
    loads: tuple[Load, ...] = ()
    gravity: np.ndarray = (0.0, 0.0, -STANDARD_GRAVITY)  # type: ignore[assignment]
    load_source: str = "none"

    def __post_init__(self) -> None:
        c = frozen_array(self.compliance, np.shape(self.compliance), "joint_errors compliance")
        if c.ndim != 1:
            raise ModelError("compliance must be one number per joint", where="joint_errors")
        object.__setattr__(self, "compliance", c)
        object.__setattr__(self, "harmonics",
                           frozen_array(self.harmonics, (c.size, 4), "joint_errors harmonics"))
        g = frozen_array(self.gravity, (3,), "joint_errors gravity")
        if np.linalg.norm(g) > MAX_GRAVITY:
            raise ModelError(f"gravity {g.tolist()} is stronger than {MAX_GRAVITY:g} m/s^2 "
                             "(expected about 9.81)", where="joint_errors gravity")
        object.__setattr__(self, "gravity", g)
        loads = tuple(self.loads)
        for ld in loads:
            if not isinstance(ld, Load):
                raise ModelError(f"expected Load, got {type(ld).__name__}", where="joint_errors")
            if not 0 <= ld.joint < c.size:
                raise ModelError(f"load {ld.name!r} rides on joint index {ld.joint}, "
                                 f"outside 0..{c.size - 1}", where="joint_errors")
        object.__setattr__(self, "loads", loads)
        if self.load_source not in LOAD_SOURCES:
            raise ModelError(f"load_source must be one of {', '.join(LOAD_SOURCES)}, "
                             f"got {self.load_source!r}", where="joint_errors")

    @classmethod
    def zeros(cls, n: int, **fields) -> JointErrors:
        return cls(np.zeros(n), np.zeros((n, 4)), **fields)

    @property
    def n_joints(self) -> int:
        return int(self.compliance.size)

    @property
    def has_harmonics(self) -> bool:
        return bool(np.any(self.harmonics != 0.0))

    @property
    def is_zero(self) -> bool:
        """No correction at all: FK equals the geometric model's."""
        return not np.any(self.compliance != 0.0) and not self.has_harmonics

    def replace(self, **changes) -> JointErrors:
        return dataclasses.replace(self, **changes)
