"""Configuration sampling within the joint limits: the one sampler of the library.

Planning, simulation and the export checks (a written URDF, DH table or offsets
file against the model it came from) draw their configurations here, so none
drives a joint beyond its limits, nor a prismatic joint without limits through
±pi metres.
"""

from __future__ import annotations

import numpy as np

from poecal.kinematics.checks import require_count, require_model, require_number, require_rng
from poecal.kinematics.model import RobotModel

__all__ = ["joint_ranges", "random_configurations"]

#: The range of a joint without limits: ±pi rad (revolute), ±0.5 m (prismatic).
UNLIMITED = {"revolute": (-np.pi, np.pi), "prismatic": (-0.5, 0.5)}


def joint_ranges(model: RobotModel, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``, each ``(n,)``: every joint's limits (:data:`UNLIMITED` without
    limits), moved inwards by ``margin`` (a fraction of the range, below 0.5) at
    both ends."""
    lo, hi = [], []
    for j in model.joints:
        a, b = j.limits if j.limits is not None else UNLIMITED[
            "prismatic" if j.type == "prismatic" else "revolute"]
        pad = margin * (b - a)
        lo.append(a + pad)
        hi.append(b - pad)
    return np.array(lo, dtype=float), np.array(hi, dtype=float)


def random_configurations(model: RobotModel, n: int, rng: np.random.Generator,
                          margin: float = 0.0) -> np.ndarray:
    """``n`` joint configurations uniform within the limits (±pi, ±0.5 m without limits)."""
    require_model(model)
    n = require_count(n, "n", 0)
    require_rng(rng)
    margin = require_number(margin, "margin", 0.0, 0.5, below=True)
    lo, hi = joint_ranges(model, margin)
    return rng.uniform(lo, hi, size=(n, model.n_joints))
