"""Parameter blocks beyond geometry: joint compliance and gear transmission error.

Both change the joint variable that the geometry sees
(:mod:`poecal.kinematics.joint_errors`), so their columns are joint ``i``'s
offset column ``Ad_{prefix_i} A_i`` (eq 21) times the derivative of ``t_i``:

* :class:`Compliance` -- ``dt_i / dc_i = tau_i(q)``, the gravity torque;
* :class:`Harmonics` -- ``dt_i / da1_i = sin q_i``, ``cos q_i``, ``sin 2q_i``, ``cos 2q_i``.

The torques do not depend on the compliance, so these columns are exact.  The
geometric blocks' columns leave out the (second-order) change of the torques
with the geometry.  Load helpers: :func:`with_unit_load` (a 1 kg load at the
wrist centre, when neither the URDF nor the user gives masses) and
:func:`with_payload`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.parameters import Block
from poecal.errors import ModelError
from poecal.kinematics.checks import require_model
from poecal.kinematics.data import ChainState
from poecal.kinematics.joint_errors import HARMONIC_LABELS, JointErrors, Load, frozen_array
from poecal.kinematics.joints import harmonic_terms, torques_at
from poecal.kinematics.model import RobotModel

__all__ = ["Compliance", "Harmonics", "TERMS", "compliance_joints", "harmonic_joints",
           "with_joint_errors", "with_unit_load", "with_payload", "with_gravity", "wrist_centre",
           "torque_spans", "GRAVITY_RANGE", "require_gravity", "MIN_LOAD_KG", "require_loads"]

#: The terms ``--terms`` and ``--select`` know.
TERMS = ("compliance", "harmonics1", "harmonics2")

#: A joint whose gravity torque varies by less than this fraction of the largest
#: variation over the data is not given a compliance (it cannot be told from an offset).
TORQUE_SPAN_RTOL = 1e-3
#: The gravity magnitudes (m/s^2) a compliance fit takes: 0.1 to 100 covers every
#: planet and centrifuge a robot works in; 0 leaves no torque to bend the joints (the
#: compliances would silently drop out) and 1e-30 makes them 1e24 times too large.
GRAVITY_RANGE = (0.1, 100.0)
#: The lightest load (kg; the loads' total in a model, each ``--payload``) a compliance
#: fit takes.  A gram 1 m out turns even a soft joint (1e-3 rad per N m: a stiffness of
#: 1000 N m/rad, below any robot arm's) by 1e-5 rad, which moves a tool 1 m away by
#: 10 µm, a tracker's noise: lighter loads bend no joint measurably, so their compliance
#: is not identifiable.  Far lighter, the fit goes wrong without a word: at 1e-300 kg the
#: compliance columns underflow and the term silently drops out; at 1e-30 kg the
#: coefficients come out 1e30 times too large (as with a gravity of 1e-30 m/s^2).
MIN_LOAD_KG = 1e-3


def require_gravity(model: RobotModel) -> None:
    """Refuse (ModelError) a gravity vector of ``model`` whose magnitude is outside
    :data:`GRAVITY_RANGE`, when compliance terms are asked for."""
    je = model.joint_errors
    g = np.asarray(je.gravity if je is not None else JointErrors().gravity, dtype=float)
    size = float(np.linalg.norm(g))
    lo, hi = GRAVITY_RANGE
    if not lo <= size <= hi:
        raise ModelError(f"compliance terms need a gravity vector of {lo:g} to {hi:g} m/s^2, "
                         f"got {g.tolist()} ({size:.3g} m/s^2); give it in m/s^2, robot base "
                         "frame (--gravity 0,0,-9.81; Python: with_gravity(model, (0, 0, "
                         "-9.81)))", source=model.name, where="gravity")


def require_loads(model: RobotModel) -> None:
    """Refuse (ModelError) loads of ``model`` that weigh less than :data:`MIN_LOAD_KG` in
    all, when compliance terms are asked for (no loads at all: the unit load is used)."""
    je = model.joint_errors
    loads = je.loads if je is not None else ()
    total = float(sum(ld.mass_kg for ld in loads))
    if loads and total < MIN_LOAD_KG:
        names = ", ".join(f"{ld.name!r} ({ld.mass_kg:.3g} kg)" for ld in loads)
        raise ModelError(f"compliance terms need loads of at least {MIN_LOAD_KG:g} kg in all "
                         f"(a lighter load bends no joint measurably, so its compliance is "
                         f"not identifiable), got {total:.3g} kg: {names}; give the load in "
                         "kg (--payload KG@X,Y,Z; Python: with_payload(model, kg, point))",
                         source=model.name, where="loads")


def with_joint_errors(model: RobotModel) -> RobotModel:
    """``model`` (checked: a RobotModel) with a (zero) :class:`JointErrors` if it had none."""
    require_model(model)
    if model.joint_errors is not None:
        return model
    return model.replace(joint_errors=JointErrors.zeros(model.n_joints))


def wrist_centre(model: RobotModel) -> np.ndarray:
    """The wrist centre at home (base frame, m): nearest point to the last three axes.

    When the last three joints are not revolute axes that (nearly, within 5 cm)
    meet, the tool origin is used instead.
    """
    tool = np.array(model.home[:3, 3])
    last = [j for j in model.joints[-3:] if j.type != "prismatic"]
    if model.n_joints < 3 or len(last) < 3:
        return tool
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for j in last:
        Pj = np.eye(3) - np.outer(j.axis, j.axis)
        A += Pj
        b += Pj @ j.point
    if np.linalg.cond(A) > 1e6:
        return tool
    c = np.linalg.solve(A, b)
    far = max(np.linalg.norm((np.eye(3) - np.outer(j.axis, j.axis)) @ (c - j.point))
              for j in last)
    return c if far < 0.05 else tool


def with_unit_load(model: RobotModel) -> RobotModel:
    """``model`` with a 1 kg load at the wrist centre if it has no loads (``load_source='unit'``).

    The compliances then absorb the real mass: ``c_i`` is in rad per (N m of a
    1 kg wrist load), not a physical stiffness.
    """
    model = with_joint_errors(model)
    if model.joint_errors.loads:
        return model
    load = Load("unit load at the wrist centre", 1.0, wrist_centre(model), model.n_joints - 1)
    return model.replace(joint_errors=model.joint_errors.replace(loads=(load,),
                                                                 load_source="unit"))


def with_payload(model: RobotModel, mass_kg: float, tool_point: np.ndarray,
                 name: str = "payload") -> RobotModel:
    """``model`` with a point mass at ``tool_point`` (tool frame, m) on the last body.

    A unit-load default is replaced; URDF or earlier user loads are kept.
    """
    model = with_joint_errors(model)
    je = model.joint_errors
    p = frozen_array(tool_point, (3,), f"load {name!r} point (tool frame)")
    point = model.home[:3, :3] @ p + model.home[:3, 3]
    keep = () if je.load_source == "unit" else je.loads
    source = "user" if je.load_source in ("none", "unit") else je.load_source
    load = Load(name, mass_kg, point, model.n_joints - 1)
    return model.replace(joint_errors=je.replace(loads=keep + (load,), load_source=source))


def with_gravity(model: RobotModel, gravity: np.ndarray) -> RobotModel:
    """``model`` with the gravity vector ``gravity`` (m/s^2, robot base frame)."""
    model = with_joint_errors(model)
    return model.replace(joint_errors=model.joint_errors.replace(gravity=gravity))


def torque_spans(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """Range (max - min) of each joint's gravity torque over configurations ``q``."""
    return np.ptp(torques_at(model, np.asarray(q, dtype=float)), axis=1)


