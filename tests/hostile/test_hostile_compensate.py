"""Hostile input to ``compensate`` (Python and command line) and ``validate --register``.

A target that is not a rigid transform, a coordinate beyond range, a nominal model
of another robot, a program whose columns are not in model order, rows that cannot
be reached, corrections that flip a branch, and a registration without redundancy:
each is a clear error naming the file and the line (the row, for the Python API) or
a one-line warning -- never a row reported "reached" with a zero rotation error,
never a half-way solution written into a robot program, never "0 mm" from a fit
with nothing left to check.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

import poecal
from poecal.kinematics.rigid import DET_TOL, RIGID_TOL

POSE = ["x", "y", "z", "qx", "qy", "qz", "qw"]


@pytest.fixture(scope="module")
def ur10() -> poecal.RobotModel:
    return poecal.robots.load("ur10")


@pytest.fixture(scope="module")
def program(ur10) -> np.ndarray:
    """Four configurations away from singularities (a program keeps away from them)."""
    q = poecal.random_configurations(ur10, 60, np.random.default_rng(3), margin=0.1)
    s = np.linalg.svd(poecal.jacobian_space(ur10, q), compute_uv=False)[:, -1]
    return q[s > 0.05][:4]


def _targets(model, q) -> np.ndarray:
    return poecal.forward_kinematics(model, q, frame="world")


def _write(path, header, rows) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([[repr(float(x)) for x in r] for r in rows])


def _pose_columns(T) -> np.ndarray:
    return np.column_stack([T[:, :3, 3], poecal.so3.as_quaternion_xyzw(T[:, :3, :3])])


def _read(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# -- the Python API: a target must be a rigid transform -----------------------------------
def _sheared(R):
    return R @ np.array([[1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("bend, problem", [
    (lambda R: 0 * R, "the rotation block is not a rotation (max |R^T R - I| = 1, det R = 0;"),
    (lambda R: 2 * R, "the rotation block is not a rotation (max |R^T R - I| = 3, det R = 8;"),
    (_sheared, "the rotation block is not a rotation (max |R^T R - I| = 0.2"),
    (lambda R: -R, "the rotation block is a reflection, not a rotation (max |R^T R - I| = "),
])
def test_a_target_whose_rotation_is_not_a_rotation_is_refused_naming_the_row(ur10, program,
                                                                             bend, problem):
    # before: every row "reached" with rotation_error 0
    T = _targets(ur10, program)
    T[2, :3, :3] = bend(T[2, :3, :3])
    with pytest.raises(poecal.DataError) as e:
        poecal.compensate(ur10, program, targets=T)
    msg = str(e.value)
    assert msg.startswith(f"targets row 2: {problem}"), msg
    assert msg.endswith(f"; a rotation has max |R^T R - I| <= {RIGID_TOL:g} and "
                        f"|det R - 1| <= {DET_TOL:g})")


def test_a_target_with_a_bad_bottom_row_or_nan_is_refused_naming_the_row(ur10, program):
    T = _targets(ur10, program)
    T[1, 3] = [0.0, 0.0, 0.5, 1.0]
    with pytest.raises(poecal.DataError) as e:
        poecal.compensate(ur10, program, targets=T)
    assert str(e.value) == "targets row 1: the bottom row is [0, 0, 0.5, 1], expected [0, 0, 0, 1]"
    T = _targets(ur10, program)
    T[3, 0, 1] = np.nan
    with pytest.raises(poecal.DataError, match=r"^targets row 3: pose entry 2 is NaN"):
        poecal.compensate(ur10, program, targets=T)
    with pytest.raises(poecal.DataError, match=r"^T_target row 3: pose entry 2 is NaN"):
        poecal.inverse_kinematics(ur10, T, program)
    # the IK, public too, names its own argument
    T = _targets(ur10, program)
    T[0, :3, :3] *= 2.0
    with pytest.raises(poecal.DataError, match=r"^T_target row 0: the rotation block is not a "
                                               r"rotation \(max \|R\^T R - I\| = 3, det R = 8;"):
        poecal.inverse_kinematics(ur10, T, program)
    with pytest.raises(poecal.DataError, match=r"^targets must have shape \(4, 4, 4\) to match "
                                               r"q, got \(3, 4, 4\)"):
        poecal.compensate(ur10, program, targets=T[:3])


def test_the_rigid_tolerance_is_the_stated_one(ur10, program):
    T = _targets(ur10, program)
    within, beyond = T.copy(), T.copy()
    # |R^T R - I| = 0.8 RIGID_TOL, |det R - 1| = 1.2 RIGID_TOL: taken, and reached
    within[0, :3, :3] *= 1 + 0.4 * RIGID_TOL
    res = poecal.compensate(ur10, program, targets=within)
    assert res.reached.all()
    assert res.rotation_error.max() <= 1e-6
    beyond[0, :3, :3] *= 1 + 0.6 * RIGID_TOL  # |R^T R - I| = 1.2 RIGID_TOL: refused
    with pytest.raises(poecal.DataError, match=r"^targets row 0: the rotation block is not a "
                                               r"rotation \(max \|R\^T R - I\| = 1\.2e-06"):
        poecal.compensate(ur10, program, targets=beyond)


def test_unreached_seed_is_an_api_choice_and_checked(ur10, program):
    T = _targets(ur10, program)
    T[1, :3, 3] += [5.0, 0.0, 0.0]  # 5 m out of reach
    best = poecal.compensate(ur10, program, targets=T)
    seed = poecal.compensate(ur10, program, targets=T, unreached="seed")
    assert list(seed.reached) == [True, False, True, True]
    np.testing.assert_array_equal(seed.q[1], program[1])  # the seed, bit for bit
    assert np.abs(best.q[1] - program[1]).max() > 0.05  # the best try moved it
    np.testing.assert_array_equal(seed.q[[0, 2, 3]], best.q[[0, 2, 3]])
    # the errors are those of the joints returned: the seed's own miss of the target
    at_seed = _targets(ur10, program[1:2])[0]
    assert seed.position_error[1] == pytest.approx(
        np.linalg.norm(at_seed[:3, 3] - T[1, :3, 3]), rel=1e-12)
    assert seed.position_error[1] > best.position_error[1] > 3.0
    assert seed.reasons == best.reasons
    with pytest.raises(poecal.DataError, match="^unreached must be 'best' or 'seed', got 'x'"):
        poecal.compensate(ur10, program, targets=T, unreached="x")


def test_a_nominal_model_with_another_joint_count_names_both_models(ur10, program):
    panda = poecal.robots.load("panda")
    with pytest.raises(poecal.ModelError) as e:
        poecal.compensate(ur10, program, nominal=panda)
    assert str(e.value) == (f"nominal: the nominal model {panda.name!r} has 7 joints, the "
                            f"model {ur10.name!r} has 6")


# -- the command line ----------------------------------------------------------------------
@pytest.fixture
def files(tmp_path, ur10, program):
    """MODEL (the UR10 as a file) and a TARGETS file with the program's poses."""
    model = tmp_path / "ur10.yaml"
    poecal.dump_model(ur10, model)
    return model, tmp_path


