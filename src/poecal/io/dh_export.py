"""POE -> DH: tables (modified, standard, Hayati) with base and tool frames that reproduce a model.

The table types, their kinematics and their file format are in :mod:`poecal.io.dh`;
this module goes the other way, from a POE model to a table, and checks the table
against the model's forward kinematics before returning it.

Every table is built from one set of frames on the joint axes at ``q = 0`` (the
model's joint offsets folded into ``theta_offset``/``d``, its measurement-frame
``base`` into the table's base): frame ``i`` sits on axis ``i`` with ``x_i`` along the
common normal to axis ``i + 1``; for parallel axes the origin is level with the
previous one (``d = 0``); a prismatic axis passes through the next revolute axis'
point, or the previous one's if none follows (its position does not change the
kinematics).

* ``modified`` (Craig): those frames themselves.
* ``standard``: frame ``i`` on axis ``i + 1`` at the foot of the same common normal.
* ``hayati``: standard, except that a revolute row whose axis and the next are within
  :data:`HAYATI_BELOW_DEG` of parallel (the next may be prismatic) uses the
  Hayati-Mooring parameters
  ``Rz(theta) Tx(a) Rx(alpha) Ry(beta)`` (``d = 0``): frame ``i`` is where axis ``i + 1``
  crosses the plane of frame ``i - 1`` normal to axis ``i``, which stays near the robot
  however parallel the axes are.

Nearly parallel axes make the DH and MDH ``d`` (and ``a``) blow up -- the DH
singularity the POE formula avoids; :func:`blown_up_joints` names the rows whose
``d`` or ``a`` is beyond the robot's reach.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from poecal.errors import ModelError
from poecal.io._warnings import warn_joint_errors_dropped
from poecal.io.dh import DHRow, DHTable, dh_forward_kinematics, dh_link_transform
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations
from poecal.lie import se3, so3
from poecal.lie.vectors import perpendicular_basis

__all__ = ["model_to_dh", "table_deviation", "blown_up_joints", "HAYATI_BELOW_DEG"]

#: Consecutive revolute axes closer than this to parallel get a Hayati row (degrees).
HAYATI_BELOW_DEG = 5.0
Style = Literal["modified", "standard", "hayati"]


def _perp_unit(v: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to unit ``v``: ``hint`` made perpendicular if it can be."""
    h = hint - (hint @ v) * v
    if np.linalg.norm(h) > 1e-9:
        return h / np.linalg.norm(h)
    return perpendicular_basis(v)[0]


def _frame(x: np.ndarray, z: np.ndarray, o: np.ndarray) -> np.ndarray:
    F = np.eye(4)
    F[:3, 0], F[:3, 1], F[:3, 2], F[:3, 3] = x, np.cross(z, x), z, o
    return F


def _axes(m: RobotModel) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """World-frame direction and a point of every joint axis at ``q = 0``."""
    screws = m.screws @ se3.adjoint(m.base).T
    z = [s[3:] if j.type == "prismatic" else s[:3] for j, s in zip(m.joints, screws)]
    z = [v / np.linalg.norm(v) for v in z]
    pts = [None if j.type == "prismatic" else np.cross(s[:3], s[3:]) / (s[:3] @ s[:3])
           for j, s in zip(m.joints, screws)]
    # A prismatic axis may pass anywhere: through the next revolute axis (so the two meet
    # and their common normal stays put), at its point nearest the previous axis point,
    # else through the previous axis point.
    for i, j in enumerate(m.joints):
        if j.type == "prismatic":
            prev = pts[i - 1] if i else m.base[:3, 3].copy()
            k = next((k for k in range(i + 1, len(pts)) if pts[k] is not None), None)
            pts[i] = prev if k is None else pts[k] + ((prev - pts[k]) @ z[k]) * z[k]
    return z, pts


