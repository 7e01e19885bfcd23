"""``poecal check``, ``plan --cell`` and ``compensate --cell``: the cell and the robot itself
on the command line, with the UR10 of example-robot-data and its collision meshes."""

from __future__ import annotations

import importlib.metadata
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("coal", reason="coal is a test dependency (the cell extra)")
pytest.importorskip("trimesh", reason="trimesh is a test dependency (the cell extra)")

JOINTS = "shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint," \
         "wrist_3_joint\n"
CLEAR = "0,-1.57,0,-1.57,0,0\n"  # the upper arm up, the forearm level: clear
ON_FLOOR = "0,1.2,0,0,0,0\n"  # the upper arm turned down through the base plane
BOX = "cell: 1\nfloor: 0.0\nobstacles:\n  - box: {center: [0.7, 0, 0.4], size: [0.3, 0.8, 0.8]}\n"


@pytest.fixture(scope="module")
def ur10():
    """The UR10 URDF of example-robot-data and the --package-dir its meshes need."""
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or ():
        if f.as_posix().endswith("ur_description/urdf/ur10_robot.urdf"):
            path = Path(dist.locate_file(f)).resolve()
            return (str(path), "--base-link", "world", "--tip-link", "tool0", "--package-dir",
                    f"example-robot-data={path.parents[3]}")
    pytest.fail("example-robot-data has no UR10 URDF")