def test_output_keeps_the_inputs_column_order_names_and_units(cli, files, ur10, program):
    model, d = files
    names = list(ur10.joint_names)
    order = [3, 0, 5, 1, 4, 2]  # not the model's order
    header = [names[k] + ("_deg" if k % 2 else "") for k in order]
    cells = np.column_stack([np.rad2deg(program[:, k]) if k % 2 else program[:, k]
                             for k in order])
    T = _targets(ur10, program)
    T[:, 2, 3] += 1e-3  # a 1 mm correction to make
    _write(d / "shuffled.csv", header + POSE, np.column_stack([cells, _pose_columns(T)]))
    _write(d / "ordered.csv", names + POSE, np.column_stack([program, _pose_columns(T)]))
    assert cli("compensate", model, d / "ordered.csv", "-o", d / "a.csv").code == 0
    r = cli("compensate", model, d / "shuffled.csv", "-o", d / "b.csv")
    assert r.code == 0, r.err
    a, b = _read(d / "a.csv"), _read(d / "b.csv")
    # before: the columns came out in model order (shoulder_pan, shoulder_lift_deg, ...)
    assert list(b[0]) == header + ["position_error", "rotation_error", "status", "compensated"]
    for k in range(6):
        col = names[k] + ("_deg" if k % 2 else "")
        got = np.array([float(row[col]) for row in b])
        want = np.array([float(row[names[k]]) for row in a])
        np.testing.assert_allclose(np.deg2rad(got) if k % 2 else got, want, rtol=1e-12,
                                   atol=1e-15)
    moved = np.array([[float(row[n]) for n in names] for row in a]) - program
    assert 1e-4 < np.abs(moved).max() < 0.02  # a real correction, in the right unit


