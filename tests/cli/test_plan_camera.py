"""``poecal plan --camera --target`` plans images that see the target, and ``poecal analyze``
with the same options reads the plan (as images) or a file of image points (issue 21)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import poecal
from poecal.calibration.planning import TargetInView
from poecal.geometry.target import checkerboard
from poecal.kinematics.camera import Camera

CAMERA = Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob", (-0.1, 0.05, 0.001, -0.0005, 0.0),
                1280, 1024)
BOARD = checkerboard(9, 6, 0.03)
FAST = ("--pool", "120", "--no-floor", "-q")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A UR10 with the eye-in-hand frames (no camera in the file), the camera, the board."""
    d = tmp_path_factory.mktemp("plan_camera")
    rig = poecal.camera_rig(poecal.robots.load("ur10"), CAMERA, BOARD)
    poecal.dump_model(rig.replace(camera=None), d / "rig.yaml")
    poecal.dump_camera(CAMERA, d / "cam.yaml")
    (d / "board.yaml").write_text("checkerboard: {cols: 9, rows: 6, square: 0.03}\n")
    return d, rig


@pytest.fixture(scope="module")
def planned(files):
    from poecal.cli.main import main

    d, _ = files
    assert main(["plan", str(d / "rig.yaml"), "--camera", str(d / "cam.yaml"), "--target",
                 str(d / "board.yaml"), "-n", "8", "-o", str(d / "plan.csv"), "--json",
                 str(d / "plan.json"), "--max-view-angle-deg", "50", *FAST]) == 0
    return d


def test_plan_writes_views_that_see_the_board(files, planned):
    d, rig = files
    q = poecal.load_joints(d / "plan.csv", rig)
    assert q.shape == (8, 6)
    view = TargetInView(BOARD, max_angle=np.deg2rad(50))
    assert all(c.passed.all() for c in view.check(rig, q))
    s = json.loads((d / "plan.json").read_text())
    assert s["kind"] == "pixel" and s["markers"] == []
    assert s["rank"] == s["expected_rank"] == s["parameters"] == 30
    assert [c["constraint"] for c in s["constraints"]][:4] == ["n_candidates", "margin", "image",
                                                               "angle"]
    assert s["constraints"][3]["description"] == "with the target viewed within 50 deg of head-on"
    o = s["options"]
    assert (o["setup"], o["sigma_pixel"], o["max_angle_deg"], o["margin_px"]) == \
        ("eye-in-hand", 0.2, 50.0, None)
    assert {r["role"] for r in s["inputs"]} == {"model", "camera", "target"}
    assert s["position_std_rms"] < s["random_position_std_rms"]


def test_plan_says_what_it_planned(cli, files, tmp_path):
    d, _ = files
    r = cli("plan", d / "rig.yaml", "--camera", d / "cam.yaml", "--target", d / "board.yaml",
            "-n", "8", "-o", tmp_path / "p.csv", *FAST[:-1])
    assert r.code == 0, r.err
    assert r.out.startswith("planned 8 configurations (I-optimal, measuring an image of the "
                            "target at each) from 120 candidates for 30 identifiable parameters")
    assert "aimed at the target" in r.out
    assert "with every corner of the target 20 px or more inside the image" in r.out


