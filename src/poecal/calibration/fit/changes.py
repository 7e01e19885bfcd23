"""How a fit (or a registration) moved the model: joint axes, tool, markers and base.

The ``geometry`` key of the calibration summary
(:class:`~poecal.calibration.schema.GeometryDict`): nominal against calibrated, in
the robot base frame at home; and the base poses that place them in the measurement
frame (what the report's 3D view draws the axes by).
"""

from __future__ import annotations

import math

import numpy as np

from poecal.calibration.schema import GeometryDict
from poecal.kinematics.model import RobotModel
from poecal.lie import so3

__all__ = ["geometry", "frame_change"]


def _angle(R: np.ndarray) -> float:
    return float(np.linalg.norm(so3.log(R)))


def frame_change(T0: np.ndarray, T1: np.ndarray) -> dict:
    """Positions of two frames, how far the origin moved and the angle it turned."""
    return {"position_nominal": T0[:3, 3].tolist(), "position_calibrated": T1[:3, 3].tolist(),
            "position_change_m": float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])),
            "rotation_change_rad": _angle(T0[:3, :3].T @ T1[:3, :3])}


def geometry(nominal: RobotModel, calibrated: RobotModel,
             start: RobotModel | None = None) -> GeometryDict:
    """Per joint axis direction and point, tool, markers and base: nominal vs calibrated;
    ``base_start`` is the base pose of ``start`` (the model the fit started from, its base
    registered if it was; the nominal when None), ``base_calibrated`` the calibrated one."""
    joints = []
    for jn, jc in zip(nominal.joints, calibrated.joints):
        row = {"name": jn.name, "type": jn.type,
               "axis_nominal": jn.axis.tolist(), "axis_calibrated": jc.axis.tolist(),
               "axis_change_rad": math.acos(float(np.clip(jn.axis @ jc.axis, -1.0, 1.0))),
               "offset_nominal": jn.offset, "offset_calibrated": jc.offset}
        if jn.type != "prismatic":
            # Distance of the nominal axis point from the calibrated axis line.
            d = jn.point - jc.point
            row.update(point_nominal=jn.point.tolist(), point_calibrated=jc.point.tolist(),
                       point_change_m=float(np.linalg.norm(d - (d @ jc.axis) * jc.axis)))
        joints.append(row)
    markers = []
    for mn in nominal.markers:
        mc = calibrated.marker(mn.name)
        markers.append({"name": mn.name, "fixed": mn.fixed,
                        "position_nominal": mn.position.tolist(),
                        "position_calibrated": mc.position.tolist(),
                        "change_m": float(np.linalg.norm(mc.position - mn.position))})
    return {"joints": joints, "tool": frame_change(nominal.home, calibrated.home),
            "markers": markers, "base": frame_change(nominal.base, calibrated.base),
            "base_start": (nominal if start is None else start).base.tolist(),
            "base_calibrated": calibrated.base.tolist()}
