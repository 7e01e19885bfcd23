"""Parameter blocks: the composable pieces of the parameter vector.

A calibration's parameter vector is the concatenation of blocks.  Each block
knows its size, a label for every entry (for reports and for describing
unidentifiable directions), the Jacobian columns it contributes, and how to
apply an increment to a model (a retraction that keeps the model valid).  New
error sources -- joint compliance, gear harmonics -- are new blocks: they only
need :meth:`Block.twist_columns` (how the world-frame tool twist moves per unit
parameter) and :meth:`Block.apply`.

Columns are world-frame spatial twists ``dT T^{-1}`` per unit parameter,
``(6, size, N)`` (batch-last, see :mod:`poecal.kinematics.batch`), ordered
``(omega, v)``; :mod:`poecal.calibration.identification.residuals`
turns them into rotation and position rows.

Blocks
------
* :class:`JointOffsets` -- ``dx_i`` of eq 18; columns ``r_k`` of eq 21.
* :class:`JointAxes` -- the minimal, constraint-preserving screw update: 4 per
  revolute or helical axis (two tilts, two shifts of the line), 2 per prismatic
  direction (two tilts).  A perturbed screw is ``Ad_{exp(xi)} A``, so revolute
  stays revolute (``|omega| = 1``, ``omega . v = 0``), helical keeps its pitch
  and prismatic stays prismatic (``omega = 0``).  Column: ``Ad_{P_{k-1}} xi -
  Ad_{P_k} xi``, from ``exp(Ad_X A t) = X exp(A t) X^{-1}``.
* :class:`RawScrews` -- the paper's ``dA_i`` (6 per joint, eq 22) with the
  constraints re-imposed after each step.
* :class:`ToolFrame` -- ``M <- M exp(delta)``, ``delta`` a tool-frame twist.
* :class:`BaseFrame` -- ``base <- exp(delta) base``, ``delta`` a world twist.
* :class:`Markers` -- tool-frame coordinates of the non-fixed markers.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from poecal.data.kinds.base import RowMap
from poecal.kinematics.cache import per_model
from poecal.kinematics.data import ChainState
from poecal.kinematics.model import RobotModel
from poecal.lie import se3
from poecal.lie.vectors import cross, perpendicular_basis

__all__ = [
    "Block",
    "JointOffsets",
    "JointAxes",
    "RawScrews",
    "ToolFrame",
    "BaseFrame",
    "Markers",
    "hold_priorities",
    "apply_step",
]

_AXES = "xyz"


def _fmt(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:+.2f}" for x in v) + ")"


def _axis_labels(joint_type: str, a: np.ndarray, b: np.ndarray) -> tuple[str, ...]:
    a_, b_ = _fmt(a.round(2)), _fmt(b.round(2))
    if joint_type == "prismatic":
        return (f"direction tilt about {a_} (rad)", f"direction tilt about {b_} (rad)")
    return (f"axis tilt about {a_} (rad)", f"axis tilt about {b_} (rad)",
            f"axis shift along {a_} (m)", f"axis shift along {b_} (m)")


def _generators(screw: np.ndarray, joint_type: str,
                ref_axis: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Twists that move a joint's screw axis without changing its type, shape ``(6, g)``.

    Revolute/helical (g = 4): rotations about ``a`` and ``b`` through the axis
    point ``p = omega x v`` and translations along ``a`` and ``b``, with ``a, b``
    perpendicular to the axis (:func:`poecal.lie.vectors.perpendicular_basis`, oriented
    after ``ref_axis``).  Prismatic (g = 2): rotations of the direction about ``a``
    and ``b``.  The other two motions (about and along the axis) leave the line
    unchanged and so are not parameters.  Also returns ``a`` and ``b``.
    """
    if joint_type == "prismatic":
        a, b = perpendicular_basis(screw[3:], ref_axis)
        G = np.zeros((6, 2))
        G[:3, 0], G[:3, 1] = a, b
        return G, a, b
    w = screw[:3]
    p = cross(w, screw[3:])
    a, b = perpendicular_basis(w, ref_axis)
    G = np.zeros((6, 4))
    G[:3, 0], G[3:, 0] = a, cross(p, a)
    G[:3, 1], G[3:, 1] = b, cross(p, b)
    G[3:, 2] = a
    G[3:, 3] = b
    return G, a, b


