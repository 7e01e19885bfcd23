"""The camera must see the target: :class:`TargetInView`, and candidates aimed at it.

For image points (:mod:`poecal.data.kinds.pixel`) a configuration is worth measuring
only if the model's camera (:attr:`~poecal.kinematics.model.RobotModel.camera`) sees
the target there.  The nominal model must carry the setup's frames for that: ``base``
(eye-in-hand: the robot base in the target frame; eye-to-hand: in the camera frame) and
the tool frame (``home``: the camera's optical frame, or the target's) -- a model from an
earlier ``calibrate --parameters frames`` on a few images, or one the user gives them.

:class:`TargetInView` is a :class:`~poecal.calibration.planning.constraints.Constraint`
on the configurations (not on the moves: images are taken where the robot stops), with
up to three reasons:

* ``"image"``: every target point (or at least :attr:`~TargetInView.fraction` of them,
  never fewer than a view's least, :data:`~poecal.data.kinds.pixel.MIN_VIEW_POINTS`) in
  front of the camera and inside the image with :attr:`~TargetInView.margin_px` to spare:
  ``-0.5 + m <= u <= width - 0.5 - m`` and the same for ``v`` (OpenCV's pixels,
  :meth:`~poecal.kinematics.camera.Camera.in_image`).  A point counts only if its pixel
  comes from the unfolded side of the lens model (undistorting it gives its own ray
  back): far outside the field of view a strong radial distortion folds points back into
  the image, mirrored, where no real camera sees them.
* ``"angle"`` (boards only: a ``points`` target has no face): the viewing angle between
  the optical axis and the board's normal (its z axis), ``arccos(R[2, 2])`` of the tool
  pose ``R`` in both setups, at most :attr:`~TargetInView.max_angle`.  A board seen from
  behind is beyond 90 degrees.
* ``"distance"`` (given :attr:`~TargetInView.distance_m`): the target's centre (the mean
  of its points) that many metres from the camera's optical centre.

:attr:`Check.detail` says what failed: ``"12 of 54 corners outside the image"``,
``"viewed at 71 deg"``, ``"target 1.4 m from the camera"``.

Random configurations rarely see a target (under 1 % of a UR10's with the whole board
in view); :func:`aimed_configurations` draws candidates that mostly do: camera poses
looking at the target's centre from a cap around its normal within the angle limit, at
distances where the target fills a quarter to most of the image (or within
:attr:`~TargetInView.distance_m`), rolled at random, reached by inverse kinematics from
random configurations (the one sampler); the constraints then judge them like any
candidate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from poecal.calibration.planning.constraints import Check, Constraint
from poecal.calibration.simulate.camera import camera_poses
from poecal.data.kinds.pixel import MIN_VIEW_POINTS, SETUPS, require_camera, target_in_camera
from poecal.errors import DataError
from poecal.geometry.target import Target
from poecal.kinematics.camera import Camera
from poecal.kinematics.checks import (
    require_count,
    require_model,
    require_number,
    require_rng,
    require_type,
)
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.ik import inverse_kinematics
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations
from poecal.lie import se3
from poecal.numbers import short

__all__ = ["TargetInView", "view_points", "aimed_configurations", "VIEW_MARGIN_PX",
           "MAX_VIEW_DEG", "FILL"]

#: The default margin (px) between every seen point and the image's edge: corner
#: detectors need a few squares' worth of image around a corner.
VIEW_MARGIN_PX = 20.0
#: The default largest viewing angle (deg): beyond it a board's corners are foreshortened
#: and blur, and detection fails.
MAX_VIEW_DEG = 60.0
#: The share of the image's smaller side a target's extent spans at the farthest and the
#: nearest aimed camera (:func:`aimed_configurations` without a distance range).
FILL = (0.25, 0.8)
#: How close undistorting a pixel must come back to its own ray (normalized coordinates):
#: the unfolded side of the lens model (Newton's method there is exact to ~1e-15).
_ROUND_TRIP = 1e-7


def view_points(model: RobotModel, q: np.ndarray, target: Target, setup: str
                ) -> tuple[np.ndarray, np.ndarray]:
    """Where the model's camera sees each target point at each configuration.

    Parameters
    ----------
    model : RobotModel
        With a camera and the setup's frames (module docstring).
    q : ndarray, shape (C, n)
    target : Target
    setup : {"eye-in-hand", "eye-to-hand"}

    Returns
    -------
    uv : ndarray, shape (C, P, 2)
        Pixels (OpenCV's); NaN for a point behind the camera or whose pixel comes from
        beyond the lens model's fold (module docstring).
    p_cam : ndarray, shape (C, P, 3)
        The points in the camera frame, metres.
    """
    camera = require_camera(model)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    P = len(target)
    p = target_in_camera(model, q, target.points, setup)
    uv = camera.project(p)
    with np.errstate(invalid="ignore", divide="ignore"):
        ab = p[:2] / np.where(p[2] > 0, p[2], np.nan)
    seen = np.isfinite(uv).all(axis=0)
    back = camera.normalize(uv[:, seen])
    unfolded = np.zeros_like(seen)
    unfolded[seen] = np.all(np.abs(back - ab[:, seen]) <= _ROUND_TRIP * (1 + np.abs(ab[:, seen])),
                            axis=0)
    uv[:, ~unfolded] = np.nan
    return uv.T.reshape(len(q), P, 2), p.T.reshape(len(q), P, 3)


def _image_size(camera: Camera) -> tuple[int, int]:
    if camera.width is None or camera.height is None:
        raise DataError("the camera has no image size (width, height): what is in view cannot "
                        "be told; give them in the camera file (image_width, image_height)",
                        where="camera")
    return camera.width, camera.height


@dataclass(frozen=True, eq=False)
class TargetInView(Constraint):
    """The model's camera sees ``target`` (module docstring).

    Attributes
    ----------
    target : Target
    setup : {"eye-in-hand", "eye-to-hand"}
        Where the camera is (:data:`~poecal.data.kinds.pixel.SETUPS`).
    fraction : float
        The share of the target's points that must be in view, ``0 < fraction <= 1``
        (default 1: all; a checkerboard is found only whole).
    margin_px : float
        Pixels between a point in view and the image's edge (default
        :data:`VIEW_MARGIN_PX`).
    max_angle : float
        The largest viewing angle, rad (default :data:`MAX_VIEW_DEG` degrees).
    distance_m : (float, float) or None
        The range of the target centre's distance from the camera, m (None: any).
    """

    target: Target
    setup: str = "eye-in-hand"
    fraction: float = 1.0
    margin_px: float = VIEW_MARGIN_PX
    max_angle: float = math.radians(MAX_VIEW_DEG)
    distance_m: tuple[float, float] | None = None
    name: ClassVar[str] = "view"

    def __post_init__(self) -> None:
        require_type(self.target, Target, "target", "a Target",
                     "read one with poecal.load_target(path)")
        if self.setup not in SETUPS:
            raise DataError(f"setup must be one of {', '.join(SETUPS)}, got {self.setup!r}",
                            where="setup")
        fraction = require_number(self.fraction, "fraction", 0.0, 1.0)
        if not fraction > 0:
            raise DataError("must be above 0 and at most 1, got 0", where="fraction")
        object.__setattr__(self, "fraction", fraction)
        object.__setattr__(self, "margin_px", require_number(self.margin_px, "margin_px", 0.0,
                                                             1e6, unit="px"))
        angle = require_number(self.max_angle, "max_angle", 0.0, math.pi, unit="rad")
        if not angle > 0:
            raise DataError("the largest viewing angle must be above 0 degrees", where="max_angle")
        object.__setattr__(self, "max_angle", angle)
        if self.distance_m is not None:
            d = np.asarray(self.distance_m, dtype=float) if not isinstance(
                self.distance_m, (str, bytes)) else np.zeros(0)
            if d.shape != (2,) or not (np.isfinite(d).all() and 0 <= d[0] < d[1] <= 1e6):
                raise DataError(f"expected (MIN, MAX) metres with 0 <= MIN < MAX, got "
                                f"{self.distance_m!r}", where="distance_m")
            object.__setattr__(self, "distance_m", (float(d[0]), float(d[1])))

    @property
    def required(self) -> int:
        """How many of the target's points must be in view."""
        P = len(self.target)
        return min(P, max(math.ceil(self.fraction * P - 1e-9), MIN_VIEW_POINTS))

    @property
    def reasons(self) -> tuple[str, ...]:
        """The names of the checks :meth:`check` gives, in order."""
        return (("image",) + (("angle",) if self.target.is_board else ())
                + (("distance",) if self.distance_m is not None else ()))

    @property
    def _noun(self) -> str:
        return "corners" if self.target.is_board else "points"

    def descriptions(self) -> dict[str, str]:
        """What passing each reason means, by name."""
        P, need = len(self.target), self.required
        who = (f"every {self._noun[:-1]} of the target" if need == P
               else f"at least {need} of the target's {P} {self._noun}")
        out = {"image": f"with {who} {self.margin_px:g} px or more inside the image",
               "angle": f"with the target viewed within {short(self.max_angle, 'deg')} deg "
                        "of head-on"}
        if self.distance_m is not None:
            out["distance"] = (f"with the target {self.distance_m[0]:g}-{self.distance_m[1]:g} m "
                               "from the camera")
        return out

    def check(self, model: RobotModel, q: np.ndarray) -> tuple[Check, ...]:
        width, height = _image_size(require_camera(model))
        uv, p = view_points(model, q, self.target, self.setup)
        P, m = len(self.target), self.margin_px
        with np.errstate(invalid="ignore"):  # NaN (not seen) compares False: not inside
            inside = ((uv[..., 0] >= m - 0.5) & (uv[..., 0] <= width - 0.5 - m)
                      & (uv[..., 1] >= m - 0.5) & (uv[..., 1] <= height - 0.5 - m))
        n_in = inside.sum(axis=1)
        behind = (p[..., 2] <= 0).sum(axis=1)
        text = self.descriptions()
        passed = n_in >= self.required
        detail = np.full(len(uv), "", dtype=object)
        for c in np.flatnonzero(~passed):
            out = P - int(n_in[c])
            detail[c] = (f"{out} of {P} {self._noun} behind the camera" if behind[c] == out
                         else f"{out} of {P} {self._noun} outside the image"
                         + (f" ({behind[c]} behind the camera)" if behind[c] else ""))
        checks = [Check("image", text["image"], passed, detail.astype(str))]
        R = forward_kinematics(model, np.atleast_2d(q), frame="world")[:, :3, :3]
        if self.target.is_board:
            angle = np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0))
            ok = angle <= self.max_angle * (1 + 1e-12)
            checks.append(Check("angle", text["angle"], ok, np.where(
                ok, "", [f"viewed at {short(a, 'deg')} deg" for a in angle])))
        if self.distance_m is not None:
            d = np.linalg.norm(p.mean(axis=1), axis=1)
            lo, hi = self.distance_m
            ok = (d >= lo) & (d <= hi)
            checks.append(Check("distance", text["distance"], ok, np.where(
                ok, "", [f"target {short(x)} m from the camera" for x in d])))
        return tuple(checks)


