"""Simulated camera calibrations: a camera on the tool (or fixed), a target, its images.

:func:`camera_rig` places the unknown frames of a setup near a robot (the target on a
table in front of it, or a fixed camera looking at the workspace; the camera a few
centimetres off the tool flange, or the target on it), :func:`view_configurations`
finds joint readings at which the camera sees the whole target from varied directions
(inverse kinematics of camera poses on a cap above the target), and
:func:`simulate_image_points` projects the target through the true robot and camera,
keeps what lands in the image and adds pixel noise.  :func:`simulate_camera_calibration`
does all three for a nominal robot, the true robot perturbed as
:func:`~poecal.calibration.simulate.perturb_model` does.  Randomness only from the
``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.measurements import Measurements
from poecal.calibration.simulate import Perturbation, perturb_model
from poecal.data.kinds.pixel import SETUPS, target_in_camera
from poecal.errors import DataError
from poecal.geometry.target import Target
from poecal.kinematics.camera import Camera
from poecal.kinematics.checks import require_count, require_model, require_rng, require_type
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.ik import inverse_kinematics
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations
from poecal.lie import se3, so3

__all__ = ["camera_poses", "camera_rig", "view_configurations", "simulate_image_points",
           "CameraSimulation", "simulate_camera_calibration", "look_at"]


def _require_setup(setup: object) -> str:
    if setup not in SETUPS:
        raise DataError(f"setup must be one of {', '.join(SETUPS)}, got {setup!r}",
                        where="setup")
    return str(setup)


def look_at(eye: np.ndarray, centre: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Camera poses ``(N, 4, 4)`` at ``eye`` ``(N, 3)`` whose optical axis (z, OpenCV's
    frame) points at ``centre`` ``(3,)``, turned by ``roll`` ``(N,)`` rad about it."""
    z = centre - eye
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    up = np.where(np.abs(z[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    x = np.cross(up, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    T = np.tile(np.eye(4), (len(eye), 1, 1))
    T[:, :3, :3] = np.stack([x, y, z], axis=2) @ so3.exp(roll[:, None] * [[0.0, 0.0, 1.0]])
    T[:, :3, 3] = eye
    return T


def camera_poses(target: Target, n: int, rng: np.random.Generator, *,
                 distance_m: tuple[float, float], max_tilt_rad: float) -> np.ndarray:
    """``n`` camera poses in the target frame ``(n, 4, 4)`` looking at its centre from
    ``distance_m`` (m), uniform on the cap within ``max_tilt_rad`` of its normal (OpenCV's
    board frame: the camera on the board's -z side, looking along +z), rolled at random
    about the optical axis."""
    centre = target.points.mean(axis=0)
    tilt = np.arccos(1.0 - rng.uniform(size=n) * (1.0 - np.cos(max_tilt_rad)))
    az = np.pi * rng.uniform(-1.0, 1.0, size=n)  # azimuths about the normal, not joints
    d = rng.uniform(*distance_m, size=n)
    eye = centre + d[:, None] * np.stack([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az),
                                          -np.cos(tilt)], axis=1)
    return look_at(eye, centre, np.pi * rng.uniform(-1.0, 1.0, size=n))


def camera_rig(model: RobotModel, camera: Camera, target: Target, *,
               setup: str = "eye-in-hand") -> RobotModel:
    """``model`` (tool frame: the flange) with a camera setup's frames: ``base`` the robot
    base in the world frame and the tool frame moved onto the camera (eye-in-hand: 4 cm
    off the flange, looking along its z axis) or the target (eye-to-hand: its centre 5
    cm off the flange), and ``camera``.  Eye-in-hand, the target lies face up where the
    robot best reaches camera poses above it (of a few places in front of the base, the
    one where most of 48 random views are reached); eye-to-hand, the camera looks at
    the workspace from 1 m in front of the home tool point."""
    require_model(model)
    require_type(camera, Camera, "camera", "a Camera", "read one with poecal.load_camera(path)")
    setup = _require_setup(setup)
    centre = target.points.mean(axis=0)
    if setup == "eye-in-hand":
        X = se3.exp(np.array([0.0, 0.0, 0.3, 0.04, -0.02, 0.05]))
        rig = model.replace(home=model.home @ X, camera=camera)
        return max((rig.replace(base=se3.inverse(T)) for T in _table_places(model, centre)),
                   key=lambda m: _reached(m, target, setup))
    home = model.home[:3, 3]
    X = np.eye(4)
    X[:3, :3] = so3.exp(np.array([0.0, np.pi, 0.0]))
    X[:3, 3] = [0.0, 0.0, 0.05]
    X[:3, 3] -= X[:3, :3] @ centre
    eye = home + np.array([1.0, 0.2, 0.3])
    T_base_cam = look_at(eye[None], home, np.zeros(1))[0]
    return model.replace(base=se3.inverse(T_base_cam), home=model.home @ X, camera=camera)


def _table_places(model: RobotModel, centre: np.ndarray) -> list[np.ndarray]:
    """Candidate poses of a face-up target in the base frame: in front of the base at
    30 to 60 % of the tool's horizontal reach, 0.45 m below the tool's lower and middle
    heights (over random configurations, a fixed seed: repeatable)."""
    q = random_configurations(model, 256, np.random.default_rng(0), margin=0.05)
    p = forward_kinematics(model, q)[:, :3, 3]
    reach = max(float(np.quantile(np.linalg.norm(p[:, :2], axis=1), 0.9)), 0.3)
    out = []
    for frac in (0.3, 0.45, 0.6):
        for z in np.quantile(p[:, 2], (0.25, 0.5)) - 0.45:
            T = np.eye(4)
            # face up: the camera looks along the target's +z, so its z points down
            T[:3, :3] = so3.exp(np.array([np.pi, 0.0, 0.0]))
            T[:3, 3] = [frac * reach, 0.0, z]
            T[:3, 3] -= T[:3, :3] @ centre
            out.append(T)
    return out


def _reached(model: RobotModel, target: Target, setup: str) -> int:
    """How many of 48 random views of ``target`` ``model`` reaches (a fixed seed)."""
    return int(_view_candidates(model, target, 6, np.random.default_rng(1), setup)[1].sum())


#: Rounds of ``8 n_views`` candidate camera poses :func:`view_configurations` tries at most.
VIEW_ROUNDS = 4


def view_configurations(model: RobotModel, target: Target, n_views: int,
                        rng: np.random.Generator, *, setup: str = "eye-in-hand",
                        distance_m: tuple[float, float] = (0.35, 0.6),
                        tilt_deg: float = 40.0) -> np.ndarray:
    """Joint readings ``(n_views, n)`` at which ``model`` (a :func:`camera_rig`) sees
    ``target`` whole: camera poses at ``distance_m`` from the target's centre, within
    ``tilt_deg`` of its normal, rolled at random, reached by inverse kinematics from
    random seeds (``8 n_views`` tries a round, at most :data:`VIEW_ROUNDS` rounds); a
    DataError if too few are reached."""
    require_model(model)
    require_rng(rng)
    n_views = require_count(n_views, "n_views")
    setup = _require_setup(setup)
    q, ok = _view_candidates(model, target, n_views, rng, setup, distance_m, tilt_deg)
    # A robot reaching one in ten tries falls a view or two short of a small count by
    # chance: more rounds of candidates, as many as it takes up to VIEW_ROUNDS.
    for _ in range(VIEW_ROUNDS - 1):
        if ok.sum() >= n_views:
            break
        more_q, more_ok = _view_candidates(model, target, n_views, rng, setup, distance_m,
                                           tilt_deg)
        q, ok = np.vstack([q, more_q]), np.concatenate([ok, more_ok])
    ok = np.flatnonzero(ok)
    if ok.size < n_views:
        raise DataError(f"only {ok.size} of {len(q)} camera poses tried are reachable with "
                        f"the whole target in view; {n_views} views were asked for (a robot "
                        "that cannot tilt its tool, such as a SCARA, sees a target from one "
                        "direction only)", where="n_views")
    return q[ok[:n_views]]


def _view_candidates(model: RobotModel, target: Target, n_views: int,
                     rng: np.random.Generator, setup: str,
                     distance_m: tuple[float, float] = (0.35, 0.6), tilt_deg: float = 40.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``8 n_views`` camera poses above the target by IK: ``(q, reached with the whole
    target in view)``."""
    k = 8 * n_views
    T_target_cam = camera_poses(target, k, rng, distance_m=distance_m,
                                max_tilt_rad=np.deg2rad(tilt_deg))
    goal = T_target_cam if setup == "eye-in-hand" else se3.inverse(T_target_cam)
    seeds = random_configurations(model, k, rng, margin=0.05)
    ik = inverse_kinematics(model, goal, seeds, frame="world")
    return ik.q, ik.reached & _sees_all(model, ik.q, target, setup)


def _projected(model: RobotModel, q: np.ndarray, target: Target, setup: str) -> np.ndarray:
    """``(V, P, 2)`` pixels of every target point at each configuration (NaN behind)."""
    uv = model.camera.project(target_in_camera(model, q, target.points, setup))
    return uv.T.reshape(len(q), len(target.points), 2)


def _sees_all(model: RobotModel, q: np.ndarray, target: Target, setup: str) -> np.ndarray:
    uv = _projected(model, q, target, setup)
    inside = model.camera.in_image(uv.reshape(-1, 2).T).reshape(uv.shape[:2])
    return np.all(np.isfinite(uv).all(axis=2) & inside, axis=1)


def simulate_image_points(true_model: RobotModel, q: np.ndarray, target: Target,
                          rng: np.random.Generator, *, setup: str = "eye-in-hand",
                          noise_px: float = 0.3) -> Measurements:
    """The image points of ``target`` that ``true_model``'s camera sees at each
    configuration of ``q`` (one view each, ``"view 1"``, ...), with Gaussian pixel
    noise ``noise_px`` (px, per axis; also each row's ``sigma_pixel``)."""
    require_model(true_model, "true_model")
    require_rng(rng)
    setup = _require_setup(setup)
    if true_model.camera is None:
        raise DataError("the true model has no camera (camera_rig gives it one)",
                        where="true_model")
    q = np.atleast_2d(np.asarray(q, dtype=float))
    P = len(target.points)
    pts = np.tile(target.points, (len(q), 1))
    uv = _projected(true_model, q, target, setup).reshape(-1, 2)
    seen = np.all(np.isfinite(uv), axis=1) & true_model.camera.in_image(uv.T)
    uv = uv + rng.normal(size=uv.shape) * noise_px
    seen &= true_model.camera.in_image(uv.T)
    view = np.repeat(np.array([f"view {i + 1}" for i in range(len(q))], dtype=object), P)
    ids = np.tile(np.array(target.ids, dtype=object), len(q))
    return Measurements.from_image_points(
        np.repeat(q, P, axis=0)[seen], uv[seen], pts[seen], ids[seen], view[seen], setup=setup,
        sigma_pixel=np.full(int(seen.sum()), noise_px), target=target)


@dataclass(frozen=True, eq=False)
class CameraSimulation:
    """A simulated camera calibration: the ``nominal`` robot as the user has it (tool
    frame the flange, base the identity: no guess of the camera or target), the hidden
    ``true`` robot with its frames and camera, the image points and held-out ones."""

    nominal: RobotModel
    true: RobotModel
    measurements: Measurements
    holdout: Measurements | None = None


def simulate_camera_calibration(nominal: RobotModel, camera: Camera, target: Target,
                                n_views: int, rng: np.random.Generator, *,
                                setup: str = "eye-in-hand",
                                perturbation: Perturbation = Perturbation(),
                                noise_px: float = 0.3, n_holdout: int = 0,
                                place: bool = True) -> CameraSimulation:
    """``n_views`` images (and ``n_holdout`` held-out ones) of ``target`` from a camera
    setup (:func:`camera_rig`) on a perturbed ``nominal`` (:func:`perturb_model`).
    ``place=False``: ``nominal``'s own base and tool frames are the setup already (a true
    or calibrated model with its camera and target frames), kept as they are."""
    require_model(nominal, "nominal")
    n_holdout = require_count(n_holdout, "n_holdout", 0)
    true = perturb_model(nominal, rng, perturbation)
    true = (camera_rig(true, camera, target, setup=setup) if place
            else true.replace(base=nominal.base, home=true.home, camera=camera))
    q = view_configurations(true, target, n_views + n_holdout, rng, setup=setup)

    def measure(rows: np.ndarray) -> Measurements:
        return simulate_image_points(true, rows, target, rng, setup=setup, noise_px=noise_px)

    return CameraSimulation(nominal.replace(camera=camera), true, measure(q[:n_views]),
                            measure(q[n_views:]) if n_holdout else None)
