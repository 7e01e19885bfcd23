"""``poecal detect``: a calibration board found in images -> the pixel file of its corners."""

from __future__ import annotations

import argparse

import poecal
from poecal.cli.context import Console, Outputs, collect_warnings, read_input, shown, warn
from poecal.cli.options import ModelSource
from poecal.errors import DataError, ModelError

HELP = "find a checkerboard or ChArUco board in images and write its corners' pixels"


def register(sub, common) -> None:
    p = sub.add_parser("detect", parents=[common], help=HELP, description=(
        HELP + " with the joint readings of each image: a measurement file of image points "
        "for 'poecal calibrate'. TARGET.yaml names the board (checkerboard: inner corners; "
        "charuco: squares, as OpenCV's CharucoBoard). JOINTS.csv has the joint columns (the "
        "model's joint names, or q1..qn without --model) and either an image column (each "
        "image's row: its file name, or its name without extension) or none (the rows in "
        "the order of the images). PIXELS.csv has the joints, image (file name), point (the "
        "corner id), u, v (pixels; (0, 0) the centre of the top-left pixel). Needs OpenCV "
        "(pip install 'poecal[camera]')."))
    p.add_argument("images", nargs="+", metavar="IMAGE", help="the images (PNG, JPEG, ...)")
    p.add_argument("--target", required=True, metavar="TARGET.yaml", help="the board")
    p.add_argument("--camera", required=True, metavar="CAM.yaml",
                   help="the camera (ROS camera_info or OpenCV YAML): its image size is "
                        "checked")
    p.add_argument("--joints", required=True, metavar="JOINTS.csv",
                   help="the joint readings of each image")
    p.add_argument("-o", "--output", required=True, metavar="PIXELS.csv",
                   help="pixel file to write")
    p.add_argument("--model", metavar="MODEL",
                   help="robot model whose joint names JOINTS.csv uses (a file or "
                        "builtin:NAME); default: columns q1..qn")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    files = {"target": args.target, "camera": args.camera, "joint file": args.joints}
    images = args.images
    with Outputs([*files.values(), args.model, *images]) as out, collect_warnings():
        out.add(args.output)
        read = {role: read_input(spec) for role, spec in files.items()}
        model = None
        if args.model is not None:
            model = ModelSource(read_input(args.model, ModelError)).load()  # type: ignore
        target = poecal.io.load_target(read["target"])
        camera = poecal.io.load_camera(read["camera"])
        joints = poecal.io.load_image_joints(read["joint file"], images, model)
        found = poecal.io.detect_target(images, target, size=(camera.width, camera.height))
        if not any(d.found for d in found):
            raise DataError(f"the {target.kind} was found in none of the {len(found)} images",
                            source=args.target)
        q, image, point, uv = poecal.io.pixel_rows(found, joints.q)
        out.write(args.output, lambda p, inputs: poecal.io.write_image_points(
            p, joints.joint_names, q, image, point, uv, inputs=inputs), suffix=".csv")
    console = Console.from_args(args)
    for d in found:
        if not d.found:
            warn(f"{d.path}: the {target.kind} was not found; the image is left out")
        elif d.note:
            console.echo(f"{d.path}: {d.note}")
    n = sum(d.found for d in found)
    console.echo(f"found the {target.kind} in {n} of {len(found)} images ({len(uv)} points; "
                 f"joint readings by {joints.matched_by}); wrote {shown(args.output)}")
    return 0