def compliance_joints(model: RobotModel, q: np.ndarray) -> tuple[int, ...]:
    """Joints whose gravity torque varies over ``q``: the default compliant joints."""
    span = torque_spans(model, q)
    if span.max(initial=0.0) <= 0.0:
        return ()
    return tuple(int(i) for i in np.flatnonzero(span > TORQUE_SPAN_RTOL * span.max()))


def harmonic_joints(model: RobotModel) -> tuple[int, ...]:
    """Joints with a transmission error: the revolute and helical ones."""
    return tuple(i for i, j in enumerate(model.joints) if j.type != "prismatic")


@dataclass(frozen=True, eq=False)
class Compliance(Block):
    """Joint compliances ``c_i`` under gravity (one per listed joint)."""

    hold_priority = 20.0
    joints: tuple[int, ...] = ()

    @classmethod
    def build(cls, model: RobotModel, joints: tuple[int, ...]) -> Compliance:
        if model.joint_errors is None or not model.joint_errors.loads:
            raise ModelError("compliance needs loads (URDF inertials, --payload or the "
                             "unit load)", source=model.name)
        require_loads(model)
        unit = model.joint_errors.load_source == "unit"
        per = "per (N m of the unit load)" if unit else "per N m"
        units = tuple("m/N" if model.joints[i].type == "prismatic" else "rad/(N m)"
                      for i in joints)
        labels = tuple(f"joint {model.joints[i].name}: compliance "
                       f"({'m per N' if u == 'm/N' else 'rad ' + per})"
                       for i, u in zip(joints, units))
        return cls("compliance", labels, units, tuple(joints))

    def twist_columns(self, st: ChainState) -> np.ndarray:
        # At zero compliance the chain did not need the torques: one more pass.
        tau = torques_at(st.model, st.q) if st.torques is None else st.torques
        idx = list(self.joints)
        return st.joint_twists(self.joints) * tau[idx][None]

    def values(self, model: RobotModel) -> np.ndarray:
        return with_joint_errors(model).joint_errors.compliance[list(self.joints)]

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        model = with_joint_errors(model)
        c = np.array(model.joint_errors.compliance)
        c[list(self.joints)] += delta
        return model.replace(joint_errors=model.joint_errors.replace(compliance=c))


@dataclass(frozen=True, eq=False)
class Harmonics(Block):
    """Transmission-error harmonics ``(a1, b1[, a2, b2])`` of the listed joints."""

    hold_priority = 20.0
    joints: tuple[int, ...] = ()
    order: int = 1

    @classmethod
    def build(cls, model: RobotModel, joints: tuple[int, ...], order: int) -> Harmonics:
        if order not in (1, 2):
            raise ModelError(f"harmonic order must be 1 or 2, got {order!r}")
        labels = tuple(f"joint {model.joints[i].name}: transmission error {h} (rad)"
                       for i in joints for h in HARMONIC_LABELS[: 2 * order])
        return cls("transmission error", labels, ("rad",) * len(labels), tuple(joints), order)

    def twist_columns(self, st: ChainState) -> np.ndarray:
        k = 2 * self.order
        idx = list(self.joints)
        H = harmonic_terms(st.q[:, idx].T)[:k]  # (k, j, N)
        cols = st.joint_twists(self.joints)[:, :, None, :] * np.moveaxis(H, 0, 1)[None]
        return cols.reshape(6, len(idx) * k, -1)

    def values(self, model: RobotModel) -> np.ndarray:
        H = with_joint_errors(model).joint_errors.harmonics
        return H[list(self.joints), : 2 * self.order].reshape(-1)

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        model = with_joint_errors(model)
        H = np.array(model.joint_errors.harmonics)
        H[list(self.joints), : 2 * self.order] += delta.reshape(len(self.joints), 2 * self.order)
        return model.replace(joint_errors=model.joint_errors.replace(harmonics=H))
