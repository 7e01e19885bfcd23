"""Simulated camera calibrations on the command line: ``poecal simulate --camera ...``
(images of a target from a camera setup on a perturbed model, as a pixel file) and
``poecal demo --camera`` (simulate, calibrate from the pixels, report), over
:func:`poecal.simulate_camera_calibration`."""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import yaml

import poecal
from poecal.cli.arguments import number, positive_int
from poecal.cli.camera import CameraOptions, add_camera
from poecal.cli.context import Console, Outputs, session, shown, warn
from poecal.cli.options import ModelSource
from poecal.cli.text import stats_table
from poecal.report import calibration_summary, numbers

__all__ = ["add_simulate_camera", "simulate_views", "add_demo_camera", "demo_views",
           "camera_demo_lines"]


def add_simulate_camera(p: argparse.ArgumentParser) -> None:
    """``simulate``'s image-point options (with :func:`~poecal.cli.camera.add_camera`'s)."""
    add_camera(p)
    g = p.add_argument_group("simulated images (with --camera and --target)")
    g.add_argument("--views", type=positive_int, default=30, metavar="N",
                   help="images of the target, each from its own configuration (default 30)")
    g.add_argument("--noise-px", type=number(0.0, 1e3), default=0.3, metavar="PX",
                   help="pixel noise per axis, 0 to 1000 (default 0.3)")
    g.add_argument("--keep-frames", action="store_true",
                   help="MODEL's base and tool frames are the camera setup already (a true or "
                        "calibrated model): keep them (default: place a camera 4 cm off the "
                        "flange and the target in front of the robot)")


def simulate_views(args: argparse.Namespace, perturbation: poecal.Perturbation) -> int:
    """``poecal simulate --camera CAM --target TARGET``: images of the target from a camera
    setup on a perturbed MODEL (:func:`poecal.simulate_camera_calibration`), as a pixel
    file; the true model (with the camera and target frames) to ``--truth``."""
    camera = CameraOptions.from_args(args)
    for option, given in (("--camera", camera.camera), ("--target", camera.target)):
        if given is None:
            raise poecal.DataError("simulated images need both --camera and --target",
                                   where=option)
    with session(ModelSource.from_args(args), outputs=[args.output],
                 model_outputs=[args.truth], camera=camera) as (inputs, out):
        model = inputs.model
        sim = poecal.simulate_camera_calibration(
            model, model.camera, inputs.target, args.views, np.random.default_rng(args.seed),
            setup=camera.setup, perturbation=perturbation, noise_px=args.noise_px,
            place=not args.keep_frames)
        out.write_measurements(sim.measurements, model, args.output)
        if args.truth:
            out.write_model(sim.true, args.truth)
    meas = sim.measurements
    Console.from_args(args).echo(
        f"wrote {len(meas)} image points of {args.views} views ({camera.setup}) to "
        f"{shown(args.output)}; the nominal model has no camera or target frames: "
        "calibrate finds them from the images")
    return 0


#: The demo's camera: 1280 x 1024 px, a mild barrel distortion.
DEMO_CAMERA = {"fx": 1000.0, "fy": 1000.0, "cx": 640.0, "cy": 512.0,
               "distortion": (-0.1, 0.05, 0.001, -0.0005, 0.0), "width": 1280, "height": 1024}
#: The demo's target (as its file says it).
DEMO_TARGET = {"checkerboard": {"cols": 9, "rows": 6, "square": 0.03}}
#: The user's camera file: what a camera calibration gave, 0.5 % off in focal length.
FOCAL_ERROR = 1.005
CAMERA_FILES = {"nominal": "nominal.yaml", "camera": "camera.yaml", "target": "target.yaml",
                "truth": "true-hidden.yaml", "data": "pixels.csv",
                "holdout": "holdout-pixels.csv", "model": "calibrated.yaml",
                "calibrated_camera": "calibrated-camera.yaml", "json": "summary.json",
                "report": "report.html"}


def add_demo_camera(p: argparse.ArgumentParser) -> None:
    p.add_argument("--camera", action="store_true",
                   help="calibrate from camera pixels instead: an eye-in-hand camera sees a "
                        "checkerboard in --poses images (--holdout-poses held out); the fit "
                        "finds the camera and board frames itself and refines the intrinsics")


