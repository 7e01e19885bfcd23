"""Camera calibration from pixels: held-out camera poses and reprojection, against PnP poses
and OpenCV's hand-eye solvers on the nominal kinematics (issue 21).

Eye-in-hand, simulated images (``poecal.simulate_camera_calibration``: poecal's own
projection with plumb_bob distortion, Gaussian pixel noise of 0.1, 0.3 and 1.0 px per
axis) of a 9 x 6 checkerboard (30 mm squares) seen by a 1280 x 1024 camera on the flange
of a UR10 and of a Panda (7-DOF), each true robot perturbed from the nominal by
:data:`PERTURBATION`; :data:`N_VIEWS` views to calibrate and :data:`N_HOLDOUT` held out.
Every trial (robot, noise, seed: its own random stream) fits, on the same images:

* ``pixels`` -- ``poecal.calibrate(sim.nominal, sim.measurements,
  sigmas=poecal.Sigmas(pixel=noise))``: the full kinematics, the camera's and the target's
  frames from the image points (the fit starts from PnP + hand-eye by itself);
* ``pnp_poses`` -- each view's PnP pose (``poecal.data.kinds.pixel.view_poses``) as a
  full-pose measurement of the camera in the target frame, calibrated (full set) on the
  nominal with its frames from the hand-eye start (``view_frames``); its sigmas are the
  per-axis RMS scatter of those PnP poses against the truth (the best single pair of
  weights a user could choose);
* ``start`` -- poecal's own start (PnP + Shah's robot-world hand-eye on the nominal
  kinematics, nothing calibrated);
* OpenCV ``cv2.calibrateHandEye`` (Tsai, Park, Horaud, Andreff, Daniilidis; gripper2base
  = the nominal flange poses, target2cam = the PnP poses; the target in the base is the
  mean over views of ``F_i X C_i``, as poecal's Park variant) and
  ``cv2.calibrateRobotWorldHandEye`` (Shah, Li), each turned into a poecal model (the
  nominal with ``base`` = the target-to-base frame and the tool moved onto the camera).

Held-out camera pose error: at the held-out views' joints, position and rotation of each
model's camera pose in the target frame (``forward_kinematics(model, q, frame="world")``)
against the true one, RMS over the views.  Held-out reprojection: ``poecal.validate(model,
sim.holdout).position_rms`` (px, RMS over points of the 2-D pixel error), against the
noise alone (the true robot's own on the same images; ``noise * sqrt(2)`` expected).
Ratios are paired (same images) per trial, then the median over seeds.  As a check of
OpenCV's conventions, its solvers also run on the true kinematics (the camera's true pose
in the robot base for ``F``): their held-out error is then the PnP noise's.
"""

from __future__ import annotations

import time

import numpy as np

import poecal
from poecal.data.kinds.pixel import view_frames, view_poses
from poecal.geometry.target import checkerboard
from poecal.lie import se3, so3

NAME = "camera"

ROBOTS = ("ur10", "panda")
ROBOT_LABELS = {"ur10": "UR10", "panda": "Panda (7-DOF)"}
CAMERA = poecal.Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob",
                       (-0.1, 0.05, 0.001, -0.0005, 0.0), 1280, 1024)
TARGET = (9, 6, 0.03)  # checkerboard inner corners (cols, rows), square (m)
N_VIEWS = 30
N_HOLDOUT = 15
NOISES_PX = (0.1, 0.3, 1.0)
#: A factory robot's error sizes (per axis): 1 mm, 0.1 deg, joint offsets 0.1 deg.
PERTURBATION = poecal.Perturbation(position_m=1e-3, angle_rad=np.deg2rad(0.1),
                                   offset_rad=np.deg2rad(0.1))
HAND_EYE = ("tsai", "park", "horaud", "andreff", "daniilidis")  # cv2.calibrateHandEye
ROBOT_WORLD = ("shah", "li")  # cv2.calibrateRobotWorldHandEye
LABELS = {"pixels": "poecal from pixels", "pnp_poses": "poecal from PnP poses",
          "start": "poecal start: PnP + hand-eye (Shah), nominal kinematics",
          **{m: f"OpenCV calibrateHandEye {m.capitalize()}, nominal kinematics"
             for m in HAND_EYE},
          **{m: f"OpenCV calibrateRobotWorldHandEye {m.capitalize()}, nominal kinematics"
             for m in ROBOT_WORLD}}
