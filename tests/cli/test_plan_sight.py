"""``plan --acceptance-deg`` and ``--line-of-sight`` (issue 20 §3): the reflectors face the
tracker in every planned configuration, the beam clears the URDF's collision meshes."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
from pathlib import Path

import numpy as np
import pytest

import poecal
import poecal.io as pio

FAST = ("--pool", "300", "--sigma-position-um", "20")


@pytest.fixture
def normals_model(tmp_path):
    """The built-in UR5 with smr1 and smr2 facing along the tool's z axis (smr3 none)."""
    m = poecal.robots.load("ur5")
    ms = tuple(dataclasses.replace(k, normal=np.array([0, 0, 1.0])) if i < 2 else k
               for i, k in enumerate(m.markers))
    path = tmp_path / "ur5n.yaml"
    poecal.dump_model(m.replace(markers=ms), path)
    return path


def facing_deg(model, q, tracker):
    """Each normal marker's angle (deg) to the tracker, computed from the poses."""
    T = poecal.forward_kinematics(model, q, frame="world")
    out = []
    for k in model.markers:
        if k.normal is None:
            continue
        x = T[:, :3, :3] @ k.position + T[:, :3, 3]
        n = T[:, :3, :3] @ k.normal
        d = np.asarray(tracker) - x
        out.append(np.degrees(np.arccos(np.sum(n * d, 1) / np.linalg.norm(d, axis=1))))
    return np.array(out)


def test_plan_keeps_the_reflectors_facing_the_tracker(cli, tmp_path, normals_model):
    out = tmp_path / "p.csv"
    r = cli("plan", normals_model, "-n", "10", "-o", out, *FAST, "--tracker", "3,0,0.5")
    assert r.code == 0, r.err
    assert ("with every reflector facing the tracker within 30 deg (1 of 3 markers without "
            "a normal, not checked)") in r.out
    assert ("line of sight: not checked (the model has no collision geometry; --link-radius "
            "M checks the beam against capsules)") in r.out
    model = pio.load_model(normals_model)
    q = pio.load_joints(out, model)
    assert facing_deg(model, q, (3, 0, 0.5)).max() <= 30 + 1e-9
    wide = tmp_path / "w.csv"
    r = cli("plan", normals_model, "-n", "10", "-o", wide, *FAST, "--tracker", "3,0,0.5",
            "--acceptance-deg", "50", "--json", tmp_path / "w.json")
    assert r.code == 0 and "within 50 deg" in r.out
    options = json.loads((tmp_path / "w.json").read_text())["options"]
    assert options["acceptance_deg"] == 50 and options["line_of_sight"] is None
    assert facing_deg(model, pio.load_joints(wide, model), (3, 0, 0.5)).max() <= 50 + 1e-9


@pytest.mark.parametrize("args, message", [
    (("--acceptance-deg", "0"), "--acceptance-deg: must be above 0 and at most 180 degrees"),
    (("--acceptance-deg", "181"), "--acceptance-deg: must be above 0 and at most 180"),
    (("--line-of-sight",), "--line-of-sight: needs a tracker"),
    (("--tracker", "3,0,0", "--line-of-sight"), "--line-of-sight: the robot's geometry: "),
])
def test_bad_sight_options_exit_2_naming_the_option(cli, tmp_path, normals_model, args,
                                                    message):
    r = cli("plan", normals_model, "-n", "10", "-o", tmp_path / "p.csv", *FAST, *args)
    assert r.code == 2 and r.err_lines[-1].startswith(f"poecal: error: {message}"), r.err


def test_without_normals_a_tracker_says_acceptance_is_not_checked(cli, tmp_path):
    r = cli("plan", "builtin:ur5", "-n", "10", "-o", tmp_path / "p.csv", *FAST,
            "--tracker", "3,0,0.5", "--range", "1,5", "--no-line-of-sight")
    assert r.code == 0, r.err
    assert "acceptance angle: not checked (no measured marker has a normal" in r.out
    assert "line of sight" not in r.out
    r = cli("plan", "builtin:ur5", "-n", "10", "-o", tmp_path / "p.csv", *FAST,
            "--tracker", "3,0,0.5")  # no normals, no range: no tracker, as before
    assert r.code == 0 and "acceptance" not in r.out and "line of sight" not in r.out


def test_line_of_sight_through_the_urdf_meshes(cli, tmp_path, monkeypatch, segment_crossings):
    dist = importlib.metadata.distribution("example-robot-data")
    f = next(f for f in dist.files or () if f.as_posix().endswith(
        "ur_description/urdf/ur5_robot.urdf"))
    urdf = Path(dist.locate_file(f)).resolve()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(urdf.parents[5]))
    out = tmp_path / "p.csv"
    tracker = (1.2, 0.3, 0.4)
    r = cli("plan", urdf, "--base-link", "world", "--tip-link", "tool0", "-n", "8", "-o", out,
            "--pool", "300", "--kind", "pose", "--tracker", ",".join(map(str, tracker)),
            "--range", "0.2,5")
    assert r.code == 0, r.err
    assert "line of sight: the beam to every measured point clear of the urdf collision " \
           "(8 links)" in r.out
    assert "with the beam to every point clear of urdf collision (but its last 25 mm)" in r.out
    model = pio.load_urdf(urdf, "world", "tool0")
    q = pio.load_joints(out, model)
    geometry = pio.model_collision_geometry(model, environ={
        "AMENT_PREFIX_PATH": str(urdf.parents[5])})
    # independently: the tool point's beam crosses no triangle of any link
    crossings = segment_crossings
    F = poecal.geometry.link_frames(geometry, model, q)
    x = poecal.forward_kinematics(model, q, frame="world")[:, :3, 3]
    for c in range(len(q)):
        d = x[c] - tracker
        end = tracker + d * (1 - 0.025 / np.linalg.norm(d))
        assert all(crossings(np.array(tracker), end, sh, F[c, k]) == 0
                   for k, lk in enumerate(geometry.links) for sh in lk.shapes), c