def write(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    return tmp_path / name


def test_check_flags_a_configuration_on_the_floor_and_passes_a_clear_one(cli, ur10, tmp_path):
    bad = write(tmp_path, "bad.csv", JOINTS + CLEAR + ON_FLOOR)
    r = cli("check", *ur10, bad)
    assert r.code == 4, r.err
    lines = r.out.splitlines()
    assert lines[0].startswith("collision checks: urdf collision (8 links), floor at z = 0 m")
    assert any(f"{bad}: line 3: cell: " in s and "and floor" in s for s in lines)
    assert not any(": line 2:" in s for s in lines)
    assert any(f"{bad}: move from line 2 to line 3: " in s and "% of the move" in s
               for s in lines)
    assert lines[-1] == f"{bad}: 1 of 2 configurations and 1 of 1 moves collide"
    good = write(tmp_path, "good.csv", JOINTS + CLEAR + CLEAR)
    r = cli("check", *ur10, good)
    assert (r.code, r.out.splitlines()[-1]) == (0, f"{good}: all 2 configurations and 1 moves "
                                                   "are clear")
    # no floor: the same configuration is clear
    assert cli("check", *ur10, bad, "--no-floor").code == 0
    assert cli("check", *ur10, bad, "--floor", "-2").code == 0


def test_plan_with_a_cell_avoids_the_box_and_says_what_it_used(cli, ur10, tmp_path):
    cell = write(tmp_path, "cell.yaml", BOX)
    plan = tmp_path / "plan.csv"
    r = cli("plan", *ur10, "-n", "8", "-o", plan, "--pool", "200", "--kind", "pose",
            "--cell", cell)
    assert r.code == 0, r.err
    out = r.out
    assert f"collision checks: cell {cell}: urdf collision (8 links), floor at z = 0 m" in out
    assert "1 obstacle, clearance 0.02 m" in out
    assert "clear of the floor and obstacles by 0.02 m" in out
    removed = next(s for s in out.splitlines() if s.startswith("candidates removed: "))
    assert " by cell" in removed and " by self" in removed
    # every planned configuration passes check against the same cell; the moves that
    # collide are the ones plan warned about
    r2 = cli("check", *ur10, plan, "--cell", cell)
    assert not any(": line " in s for s in r2.out.splitlines())
    bad_moves = sum(": move from line " in s for s in r2.out.splitlines())
    if bad_moves:
        assert f"poecal: warning: {bad_moves} of 7 moves between consecutive configurations " \
               "collide (the first, configurations " in r.err
        assert r2.code == 4
    else:
        assert "warning" not in r.err and r2.code == 0


def test_a_builtin_model_gets_capsules_and_says_so(cli, tmp_path):
    r = cli("plan", "builtin:ur10", "-n", "6", "-o", tmp_path / "p.csv", "--pool", "200",
            "--kind", "pose")
    assert r.code == 0, r.err
    assert ("collision checks: capsules of radius 0.05 m (6 links), floor at z = 0 m of the "
            "base frame (shoulder_pan exempt: on it at q = 0), 0 obstacles, clearance 0.02 m "
            "(the model has no collision geometry)") in r.out
    q = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    r = cli("check", "builtin:ur10", tmp_path / "p.csv", "--link-radius", "0.05")
    assert "capsules of radius 0.05 m" in r.out and "no collision geometry" not in r.out
    assert not any(": line " in s for s in r.out.splitlines()), r.out
    assert len(q) == 6


def test_compensate_with_a_cell_warns_with_the_first_collision(cli, tmp_path):
    targets = write(tmp_path, "t.csv", "shoulder_pan,shoulder_lift,elbow,wrist_1,wrist_2,"
                    "wrist_3\n" + CLEAR + ON_FLOOR)
    args = ("compensate", "builtin:ur10", targets, "-o", tmp_path / "c.csv", "--nominal",
            "builtin:ur10", "--frame", "base")
    r = cli(*args)
    assert r.code == 0 and "collide" not in r.err
    r = cli(*args, "--floor", "0")
    assert r.code == 0
    assert "c.csv: 1 of 2 configurations collide (the first, line 3: cell: shoulder_lift " \
           "and floor)" in r.err
    assert "1 of 1 moves between consecutive configurations collide (the first, " \
           "configurations on lines 2 -> 3: cell: " in r.err


@pytest.mark.parametrize(("extra", "message"), [
    (("--clearance", "2"), "error: --clearance: must be 0 to 1 m, got 2"),
    (("--link-radius", "0"), "error: --link-radius: must be a positive number, got 0"),
    (("--floor", "0", "--no-floor"), "--no-floor: give --floor Z or --no-floor, not both"),
    (("--package-dir", "nothing"), "--package-dir: a package directory is NAME=DIR"),
    (("--package-dir", "ur=/no/such/folder"),
     "error: --package-dir: ur=/no/such/folder: /no/such/folder does not exist"),
    (("--link-radius", "1e308"),
     "error: --link-radius: must be a finite number of at least 0 and at most 1e+06 m, "
     "got 1e+308"),
    (("--floor", "1e308"),
     "error: --floor: must be a finite number of at least -1e+06 and at most 1e+06 m, "
     "got 1e+308"),
])
def test_bad_options_are_one_line(cli, tmp_path, extra, message):
    joints = write(tmp_path, "j.csv", "q1,q2,q3,q4,q5,q6\n" + CLEAR)
    r = cli("check", "builtin:ur10", joints, *extra)
    assert r.code == 2 and len(r.err.strip().splitlines()) == 1
    assert message in r.err


@pytest.mark.parametrize(("name", "text", "message"), [
    ("cell.yaml", "cell: 1\nobstacles:\n  - cone: {center: [0, 0, 0]}\n",
     "cell.yaml: obstacles[0]: an obstacle is one of box, sphere, cylinder, mesh"),
    ("cell.yaml", "cell: 1\nobstacles:\n  - box: {center: [1, 0, 0], size: [1, 0, 1]}\n",
     "cell.yaml: obstacles[0].box.size[1]: must be a positive length in metres, got 0"),
    ("cell.yaml", "cell: 2\n", "cell.yaml: cell: this poecal reads cell files of version 1"),
    ("tool.yaml", "cell: 1\nfloor: 0\n", "tool.yaml: floor: tool geometry has no floor"),
])
def test_bad_cell_files_are_one_line(cli, tmp_path, name, text, message):
    joints = write(tmp_path, "j.csv", "q1,q2,q3,q4,q5,q6\n" + CLEAR)
    path = write(tmp_path, name, text)
    option = "--tool-geometry" if name == "tool.yaml" else "--cell"
    r = cli("check", "builtin:ur10", joints, option, path)
    assert r.code == 2 and len(r.err.strip().splitlines()) == 1, r.err
    assert message in r.err


def test_a_package_dir_that_is_a_file_and_a_mesh_that_is_a_pipe_are_one_line(cli, tmp_path):
    joints = write(tmp_path, "j.csv", "q1,q2,q3,q4,q5,q6\n" + CLEAR)
    r = cli("check", "builtin:ur10", joints, "--package-dir", f"ur={joints}")
    assert r.code == 2 and f"--package-dir: ur={joints}: {joints} is not a folder" in r.err
    os.mkfifo(tmp_path / "nest.stl")  # made here, in the test's own folder
    cell = write(tmp_path, "cell.yaml", "cell: 1\nobstacles:\n  - mesh: {file: nest.stl}\n")
    r = cli("check", "builtin:ur10", joints, "--cell", cell)
    assert r.code == 2 and len(r.err.strip().splitlines()) == 1, r.err
    assert ("cell.yaml: obstacles[0].mesh.file: mesh file nest.stl is not a regular file "
            "(a pipe or device?)") in r.err


def test_a_negative_zero_clearance_is_said_as_zero(cli, tmp_path):
    joints = write(tmp_path, "j.csv", "q1,q2,q3,q4,q5,q6\n" + CLEAR)
    r = cli("check", "builtin:ur10", joints, "--clearance", "-0")
    assert r.code == 0 and "clearance 0 m" in r.out and "-0" not in r.out, r.out


def test_a_tool_shape_is_checked(cli, tmp_path):
    down = "0,-1.2,1.2,-1.57,-1.57,0\n"  # the tool 0.6 m above the floor, pointing down
    joints = write(tmp_path, "j.csv", "q1,q2,q3,q4,q5,q6\n" + down)
    assert cli("check", "builtin:ur10", joints).code == 0
    # a 1 m bar along the tool's z axis reaches the floor
    tool = write(tmp_path, "tool.yaml", "cell: 1\nobstacles:\n  - cylinder: {center: [0, 0, "
                 "0.5], axis: [0, 0, 1], radius: 0.02, length: 1.0}\n")
    r = cli("check", "builtin:ur10", joints, "--tool-geometry", tool)
    assert r.code == 4 and "line 2: cell: tool and floor" in r.out, r.out


def test_an_srdf_pair_is_not_checked(cli, tmp_path):
    folded = "2.26,-1.66,1.13,2.13,2.13,0.29\n"  # the elbow's capsule meets the wrist's
    joints = write(tmp_path, "j.csv", "q1,q2,q3,q4,q5,q6\n" + folded)
    r = cli("check", "builtin:ur10", joints)
    assert r.code == 4 and "line 2: self: elbow and wrist_3" in r.out, r.out
    srdf = write(tmp_path, "ur10.srdf", '<robot name="ur10"><disable_collisions link1="wrist_3"'
                 ' link2="elbow" reason="Never"/></robot>')
    r = cli("check", "builtin:ur10", joints, "--srdf", srdf)
    assert "elbow and wrist_3" not in r.out, r.out
