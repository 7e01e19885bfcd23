"""Image-point measurements: where a camera saw a target point, two residual rows.

A row is one target point (a checkerboard corner, a ChArUco corner, a listed point) seen
in one image: its pixel ``(u, v)`` at the joint readings of that image.  The model's
prediction is OpenCV's projection (:class:`~poecal.kinematics.camera.Camera`, the
model's :attr:`~poecal.kinematics.model.RobotModel.camera`) of the point in the camera
frame, in one of two setups (:attr:`Measurements.setup`):

* ``eye-in-hand`` -- the camera is the tool: the model's tool frame is the camera's
  optical frame (OpenCV's: x right, y down, z forward) and the measurement (world)
  frame is the target's, so ``base @ f(q)`` is the camera pose in the target frame
  (``camera_in_board``) and the point ``x`` (target frame) is at
  ``p_cam = R^T (x - t)`` in the camera.
* ``eye-to-hand`` -- the camera is fixed: the world frame is the camera's and the tool
  frame is the target's, so the point is at ``p_cam = R x + t``.

Rows per measurement: ``(project(p_cam) - (u, v)) / sigma_pixel``.  A world twist
``(w, v)`` of the tool moves ``p_cam`` by ``-R^T (w x x + v)`` (eye-in-hand, ``x`` the
fixed point) or by ``w x p_cam + v`` (eye-to-hand, ``x = p_cam`` the moving point), so
both are ``G (w x x + v)`` with a ``2 x 3`` map ``G = d(uv)/d(p_cam) (-R^T or I) /
sigma`` per measurement.  The derivatives by the camera's intrinsics are direct rows
(:attr:`PixelRowMap.intrinsic`).  In a file: ``u, v`` (pixels; ``(0, 0)`` is the centre
of the top-left pixel, u right, v down), ``point`` (the target point's id), optional
``image`` (the view's label), ``camera`` (its label; one camera per file) and
``sigma_pixel`` (px).  Error sizes are pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from poecal.data.kinds.base import (
    CsvColumn,
    MeasurementFields,
    MeasurementKind,
    RowMap,
    as_numbers,
    check_magnitude,
    point_pose_maps,
    point_twist_rows,
)
from poecal.data.kinds.position import MARKER_NAMES
from poecal.errors import DataError
from poecal.geometry.handeye import eye_in_hand_frames, eye_to_hand_frames
from poecal.geometry.pnp import faces_camera, solve_pnp
from poecal.kinematics.fk import forward_kinematics

if TYPE_CHECKING:
    from poecal.kinematics.camera import Camera
    from poecal.kinematics.data import ChainState
    from poecal.kinematics.model import RobotModel

__all__ = ["PIXEL", "PixelKind", "PixelRowMap", "SETUPS", "MIN_VIEW_POINTS", "camera_points",
           "require_camera", "view_poses", "view_frames", "target_in_camera"]

#: The setups: where the camera is (see the module docstring).
SETUPS = ("eye-in-hand", "eye-to-hand")
#: The fewest points a view needs (a pose from one view: PnP's minimum).
MIN_VIEW_POINTS = 4

_COLUMNS = (
    CsvColumn("u", None, True, "pixel column u",
              misplaced="u and v (pixels) are image points, which take no x, y, z or quaternion"),
    CsvColumn("v", None, True, "pixel row v",
              misplaced="u and v (pixels) are image points, which take no x, y, z or quaternion"),
    # the point name column (``point``) names the target point here
    CsvColumn("marker", None, True, "target point id (point)", aliases=MARKER_NAMES),
    CsvColumn("image", None, False, "image label", aliases=("image", "image_name", "view",
                                                            "frame", "file"),
              misplaced="an image column goes with image points (u, v, point)"),
    CsvColumn("camera", None, False, "camera label", aliases=("camera", "camera_name"),
              misplaced="a camera column goes with image points (u, v, point)"),
    CsvColumn("sigma_pixel", None, False, "sigma_pixel", aliases=("sigma_pixel", "sigma_px"),
              misplaced="sigma_pixel goes with image points (u, v, point)"),
)


@dataclass(frozen=True, eq=False)
class PixelRowMap(RowMap):
    """The row map of image points: ``G`` ``(2, 3, N)`` maps the world displacement of
    the point ``x`` (``w x x + v``) to the scaled rows; ``intrinsic`` ``(P, 2, N)``: the
    scaled rows' derivatives by the camera's intrinsics
    (:attr:`~poecal.kinematics.camera.Camera.intrinsic_labels`)."""

    G: np.ndarray = None  # type: ignore[assignment]
    intrinsic: np.ndarray = None  # type: ignore[assignment]


def require_camera(model: RobotModel, source: str | None = None) -> Camera:
    """The model's camera, else a DataError saying how to give one."""
    if model.camera is None:
        raise DataError(f"image points need a camera, and the model {model.name!r} has none: "
                        "give its intrinsics (--camera CAM.yaml, or RobotModel.camera)",
                        source=source)
    return model.camera


