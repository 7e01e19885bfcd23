"""Forward kinematics of the POE chain (eq 10-11), batched over configurations.

``q`` has shape ``(..., n)``; results have the same leading dimensions.  The only
Python loops are over joints and over blocks of configurations; the arithmetic is
the batch-last kernels of :mod:`poecal.kinematics.batch`.  A single configuration
``(n,)`` of a geometric model takes the lean path of
:mod:`poecal.kinematics.single` instead (same result to round-off).
"""

from __future__ import annotations

import os
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics import batch
from poecal.kinematics.checks import (
    file_hint,
    require_array,
    require_choice,
    require_model,
    type_error,
)
from poecal.kinematics.joints import configuration_blocks, joint_variables
from poecal.kinematics.model import RobotModel
from poecal.kinematics.single import compiled_chain
from poecal.lie import se3

__all__ = [
    "joint_exponentials",
    "forward_kinematics",
    "forward_kinematics_body",
    "link_poses",
    "marker_positions",
    "check_joints",
]

Frame = Literal["base", "world"]
FRAMES = ("base", "world")


def check_joints(model: RobotModel, q: ArrayLike, what: str = "q") -> np.ndarray:
    """``q`` as a float array of shape ``(..., n)`` for ``model`` (checked: a RobotModel),
    or a TypeError (a file name where the joint values go) or a :class:`DataError`."""
    require_model(model)
    if not isinstance(q, np.ndarray) and (q is None or isinstance(q, (str, bytes, os.PathLike))):
        raise type_error(q, what, f"joint values, an array of shape (..., {model.n_joints})",
                         file_hint(q, "read it with poecal.load_joints({}, model)"))
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise DataError("joint values must be numbers", where=what) from None
    if q.ndim == 0 or q.shape[-1] != model.n_joints:
        raise DataError(
            f"expected {model.n_joints} joint values per configuration "
            f"({', '.join(model.joint_names)}), got shape {q.shape}",
            where=what,
        )
    return q


def joint_exponentials(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """``exp([S_i](q_i + o_i))`` for every joint, shape ``(..., n, 4, 4)``.

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (..., n)
        Joint readings (rad; m for prismatic joints).

    Returns
    -------
    ndarray, shape (..., n, 4, 4)
        Equal to ``se3.exp(model.screws * t[..., None])`` with ``t = q + model.offsets``
        plus the model's joint errors (:mod:`poecal.kinematics.joints`).
    """
    q = check_joints(model, q)
    qf = q.reshape(-1, model.n_joints)
    E = np.empty(qf.shape + (4, 4))
    for sl, t in configuration_blocks(model, qf):
        batch.write_poses(E[sl], batch.exponentials(model, t))
    return E.reshape(q.shape + (4, 4))


def link_poses(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """Partial products ``E_1 ... E_i`` for ``i = 1..n`` (base frame), ``(..., n, 4, 4)``."""
    q = check_joints(model, q)
    n = model.n_joints
    qf = q.reshape(-1, n)
    out = np.empty((qf.shape[0], n, 4, 4))
    prefixes = np.empty((n, 3, 4, batch.block_width(qf.shape[0])))
    for sl, t in configuration_blocks(model, qf):
        P = prefixes[..., : t.shape[1]]
        batch.chain(batch.exponentials(model, t), model.home, prefixes=P)
        batch.write_poses(out[sl], P)
    return out.reshape(q.shape[:-1] + (n, 4, 4))


def forward_kinematics(model: RobotModel, q: ArrayLike, *, frame: Frame = "base") -> np.ndarray:
    """Tool pose ``f(q) = exp([S_1](q_1+o_1)) ... exp([S_n](q_n+o_n)) M`` (eq 10).

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (..., n)
        Joint readings; the model's offsets (and joint errors, if any:
        :mod:`poecal.kinematics.joint_errors`) are added.
    frame : {"base", "world"}
        ``"base"``: in the robot base frame (eq 10).  ``"world"``: in the
        measurement frame, ``model.base @ f(q)``.

    Returns
    -------
    ndarray, shape (..., 4, 4)

    Examples
    --------
    >>> from poecal import robots
    >>> m = robots.load("elbow3r")
    >>> forward_kinematics(m, [0.0, 0.0, 0.0]).round(3)[:3, 3]
    array([2., 0., 0.])
    """
    q = check_joints(model, q)
    require_choice(frame, "frame", FRAMES)
    if q.ndim == 1:  # one configuration: the lean path (same result to round-off)
        chain = compiled_chain(model)
        if chain is not None:
            return chain.pose(q, world=frame == "world")
    qf = q.reshape(-1, model.n_joints)
    T = np.empty((qf.shape[0], 4, 4))
    for sl, t in configuration_blocks(model, qf):
        batch.write_poses(T[sl], batch.chain(batch.exponentials(model, t), model.home))
    T = T.reshape(q.shape[:-1] + (4, 4))
    return model.base @ T if frame == "world" else T


def forward_kinematics_body(model: RobotModel, q: ArrayLike, *,
                            frame: Frame = "base") -> np.ndarray:
    """Tool pose from the body form ``M exp([B_1] x_1) ... exp([B_n] x_n)`` (eq 11).

    Equal to :func:`forward_kinematics`; kept as an independent check of eq 11
    (plain batch-first matrix products, no shared kernel).
    """
    q = check_joints(model, q)
    require_choice(frame, "frame", FRAMES)
    t = joint_variables(model, q.reshape(-1, model.n_joints))[0].T.reshape(q.shape)
    B = model.body_screws
    T = np.broadcast_to(model.home, q.shape[:-1] + (4, 4)).copy()
    for i in range(model.n_joints):
        T = T @ se3.exp(B[i] * t[..., i : i + 1])
    return model.base @ T if frame == "world" else T


def marker_positions(model: RobotModel, q: ArrayLike, markers: ArrayLike | None = None, *,
                     frame: Frame = "base") -> np.ndarray:
    """Positions of tool-frame points ``f(q) @ marker``, shape ``(..., k, 3)``.

    Parameters
    ----------
    markers : array_like, shape (k, 3), optional
        Tool-frame points (m); the model's markers by default.
    """
    T = forward_kinematics(model, q, frame=frame)
    m = model.marker_positions if markers is None else require_array(  # kind and shape:
        markers, "markers", (None, 3), what="tool-frame points (m)",  # the values may be a
        hint="leave it out for the model's markers", finite=False)  # model's, checked later
    return np.einsum("...ij,kj->...ki", T[..., :3, :3], m) + T[..., None, :3, 3]
