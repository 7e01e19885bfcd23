"""Warnings of the io layer (not errors: the input is read, but looks suspicious)."""

from __future__ import annotations

import warnings

import numpy as np

from poecal.kinematics.model import RobotModel

__all__ = ["UnitsWarning", "ExportWarning", "TargetWarning", "warn_joint_errors_dropped"]


class UnitsWarning(UserWarning):
    """A column's values look like the wrong unit (degrees in a radians column, ...)."""


class ExportWarning(UserWarning):
    """An export is exact but unwieldy or lossy (DH parameters beyond the reach, ...)."""


class TargetWarning(UserWarning):
    """A calibration target whose point ids a detector may give ambiguously (a checkerboard
    that looks the same turned half a turn)."""


def warn_joint_errors_dropped(model: RobotModel, fmt: str, *, target: str | None = None,
                              cost: str | None = None, stacklevel: int = 3) -> None:
    """Warn (:class:`ExportWarning`) that ``fmt`` ("a URDF", "a DH table") loses the model's
    non-geometric joint errors; nothing for a geometric model (``model.is_geometric``).

    The message starts with ``target`` (the file written; default the model's name) and
    ends with ``cost``, what dropping them costs, when the caller measured it."""
    if model.is_geometric:
        return
    je = model.joint_errors
    names = model.joint_names
    lost = []
    for what, mask in (("compliance", je.compliance != 0.0),
                       ("transmission-error harmonics", np.any(je.harmonics != 0.0, axis=1))):
        if np.any(mask):
            lost.append(f"{what} of {', '.join(n for n, m in zip(names, mask) if m)}")
    warnings.warn(ExportWarning(
        f"{target or model.name}: {fmt} cannot carry joint compliance or transmission errors; "
        f"the model's {' and '.join(lost)} are dropped, and the file describes the geometric "
        "model only" + (f"; {cost}" if cost else "")), stacklevel=stacklevel)