#: Targets (issue 21): never loosened.
TARGET_POSITION_RATIO = 1.5  # PnP-pose calibration's held-out position error / the pixels'
TARGET_REPROJECTION = 1.2  # pixels' held-out reprojection RMS / the noise alone


def camera_pose_error(model, true, q: np.ndarray) -> tuple[float, float]:
    """RMS position (m) and rotation (rad) error of ``model``'s camera pose in the target
    frame against the ``true`` robot's at ``q``."""
    dp, dr = se3.distance(poecal.forward_kinematics(model, q, frame="world"),
                          poecal.forward_kinematics(true, q, frame="world"))
    return float(np.sqrt(np.mean(dp**2))), float(np.sqrt(np.mean(dr**2)))


def _mean_pose(T: np.ndarray) -> np.ndarray:
    return se3.from_rotation_translation(so3.project_to_so3(T[:, :3, :3].mean(axis=0)),
                                         T[:, :3, 3].mean(axis=0))


def _pose(R, t) -> np.ndarray:
    return se3.from_rotation_translation(np.asarray(R, dtype=float), np.ravel(t))


def _cv2_lists(T: np.ndarray) -> tuple[list, list]:
    return list(T[:, :3, :3]), list(T[:, :3, 3:])  # 3x3 rotations, 3x1 translations


