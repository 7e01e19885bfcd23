"""The options of image points (camera calibration), shared by the commands that read them.

``--camera CAM.yaml`` (the intrinsics: ROS camera_info or OpenCV FileStorage,
:mod:`poecal.io.camera_file`), ``--target TARGET.yaml`` (what the points are,
:mod:`poecal.io.target_file`), ``--setup`` (eye-in-hand or eye-to-hand) and
``--sigma-pixel``; ``calibrate`` adds ``--refine-intrinsics`` and ``--camera-out``.
:class:`CameraOptions` holds them checked; :func:`poecal.cli.context.session` reads the
two files once (recorded as inputs) and gives the model its camera and the data their
target.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass

import poecal
from poecal.cli.arguments import number

__all__ = ["add_camera", "CameraOptions"]


def add_camera(p: argparse.ArgumentParser, *, calibrate: bool = False) -> None:
    """The image-point options (``calibrate``: also the intrinsics' refinement)."""
    g = p.add_argument_group("image points (DATA with u, v, point columns)")
    g.add_argument("--camera", metavar="CAM.yaml",
                   help="the camera's intrinsics: ROS camera_info YAML or OpenCV FileStorage "
                        "YAML/XML (camera_matrix, distortion_coefficients); replaces a camera "
                        "the model file carries")
    g.add_argument("--target", metavar="TARGET.yaml",
                   help="the target the images show: checkerboard, charuco or points "
                        "(the ids of DATA's point column)")
    g.add_argument("--setup", choices=poecal.SETUPS, default="eye-in-hand",
                   help="eye-in-hand (default: the camera on the tool; the measurement frame "
                        "is the target's) or eye-to-hand (a fixed camera; the tool frame is "
                        "the target's)")
    g.add_argument("--sigma-pixel", type=number(1e-6, 1e6), default=0.2, metavar="PX",
                   help="a priori pixel standard deviation for rows without a sigma_pixel "
                        "column, 1e-6 to 1e6 (default 0.2)")
    if calibrate:
        g.add_argument("--refine-intrinsics", action="store_true",
                       help="fit the camera's intrinsics (focal lengths, principal point, "
                            "distortion) with the kinematics")
        g.add_argument("--camera-out", metavar="CAM_OUT.yaml",
                       help="write the calibrated camera (ROS camera_info YAML)")


@dataclass(frozen=True)
class CameraOptions:
    """The image-point options as given (paths, setup, pixel sigma, refinement)."""

    camera: str | None = None
    target: str | None = None
    setup: str = "eye-in-hand"
    sigma_pixel: float = 0.2
    refine_intrinsics: bool = False
    camera_out: str | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> CameraOptions:
        return cls(args.camera, args.target, args.setup, args.sigma_pixel,
                   getattr(args, "refine_intrinsics", False), getattr(args, "camera_out", None))

    @property
    def files(self) -> dict[str, str]:
        """The input files by role (for :func:`poecal.cli.context.session`)."""
        return {k: v for k, v in (("camera", self.camera), ("target", self.target))
                if v is not None}

    def settings(self, settings: poecal.FitSettings) -> poecal.FitSettings:
        """``settings`` with the pixel sigma and the intrinsics' refinement."""
        sigmas = dataclasses.replace(settings.sigmas, pixel=self.sigma_pixel)
        return settings.replace(sigmas=sigmas, intrinsics=self.refine_intrinsics)

    def record(self) -> dict:
        """The options as given, for the summary's ``cli_options``."""
        return {"camera": self.camera, "target": self.target, "setup": self.setup,
                "sigma_pixel": self.sigma_pixel, "refine_intrinsics": self.refine_intrinsics}

