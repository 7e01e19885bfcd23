"""POE -> DH: a modified-DH (Craig) table with base and tool frames that reproduces a model.

The table types, their kinematics and their file format are in :mod:`poecal.io.dh`;
this module goes the other way, from a POE model to a table, and checks the table
against the model's forward kinematics before returning it.
"""

from __future__ import annotations

import numpy as np

from poecal.errors import ModelError
from poecal.io.dh import DHRow, DHTable, dh_forward_kinematics
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.model import RobotModel
from poecal.lie import se3
from poecal.lie.vectors import perpendicular_basis

__all__ = ["model_to_dh"]

def _perp_unit(v: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to unit ``v``: ``hint`` made perpendicular if it can be."""
    h = hint - (hint @ v) * v
    if np.linalg.norm(h) > 1e-9:
        return h / np.linalg.norm(h)
    return perpendicular_basis(v)[0]


def model_to_dh(model: RobotModel, *, tol: float = 1e-9) -> DHTable:
    """A modified-DH (Craig) table with base and tool that reproduces ``model``'s FK.

    Every chain of revolute and prismatic joints has one: at ``q = 0`` frame ``i``
    sits on joint axis ``i`` with ``x_i`` along the common normal to axis ``i + 1``;
    for parallel axes the origin is taken level with the previous one (``d = 0``),
    a prismatic axis is placed through the previous joint's origin (its position
    does not change the kinematics).  The model's joint offsets are folded into
    ``theta_offset``/``d`` and its measurement-frame ``base`` into the table's base.
    Nearly parallel axes give large ``d`` and ``a`` values: the DH singularity the
    POE formula avoids.  The result is checked against the model at random
    configurations; a mismatch above ``tol`` (relative to the reach) raises.

    Raises
    ------
    ModelError
        For helical joints, which DH cannot describe.
    """
    for j in model.joints:
        if j.type == "helical":
            raise ModelError(f"joint {j.name!r} is helical: DH tables describe only revolute "
                             "and prismatic joints", source=model.name)
    m = model.with_offsets_folded()
    n = m.n_joints
    Ad_base = se3.adjoint(m.base)
    screws = m.screws @ Ad_base.T  # world-frame screws at q = 0
    z = [s[3:] if j.type == "prismatic" else s[:3] for j, s in zip(m.joints, screws)]
    z = [v / np.linalg.norm(v) for v in z]
    pts: list[np.ndarray] = []
    for j, s in zip(m.joints, screws):
        if j.type == "prismatic":
            pts.append(pts[-1] if pts else m.base[:3, 3].copy())
        else:
            pts.append(np.cross(s[:3], s[3:]) / (s[:3] @ s[:3]))
    origins: list[np.ndarray] = []
    xs: list[np.ndarray] = []
    prev_origin = m.base[:3, 3]
    prev_x = m.base[:3, 0]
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
                foot = pj + (zj @ (o - pj)) * zj
                gap = foot - o
                x = gap / np.linalg.norm(gap) if np.linalg.norm(gap) > 1e-12 else \
                    c / np.linalg.norm(c)
            else:  # parallel: level with the previous origin
                o = pi + (zi @ (prev_origin - pi)) * zi
                x = _perp_unit(zi, (pj - o) if np.linalg.norm(np.cross(pj - o, zi)) > 1e-12
                               else prev_x)
        else:
            o = pi + (zi @ (prev_origin - pi)) * zi
            x = _perp_unit(zi, prev_x)
        origins.append(o)
        xs.append(x)
        prev_origin, prev_x = o, x
    frames = []
    for i in range(n):
        F = np.eye(4)
        F[:3, 0], F[:3, 2] = xs[i], z[i]
        F[:3, 1] = np.cross(z[i], xs[i])
        F[:3, 3] = origins[i]
        frames.append(F)
    rows = []
    prev = frames[0]  # DH frame 0 coincides with frame 1 at q = 0
    for j, F in zip(m.joints, frames):
        X = se3.inverse(prev) @ F
        R, t = X[:3, :3], X[:3, 3]
        alpha = float(np.arctan2(-R[1, 2], R[2, 2]))
        theta = float(np.arctan2(-R[0, 1], R[0, 0]))
        a = float(t[0])
        d = float(-np.sin(alpha) * t[1] + np.cos(alpha) * t[2])
        rows.append(DHRow(a=a + 0.0, alpha=alpha + 0.0, d=d + 0.0, theta_offset=theta + 0.0,
                          type=j.type, name=j.name, limits=j.limits))  # + 0.0: no "-0.0"
        prev = F
    table = DHTable(tuple(rows), "modified", base=frames[0],
                    tool=se3.inverse(frames[-1]) @ m.base @ m.home, name=model.name,
                    markers=model.markers)
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, size=(64, n))
    ref = forward_kinematics(model, q, frame="world")
    got = dh_forward_kinematics(table, q)
    reach = 1.0 + float(np.abs(ref[:, :3, 3]).max())
    err = float(np.abs(got - ref).max())
    if err > tol * reach:
        raise ModelError(f"the DH table does not reproduce the model (max error {err:.3g}); "
                         "the axes may be too close to parallel for a DH description",
                         source=model.name)
    return table