@per_model
def _reference_labels(reference: RobotModel) -> tuple[tuple[str, ...], ...]:
    """Labels of every joint's axis generators, from the reference (starting) model.

    The labels name directions of the reference axes, so they stay the same
    while the solver moves the axes; cached because the model is immutable.
    """
    out = []
    for j in reference.joints:
        _, a, b = _generators(j.screw, j.type, None)
        out.append(tuple(f"joint {j.name}: {s}" for s in _axis_labels(j.type, a, b)))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class Block:
    """Base class of a parameter block (see module docstring)."""

    name: str
    labels: tuple[str, ...]
    units: tuple[str, ...]

    #: When data cannot separate parameters, those of the block with the higher
    #: priority are held at their starting value first: a joint axis keeps its
    #: nominal geometry and the catch-all frames (tool, markers) absorb the rest.
    hold_priority = 1.0

    @property
    def size(self) -> int:
        return len(self.labels)

    def twist_columns(self, st: ChainState) -> np.ndarray | None:
        """World-frame tool twist per unit parameter, ``(6, size, N)``."""
        raise NotImplementedError

    def marker_columns(self, st: ChainState, marker: np.ndarray) -> np.ndarray | None:
        """Direct derivative of measured marker positions ``(3, size, N)``, or None."""
        return None

    def row_columns(self, rows: RowMap) -> np.ndarray | None:
        """Direct derivative of the scaled residual rows, ``(size, k, N)``, or None: for
        parameters of the instrument rather than of the chain (a camera's intrinsics,
        :class:`~poecal.calibration.identification.camera.Intrinsics`)."""
        return None

    def prefix_terms(self, model: RobotModel) -> tuple | None:
        """The columns as ``sum_c coef_c Ad_{P_c} G`` of constant generators, or None.

        ``(start, G, ((coef, key), ...))`` per group of columns from ``start``
        (within the block), ``G`` ``(6, g)`` and ``key`` a pose of the chain: a
        prefix index, ``"tool"`` or ``"world"`` (:mod:`poecal.calibration.identification.rows`).
        Must equal :meth:`twist_columns` at ``model``; None: use that instead.
        """
        return None

    def values(self, model: RobotModel) -> np.ndarray:
        """The parameters' values in ``model``, shape ``(size,)``.

        Blocks whose parameters are deviations from the starting model (axes,
        tool, base) are 0 at every model; offsets and markers have values of their own.
        """
        return np.zeros(self.size)

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        raise NotImplementedError


@dataclass(frozen=True, eq=False)
class JointOffsets(Block):
    """Joint zero offsets ``dx_i`` (eq 18); column ``r_k`` of eq 21."""

    hold_priority = 3.0
    joints: tuple[int, ...] = ()

    @classmethod
    def build(cls, model: RobotModel, joints: tuple[int, ...] | None = None) -> JointOffsets:
        idx = tuple(range(model.n_joints)) if joints is None else tuple(joints)
        labels = tuple(f"joint {model.joints[i].name}: zero offset "
                       f"({'m' if model.joints[i].type == 'prismatic' else 'rad'})" for i in idx)
        units = tuple("m" if model.joints[i].type == "prismatic" else "rad" for i in idx)
        return cls("joint offsets", labels, units, idx)

    def twist_columns(self, st: ChainState) -> np.ndarray:
        return st.joint_twists(self.joints)

    def prefix_terms(self, model: RobotModel) -> tuple:
        S = model.screws
        return tuple((k, S[i][:, None], ((1.0, i),)) for k, i in enumerate(self.joints))

    def values(self, model: RobotModel) -> np.ndarray:
        return model.offsets[list(self.joints)]

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        off = np.array(model.offsets)
        off[list(self.joints)] += delta
        return model.with_offsets(off)


