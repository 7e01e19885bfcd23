"""The camera calibration on the command line: simulate images, calibrate from the pixels
(the frames found, the intrinsics refined and written), validate, the demo."""

from __future__ import annotations

import json

import numpy as np
import pytest

import poecal

CAMERA = poecal.Camera(1000.0, 1000.0, 640.0, 512.0, "plumb_bob",
                       (-0.1, 0.05, 0.001, -0.0005, 0.0), 1280, 1024)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from poecal.cli.main import main

    d = tmp_path_factory.mktemp("camera")
    poecal.dump_camera(CAMERA, d / "cam.yaml")
    (d / "target.yaml").write_text("checkerboard: {cols: 9, rows: 6, square: 0.03}\n")
    common = ["--camera", str(d / "cam.yaml"), "--target", str(d / "target.yaml")]
    assert main(["simulate", "builtin:ur10", *common, "--views", "16", "--seed", "5",
                 "-o", str(d / "px.csv"), "--truth", str(d / "true.yaml"), "-q"]) == 0
    assert main(["simulate", str(d / "true.yaml"), *common, "--views", "6", "--seed", "6",
                 "--perturb-mm", "0", "--perturb-deg", "0", "--keep-frames",
                 "-o", str(d / "held.csv"), "-q"]) == 0
    return d, common


def test_simulated_images_calibrate_from_the_flange(files, cli):
    d, common = files
    # a camera file 1 % off in focal length, as an earlier camera calibration might give
    poecal.dump_camera(CAMERA.with_intrinsics(CAMERA.intrinsics * np.r_[1.01, 1.01, [1] * 7]),
                       d / "cam-off.yaml")
    r = cli("calibrate", "builtin:ur10", d / "px.csv", "--camera", d / "cam-off.yaml",
            "--target", d / "target.yaml", "--sigma-pixel", "0.3", "--refine-intrinsics",
            "--camera-out", d / "cam-fit.yaml", "-o", d / "cal.yaml", "--json", d / "s.json",
            "--holdout", d / "held.csv")
    assert r.code == 0, r.err
    assert "wrote" in r.out and "cam-fit.yaml (calibrated camera)" in r.out
    s = json.loads((d / "s.json").read_text())
    assert s["after"]["quantity"] == "pixel" and s["options"]["refine_intrinsics"] is True
    assert s["options"]["sigma_pixel_px"] == 0.3
    assert 0.3 < s["after"]["position_rms"] < 0.47  # px: the noise is 0.3 px per axis
    fitted = poecal.load_camera(d / "cam-fit.yaml")
    assert abs(fitted.fx - CAMERA.fx) < 3.0  # from 1010 px
    model = poecal.load_model(d / "cal.yaml")  # the model file carries the camera
    np.testing.assert_allclose(model.camera.intrinsics, fitted.intrinsics, rtol=0, atol=0)
    # validate: the calibrated model's own camera; the held-out images within the noise
    r = cli("validate", d / "cal.yaml", d / "held.csv", "--target", d / "target.yaml",
            "--json", d / "v.json")
    assert r.code == 0, r.err
    v = json.loads((d / "v.json").read_text())
    assert v["errors"]["quantity"] == "pixel"
    assert v["errors"]["position_rms"] < 0.3 * np.sqrt(2) * 1.2


def test_the_camera_options_are_checked(files, cli):
    d, common = files
    r = cli("calibrate", "builtin:ur10", d / "px.csv", "--target", d / "target.yaml",
            "-o", d / "x.yaml")
    assert r.code == 2 and "image points need a camera" in r.err and not (d / "x.yaml").exists()
    r = cli("calibrate", "builtin:ur10", d / "px.csv", "--camera", d / "cam.yaml",
            "-o", d / "x.yaml")
    assert r.code == 2 and "need the target they saw: give --target" in r.err
    r = cli("calibrate", "builtin:ur10", d / "px.csv", *common, "-o", d / "x.yaml",
            "--camera-out", d / "cam.yaml")
    assert r.code == 2 and "cam.yaml" in r.err and "input" in r.err
    assert poecal.load_camera(d / "cam.yaml").fx == CAMERA.fx  # the input is untouched
    r = cli("simulate", "builtin:ur10", "--target", d / "target.yaml", "-o", d / "y.csv")
    assert r.code == 2 and "--camera" in r.err and not (d / "y.csv").exists()
    r = cli("calibrate", "builtin:ur10", d / "px.csv", *common, "--setup", "eye-to-hand",
            "-o", d / "z.yaml")
    assert r.code == 2 and not (d / "z.yaml").exists()


def test_the_camera_demo_runs_end_to_end(tmp_path, cli):
    r = cli("demo", "--camera", "--robot", "ur10", "--poses", "12", "--holdout-poses", "4",
            "-o", tmp_path / "demo")
    assert r.code == 0, r.err
    assert "held-out reprojection error" in r.out
    for name in ("pixels.csv", "camera.yaml", "target.yaml", "calibrated.yaml",
                 "calibrated-camera.yaml", "report.html", "summary.json"):
        assert (tmp_path / "demo" / name).exists(), name
    # the files it wrote calibrate again through the CLI
    d = tmp_path / "demo"
    r = cli("calibrate", d / "nominal.yaml", d / "pixels.csv", "--target", d / "target.yaml",
            "--sigma-pixel", "0.3", "-o", tmp_path / "again.yaml")
    assert r.code == 0, r.err


def test_the_default_robots_camera_demo_finds_a_few_views_too(tmp_path, cli):
    # the PUMA reaches about one camera pose in eight tried: 16 views once fell short by
    # one in the first round of 128 candidates
    r = cli("demo", "--camera", "--poses", "12", "--holdout-poses", "4", "-o", tmp_path / "d")
    assert r.code == 0, r.err
    assert "held-out reprojection error" in r.out
    summary = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert len(summary["data"]["calibration"]["views"]) == 12
    assert len(summary["data"]["holdout"]["views"]) == 4


def test_the_readme_camera_commands_run_as_written(tmp_path, monkeypatch, capsys, root):
    import re
    import shlex

    from poecal.cli.main import main

    text = (root / "README.md").read_text()
    block = re.search(r"<!-- camera-commands[^>]*-->\s*```sh\n(.*?)```", text, re.S).group(1)
    cmds = [shlex.split(ln, comments=True) for ln in block.splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")]
    assert [c[0] for c in cmds] == [".venv/bin/poecal"] * 3
    monkeypatch.chdir(tmp_path)
    out = []
    for argv in cmds:
        assert main(argv[1:]) == 0, (argv, capsys.readouterr().err)
        out.append(capsys.readouterr().out)
    assert "held-out reprojection error" in out[0] and "px" in out[2]
    fitted = poecal.load_camera(tmp_path / "camera-demo" / "fitted-camera.yaml")
    assert abs(fitted.fx - 1000.0) < 1.0  # the camera file said 1005 px


def test_term_selection_on_pixels_reads_in_pixels(files, cli):
    d, common = files
    r = cli("calibrate", "builtin:ur10", d / "px.csv", *common, "--sigma-pixel", "0.3",
            "--select", "--folds", "3", "-o", d / "sel.yaml")
    assert r.code == 0, r.err
    table = r.out.split("gain:")[0]
    assert "gain vs geometric (px²)" in table and " px " in table and "mm" not in table