def test_a_coordinate_beyond_range_is_named_by_file_line_and_column(cli, files, ur10, program):
    model, d = files
    cols = _pose_columns(_targets(ur10, program))
    cols[2, 0] = 1e10
    _write(d / "t.csv", list(ur10.joint_names) + ["x_mm", "y_mm", "z_mm"] + POSE[3:],
           np.column_stack([program, cols[:, :3] * 1e3, cols[:, 3:]]))
    r = cli("compensate", model, d / "t.csv", "-o", d / "o.csv")
    # before: "T_target row 2: pose entry 4 is 1e+10, beyond ±1e+06"
    assert r.code == 2 and r.err_lines == [
        f"poecal: error: {d / 't.csv'}: line 4: column 'x_mm' is 10000000000000.0 (1e+10 m), "
        "beyond ±1e+06 m"], r.err
    assert not (d / "o.csv").exists()


def test_a_nominal_pose_beyond_range_is_named_by_file_line(cli, files, tmp_path):
    # a slide at 999,999 m with a 10 m tool puts NOMINAL's tool beyond 1e6 m, which only
    # the IK sees (the reading itself is within range)
    model = tmp_path / "slide.yaml"
    home = np.eye(4)
    home[0, 3] = 10.0
    poecal.dump_model(poecal.RobotModel((poecal.Joint.prismatic("s", [1, 0, 0]),), home,
                                        name="slide"), model)
    (tmp_path / "p.csv").write_text("s\n0.5\n999999\n")
    r = cli("compensate", model, tmp_path / "p.csv", "-o", tmp_path / "o.csv", "--nominal",
            model)
    # before: "T_target row 1: pose entry 4 is 1.00001e+06, beyond ±1e+06"
    assert r.code == 2 and r.err_lines == [
        f"poecal: error: {tmp_path / 'p.csv'}: line 3: NOMINAL's tool pose at the joint "
        "readings: position x (m) is 1.00001e+06, beyond ±1e+06"], r.err


def test_nominal_with_another_joint_count_names_the_file_and_both_counts(cli, files, ur10,
                                                                          program):
    model, d = files
    poecal.dump_model(poecal.robots.load("panda"), d / "panda.yaml")
    _write(d / "p.csv", list(ur10.joint_names), program)
    r = cli("compensate", model, d / "p.csv", "-o", d / "o.csv", "--nominal", d / "panda.yaml")
    assert r.code == 2 and len(r.err_lines) == 1, r.err
    # before: "Franka Panda / FR3 (...): the nominal model has 7 joints, the model 6"
    assert r.err_lines == [
        f"poecal: error: --nominal {d / 'panda.yaml'}: 7 joints (joint1, joint2, joint3, "
        f"joint4, joint5, joint6, joint7), the calibrated model {model} has 6 (and "
        f"{d / 'p.csv'} its joint columns); give --nominal the model the program was "
        "planned on"]
    assert not (d / "o.csv").exists()