@dataclass(frozen=True, eq=False)
class JointAxes(Block):
    """Minimal screw-axis parameters (4 per revolute/helical, 2 per prismatic joint)."""

    hold_priority = 10.0
    joints: tuple[int, ...] = ()
    generators: tuple[np.ndarray, ...] = ()

    @classmethod
    def build(cls, model: RobotModel, joints: tuple[int, ...] | None = None, *,
              reference: RobotModel | None = None) -> JointAxes:
        """Generators at ``model``'s axes, oriented after ``reference``'s (default ``model``)."""
        idx = tuple(range(model.n_joints)) if joints is None else tuple(joints)
        ref = model if reference is None else reference
        ref_labels = _reference_labels(ref)
        labels: list[str] = []
        units: list[str] = []
        gens = []
        for i in idx:
            j = model.joints[i]
            G, _, _ = _generators(j.screw, j.type, ref.joints[i].axis)
            gens.append(G)
            labels += ref_labels[i]
            units += ["rad" if "tilt" in s else "m" for s in ref_labels[i]]
        return cls("joint axes", tuple(labels), tuple(units), idx, tuple(gens))

    def twist_columns(self, st: ChainState) -> np.ndarray:
        # Column block of joint i is Ad_{P_i} G_i - Ad_{P_{i+1}} G_i.  Each prefix
        # pose is applied once, to the generators of both joints that use it.
        gen = dict(zip(self.joints, self.generators))
        out = {i: 0.0 for i in self.joints}
        for k in range(st.model.n_joints + 1):
            before, after = gen.get(k), gen.get(k - 1)
            if before is None and after is None:
                continue
            parts = [g for g in (before, after) if g is not None]
            A = st.ad_prefix(k, np.hstack(parts))
            if before is not None:
                out[k] = out[k] + A[:, : before.shape[1]]
            if after is not None:
                out[k - 1] = out[k - 1] - A[:, A.shape[1] - after.shape[1]:]
        return np.concatenate([out[i] for i in self.joints], axis=1)

    def prefix_terms(self, model: RobotModel) -> tuple:
        out, start = [], 0
        for i, G in zip(self.joints, self.generators):
            out.append((start, G, ((1.0, i), (-1.0, i + 1))))
            start += G.shape[1]
        return tuple(out)

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        xi = np.zeros((len(self.joints), 6))
        pos = 0
        for k, G in enumerate(self.generators):
            g = G.shape[1]
            xi[k] = G @ delta[pos : pos + g]
            pos += g
        screws = np.array(model.screws)
        idx = list(self.joints)
        screws[idx] = np.einsum("kij,kj->ki", se3.adjoint(se3.exp(xi)), screws[idx])
        return _with_projected_screws(model, screws)


def apply_step(model: RobotModel, blocks: tuple[Block, ...], dp: np.ndarray) -> RobotModel:
    """``model`` with the step ``dp`` (the blocks' parameters, concatenated) retracted."""
    pos = 0
    for b in blocks:
        model = b.apply(model, dp[pos : pos + b.size])
        pos += b.size
    return model


def hold_priorities(blocks: tuple[Block, ...]) -> np.ndarray:
    """Each parameter's :attr:`Block.hold_priority`, concatenated over ``blocks``."""
    return np.concatenate([np.full(b.size, b.hold_priority) for b in blocks])


def _with_projected_screws(model: RobotModel, screws: np.ndarray) -> RobotModel:
    """Re-impose each joint's constraint (|omega| = 1, pitch kept; prismatic omega = 0)."""
    out = []
    for j, s in zip(model.joints, screws):
        s = np.array(s)
        if j.type == "prismatic":
            s[:3] = 0.0
            s[3:] /= np.linalg.norm(s[3:])
        else:
            n = np.linalg.norm(s[:3])
            s /= n  # the pitch omega.v / |omega|^2 is scale invariant
            w = s[:3]
            pitch = 0.0 if j.type == "revolute" else j.pitch
            s[3:] += (pitch - w @ s[3:]) * w
        out.append(dataclasses.replace(j, screw=s))
    return model.replace(joints=tuple(out))