def demo_views(args: argparse.Namespace, nominal: poecal.RobotModel,
               perturbation: poecal.Perturbation) -> int:
    """``poecal demo --camera``: simulated images of a checkerboard from a camera on the
    tool of a perturbed ``nominal``, calibrated from the pixels (kinematics, both frames,
    the intrinsics), validated on held-out images, reported."""
    t0 = time.perf_counter()
    console = Console.from_args(args)
    with Outputs([]) as out:  # the folder, if it creates it, goes again on failure
        outdir = out.make_folder(args.output_dir)
        paths = {k: outdir / v for k, v in CAMERA_FILES.items()}
        for p in paths.values():
            out.add(p)
        true_camera = poecal.Camera(**DEMO_CAMERA, name="demo camera")
        target = poecal.io.target_from_dict(DEMO_TARGET, source=str(paths["target"]))
        sim = poecal.simulate_camera_calibration(
            nominal, true_camera, target, args.poses, np.random.default_rng(args.seed),
            perturbation=perturbation, noise_px=NOISE_PX, n_holdout=args.holdout_poses)
        scale = np.ones(len(true_camera.intrinsics))
        scale[:2] = FOCAL_ERROR
        model = nominal.replace(camera=true_camera.with_intrinsics(true_camera.intrinsics * scale))
        meas = dataclasses.replace(sim.measurements, source=str(paths["data"]))
        with console.progress(50, "calibrating") as cb:
            result = poecal.calibrate(model, meas, holdout=sim.holdout, intrinsics=True,
                                      sigmas=poecal.Sigmas(pixel=NOISE_PX), callback=cb)
        for key, m in (("nominal", model), ("truth", sim.true), ("model", result.model)):
            out.write_model(m, paths[key])
        out.write_camera(model, paths["camera"])
        out.write_camera(result.model, paths["calibrated_camera"])
        out.write_text(paths["target"], yaml.safe_dump(DEMO_TARGET, sort_keys=False))
        for key, data in (("data", meas), ("holdout", sim.holdout)):
            out.write_measurements(data, model, paths[key])
        record = {"role": "model", "path": f"builtin:{args.robot} ({nominal.name})",
                  "sha256": None}
        options = {"argv_command": "demo", "seed": args.seed, "poses": args.poses,
                   "holdout_poses": args.holdout_poses, "camera": True}
        out.write_reports(lambda: calibration_summary(result, command="demo", inputs=[record],
                                                      options=options), json_path=paths["json"],
                          html_path=paths["report"])
    for text in result.warnings:
        warn(text)
    console.echo(*camera_demo_lines(result, sim, model), f"report: {paths['report']}  (also "
                 f"{', '.join(v for k, v in CAMERA_FILES.items() if k != 'report')} in "
                 f"{outdir}; {time.perf_counter() - t0:.1f} s)")
    return 0


#: The demo's pixel noise (px, per axis).
NOISE_PX = 0.3


def camera_demo_lines(result: poecal.CalibrationResult, sim: poecal.CameraSimulation,
                      start: poecal.RobotModel) -> list[str]:
    """What ``poecal demo --camera`` found: the errors in pixels, the noise floor, the
    camera's held-out pose error against the hidden truth, the focal lengths."""
    held = result.holdout
    q = sim.holdout.q
    T_fit = poecal.forward_kinematics(result.model, q, frame="world")
    T_true = poecal.forward_kinematics(sim.true, q, frame="world")
    err = np.linalg.norm(T_fit[:, :3, 3] - T_true[:, :3, 3], axis=1)
    fx = [m.camera.fx for m in (start, result.model, sim.true)]
    return [
        f"{result.nominal.name}: {len(np.unique(result.data.measurements.view))} images of a "
        f"9 x 6 checkerboard, calibrated {result.identifiability.rank} parameters (kinematics, "
        f"camera and board frames, intrinsics) in {result.iterations} iterations",
        stats_table([("calibration images, start", result.before),
                     ("calibration images, calibrated", result.after),
                     ("held-out, start", held.before_stats),
                     ("held-out, calibrated", held.after_stats)]),
        f"held-out reprojection error: {held.before_stats.position_rms:.3g} px RMS -> "
        f"{held.after_stats.position_rms:.3g} px RMS (the pixel noise alone gives "
        f"{NOISE_PX * np.sqrt(2):.3g} px)",
        f"held-out camera position: {numbers.length(float(np.sqrt(np.mean(err ** 2))))} RMS "
        f"from the hidden true camera; focal length fx {fx[0]:.1f} px (camera file) -> "
        f"{fx[1]:.1f} px (true {fx[2]:.1f} px)"]