def test_allow_unreached_writes_the_seed_and_marks_the_row(cli, files, ur10, program):
    model, d = files
    T = _targets(ur10, program)
    T[2, :3, 3] *= 10.0  # beyond the reach, arm stretched: singular
    _write(d / "t.csv", [f"{n}_deg" for n in ur10.joint_names] + POSE,
           np.column_stack([np.rad2deg(program), _pose_columns(T)]))
    r = cli("compensate", model, d / "t.csv", "-o", d / "o.csv", "--allow-unreached")
    assert r.code == 0, r.err
    assert "line 4:" in r.err and "compensated 0" in r.err and len(r.err_lines) == 1
    rows = _read(d / "o.csv")
    assert [row["compensated"] for row in rows] == ["1", "1", "0", "1"]
    assert rows[2]["status"] != "reached" and rows[0]["status"] == "reached"
    q = np.array([[float(row[f"{n}_deg"]) for n in ur10.joint_names] for row in rows])
    # before: the moved joints of the best (half-way) solution were written
    np.testing.assert_allclose(q[2], np.rad2deg(program[2]), rtol=1e-14)
    seed_miss = np.linalg.norm(_targets(ur10, program[2:3])[0, :3, 3] - T[2, :3, 3])
    assert float(rows[2]["position_error"]) == pytest.approx(seed_miss, rel=1e-9)


def test_a_branch_flip_is_warned_and_the_threshold_is_an_option(cli, files, ur10, program):
    model, d = files
    seed = program.copy()
    seed[1, 4] += np.deg2rad(20.0)  # the program's reading 20 degrees off its pose
    _write(d / "t.csv", list(ur10.joint_names) + POSE,
           np.column_stack([seed, _pose_columns(_targets(ur10, program))]))
    r = cli("compensate", model, d / "t.csv", "-o", d / "o.csv")
    assert r.code == 0, r.err
    flips = [ln for ln in r.err_lines if "solution branch" in ln]
    assert len(flips) == 1 and flips[0].startswith(
        f"poecal: warning: {d / 't.csv'}: 1 of 4 compensated rows move a joint more than 5° "
        "from the program's reading"), r.err
    assert flips[0].endswith("line 3: joint 'wrist_2' by 20°"), flips[0]
    r = cli("compensate", model, d / "t.csv", "-o", d / "o.csv", "--max-joint-move-deg", "25")
    assert r.code == 0 and "solution branch" not in r.err, r.err
    r = cli("compensate", model, d / "t.csv", "-o", d / "o.csv", "--max-joint-move-deg", "19")
    assert "line 3: joint 'wrist_2' by 20°" in r.err


@pytest.mark.parametrize("value, problem", [
    ("0", "must be above 0 and at most 360, got 0"),
    ("-1", "must be above 0 and at most 360, got -1"),
    ("nan", "expected a finite decimal number, got 'nan'"),
    ("1_0", "expected a finite decimal number, got '1_0'"),
    ("400", "must be above 0 and at most 360, got 400"),
])
def test_the_branch_flip_threshold_is_checked(cli, tmp_path, value, problem):
    r = cli("compensate", "builtin:ur10", tmp_path / "t.csv", "-o", tmp_path / "o.csv",
            f"--max-joint-move-deg={value}")
    assert r.code == 2 and r.err_lines == [
        f"poecal: error: compensate: --max-joint-move-deg: {problem} (see 'poecal compensate "
        "--help')"], r.err


# -- validate --register needs redundancy --------------------------------------------------
@pytest.fixture(scope="module")
def other_robot(tmp_path_factory, ur10):
    """A UR10 calibrated on simulated poses, and pose readings of another robot (a
    perturbed UR10, as measured by a tracker): the registration can hide the difference
    only if it has the equations to."""
    d = tmp_path_factory.mktemp("register")
    sim = poecal.simulate_calibration(ur10, 30, np.random.default_rng(5), kind="pose",
                                      n_holdout=12)
    poecal.dump_model(ur10, d / "ur10.yaml")
    poecal.dump_measurements(sim.holdout, ur10, d / "all.csv")
    return d, sim.holdout