def _axis_frames(m: RobotModel) -> list[np.ndarray]:
    """The modified-DH frames (module docstring), world frame, one per joint."""
    z, pts = _axes(m)
    n = m.n_joints
    frames = []
    prev_origin, prev_x = m.base[:3, 3], m.base[:3, 0]
    for i in range(n):
        zi, pi = z[i], pts[i]
        if i + 1 < n:
            zj, pj = z[i + 1], pts[i + 1]
            c = np.cross(zi, zj)
            if np.linalg.norm(c) > 1e-9:  # skew or intersecting: the common normal
                w0 = pi - pj
                b = zi @ zj
                si = (b * (zj @ w0) - (zi @ w0)) / (1.0 - b * b)
                o = pi + si * zi
                gap = pj + (zj @ (o - pj)) * zj - o
                x = gap / np.linalg.norm(gap) if np.linalg.norm(gap) > 1e-12 else \
                    c / np.linalg.norm(c)
            else:  # parallel: level with the previous origin
                o = pi + (zi @ (prev_origin - pi)) * zi
                x = _perp_unit(zi, (pj - o) if np.linalg.norm(np.cross(pj - o, zi)) > 1e-12
                               else prev_x)
        else:
            o = pi + (zi @ (prev_origin - pi)) * zi
            x = _perp_unit(zi, prev_x)
        frames.append(_frame(x, zi, o))
        prev_origin, prev_x = o, x
    return frames


def _mdh_row(X: np.ndarray) -> tuple[float, float, float, float]:
    """``(a, alpha, d, theta)`` of ``X = Rx(alpha) Tx(a) Rz(theta) Tz(d)``."""
    R, t = X[:3, :3], X[:3, 3]
    alpha = float(np.arctan2(-R[1, 2], R[2, 2]))
    theta = float(np.arctan2(-R[0, 1], R[0, 0]))
    return float(t[0]), alpha, float(-np.sin(alpha) * t[1] + np.cos(alpha) * t[2]), theta


def _sdh_row(X: np.ndarray) -> tuple[float, float, float, float]:
    """``(a, alpha, d, theta)`` of ``X = Rz(theta) Tz(d) Tx(a) Rx(alpha)``."""
    R, t = X[:3, :3], X[:3, 3]
    theta = float(np.arctan2(R[1, 0], R[0, 0]))
    alpha = float(np.arctan2(R[2, 1], R[2, 2]))
    return float(t[0] * np.cos(theta) + t[1] * np.sin(theta)), alpha, float(t[2]), theta


def _hayati_row(P: np.ndarray, z_next: np.ndarray, p_next: np.ndarray
                ) -> tuple[float, float, float, float]:
    """``(a, alpha, beta, theta)`` from frame ``P`` (on axis i) to the next axis' frame."""
    e, o = P[:3, 2], P[:3, 3]
    c = p_next + ((o - p_next) @ e) / (z_next @ e) * z_next  # axis i+1 meets P's x-y plane
    cx, cy, _ = P[:3, :3].T @ (c - o)
    theta = float(np.arctan2(cy, cx))
    u = so3.exp(np.array([0, 0, -theta])) @ P[:3, :3].T @ z_next
    beta = float(np.arcsin(np.clip(u[0], -1.0, 1.0)))
    return float(np.hypot(cx, cy)), float(np.arctan2(-u[1], u[2])), beta, theta


def _clean(x: float) -> float:
    return x + 0.0  # no "-0.0" in files