@dataclass(frozen=True, eq=False)
class RawScrews(Block):
    """The paper's raw screw increments ``dA_i`` (eq 18, 22): 6 per joint.

    Redundant by construction (the constraints remove 2 per revolute joint and
    4 per prismatic joint, the joint offsets duplicate more); use with the
    rank-revealing solver, which never moves unidentifiable directions.
    """

    hold_priority = 10.0
    joints: tuple[int, ...] = ()

    @classmethod
    def build(cls, model: RobotModel, joints: tuple[int, ...] | None = None) -> RawScrews:
        idx = tuple(range(model.n_joints)) if joints is None else tuple(joints)
        labels = tuple(f"joint {model.joints[i].name}: d{c}" for i in idx
                       for c in ("wx", "wy", "wz", "vx", "vy", "vz"))
        units = tuple(u for _ in idx for u in ("1", "1", "1", "m", "m", "m"))
        return cls("raw screws", labels, units, idx)

    def twist_columns(self, st: ChainState) -> np.ndarray:
        S = st.model.screws
        t = st.t
        cols = []
        for i in self.joints:
            Q = t[i, :, None, None] * se3.left_jacobian(S[i] * t[i, :, None])  # eq 22
            Ad = se3.adjoint(st.poses(i))
            cols.append(np.moveaxis(Ad @ Q, 0, -1))
        return np.concatenate(cols, axis=1)

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        screws = np.array(model.screws)
        for k, i in enumerate(self.joints):
            screws[i] += delta[6 * k : 6 * k + 6]
        return _with_projected_screws(model, screws)


_TWIST_LABELS = tuple(f"rotation about {a}" for a in _AXES) + tuple(f"position {a}" for a in _AXES)
_TWIST_UNITS = ("rad", "rad", "rad", "m", "m", "m")
_EYE6 = np.eye(6)
_EYE6.setflags(write=False)


@dataclass(frozen=True, eq=False)
class ToolFrame(Block):
    """Tool frame ``M <- M exp(delta)``, ``delta`` in tool-frame axes (6)."""

    @classmethod
    def build(cls, model: RobotModel) -> ToolFrame:
        return cls("tool frame", tuple(f"tool: {s} (tool frame)" for s in _TWIST_LABELS),
                   _TWIST_UNITS)

    def twist_columns(self, st: ChainState) -> np.ndarray:
        return st.adjoint_tool()

    def prefix_terms(self, model: RobotModel) -> tuple:
        return ((0, _EYE6, ((1.0, "tool"),)),)

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        return model.replace(home=model.home @ se3.exp(delta))


@dataclass(frozen=True, eq=False)
class BaseFrame(Block):
    """Robot base in the measurement frame, ``base <- exp(delta) base`` (6)."""

    hold_priority = 5.0

    @classmethod
    def build(cls, model: RobotModel) -> BaseFrame:
        return cls("base frame", tuple(f"base: {s} (measurement frame)" for s in _TWIST_LABELS),
                   _TWIST_UNITS)

    def twist_columns(self, st: ChainState) -> np.ndarray:
        return np.broadcast_to(np.eye(6)[:, :, None], (6, 6, st.n_configurations))

    def prefix_terms(self, model: RobotModel) -> tuple:
        return ((0, _EYE6, ((1.0, "world"),)),)

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        return model.replace(base=se3.exp(delta) @ model.base)


@dataclass(frozen=True, eq=False)
class Markers(Block):
    """Tool-frame coordinates of the markers not marked ``fixed`` (3 each, metres)."""

    markers: tuple[int, ...] = ()

    @classmethod
    def build(cls, model: RobotModel, markers: tuple[int, ...] | None = None) -> Markers:
        idx = (tuple(i for i, m in enumerate(model.markers) if not m.fixed)
               if markers is None else tuple(markers))
        labels = tuple(f"marker {model.markers[i].name}: {a} (tool frame, m)"
                       for i in idx for a in _AXES)
        return cls("markers", labels, ("m",) * len(labels), idx)

    def twist_columns(self, st: ChainState) -> None:
        return None

    def marker_columns(self, st: ChainState, marker: np.ndarray) -> np.ndarray:
        out = np.zeros((3, self.size, st.n_configurations))
        R = st.T[:, :3]
        for k, i in enumerate(self.markers):
            rows = marker == i
            out[:, 3 * k : 3 * k + 3, rows] = R[:, :, rows]
        return out

    def values(self, model: RobotModel) -> np.ndarray:
        return np.array([model.markers[i].position for i in self.markers]).reshape(-1)

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        pos = {model.markers[i].name: model.markers[i].position + delta[3 * k : 3 * k + 3]
               for k, i in enumerate(self.markers)}
        return model.with_markers(pos)