def _distances(camera: Camera, target: Target) -> tuple[float, float]:
    """The distances (m) at which the target's extent spans :data:`FILL` of the image's
    smaller side (pinhole: ``f s / d`` pixels)."""
    width, height = _image_size(camera)
    pts = target.points
    extent = 2.0 * float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    if not extent > 0:  # one point: as a 10 cm target
        extent = 0.1
    span = math.sqrt(camera.fx * camera.fy) * extent / min(width, height)
    return span / FILL[1], span / FILL[0]


def aimed_configurations(model: RobotModel, view: TargetInView, n: int,
                         rng: np.random.Generator, margin: float = 0.0, *,
                         max_iterations: int = 100) -> np.ndarray:
    """``n`` configurations ``(n, n_joints)`` aimed at ``view``'s target (module
    docstring): inverse kinematics (``max_iterations``, within the joint limits) of camera
    poses that look at its centre, from ``n`` random seeds ``margin`` inside the limits.
    Not every one sees the target (an unreached pose gives the nearest the solver got):
    check them with ``view``."""
    require_model(model)
    require_type(view, TargetInView, "view", "a TargetInView")
    n = require_count(n, "n")
    require_rng(rng)
    camera = require_camera(model)
    target = view.target
    lo, hi = view.distance_m if view.distance_m is not None else _distances(camera, target)
    # a board from its front within the angle limit (uniform on the cap); points from anywhere
    cap = view.max_angle if target.is_board else math.pi
    T_target_cam = camera_poses(target, n, rng, distance_m=(max(lo, 1e-3), hi),
                                max_tilt_rad=cap)
    goal = T_target_cam if view.setup == "eye-in-hand" else se3.inverse(T_target_cam)
    seeds = random_configurations(model, n, rng, margin)
    return inverse_kinematics(model, goal, seeds, frame="world",
                              max_iterations=max_iterations).q