def model_to_dh(model: RobotModel, *, convention: Style = "modified", tol: float = 1e-9,
                hayati_below_deg: float = HAYATI_BELOW_DEG) -> DHTable:
    """A DH table with base and tool frames that reproduces ``model``'s FK (world frame).

    Parameters
    ----------
    convention : {"modified", "standard", "hayati"}
        Modified DH (Craig), standard DH, or standard DH with Hayati rows for nearly
        parallel consecutive revolute axes (see the module docstring).
    tol : float
        The table is checked against the model at random configurations; a mismatch
        above ``tol`` (relative to the reach) raises.

    Notes
    -----
    A table describes the geometry only: a model's non-zero joint errors
    (compliance, transmission harmonics) are dropped with an
    :class:`~poecal.io.ExportWarning`, and the table reproduces the model without them.

    Raises
    ------
    ModelError
        For helical joints, which DH cannot describe, or a table that does not
        reproduce the model.
    """
    for j in model.joints:
        if j.type == "helical":
            raise ModelError(f"joint {j.name!r} is helical: DH tables describe only revolute "
                             "and prismatic joints", source=model.name)
    if convention not in ("modified", "standard", "hayati"):
        raise ModelError(f"unknown DH convention {convention!r}; expected modified, standard "
                         "or hayati")
    warn_joint_errors_dropped(model, "a DH table")
    model = model.replace(joint_errors=None)  # what a table carries
    m = model.with_offsets_folded()
    F = _axis_frames(m)
    n = m.n_joints
    rows: list[DHRow] = []
    if convention == "modified":
        base = F[0]  # DH frame 0 coincides with frame 1 at q = 0
        for j, prev, cur in zip(m.joints, [F[0]] + F[:-1], F):
            a, alpha, d, theta = _mdh_row(se3.inverse(prev) @ cur)
            rows.append(DHRow(_clean(a), _clean(alpha), _clean(d), _clean(theta), j.type,
                              j.name, j.limits, max_speed=j.max_speed))
        last = F[-1]
    else:
        z, pts = _axes(m)
        # DH frame 0: on axis 1, at its point nearest the base origin (MDH's frame 1 is at
        # the common normal to axis 2, far away when the two are nearly parallel); then
        # standard frame i on axis i+1, at the foot of the common normal from axis i
        o0 = m.base[:3, 3]
        p0 = pts[0] if pts[0] is not None else o0
        S = [_frame(F[0][:3, 0], z[0], p0 + ((o0 - p0) @ z[0]) * z[0])] + [
            _frame(F[i][:3, 0], z[i + 1],
                             F[i][:3, 3] + _mdh_row(se3.inverse(F[i]) @ F[i + 1])[0]
                             * F[i][:3, 0]) for i in range(n - 1)] + [F[-1]]
        limit = np.cos(np.deg2rad(hayati_below_deg))
        P = S[0]
        for i, j in enumerate(m.joints):
            parallel = (convention == "hayati" and i + 1 < n and j.type == "revolute"
                        and abs(z[i] @ z[i + 1]) > limit)
            if parallel:
                a, alpha, beta, theta = _hayati_row(P, z[i + 1], pts[i + 1])
                row = DHRow(_clean(a), _clean(alpha), 0.0, _clean(theta), j.type, j.name,
                            j.limits, beta=_clean(beta), max_speed=j.max_speed)
                P = P @ dh_link_transform(row, 0.0, "standard")
            else:
                a, alpha, d, theta = _sdh_row(se3.inverse(P) @ S[i + 1])
                row = DHRow(_clean(a), _clean(alpha), _clean(d), _clean(theta), j.type, j.name,
                            j.limits, max_speed=j.max_speed)
                P = S[i + 1]
            rows.append(row)
        base, last = S[0], P
    table = DHTable(tuple(rows), "modified" if convention == "modified" else "standard",
                    base=base, tool=se3.inverse(last) @ m.base @ m.home, name=model.name,
                    markers=model.markers)
    pos, rot = table_deviation(model, table)
    reach = 1.0 + _reach(model)
    if pos > tol * reach or rot > tol:
        raise ModelError(f"the DH table does not reproduce the model (max error {pos:.3g} m, "
                         f"{rot:.3g} rad); the axes may be too close to parallel for a DH "
                         "description", source=model.name)
    return table


def _reach(model: RobotModel) -> float:
    """A bound of the robot's size: the farthest axis point or tool origin from the base."""
    pts = [j.point for j in model.joints if j.type != "prismatic"] + [model.home[:3, 3]]
    return float(max(np.linalg.norm(p) for p in pts))


def table_deviation(model: RobotModel, table: DHTable, n: int = 64,
                    seed: int = 0) -> tuple[float, float]:
    """Worst position (m) and rotation (rad) difference of the table's FK from the model's
    (world frame) at ``n`` random configurations within the joint limits."""
    q = random_configurations(model, n, np.random.default_rng(seed))
    pos, rot = se3.distance(dh_forward_kinematics(table, q),
                            forward_kinematics(model, q, frame="world"))
    return float(pos.max()), float(rot.max())


def blown_up_joints(model: RobotModel, table: DHTable, factor: float = 2.0) -> list[str]:
    """Rows whose ``|d|`` or ``|a|`` exceed ``factor`` times the robot's reach (+0.1 m)."""
    limit = factor * _reach(model) + 0.1
    return [r.name or f"j{i + 1}" for i, r in enumerate(table.rows)
            if max(abs(r.d), abs(r.a)) > limit]
