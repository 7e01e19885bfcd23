"""``poecal compensate``: a program planned on the nominal robot, corrected for the real one."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import poecal


def _write(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([[repr(float(x)) for x in r] for r in rows])


def _read(path):
    rows = list(csv.DictReader(open(path)))
    return rows


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """A hidden true UR10, its pose data, the calibrated model and a robot program."""
    from poecal.cli.main import main

    d = tmp_path_factory.mktemp("cell")
    assert main(["convert", "builtin:ur10", str(d / "nominal.yaml"), "-q"]) == 0
    assert main(["simulate", str(d / "nominal.yaml"), "-o", str(d / "poses.csv"), "--kind",
                 "pose", "--poses", "60", "--seed", "5", "--perturb-mm", "2", "--perturb-deg",
                 "0.2", "--truth", str(d / "true.yaml"), "-q"]) == 0
    assert main(["calibrate", str(d / "nominal.yaml"), str(d / "poses.csv"), "-o",
                 str(d / "cal.yaml"), "-q"]) == 0
    nominal = poecal.load_model(d / "nominal.yaml")
    q = poecal.random_configurations(nominal, 200, np.random.default_rng(6), margin=0.1)
    s = np.linalg.svd(poecal.jacobian_space(nominal, q), compute_uv=False)[:, -1]
    q = q[s > 0.05][:40]  # a program keeps away from singular configurations
    _write(d / "program.csv", [f"{n}_deg" for n in nominal.joint_names], np.rad2deg(q))
    return d, nominal, q


def test_compensated_program_drives_the_true_robot_onto_the_nominal_poses(cli, cell, tmp_path):
    d, nominal, q = cell
    r = cli("compensate", d / "cal.yaml", d / "program.csv", "-o", tmp_path / "out.csv",
            "--nominal", d / "nominal.yaml")
    assert r.code == 0, r.err
    assert "40 of 40 targets reached" in r.out
    rows = _read(tmp_path / "out.csv")
    assert list(rows[0]) == [f"{n}_deg" for n in nominal.joint_names] + [
        "position_error", "rotation_error", "status", "compensated"]
    assert all(row["status"] == "reached" and row["compensated"] == "1" for row in rows)
    assert max(float(row["position_error"]) for row in rows) <= 1e-6
    qc = np.deg2rad([[float(row[f"{n}_deg"]) for n in nominal.joint_names] for row in rows])
    true = poecal.load_model(d / "true.yaml")
    want = poecal.forward_kinematics(nominal, q, frame="world")[:, :3, 3]

    def rms(qq):
        got = poecal.forward_kinematics(true, qq, frame="world")[:, :3, 3]
        return np.sqrt(np.mean(np.sum((got - want) ** 2, axis=1)))

    assert rms(q) > 3e-3  # millimetres as programmed
    assert rms(qc) < 50e-6  # micrometres compensated (tracker-grade pose data)


def test_pose_columns_give_the_same_compensation(cli, cell, tmp_path):
    d, nominal, q = cell
    T = poecal.forward_kinematics(nominal, q, frame="world")
    quat = poecal.so3.as_quaternion_xyzw(T[:, :3, :3])
    _write(tmp_path / "targets.csv", list(nominal.joint_names) + ["x_mm", "y_mm", "z_mm", "qx",
                                                                  "qy", "qz", "qw"],
           np.column_stack([q, T[:, :3, 3] * 1e3, quat]))
    assert cli("compensate", d / "cal.yaml", tmp_path / "targets.csv", "-o",
               tmp_path / "a.csv").code == 0
    assert cli("compensate", d / "cal.yaml", d / "program.csv", "-o", tmp_path / "b.csv",
               "--nominal", d / "nominal.yaml").code == 0
    a = np.array([[float(r[n]) for n in nominal.joint_names] for r in _read(tmp_path / "a.csv")])
    b = np.deg2rad([[float(r[f"{n}_deg"]) for n in nominal.joint_names]
                    for r in _read(tmp_path / "b.csv")])
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_unreached_rows_are_named_and_nothing_is_written(cli, cell, tmp_path):
    d, nominal, q = cell
    T = poecal.forward_kinematics(nominal, q[:3], frame="world")
    T[1, :3, 3] += [5.0, 0, 0]  # 5 m out of reach
    quat = poecal.so3.as_quaternion_xyzw(T[:, :3, :3])
    _write(tmp_path / "t.csv", list(nominal.joint_names) + ["x", "y", "z", "qx", "qy", "qz",
                                                            "qw"],
           np.column_stack([q[:3], T[:, :3, 3], quat]))
    r = cli("compensate", d / "cal.yaml", tmp_path / "t.csv", "-o", tmp_path / "o.csv")
    assert r.code == 2 and not (tmp_path / "o.csv").exists()
    assert r.err_lines == [r.err_lines[0]] and "t.csv: 1 of 3 targets not reached: line 3" \
        in r.err_lines[0], r.err
    r = cli("compensate", d / "cal.yaml", tmp_path / "t.csv", "-o", tmp_path / "o.csv",
            "--allow-unreached")
    assert r.code == 0 and "warning" in r.err and "line 3" in r.err
    status = [row["status"] for row in _read(tmp_path / "o.csv")]
    assert status[0] == status[2] == "reached" and status[1] != "reached"


@pytest.mark.parametrize("header, expect", [
    (["q1", "q2", "q3", "q4", "q5", "q6"], "give the model the program was planned on"),
    (["q1", "q2", "q3", "q4", "q5", "q6", "x", "y", "z"], "incomplete target pose"),
    (["q1", "q2", "q3", "q4", "q5", "q6", "marker"], "unknown column 'marker'"),
])
def test_bad_targets_files(cli, cell, tmp_path, header, expect):
    d, _, _ = cell
    (tmp_path / "t.csv").write_text(",".join(header) + "\n" + ",".join(["0.1"] * len(header))
                                    + "\n")
    r = cli("compensate", d / "cal.yaml", tmp_path / "t.csv", "-o", tmp_path / "o.csv")
    assert r.code == 2 and expect in r.err and "t.csv" in r.err, r.err
    assert not (tmp_path / "o.csv").exists()
