"""Built-in robot models, loadable by name: ``poecal.robots.load("puma560")``."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from poecal.errors import ModelError
from poecal.kinematics.model import Joint, RobotModel

__all__ = ["load", "names"]


def elbow3r(L1: float = 1.0, L2: float = 1.0) -> RobotModel:
    """The paper's 3R elbow of Example 1 (Figure 1), link lengths in metres."""
    joints = (
        Joint.revolute("j1", [0, 0, 1], [0, 0, 0]),
        Joint.revolute("j2", [0, -1, 0], [0, 0, 0]),
        Joint.revolute("j3", [0, -1, 0], [L1, 0, 0]),
    )
    home = np.eye(4)
    home[0, 3] = L1 + L2
    return RobotModel(joints, home, name="3R elbow (Okamura & Park, Example 1)")


def ur5() -> RobotModel:
    """UR5 of Modern Robotics Example 4.5 (metres)."""
    W1, W2, L1, L2, H1, H2 = 0.109, 0.082, 0.425, 0.392, 0.089, 0.095
    joints = (
        Joint.revolute("shoulder_pan", [0, 0, 1], [0, 0, 0]),
        Joint.revolute("shoulder_lift", [0, 1, 0], [0, 0, H1]),
        Joint.revolute("elbow", [0, 1, 0], [L1, 0, H1]),
        Joint.revolute("wrist_1", [0, 1, 0], [L1 + L2, 0, H1]),
        Joint.revolute("wrist_2", [0, 0, -1], [L1 + L2, W1, 0]),
        Joint.revolute("wrist_3", [0, 1, 0], [L1 + L2, 0, H1 - H2]),
    )
    home = np.array([[-1, 0, 0, L1 + L2], [0, 0, 1, W1 + W2], [0, 1, 0, H1 - H2], [0, 0, 0, 1]],
                    dtype=float)
    return RobotModel(joints, home, name="UR5 (Modern Robotics Example 4.5)")


_BUILTINS: dict[str, Callable[[], RobotModel]] = {
    "elbow3r": elbow3r,
    "ur5": ur5,
}


def names() -> list[str]:
    """Names accepted by :func:`load`."""
    return sorted(_BUILTINS)


def load(name: str) -> RobotModel:
    """A built-in robot by name (case-insensitive), e.g. ``load("ur5")``."""
    key = name.lower().replace("-", "").replace("_", "").replace(" ", "")
    for k, f in _BUILTINS.items():
        if k.replace("_", "") == key:
            return f()
    raise ModelError(f"unknown built-in robot {name!r}; available: {', '.join(names())}")
