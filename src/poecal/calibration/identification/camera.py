"""The camera's intrinsics as a parameter block: refined with the kinematics from pixels.

:class:`Intrinsics` is the block of ``fx, fy, cx, cy`` (px) and the distortion
coefficients of the model's :class:`~poecal.kinematics.camera.Camera`
(:attr:`~poecal.kinematics.camera.Camera.intrinsic_labels`, in that order).  Its
columns are not tool twists: the image-point rows' derivatives by the intrinsics come
straight from the projection (:class:`~poecal.data.kinds.pixel.PixelRowMap`), and a
step is added to the camera's vector (``P' = P + p`` as for the joint offsets).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.parameters import Block
from poecal.data.kinds.base import RowMap
from poecal.data.kinds.pixel import require_camera
from poecal.kinematics.data import ChainState
from poecal.kinematics.model import RobotModel

__all__ = ["Intrinsics"]

_PIXEL_TERMS = ("fx", "fy", "cx", "cy")


@dataclass(frozen=True, eq=False)
class Intrinsics(Block):
    """The model camera's intrinsics (focal lengths, principal point, distortion)."""

    # Held before the tool and base frames when the data cannot separate them from the
    # kinematics: a camera calibrated on its own (cv2.calibrateCamera) keeps its values.
    hold_priority = 6.0

    @classmethod
    def build(cls, model: RobotModel) -> Intrinsics:
        camera = require_camera(model)
        labels = camera.intrinsic_labels
        units = tuple("px" if s in _PIXEL_TERMS else "1" for s in labels)
        return cls("camera intrinsics",
                   tuple(f"camera: {s} ({u})" for s, u in zip(labels, units)), units)

    def twist_columns(self, st: ChainState) -> np.ndarray | None:
        return None

    def marker_columns(self, st: ChainState, marker: np.ndarray) -> np.ndarray:
        # the intrinsics move no point of the chain (the predicted accuracy's columns)
        return np.zeros((3, self.size, st.n_configurations))

    def row_columns(self, rows: RowMap) -> np.ndarray | None:
        # rows of another kind (a plan's tool points): the intrinsics move no point there,
        # and marker_columns says so
        return getattr(rows, "intrinsic", None)

    def values(self, model: RobotModel) -> np.ndarray:
        return np.array(require_camera(model).intrinsics, dtype=float)

    def apply(self, model: RobotModel, delta: np.ndarray) -> RobotModel:
        camera = require_camera(model)
        return model.replace(camera=camera.with_intrinsics(camera.intrinsics + delta))