def camera_points(T: np.ndarray, points: np.ndarray, setup: str) -> np.ndarray:
    """The target points in the camera frame ``(3, N)``: batch-last tool poses ``T``
    ``(3, 4, N)`` and the points ``(3, N)`` in the target frame, in ``setup``."""
    R, t = T[:, :3], T[:, 3]
    if setup == "eye-to-hand":
        return np.einsum("ikn,kn->in", R, points) + t
    return np.einsum("kin,kn->in", R, points - t)


def target_in_camera(model: RobotModel, q: np.ndarray, points: np.ndarray,
                     setup: str) -> np.ndarray:
    """Every target point ``points`` ``(P, 3)`` (target frame, m) in the camera frame at
    each configuration of ``q`` ``(C, n)``: ``(3, C * P)``, configuration-major (what a
    simulation or a plan of views projects)."""
    T = forward_kinematics(model, q, frame="world")
    P = len(points)
    TT = np.repeat(T[:, :3], P, axis=0).transpose(1, 2, 0)  # (3, 4, C * P)
    return camera_points(TT, np.tile(points, (len(q), 1)).T, setup)


@dataclass(frozen=True)
class PixelKind(MeasurementKind):
    """Image points (:attr:`Measurements.pixels`, :attr:`Measurements.target_points`,
    :attr:`Measurements.point_ids`, :attr:`Measurements.view`)."""

    def check_fields(self, meas: MeasurementFields, m: int) -> None:
        if meas.pixels is None or np.shape(meas.pixels) != (m, 2):
            raise DataError("image points need pixels of shape (m, 2)", source=meas.source)
        if meas.target_points is None or np.shape(meas.target_points) != (m, 3):
            raise DataError("image points need target_points of shape (m, 3)",
                            source=meas.source)
        pixels = as_numbers(meas.pixels, "pixels")
        check_magnitude(meas, pixels, "pixel", "uv")
        points = as_numbers(meas.target_points, "target_points")
        check_magnitude(meas, points, "target point", "xyz")
        object.__setattr__(meas, "pixels", pixels)
        object.__setattr__(meas, "target_points", points)
        if meas.setup not in SETUPS:
            raise DataError(f"setup must be one of {', '.join(SETUPS)}, got {meas.setup!r}",
                            source=meas.source)
        ids = _labels(meas, meas.point_ids, m, "point_ids", None)
        view = _labels(meas, meas.view, m, "view", _views_of(meas.q))
        object.__setattr__(meas, "point_ids", ids)
        object.__setattr__(meas, "view", view)
        _check_views(meas, view)

    def check_model(self, meas: MeasurementFields, model: RobotModel) -> None:
        camera = require_camera(model, meas.source)
        inside = camera.in_image(meas.pixels.T)
        if not np.all(inside):
            i = int(np.flatnonzero(~inside)[0])
            u, v = meas.pixels[i]
            raise DataError(f"pixel ({u:g}, {v:g}) is outside the camera's {camera.width} x "
                            f"{camera.height} image ({int(np.sum(~inside))} of the "
                            f"{len(meas)} rows)", source=meas.source, where=meas.where(i))

    def residual(self, st: ChainState, meas: MeasurementFields, sp: np.ndarray, sr: np.ndarray,
                 out: np.ndarray) -> RowMap:
        camera = require_camera(st.model, meas.source)
        T = st.T
        x_target = meas.target_points.T
        p_cam = camera_points(T, x_target, meas.setup)
        uv, d_point, d_intr = camera.projection_jacobians(p_cam)
        inv = 1.0 / sp
        np.multiply(uv - meas.pixels.T, inv, out=out)
        if meas.setup == "eye-to-hand":
            x, G = p_cam, d_point * inv
        else:  # d p_cam = -R^T d x:  G[a, j] = -sum_i Jp[a, i] R[j, i]
            x = x_target
            G = -np.einsum("ain,jin->ajn", d_point, T[:, :3]) * inv
        return PixelRowMap(self, x, None, np.ones_like(sp), 1.0 / sr, G=G,
                           intrinsic=(d_intr * inv).transpose(1, 0, 2))

    def twist_rows(self, rows: RowMap, tw: np.ndarray) -> np.ndarray:
        d = point_twist_rows(rows, tw)  # (3, g, N): w x x + v (inv_sp is 1)
        return np.einsum("ajn,jgn->agn", rows.G, d)

    def pose_maps(self, rows: RowMap, P: np.ndarray, out: np.ndarray, tmp: np.ndarray,
                  u: np.ndarray, fresh: bool) -> None:
        K, N = P.shape[0], P.shape[-1]
        pos = np.empty((K, 6, 3, N))
        point_pose_maps(rows, P, pos, tmp, u)
        G = rows.G
        for a in range(2):
            o = np.multiply(pos[:, :, 0], G[a, 0], out=out[:, :, a])
            o += pos[:, :, 1] * G[a, 1]
            o += pos[:, :, 2] * G[a, 2]

    def place_point_columns(self, out: np.ndarray, direct: np.ndarray) -> None:
        # A target point is given, not a marker of the model: nothing moves it directly.
        out[...] = 0.0

    def error_sizes(self, e: np.ndarray, sp: np.ndarray, sr: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray | None]:
        return np.linalg.norm(e, axis=1) * sp, None

    def as_poses(self, model: RobotModel, meas: MeasurementFields
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each view's tool pose in the world frame, from PnP: the camera in the target
        frame (eye-in-hand), the target in the camera frame (eye-to-hand); the joint
        readings and rows are each view's first."""
        first, T_cam_target, _ = view_poses(model, meas)
        poses = np.linalg.inv(T_cam_target) if meas.setup == "eye-in-hand" else T_cam_target
        return meas.q[first], poses, meas.rows[first]

    def start(self, model: RobotModel, meas: MeasurementFields) -> RobotModel | None:
        """The model with the camera and target frames from the images alone: each view's
        pose by PnP (:func:`~poecal.geometry.pnp.solve_pnp`), then the robot-world /
        hand-eye solution on ``model``'s kinematics
        (:func:`~poecal.geometry.handeye.eye_in_hand_frames`,
        :func:`~poecal.geometry.handeye.eye_to_hand_frames`): ``base`` becomes the
        robot base in the world frame (target or camera) and the tool frame moves by the
        camera's (target's) pose in it, so no guess of either is needed."""
        return model.replace(**view_frames(model, meas))


def view_poses(model: RobotModel, meas: MeasurementFields
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per view: ``(first row, T_cam_target (V, 4, 4) by PnP, RMS reprojection px)``;
    a view PnP cannot solve, or that sees the target from behind, is a DataError
    naming its first row."""
    camera = require_camera(model, meas.source)
    _, first, inverse = np.unique(meas.view, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    poses = np.empty((first.size, 4, 4))
    rms = np.empty(first.size)
    for k in range(first.size):  # one small solve per image
        rows = np.flatnonzero(inverse == k)
        where = meas.where(int(rows[0]))
        try:
            T, _ = solve_pnp(meas.target_points[rows].T, camera.normalize(meas.pixels[rows].T))
        except DataError as e:
            raise DataError(f"image {meas.view[rows[0]]!r}: {e.message}", source=meas.source,
                            where=where) from None
        if meas.target is not None and meas.target.is_board and not faces_camera(T):
            raise DataError(f"image {meas.view[rows[0]]!r}: the {meas.target.kind} is seen "
                            "from behind (its points in mirrored order): check the point ids "
                            "and the target's cols and rows", source=meas.source, where=where)
        poses[k] = T
        pred = camera.project(camera_points(_batch_last(np.linalg.inv(T)),
                                            meas.target_points[rows].T, "eye-in-hand"))
        rms[k] = float(np.sqrt(np.mean(np.sum((pred - meas.pixels[rows].T) ** 2, axis=0))))
    return first, poses, rms


def _batch_last(T: np.ndarray) -> np.ndarray:
    """One pose ``(4, 4)`` as a batch-last ``(3, 4, N)`` of N = 1."""
    return np.asarray(T)[:3, :, None]


def view_frames(model: RobotModel, meas: MeasurementFields) -> dict[str, np.ndarray]:
    """``{"base": ..., "home": ...}`` of :meth:`PixelKind.start`."""
    first, T_cam_target, _ = view_poses(model, meas)
    T_base_tool = forward_kinematics(model, meas.q[first])  # the base frame: not the world
    try:
        if meas.setup == "eye-to-hand":
            X, Z = eye_to_hand_frames(T_base_tool, T_cam_target)
        else:
            X, Z = eye_in_hand_frames(T_base_tool, T_cam_target)
    except DataError as e:
        raise DataError(f"the camera and target frames: {e.message} (vary the tool's "
                        "orientation between images)", source=meas.source) from None
    return {"base": Z, "home": model.home @ X}


def _views_of(q: np.ndarray) -> np.ndarray:
    """One view per distinct joint reading (rows of one image share their joints)."""
    _, first, inverse = np.unique(q, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))  # views numbered in order of first appearance
    return np.array([f"view {k + 1}" for k in order[inverse.reshape(-1)]], dtype=object)


def _labels(meas: MeasurementFields, val, m: int, name: str,
            default: np.ndarray | None) -> np.ndarray:
    """A read-only object array of ``m`` text labels (``default`` if ``val`` is None)."""
    if val is None:
        if default is None:
            raise DataError(f"image points need {name}, one label per row", source=meas.source)
        return default
    arr = np.array([str(x) for x in np.asarray(val, dtype=object).reshape(-1)], dtype=object)
    if arr.shape != (m,):
        raise DataError(f"{name} must be one label per row, shape ({m},), got shape "
                        f"{np.shape(val)}", source=meas.source)
    return arr


def _check_views(meas: MeasurementFields, view: np.ndarray) -> None:
    """Every view has at least :data:`MIN_VIEW_POINTS` points, one joint reading, and no
    point twice."""
    names, inverse, counts = np.unique(view, return_inverse=True, return_counts=True)
    few = np.flatnonzero(counts < MIN_VIEW_POINTS)
    if few.size:
        i = int(np.flatnonzero(inverse == few[0])[0])
        raise DataError(f"image {names[few[0]]!r} has {counts[few[0]]} point(s); a view needs "
                        f"at least {MIN_VIEW_POINTS} (drop it, or detect the target in it again)",
                        source=meas.source, where=meas.where(i))
    order = np.lexsort((np.arange(len(view)), inverse))
    sv = inverse[order]
    same = sv[1:] == sv[:-1]
    moved = same & np.any(meas.q[order[1:]] != meas.q[order[:-1]], axis=1)
    if np.any(moved):
        i = int(order[1:][moved][0])
        raise DataError(f"image {view[i]!r} has rows with different joint readings: one "
                        "image is one configuration", source=meas.source, where=meas.where(i))
    _, codes = np.unique(meas.point_ids.astype(str), return_inverse=True)
    order = np.lexsort((codes.reshape(-1), inverse))
    twice = (inverse[order][1:] == inverse[order][:-1]) & \
        (codes.reshape(-1)[order][1:] == codes.reshape(-1)[order][:-1])
    if np.any(twice):
        i = int(order[1:][twice][0])
        raise DataError(f"point {meas.point_ids[i]!r} appears twice in image {view[i]!r}",
                        source=meas.source, where=meas.where(i))


#: The image-point kind (a file with ``u, v`` columns).
PIXEL = PixelKind("pixel", rows=2, csv_columns=_COLUMNS, csv_selects=("u", "v"),
                  sigma_fields=("sigma_pixel", "sigma_rotation"),
                  sigma_defaults=("pixel", "rotation_rad"), error_quantity="pixel",
                  rank_like="pose")