def opencv_frames(cv2, F: np.ndarray, C: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{method: (T_flange_cam, T_target_base)}`` of OpenCV's solvers from the flange
    poses in the base ``F`` (K, 4, 4) and the target's PnP poses in the camera ``C``."""
    out = {}
    for m in HAND_EYE:
        flag = getattr(cv2, f"CALIB_HAND_EYE_{m.upper()}")
        R, t = cv2.calibrateHandEye(*_cv2_lists(F), *_cv2_lists(C), method=flag)
        X = _pose(R, t)  # cam2gripper
        out[m] = X, _mean_pose(se3.inverse(F @ X @ C))
    B = se3.inverse(F)
    for m in ROBOT_WORLD:
        flag = getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{m.upper()}")
        # world = the target: world2cam = C, base2gripper = F^-1; out: base2world =
        # T_target_base, gripper2cam = T_cam_flange
        R_bw, t_bw, R_gc, t_gc = cv2.calibrateRobotWorldHandEye(*_cv2_lists(C), *_cv2_lists(B),
                                                                method=flag)
        out[m] = se3.inverse(_pose(R_gc, t_gc)), _pose(R_bw, t_bw)
    return out


def _framed(model, X: np.ndarray, Z: np.ndarray):
    """``model`` with the target-to-base frame ``Z`` and the tool moved by ``X``."""
    return model.replace(base=Z, home=model.home @ X)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def pnp_pose_data(sim):
    """The PnP poses of the calibration views as full-pose measurements of the camera in
    the target frame, with the sigmas of their scatter against the truth (per axis, RMS)."""
    first, C, _ = view_poses(sim.nominal, sim.measurements)
    q = sim.measurements.q[first]
    P = se3.inverse(C)
    T = poecal.forward_kinematics(sim.true, q, frame="world")
    dp = P[:, :3, 3] - T[:, :3, 3]
    dr = so3.log(P[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2))
    sigmas = poecal.Sigmas(position_m=float(np.sqrt(np.mean(dp**2))),
                           rotation_rad=float(np.sqrt(np.mean(dr**2))))
    return q, C, poecal.Measurements.from_poses(q, P), sigmas


def trial(nominal, noise: float, rng: np.random.Generator, cv2) -> dict:
    """One simulated calibration and every method's held-out errors on it."""
    tgt = checkerboard(*TARGET)
    sim = poecal.simulate_camera_calibration(nominal, CAMERA, tgt, N_VIEWS, rng,
                                             perturbation=PERTURBATION, noise_px=noise,
                                             n_holdout=N_HOLDOUT)
    qh = np.unique(sim.holdout.q, axis=0)
    models, seconds, converged = {}, {}, {}
    res, seconds["pixels"] = _timed(lambda: poecal.calibrate(
        sim.nominal, sim.measurements, sigmas=poecal.Sigmas(pixel=noise)))
    models["pixels"], converged["pixels"] = res.model, bool(res.converged)
    q, C, pose_meas, pose_sigmas = pnp_pose_data(sim)
    start, seconds["start"] = _timed(lambda: sim.nominal.replace(
        **view_frames(sim.nominal, sim.measurements)))
    models["start"] = start
    res, seconds["pnp_poses"] = _timed(lambda: poecal.calibrate(start, pose_meas,
                                                                sigmas=pose_sigmas))
    models["pnp_poses"], converged["pnp_poses"] = res.model, bool(res.converged)
    true_check, start_vs_shah = {}, None
    if cv2 is not None:
        F = poecal.forward_kinematics(sim.nominal, q)  # the nominal flange in the base
        frames, t = _timed(lambda: opencv_frames(cv2, F, C))
        for m, (X, Z) in frames.items():
            models[m], seconds[m] = _framed(sim.nominal, X, Z), t / len(frames)
        # poecal's start is Shah's solution too: the two predictions should coincide
        start_vs_shah = camera_pose_error(models["start"], models["shah"], qh)[0]
        # the same solvers on the true kinematics: the true camera pose in the base as F
        # (so X is about the identity): what is left comes from the PnP poses alone
        true_base = sim.true.replace(base=np.eye(4))
        Ft = poecal.forward_kinematics(true_base, q)
        for m, (X, Z) in opencv_frames(cv2, Ft, C).items():
            true_check[m] = camera_pose_error(_framed(true_base, X, Z), sim.true, qh)[0]
    out = {"floor_px": poecal.validate(sim.true, sim.holdout).position_rms,
           "pnp_sigma_position_m": pose_sigmas.position_m,
           "pnp_sigma_rotation_rad": pose_sigmas.rotation_rad,
           "converged": converged, "true_kinematics_position_m": true_check,
           "start_vs_opencv_shah_m": start_vs_shah,
           "image_points": len(sim.measurements), "holdout_points": len(sim.holdout),
           "methods": {}}
    for m, model in models.items():
        pos, rot = camera_pose_error(model, sim.true, qh)
        out["methods"][m] = {"position_m": pos, "rotation_rad": rot,
                             "reprojection_px": poecal.validate(model, sim.holdout).position_rms,
                             "seconds": seconds[m]}
    return out


def _median(trials: list[dict], *path) -> float:
    vals = []
    for t in trials:
        for k in path:
            t = t[k]
        vals.append(t)
    return float(np.median(vals))


def cell(robot: str, noise: float, trials: list[dict]) -> dict:
    """The medians over seeds of one robot at one noise level, and the paired ratios."""
    methods = {}
    for m in trials[0]["methods"]:
        methods[m] = {k: _median(trials, "methods", m, k)
                      for k in ("position_m", "rotation_rad", "reprojection_px", "seconds")}
    ratio = [t["methods"]["pnp_poses"]["position_m"] / t["methods"]["pixels"]["position_m"]
             for t in trials]
    rot_ratio = [t["methods"]["pnp_poses"]["rotation_rad"]
                 / t["methods"]["pixels"]["rotation_rad"] for t in trials]
    reproj = [t["methods"]["pixels"]["reprojection_px"] / t["floor_px"] for t in trials]
    pnp_reproj = [t["methods"]["pnp_poses"]["reprojection_px"] / t["floor_px"] for t in trials]
    cv = [m for m in HAND_EYE + ROBOT_WORLD if m in methods]
    best = min(cv, key=lambda m: methods[m]["position_m"]) if cv else None
    return {
        "robot": robot, "noise_px": noise, "seeds": len(trials),
        "floor_px": _median(trials, "floor_px"), "floor_expected_px": noise * np.sqrt(2.0),
        "pnp_sigma_position_m": _median(trials, "pnp_sigma_position_m"),
        "pnp_sigma_rotation_rad": _median(trials, "pnp_sigma_rotation_rad"),
        "methods": methods,
        "position_ratio_pnp_over_pixels": float(np.median(ratio)),
        "position_ratio_by_seed": ratio,
        "rotation_ratio_pnp_over_pixels": float(np.median(rot_ratio)),
        "reprojection_over_floor": float(np.median(reproj)),
        "reprojection_over_floor_by_seed": reproj,
        "pnp_reprojection_over_floor": float(np.median(pnp_reproj)),
        "best_opencv": best,
        "best_opencv_position_over_pixels": (None if best is None else
                                             methods[best]["position_m"]
                                             / methods["pixels"]["position_m"]),
        "true_kinematics_position_m": {m: float(np.median([t["true_kinematics_position_m"][m]
                                                           for t in trials])) for m in cv},
        "start_vs_opencv_shah_max_m": (None if not cv else
                                       max(t["start_vs_opencv_shah_m"] for t in trials)),
        "not_converged": {m: int(sum(not t["converged"][m] for t in trials))
                          for m in ("pixels", "pnp_poses")},
        "image_points_median": _median(trials, "image_points"),
    }


def run(quick: bool) -> dict:
    try:
        import cv2
    except ImportError:  # the poecal methods still run; OpenCV's are reported missing
        cv2 = None
    seeds = 2 if quick else 8
    cells = []
    for i, robot in enumerate(ROBOTS):
        nominal = poecal.robots.load(robot)
        for j, noise in enumerate(NOISES_PX):
            trials = [trial(nominal, noise, np.random.default_rng([21, i, j, s]), cv2)
                      for s in range(seeds)]
            c = cell(robot, noise, trials)
            cells.append(c)
            px, pp = c["methods"]["pixels"], c["methods"]["pnp_poses"]
            print(f"  {robot} {noise:g} px: held-out position pixels {px['position_m'] * 1e6:.0f}"
                  f" µm, PnP poses {pp['position_m'] * 1e6:.0f} µm "
                  f"({c['position_ratio_pnp_over_pixels']:.2f}x); reprojection "
                  f"{px['reprojection_px']:.3f} px = {c['reprojection_over_floor']:.3f}x the "
                  f"noise alone", flush=True)
    worst_pos = min(cells, key=lambda c: c["position_ratio_pnp_over_pixels"])
    worst_rep = max(cells, key=lambda c: c["reprojection_over_floor"])
    return {
        "robots": list(ROBOTS), "robot_labels": ROBOT_LABELS, "setup": "eye-in-hand",
        "camera": f"{CAMERA.width} x {CAMERA.height}, fx = fy = {CAMERA.intrinsics[0]:g} px, "
                  f"plumb_bob {tuple(float(k) for k in CAMERA.intrinsics[4:])}",
        "target": f"{TARGET[0]} x {TARGET[1]} checkerboard, {TARGET[2] * 1e3:g} mm squares",
        "views": N_VIEWS, "holdout_views": N_HOLDOUT, "noises_px": list(NOISES_PX),
        "seeds": seeds, "perturbation": "1 mm, 0.1 deg per axis; joint offsets 0.1 deg",
        "opencv": None if cv2 is None else cv2.__version__, "labels": LABELS,
        "cells": cells,
        "targets": {
            "position_ratio": TARGET_POSITION_RATIO, "reprojection": TARGET_REPROJECTION,
            "worst_position_ratio": worst_pos["position_ratio_pnp_over_pixels"],
            "worst_position_cell": f"{worst_pos['robot']}, {worst_pos['noise_px']:g} px",
            "worst_reprojection_over_floor": worst_rep["reprojection_over_floor"],
            "worst_reprojection_cell": f"{worst_rep['robot']}, {worst_rep['noise_px']:g} px",
            "position_met": worst_pos["position_ratio_pnp_over_pixels"] >= TARGET_POSITION_RATIO,
            "reprojection_met": worst_rep["reprojection_over_floor"] <= TARGET_REPROJECTION,
        },
    }


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    print(json.dumps(run("--quick" in sys.argv), indent=1, default=float))