def test_analyze_reads_the_plan_as_images_and_a_file_of_image_points(cli, files, planned):
    d, rig = files
    camera = ("--camera", d / "cam.yaml", "--target", d / "board.yaml")
    r = cli("analyze", d / "rig.yaml", d / "plan.csv", *camera)
    assert r.code == 0, r.err
    lines = r.out.splitlines()
    assert lines[0] == (f"{d / 'plan.csv'}: joints only, read as a plan of 8 images of the "
                        "target (432 image points in view)")
    assert lines[1] == "432 measurements (864 equations), parameter set 'full': 30 parameters"
    assert lines[2] == "rank 30 (expected 30 with generic data)"
    assert any(ln.startswith("  only 8 distinct configurations among 432 measurements (54 "
                             "image points read at each): ") for ln in lines)
    # the images taken there, as a detection writes them
    q = poecal.load_joints(d / "plan.csv", rig)
    meas = poecal.simulate_image_points(rig, q, BOARD, np.random.default_rng(0), noise_px=0.2)
    poecal.dump_measurements(meas, rig, d / "pixels.csv")
    r = cli("analyze", d / "rig.yaml", d / "pixels.csv", *camera, "--json", d / "a.json")
    assert r.code == 0, r.err
    a = json.loads((d / "a.json").read_text())
    assert (a["measurements"], a["rank"], a["expected_rank"], a["joints_only"]) == \
        (len(meas), 30, 30, False)
    # at the same sigma (0.2 px) the plan and the images taken at it predict the same
    r = cli("analyze", d / "rig.yaml", d / "plan.csv", *camera, "--json", d / "b.json")
    b = json.loads((d / "b.json").read_text())
    assert b["joints_only"] is True and b["measurements"] == 432
    assert b["predicted_accuracy"]["position_std_rms"] == pytest.approx(
        a["predicted_accuracy"]["position_std_rms"], rel=0.05)


@pytest.mark.parametrize("args, message", [
    (("--target", "{d}/board.yaml"),
     "--camera: the model 'UR10 (pybotics modified DH)' has no camera: give its intrinsics "
     "(--camera CAM.yaml) to plan images"),
    (("--camera", "{d}/cam.yaml", "--view-margin-px", "5"),
     "--view-margin-px: goes with --target (the target the camera is to see)"),
    (("--camera", "{d}/cam.yaml"),
     "--camera: goes with --target (the target the camera is to see)"),
    (("--camera", "{d}/cam.yaml", "--target", "{d}/board.yaml", "--view-fraction", "0"),
     "--view-fraction: must be above 0 and at most 1, got 0"),
    (("--camera", "{d}/cam.yaml", "--target", "{d}/board.yaml", "--view-distance", "3,2"),
     "--view-distance: expected (MIN, MAX) metres with 0 <= MIN < MAX, got (3.0, 2.0)"),
    (("--camera", "{d}/cam.yaml", "--target", "{d}/board.yaml", "--kind", "pose"),
     "--kind: a target goes with image points, not pose data"),
])
def test_plan_refuses_camera_options_that_do_not_go_together(cli, files, tmp_path, args,
                                                             message):
    d, _ = files
    r = cli("plan", d / "rig.yaml", "-n", "8", "-o", tmp_path / "p.csv", *FAST,
            *(a.format(d=d) for a in args))
    assert r.code == 2 and r.err_lines == [f"poecal: error: {message}"]
    assert not (tmp_path / "p.csv").exists()


def test_plan_says_when_too_few_views_are_left(cli, files, tmp_path):
    d, _ = files
    r = cli("plan", d / "rig.yaml", "--camera", d / "cam.yaml", "--target", d / "board.yaml",
            "-n", "8", "-o", tmp_path / "p.csv", *FAST, "--view-distance", "3,4")
    assert r.code == 2
    assert r.err.startswith("poecal: error: --view-distance: only 0 candidate configurations "
                            "are left (1200 aimed at the target, ")
    assert "with the target 3-4 m from the camera); 8 are needed" in r.err


def test_analyze_of_a_plan_whose_views_miss_the_target_names_the_file(cli, files, tmp_path):
    d, rig = files
    (tmp_path / "zeros.csv").write_text(",".join(rig.joint_names) + "\n" + "0,0,0,0,0,0\n" * 2)
    r = cli("analyze", d / "rig.yaml", tmp_path / "zeros.csv", "--camera", d / "cam.yaml",
            "--target", d / "board.yaml")
    assert r.code == 2
    assert r.err_lines == [f"poecal: error: {tmp_path / 'zeros.csv'}: configuration 1 sees 0 of "
                           "the target's 54 points in the image (2 of the 2 configurations too "
                           "few); a view needs at least 4: is the model's base and tool frame "
                           "the camera setup's?"]
