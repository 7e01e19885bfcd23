"""Forward kinematics of the POE chain (eq 10-11), batched over configurations.

``q`` has shape ``(..., n)``; results have the same leading dimensions.  The only
Python loop is over joints.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = [
    "joint_exponentials",
    "screw_powers",
    "forward_kinematics",
    "forward_kinematics_body",
    "link_poses",
    "marker_positions",
    "check_joints",
]

Frame = Literal["base", "world"]


def check_joints(model: RobotModel, q: ArrayLike, what: str = "q") -> np.ndarray:
    """``q`` as a float array of shape ``(..., n)``, or a :class:`DataError`."""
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


def screw_powers(screws: ArrayLike) -> np.ndarray:
    """``[X, X^2, X^3]`` for each screw's 4x4 ``X = hat(S)``, shape ``(n, 3, 4, 4)``.

    For ``|omega| = 1`` (revolute, helical), ``exp(X t) = I + t X + (1 - cos t) X^2
    + (t - sin t) X^3``; for ``omega = 0`` (prismatic) ``exp(X t) = I + t X``.  Both
    equal Lemma 1 and turn each joint's exponential into one small matrix product.
    """
    X = se3.hat(np.asarray(screws, dtype=float))
    X2 = X @ X
    return np.stack([X, X2, X2 @ X], axis=1)


def joint_exponentials(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """``exp([S_i](q_i + o_i))`` for every joint, shape ``(..., n, 4, 4)``.

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (..., n)
        Joint readings (rad; m for prismatic joints).
    """
    q = check_joints(model, q)
    t = q + model.offsets
    rot = np.array([j.type != "prismatic" for j in model.joints], dtype=float)
    c = np.stack([t, (1.0 - np.cos(t)) * rot, (t - np.sin(t)) * rot], axis=-1)  # (..., n, 3)
    P = screw_powers(model.screws).reshape(model.n_joints, 3, 16)
    E = np.einsum("...nk,nkj->...nj", c, P).reshape(q.shape + (4, 4))
    E[..., 0, 0] += 1.0
    E[..., 1, 1] += 1.0
    E[..., 2, 2] += 1.0
    E[..., 3, 3] += 1.0
    return E


def _prefixes(E: np.ndarray) -> list[np.ndarray]:
    """``[E_1, E_1 E_2, ..., E_1 ... E_n]`` from ``E`` of shape ``(..., n, 4, 4)``."""
    out = [E[..., 0, :, :]]
    for i in range(1, E.shape[-3]):
        out.append(out[-1] @ E[..., i, :, :])
    return out


def link_poses(model: RobotModel, q: ArrayLike) -> np.ndarray:
    """Partial products ``E_1 ... E_i`` for ``i = 1..n``, shape ``(..., n, 4, 4)``."""
    return np.stack(_prefixes(joint_exponentials(model, q)), axis=-3)


def forward_kinematics(model: RobotModel, q: ArrayLike, *, frame: Frame = "base") -> np.ndarray:
    """Tool pose ``f(q) = exp([S_1](q_1+o_1)) ... exp([S_n](q_n+o_n)) M`` (eq 10).

    Parameters
    ----------
    model : RobotModel
    q : array_like, shape (..., n)
        Joint readings; the model's offsets are added.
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
    E = joint_exponentials(model, q)
    T = _prefixes(E)[-1] @ model.home
    return model.base @ T if frame == "world" else T


def forward_kinematics_body(model: RobotModel, q: ArrayLike, *,
                            frame: Frame = "base") -> np.ndarray:
    """Tool pose from the body form ``M exp([B_1] x_1) ... exp([B_n] x_n)`` (eq 11).

    Equal to :func:`forward_kinematics`; kept as an independent check of eq 11.
    """
    q = check_joints(model, q)
    t = q + model.offsets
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
    m = model.marker_positions if markers is None else np.asarray(markers, float).reshape(-1, 3)
    return np.einsum("...ij,kj->...ki", T[..., :3, :3], m) + T[..., None, :3, 3]
