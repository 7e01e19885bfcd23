"""The immutable robot model: joints with screw axes, home pose, markers, base.

The model is built once and never mutated (pinocchio's split of model and
per-evaluation data); algorithms are free functions of ``(model, q, ...)`` in
:mod:`poecal.kinematics.fk` and :mod:`poecal.kinematics.jacobian`.

Conventions
-----------
* Screws are ``(omega, v)`` in the robot base frame at the home configuration
  (the ``A_i`` of eq 10), lengths in metres, angles in radians.
* Revolute joint through point ``p`` along unit ``omega``: ``(omega, -omega x p)``.
  Helical joint with pitch ``h`` (metres per radian): ``(omega, -omega x p + h omega)``.
  Prismatic joint along unit ``u``: ``(0, u)``.
* ``f(q) = exp([S_1](q_1 + o_1)) ... exp([S_n](q_n + o_n)) M`` (eq 10), with
  ``o_i`` the joint zero offsets added to the readings.
* ``base`` is the robot base frame expressed in the measurement (world) frame,
  so a measured pose is predicted by ``base @ f(q)`` and a marker by
  ``base @ f(q) @ marker``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import ModelError
from poecal.kinematics.camera import Camera
from poecal.kinematics.joint_errors import JointErrors, frozen_array
from poecal.kinematics.stations import Station, rigid_pose
from poecal.kinematics.urdf_source import UrdfSource

__all__ = ["Joint", "Marker", "RobotModel", "JointType", "UrdfSource", "Station"]

JointType = Literal["revolute", "prismatic", "helical"]
_JOINT_TYPES = ("revolute", "prismatic", "helical")
_UNIT_TOL = 1e-9


def _unit(a: ArrayLike, what: str, *, normalize: bool) -> np.ndarray:
    arr = frozen_array(a, (3,), what)
    n = float(np.linalg.norm(arr))
    if n < 1e-12:
        raise ModelError("axis has zero length", where=what)
    if not normalize and abs(n - 1.0) > 1e-6:
        raise ModelError(
            f"axis must be a unit vector, |axis| = {n:.9g} (normalize it, or pass normalize=True)",
            where=what,
        )
    out = np.array(arr / n)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Joint:
    """One joint of a serial chain.

    Attributes
    ----------
    name : str
    type : {"revolute", "prismatic", "helical"}
    screw : ndarray, shape (6,)
        ``(omega, v)`` in the base frame at home (eq 10's ``A_i``).
    offset : float
        Joint zero offset added to the reading (rad, or m for prismatic).
    limits : tuple of float or None
        ``(lower, upper)`` of the joint reading, same units as the reading.
    max_speed : float or None
        The joint's speed limit (rad/s; m/s for prismatic), positive, or None if
        unknown: what a move takes (:mod:`poecal.calibration.planning.order`).
    """

    name: str
    type: JointType
    screw: np.ndarray
    offset: float = 0.0
    limits: tuple[float, float] | None = None
    max_speed: float | None = None

    def __post_init__(self) -> None:
        where = f"joint {self.name!r}"
        if self.type not in _JOINT_TYPES:
            raise ModelError(
                f"unknown joint type {self.type!r}; expected one of {', '.join(_JOINT_TYPES)}",
                where=where,
            )
        screw = frozen_array(self.screw, (6,), f"{where} screw")
        w, v = screw[:3], screw[3:]
        if self.type == "prismatic":
            if np.linalg.norm(w) > _UNIT_TOL:
                raise ModelError("a prismatic screw must have omega = 0", where=where)
            if abs(np.linalg.norm(v) - 1.0) > 1e-6:
                raise ModelError("a prismatic direction must be a unit vector", where=where)
        else:
            if abs(np.linalg.norm(w) - 1.0) > 1e-6:
                raise ModelError(
                    f"the axis must be a unit vector, |omega| = {np.linalg.norm(w):.9g}",
                    where=where,
                )
            if self.type == "revolute" and abs(float(w @ v)) > 1e-9:
                raise ModelError(
                    f"a revolute screw must have omega . v = 0 (pitch {float(w @ v):.3g});"
                    " use type 'helical' for a pitched joint",
                    where=where,
                )
        object.__setattr__(self, "screw", screw)
        off = float(self.offset)
        if not np.isfinite(off):
            raise ModelError("offset is NaN or infinite", where=where)
        object.__setattr__(self, "offset", off)
        if self.limits is not None:
            lo, hi = (float(x) for x in self.limits)
            if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
                raise ModelError(f"limits must be finite with lower <= upper, got {self.limits}",
                                 where=where)
            object.__setattr__(self, "limits", (lo, hi))
        if self.max_speed is not None:
            v = float(self.max_speed)
            if not (np.isfinite(v) and v > 0):
                raise ModelError(f"max_speed must be positive and finite, got {self.max_speed}",
                                 where=where)
            object.__setattr__(self, "max_speed", v)

    # -- constructors ------------------------------------------------------------------
    @classmethod
    def revolute(cls, name: str, axis: ArrayLike, point: ArrayLike = (0, 0, 0), *,
                 offset: float = 0.0, limits: tuple[float, float] | None = None,
                 normalize: bool = False, max_speed: float | None = None) -> Joint:
        """Revolute joint about unit ``axis`` through ``point`` (base frame, metres)."""
        w = _unit(axis, f"joint {name!r} axis", normalize=normalize)
        p = frozen_array(point, (3,), f"joint {name!r} point")
        return cls(name, "revolute", np.concatenate([w, -np.cross(w, p)]), offset, limits,
                   max_speed)

    @classmethod
    def prismatic(cls, name: str, axis: ArrayLike, *, offset: float = 0.0,
                  limits: tuple[float, float] | None = None, normalize: bool = False,
                  max_speed: float | None = None) -> Joint:
        """Prismatic joint translating along unit ``axis`` (base frame)."""
        u = _unit(axis, f"joint {name!r} axis", normalize=normalize)
        return cls(name, "prismatic", np.concatenate([np.zeros(3), u]), offset, limits,
                   max_speed)

    @classmethod
    def helical(cls, name: str, axis: ArrayLike, point: ArrayLike = (0, 0, 0), *,
                pitch: float, offset: float = 0.0,
                limits: tuple[float, float] | None = None, normalize: bool = False,
                max_speed: float | None = None) -> Joint:
        """Helical (screw) joint: rotation about ``axis`` with ``pitch`` metres per radian."""
        w = _unit(axis, f"joint {name!r} axis", normalize=normalize)
        p = frozen_array(point, (3,), f"joint {name!r} point")
        h = float(pitch)
        return cls(name, "helical", np.concatenate([w, -np.cross(w, p) + h * w]), offset, limits,
                   max_speed)

    @classmethod
    def from_screw(cls, name: str, screw: ArrayLike, *, type: JointType | None = None,
                   offset: float = 0.0, limits: tuple[float, float] | None = None,
                   max_speed: float | None = None) -> Joint:
        """Joint from a raw screw; the type is inferred when not given."""
        s = frozen_array(screw, (6,), f"joint {name!r} screw")
        if type is None:
            if np.linalg.norm(s[:3]) <= _UNIT_TOL:
                type = "prismatic"
            elif abs(float(s[:3] @ s[3:])) <= 1e-9:
                type = "revolute"
            else:
                type = "helical"
        return cls(name, type, s, offset, limits, max_speed)

    # -- derived quantities ------------------------------------------------------------
    @property
    def axis(self) -> np.ndarray:
        """Unit direction of the joint (omega, or v for prismatic), shape (3,)."""
        return self.screw[3:] if self.type == "prismatic" else self.screw[:3]

    @property
    def pitch(self) -> float:
        """``omega . v`` in metres per radian (0 for revolute, nan for prismatic)."""
        if self.type == "prismatic":
            return float("nan")
        return float(self.screw[:3] @ self.screw[3:])

    @property
    def point(self) -> np.ndarray:
        """Point on the axis nearest the base origin, ``omega x v`` (zeros for prismatic)."""
        if self.type == "prismatic":
            return np.zeros(3)
        return np.cross(self.screw[:3], self.screw[3:])

    def with_screw(self, screw: ArrayLike) -> Joint:
        return dataclasses.replace(self, screw=np.asarray(screw, dtype=float))


@dataclass(frozen=True, eq=False)
class Marker:
    """A point fixed in the tool frame (e.g. a laser-tracker reflector), metres.

    ``fixed`` markers are known exactly and never estimated by calibration.  ``normal``
    (optional, tool frame) is the unit direction the marker faces (a reflector's
    axis), normalized here, for a tracker's acceptance angle; None if unknown.
    """

    name: str
    position: np.ndarray
    fixed: bool = False
    normal: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "position",
                           frozen_array(self.position, (3,), f"marker {self.name!r}"))
        if self.normal is not None:
            nv = frozen_array(self.normal, (3,), f"marker {self.name!r} normal")
            if float(np.linalg.norm(nv)) < 1e-12:
                raise ModelError("the normal has zero length", where=f"marker {self.name!r}")
            unit = np.array(nv / np.linalg.norm(nv))
            unit.setflags(write=False)
            object.__setattr__(self, "normal", unit)


@dataclass(frozen=True, eq=False)
class RobotModel:
    """An open serial chain in product-of-exponentials form (eq 10).

    Attributes
    ----------
    joints : tuple of Joint
    home : ndarray, shape (4, 4)
        ``M``, the tool frame in the robot base frame at ``q + offset = 0``.
    name : str
    markers : tuple of Marker
    base : ndarray, shape (4, 4)
        Robot base frame in the measurement frame (identity by default).
    urdf : UrdfSource or None
        The URDF the chain came from, if it did: kept through calibration so that
        the calibrated model can be written back as that URDF.
    joint_errors : JointErrors or None
        Non-geometric joint errors (compliance, transmission error;
        :mod:`poecal.kinematics.joint_errors`), or None for a purely geometric model.
    stations : tuple of Station
        Instrument stations the robot was measured from
        (:mod:`poecal.kinematics.stations`); empty for one instrument placement.
    camera : Camera or None
        The camera of image-point data (:mod:`poecal.kinematics.camera`): its intrinsics,
        which a calibration from pixels uses and may refine; None without one.
    """

    joints: tuple[Joint, ...]
    home: np.ndarray
    name: str = "robot"
    markers: tuple[Marker, ...] = ()
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    urdf: UrdfSource | None = None
    joint_errors: JointErrors | None = None
    stations: tuple[Station, ...] = ()
    camera: Camera | None = None

    def __post_init__(self) -> None:
        joints = tuple(self.joints)
        if not joints:
            raise ModelError("a model needs at least one joint", source=self.name)
        for j in joints:
            if not isinstance(j, Joint):
                raise ModelError(f"expected Joint, got {type(j).__name__}", source=self.name)
        names = [j.name for j in joints]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ModelError(f"duplicate joint names {sorted(dup)}", source=self.name)
        markers = tuple(self.markers)
        mnames = [m.name for m in markers]
        mdup = {n for n in mnames if mnames.count(n) > 1}
        if mdup:
            raise ModelError(f"duplicate marker names {sorted(mdup)}", source=self.name)
        if self.urdf is not None and not isinstance(self.urdf, UrdfSource):
            raise ModelError(f"urdf must be a UrdfSource, got {type(self.urdf).__name__}",
                             source=self.name)
        je = self.joint_errors
        if je is not None:
            if not isinstance(je, JointErrors):
                raise ModelError(f"joint_errors must be JointErrors, got {type(je).__name__}",
                                 source=self.name)
            if je.n_joints != len(joints):
                raise ModelError(f"joint_errors has {je.n_joints} joints, the chain "
                                 f"{len(joints)}", source=self.name)
        stations = tuple(self.stations)
        if not all(isinstance(s, Station) for s in stations):
            raise ModelError("stations must be Station objects", source=self.name)
        snames = [s.name for s in stations]
        sdup = {n for n in snames if snames.count(n) > 1}
        if sdup:
            raise ModelError(f"duplicate station names {sorted(sdup)}", source=self.name)
        if self.camera is not None and not isinstance(self.camera, Camera):
            raise ModelError(f"camera must be a Camera, got {type(self.camera).__name__}",
                             source=self.name)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "markers", markers)
        object.__setattr__(self, "stations", stations)
        object.__setattr__(self, "home", rigid_pose(self.home, f"{self.name}: home"))
        object.__setattr__(self, "base", rigid_pose(self.base, f"{self.name}: base"))
        screws = np.array([j.screw for j in joints])
        offsets = np.array([j.offset for j in joints])
        screws.setflags(write=False)
        offsets.setflags(write=False)
        object.__setattr__(self, "_screws", screws)
        object.__setattr__(self, "_offsets", offsets)

    # -- array views -------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def screws(self) -> np.ndarray:
        """Space-frame screws ``A_i`` (eq 10), shape ``(n, 6)``."""
        return self._screws  # type: ignore[attr-defined]

    @property
    def body_screws(self) -> np.ndarray:
        """Body-frame screws ``B_i = Ad_{M^-1} A_i`` (eq 11), shape ``(n, 6)``."""
        from poecal.lie import se3

        return self.screws @ se3.adjoint(se3.inverse(self.home)).T

    @property
    def offsets(self) -> np.ndarray:
        """Joint zero offsets, shape ``(n,)``."""
        return self._offsets  # type: ignore[attr-defined]

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def joint_types(self) -> tuple[str, ...]:
        return tuple(j.type for j in self.joints)

    @property
    def prismatic(self) -> np.ndarray:
        """Which joints slide (values in m), shape ``(n,)`` of bool; the others (revolute,
        helical) turn (values in rad)."""
        return np.array([j.type == "prismatic" for j in self.joints], dtype=bool)

    @property
    def max_speeds(self) -> np.ndarray:
        """The joints' speed limits (rad/s; m/s prismatic), nan where unknown, shape ``(n,)``."""
        return np.array([np.nan if j.max_speed is None else j.max_speed for j in self.joints])

    @property
    def marker_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.markers)

    @property
    def marker_positions(self) -> np.ndarray:
        """Marker coordinates in the tool frame, shape ``(k, 3)``."""
        return np.array([m.position for m in self.markers]).reshape(-1, 3)

    @property
    def station_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.stations)

    def station_pose(self, name: str) -> np.ndarray | None:
        """The pose of station ``name`` in the measurement frame, or None if unknown."""
        for s in self.stations:
            if s.name == name:
                return s.pose
        return None

    def with_station_poses(self, poses: dict[str, ArrayLike]) -> RobotModel:
        """This model with the stations in ``poses`` set (added if new, in ``poses`` order)."""
        out = [Station(s.name, poses[s.name]) if s.name in poses else s for s in self.stations]
        out += [Station(n, T) for n, T in poses.items() if n not in self.station_names]
        return self.replace(stations=tuple(out))

    def marker(self, name: str) -> Marker:
        for m in self.markers:
            if m.name == name:
                return m
        raise ModelError(f"no marker named {name!r} (model has {list(self.marker_names)})",
                         source=self.name)

    # -- functional updates ------------------------------------------------------------
    def replace(self, **changes) -> RobotModel:
        """A copy with some fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def with_screws(self, screws: ArrayLike) -> RobotModel:
        screws = np.asarray(screws, dtype=float)
        return self.replace(joints=tuple(j.with_screw(s) for j, s in zip(self.joints, screws)))

    def with_offsets(self, offsets: ArrayLike) -> RobotModel:
        offsets = np.asarray(offsets, dtype=float)
        return self.replace(joints=tuple(dataclasses.replace(j, offset=float(o))
                                         for j, o in zip(self.joints, offsets)))

    def with_markers(self, positions: ArrayLike | dict[str, ArrayLike]) -> RobotModel:
        if isinstance(positions, dict):
            ms = tuple(dataclasses.replace(m, position=positions.get(m.name, m.position))
                       for m in self.markers)
        else:
            positions = np.asarray(positions, dtype=float).reshape(-1, 3)
            ms = tuple(dataclasses.replace(m, position=p) for m, p in zip(self.markers, positions))
        return self.replace(markers=ms)

    def with_offsets_folded(self) -> RobotModel:
        """Equivalent model with all joint offsets zero (eq 10 re-expressed).

        ``exp(S_k (q + o)) = exp(S_k q) exp(S_k o)`` and ``X exp(S) = exp(Ad_X S) X``
        move each offset into the screws after it and into ``M``.
        """
        from poecal.lie import se3

        screws = self.screws.copy()
        home = np.array(self.home)
        for k in range(self.n_joints - 1, -1, -1):
            E = se3.exp(screws[k] * self.offsets[k])
            screws[k + 1:] = screws[k + 1:] @ se3.adjoint(E).T
            home = E @ home
        # Limits apply to the readings, which do not change.
        joints = tuple(dataclasses.replace(j, screw=s, offset=0.0)
                       for j, s in zip(self.joints, screws))
        je = self.joint_errors
        if je is not None and je.loads:
            # Load points are given at t = 0, which moves with the offsets: carry
            # each to where the old chain put it at the new home (t = offsets).
            P = np.eye(4)
            at_home = []
            for k in range(self.n_joints):
                P = P @ se3.exp(self.screws[k] * self.offsets[k])
                at_home.append(np.array(P))
            loads = tuple(dataclasses.replace(ld, point=at_home[ld.joint][:3, :3] @ ld.point
                                              + at_home[ld.joint][:3, 3]) for ld in je.loads)
            je = je.replace(loads=loads)
        return self.replace(joints=joints, home=home, joint_errors=je)

    @property
    def is_geometric(self) -> bool:
        """True when the model has no non-geometric joint errors (or all are zero)."""
        return self.joint_errors is None or self.joint_errors.is_zero