def test_register_on_one_pose_is_refused_not_0_mm(cli, other_robot, ur10):
    d, held = other_robot
    poecal.dump_measurements(held.subset([0]), ur10, d / "one.csv")
    r = cli("validate", d / "ur10.yaml", d / "one.csv", "--register")
    # before: "0 mm" RMS, exit 0
    assert r.code == 2 and r.err_lines == [
        f"poecal: error: {d / 'one.csv'}: --register: the data have 1 pose reading, 6 equations, "
        "no more than the 6 parameters of the base frame the registration fits: its registered "
        "errors would be 0 whatever the model; registration needs redundancy (at least 2 pose "
        "readings), or validate without --register"], r.err
    assert r.out == ""
    with pytest.raises(poecal.IdentifiabilityError, match=r"^register: the data have 1 pose "
                                                          r"reading, 6 equations"):
        poecal.validate(ur10, held.subset([0]), register=True)
    # unregistered, one pose is a fine check
    assert cli("validate", d / "ur10.yaml", d / "one.csv").code == 0


def test_two_positions_are_refused_three_run_with_a_loud_warning(cli, other_robot, ur10,
                                                                  tmp_path):
    d, held = other_robot
    T = poecal.forward_kinematics(ur10, held.q, frame="world")
    pts = T[:, :3, 3] + np.array([0.01, -0.02, 0.005])  # another robot's tool point
    for n in (2, 3):
        meas = poecal.Measurements.from_positions(held.q[:n], pts[:n], np.full(n, -1))
        poecal.dump_measurements(meas, ur10, tmp_path / f"p{n}.csv")
    r = cli("validate", d / "ur10.yaml", tmp_path / "p2.csv", "--register")
    assert r.code == 2 and r.err_lines == [
        f"poecal: error: {tmp_path / 'p2.csv'}: --register: the data have 2 position readings, "
        "6 equations, no more than the 6 parameters of the base frame the registration fits: "
        "its registered errors would be 0 whatever the model; registration needs redundancy "
        "(at least 3 position readings), or validate without --register"], r.err
    r = cli("validate", d / "ur10.yaml", tmp_path / "p3.csv", "--register")
    assert r.code == 0, r.err
    assert r.out.splitlines()[-1].endswith(
        "; 3 redundant equations remain (9 equations, 6 registered parameters)"), r.out
    # sqrt(3 / 9) = 0.58: the registered RMS is some 42 % below the model's error
    assert r.err_lines == [
        f"poecal: warning: {tmp_path / 'p3.csv'}: --register: 3 redundant equations remain (9 "
        "equations, 6 registered parameters): the registered errors understate the model's by "
        "about 42% (RMS x sqrt(redundant / equations)); measure more readings for a check you "
        "can trust"], r.err


def test_enough_readings_print_what_remains_without_a_warning(cli, other_robot):
    d, held = other_robot
    r = cli("validate", d / "ur10.yaml", d / "all.csv", "--register")
    assert r.code == 0 and r.err == "", r.err
    assert r.out.splitlines()[-1].endswith(
        f"; {6 * len(held) - 6} redundant equations remain ({6 * len(held)} equations, 6 "
        "registered parameters)"), r.out


def test_a_station_with_one_pose_is_refused_naming_it(ur10):
    sim = poecal.simulate_calibration(ur10, 13, np.random.default_rng(2), kind="pose",
                                      stations=2)
    m = sim.measurements
    ref = int(m.station[0])
    keep = np.r_[np.flatnonzero(m.station == ref), np.flatnonzero(m.station != ref)[:1]]
    few = m.subset(np.sort(keep))
    other = next(n for i, n in enumerate(m.station_names) if i != ref)
    with pytest.raises(poecal.IdentifiabilityError) as e:
        poecal.validate(sim.true, few, register=True)
    assert str(e.value).startswith(
        f"register: station {other!r} has 1 pose reading, 6 equations, no more than the 6 "
        f"parameters of the pose of station {other!r} the registration fits"), str(e.value)
    assert str(e.value).endswith("(at least 2 pose readings per station), or validate "
                                 "without register")
