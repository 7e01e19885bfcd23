"""Measurement and joint CSV files: good files parse to the right numbers, bad ones fail clearly."""

from __future__ import annotations

import csv
import warnings

import numpy as np
import pytest

import poecal
from poecal.errors import DataError
from poecal.io import UnitsWarning, dump_measurements, dump_poses, load_joints, load_measurements
from poecal.lie import so3

S2 = 0.7071067811865476


@pytest.fixture(scope="module")
def puma():
    return poecal.robots.load("puma560")


@pytest.fixture(scope="module")
def scara():
    return poecal.robots.load("scara")


def _write(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_pose_file_si(tmp_path, puma):
    p = _write(tmp_path, f"""# a comment line
q1,q2,q3,q4,q5,q6,x,y,z,qx,qy,qz,qw
0.1,0.2,0.3,0.4,0.5,0.6,1.0,2.0,3.0,0,0,{S2},{S2}
0,0,0,0,0,0,0.5,-0.5,0.25,0,0,0,1.0005
""")
    m = load_measurements(p, puma)
    assert m.kind == "pose" and len(m) == 2
    np.testing.assert_array_equal(m.q, [[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0] * 6])
    np.testing.assert_allclose(m.poses[0], [[0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 3],
                                            [0, 0, 0, 1]], rtol=0, atol=1e-15)
    # norm 1.0005 is within 1e-3: normalized to the identity
    np.testing.assert_allclose(m.poses[1][:3, :3], np.eye(3), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(m.poses[1][:3, 3], [0.5, -0.5, 0.25])
    np.testing.assert_array_equal(m.rows, [3, 4])  # line numbers (comment = line 1)
    assert m.source == str(p)
    assert m.sigma_position is None and m.sigma_rotation is None


def test_position_file_with_markers_units_and_sigmas(tmp_path, puma):
    names = ",".join(f"{n}_deg" for n in puma.joint_names)
    p = _write(tmp_path, f"""{names},x_mm,y_mm,z_mm,marker,sigma_position_mm
10,20,30,40,50,60,1000,-250,12.5,smr1,0.05
10,20,30,40,50,60,1001,-251,13.5,smr3,0.02
0,0,0,0,0,0,1,2,3,,0.1
""")
    m = load_measurements(p, puma)
    assert m.kind == "position" and len(m) == 3
    np.testing.assert_allclose(m.q[0], np.deg2rad([10, 20, 30, 40, 50, 60]), rtol=0, atol=1e-16)
    np.testing.assert_allclose(m.positions, [[1.0, -0.25, 0.0125], [1.001, -0.251, 0.0135],
                                             [0.001, 0.002, 0.003]], rtol=0, atol=1e-16)
    np.testing.assert_array_equal(m.marker, [0, 2, -1])  # empty cell = tool origin
    np.testing.assert_allclose(m.sigma_position, [5e-5, 2e-5, 1e-4], rtol=0, atol=1e-19)


def test_pose_sigma_rotation_deg(tmp_path, puma):
    p = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z,qx,qy,qz,qw,sigma_position,sigma_rotation_deg\n"
                         "0,0,0,0,0,0,1,2,3,0,0,0,1,0.001,0.5\n")
    m = load_measurements(p, puma)
    assert m.sigma_position[0] == 0.001
    assert m.sigma_rotation[0] == pytest.approx(np.deg2rad(0.5), abs=1e-18)


def test_prismatic_joint_in_mm(tmp_path, scara):
    p = _write(tmp_path, "j1_deg,j2_deg,j3_mm,j4,x,y,z\n90,-45,120,0.5,0.1,0.2,-0.1\n")
    m = load_measurements(p, scara)
    np.testing.assert_allclose(m.q, [[np.pi / 2, -np.pi / 4, 0.12, 0.5]], rtol=0, atol=1e-16)
    with pytest.raises(DataError, match="'j3_deg': joint 'j3' is prismatic"):
        load_measurements(_write(tmp_path, "j1,j2,j3_deg,j4,x,y,z\n0,0,0,0,0,0,0\n"), scara)
    with pytest.raises(DataError, match="'j1_mm': joint 'j1' is revolute"):
        load_measurements(_write(tmp_path, "j1_mm,j2,j3,j4,x,y,z\n0,0,0,0,0,0,0\n"), scara)


def test_franka_controller_file(shared_dir):
    m = load_measurements(shared_dir / "data/franka-camera/controller_tcp.csv",
                          poecal.robots.load("panda"))
    assert m.kind == "pose" and len(m) == 114
    assert m.q[0, 0] == 0.19400003697783466
    np.testing.assert_array_equal(m.poses[0][:3, 3],
                                  [0.42624773097255053, -0.27040146447614155, 0.3070149004460472])
    R = so3.from_quaternion_xyzw([-0.38225152328067646, 0.9240582929660136,
                                  0.00019751320737978591, -7.168592972129721e-05])
    np.testing.assert_allclose(m.poses[0][:3, :3], R, rtol=0, atol=1e-15)


def test_degrees_in_radian_column_warn(tmp_path, puma):
    p = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z\n-45,147,-39,96,49,67,0,0,0\n")
    with pytest.warns(UnitsWarning) as rec:
        load_measurements(p, puma)
    assert len(rec) == 1  # one warning for the file, not one per column
    msg = str(rec[0].message)
    assert f"{p}: line 2: column 'q1' has -45 rad, column 'q2' has 147 rad" in msg
    assert "looks like degrees" in msg and "q1_deg, q2_deg, q3_deg" in msg
    p = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z\n0,0,0,0,0,0,0,0,0\n1,2,3,4,5,10,0,0,0\n")
    with pytest.warns(UnitsWarning, match=r"line 3: column 'q6' has 10 rad.*rename the "
                                          r"column\(s\) q6_deg$"):
        load_measurements(p, puma)
    ok = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z\n-3,9.4,0,0,0,0,0,0,0\n", "ok.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnitsWarning)
        load_measurements(ok, puma)  # 9.4 < 3 pi: no units warning (q2 is past its limit)


def test_millimetres_in_metre_columns_warn(tmp_path, puma):
    p = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z\n0,0,0,0,0,0,341.2,-658.5,-625.3\n")
    with pytest.warns(UnitsWarning, match="look like millimetres; rename the columns x_mm"):
        load_measurements(p, puma)


def test_dump_load_round_trip(tmp_path, puma):
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (6, 6))
    T = poecal.forward_kinematics(puma, q)
    meas = poecal.Measurements.from_poses(q, T, sigma_position=1e-4, sigma_rotation=2e-4)
    back = load_measurements(dump_measurements(meas, puma, tmp_path / "p.csv"), puma)
    np.testing.assert_array_equal(back.q, q)
    np.testing.assert_array_equal(back.poses[:, :3, 3], T[:, :3, 3])
    np.testing.assert_allclose(back.poses, T, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(back.sigma_rotation, meas.sigma_rotation)
    P = poecal.marker_positions(puma, q)[:, 1]
    pm = poecal.Measurements.from_positions(q, P, marker=[1, 1, -1, 1, 1, 1])
    back = load_measurements(dump_measurements(pm, puma, tmp_path / "m.csv"), puma)
    np.testing.assert_array_equal(back.positions, P)
    np.testing.assert_array_equal(back.marker, [1, 1, -1, 1, 1, 1])


def test_dump_poses_is_a_measurement_file(tmp_path, puma):
    q = np.random.default_rng(1).uniform(-1, 1, (4, 6))
    back = load_measurements(dump_poses(puma, q, tmp_path / "fk.csv"), puma)
    np.testing.assert_allclose(back.poses, poecal.forward_kinematics(puma, q, frame="world"),
                               rtol=0, atol=1e-15)
    back = load_measurements(dump_poses(puma, q, tmp_path / "mk.csv", kind="position"), puma)
    assert len(back) == 12
    np.testing.assert_array_equal(back.marker, [0, 1, 2] * 4)
    np.testing.assert_allclose(back.positions,
                               poecal.marker_positions(puma, q, frame="world").reshape(-1, 3),
                               rtol=0, atol=1e-16)


def test_load_joints(tmp_path, puma, shared_dir):
    p = _write(tmp_path, "q1_deg,q2,q3,q4,q5,q6\n180,0.5,0,0,0,0\n0,0,0,0,0,1\n")
    q = load_joints(p, puma)
    np.testing.assert_allclose(q, [[np.pi, 0.5, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1]],
                               rtol=0, atol=1e-16)
    with pytest.raises(DataError, match="unknown column 'x'"):
        load_joints(_write(tmp_path, "q1,q2,q3,q4,q5,q6,x\n0,0,0,0,0,0,0\n", "j.csv"), puma)


def test_dump_refuses_input(tmp_path, puma):
    p = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z\n0,0,0,0,0,0,1,2,3\n")
    meas = load_measurements(p, puma)
    with pytest.raises(poecal.OutputError):
        dump_measurements(meas, puma, p, inputs=[p])
    assert p.read_text().startswith("q1,")


# -- bad input: one DataError naming file and line; nothing written ----------------------
HEAD = "q1,q2,q3,q4,q5,q6,x,y,z,qx,qy,qz,qw\n"
ROW = "0,0,0,0,0,0,1,2,3,0,0,0,1\n"
BAD = {
    "empty file": ("", None, "file is empty"),
    "only comments": ("# nothing\n\n", None, "file is empty"),
    "no header": (ROW + ROW, "line 1", "no header row"),
    "no data rows": (HEAD, None, "no data rows"),
    "duplicated column": ("q1,q2,q3,q4,q5,q6,x,y,z,x\n0,0,0,0,0,0,1,2,3,4\n", "line 1",
                          "duplicated column 'x'"),
    "unknown column": ("q1,q2,q3,q4,q5,q6,x,y,z,temp\n0,0,0,0,0,0,1,2,3,20\n", "line 1",
                       "unknown column 'temp'"),
    "too many joints": ("q1,q2,q3,q4,q5,q6,q7,x,y,z\n0,0,0,0,0,0,0,1,2,3\n", "line 1",
                        "unknown column 'q7': the model 'PUMA 560 (Corke, standard DH)' has 6"),
    "missing joint column": ("q1,q2,q3,q4,q5,x,y,z\n0,0,0,0,0,1,2,3\n", "line 1",
                             "missing joint column(s) q6"),
    "mixed joint styles": ("j1,q2,q3,q4,q5,q6,x,y,z\n0,0,0,0,0,0,1,2,3\n", "line 1",
                           "mixed joint column styles"),
    "missing position column": ("q1,q2,q3,q4,q5,q6,x,y\n0,0,0,0,0,0,1,2\n", "line 1",
                                "missing position column(s) z"),
    "incomplete quaternion": ("q1,q2,q3,q4,q5,q6,x,y,z,qx,qy,qz\n0,0,0,0,0,0,1,2,3,0,0,0\n",
                              "line 1", "incomplete quaternion: missing qw"),
    "wrong cell count": (HEAD + ROW + "0,0,0,0,0,0,1,2,3,0,0,0\n", "line 3",
                         "row has 12 cells, the header has 13"),
    "non-numeric cell": (HEAD + ROW + "0,0,abc,0,0,0,1,2,3,0,0,0,1\n", "line 3",
                         "column 'q3': 'abc' is not a number"),
    "empty cell": (HEAD + "0,0,,0,0,0,1,2,3,0,0,0,1\n", "line 2", "empty cell in column 'q3'"),
    "NaN": (HEAD + ROW + ROW + "0,0,0,0,0,0,nan,2,3,0,0,0,1\n", "line 4",
            "column 'x' is nan (NaN or infinity)"),
    "inf": (HEAD + "0,0,0,0,0,-inf,1,2,3,0,0,0,1\n", "line 2", "column 'q6' is -inf"),
    "quaternion norm": (HEAD + ROW + "0,0,0,0,0,0,1,2,3,0,0,0.1,1\n", "line 3",
                        "quaternion (qx, qy, qz, qw) has norm 1.00499"),
    "marker not in model": ("q1,q2,q3,q4,q5,q6,x,y,z,marker\n0,0,0,0,0,0,1,2,3,smr1\n"
                            "0,0,0,0,0,0,1,2,3,smr9\n", "line 3",
                            "marker 'smr9' is not in the model (it has smr1, smr2, smr3)"),
    "mixed kinds": (HEAD + ROW + "0,0,0,0,0,0,1,2,3,,,,\n", "line 3", "rows of mixed kinds"),
    "marker with poses": ("q1,q2,q3,q4,q5,q6,x,y,z,qx,qy,qz,qw,marker\n" + ROW[:-1] + ",smr1\n",
                          "line 1", "marker column goes with position data"),
    "sigma not positive": (HEAD[:-1] + ",sigma_position\n" + ROW[:-1] + ",0\n", "line 2",
                           "sigma_position must be positive"),
    "digit separator": (HEAD + ROW + "0,0,0,0,0,0,1_0.5,2,3,0,0,0,1\n", "line 3",
                        "column 'x': '1_0.5' is not a number (write plain decimal numbers"),
    "full-width digits": (HEAD + "0,0,0,0,0,0,1,\uff12,3,0,0,0,1\n", "line 2",
                          "column 'y': '\uff12' is not a number"),
    "unclosed quote": (HEAD + ROW + '0,0,0,0,0,0,"1,2,3,0,0,0,1\n' + ROW, "line 3",
                       "column 7 ('x'): the quote (\") that opens this cell is not closed"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_file_and_line(tmp_path, puma, case):
    text, where, problem = BAD[case]
    p = _write(tmp_path, text, "bad.csv")
    before = sorted(tmp_path.iterdir())
    with pytest.raises(DataError) as e:
        load_measurements(p, puma)
    msg = str(e.value)
    assert msg.startswith(f"{p}: "), msg
    if where:
        assert f"{p}: {where}: " in msg, msg
    assert problem in msg, msg
    assert "\n" not in msg
    assert sorted(tmp_path.iterdir()) == before  # nothing written


def test_missing_file(tmp_path, puma):
    with pytest.raises(DataError, match="nope.csv: file not found"):
        load_measurements(tmp_path / "nope.csv", puma)
    with pytest.raises(DataError, match="nope.csv: file not found"):
        load_joints(tmp_path / "nope.csv", puma)


def test_semicolon_and_tab_separated_exports_read_like_commas(tmp_path):
    import poecal

    model = poecal.robots.load("ur5")
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, size=(4, 6))
    meas = poecal.Measurements.from_poses(q, poecal.forward_kinematics(model, q))
    path = tmp_path / "m.csv"
    poecal.dump_measurements(meas, model, path)
    text = path.read_text()
    ref = poecal.load_measurements(path, model)
    for sep in (";", "\t"):
        other = tmp_path / f"m{ord(sep)}.csv"
        other.write_text(text.replace(",", sep))
        got = poecal.load_measurements(other, model)
        np.testing.assert_array_equal(got.q, ref.q)
        np.testing.assert_array_equal(got.poses, ref.poses)


def test_column_names_ignore_case(tmp_path):
    import poecal

    model = poecal.robots.load("puma560")
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, size=(5, 6))
    x = poecal.marker_positions(model, q)[:, 0]
    lines = ["Q1,Q2,Q3,Q4,Q5,Q6_DEG,X_MM,Y_MM,Z_MM,Marker"]
    for qi, xi in zip(q, x):
        vals = list(qi[:5]) + [np.rad2deg(qi[5])] + list(xi * 1000)
        lines.append(",".join(repr(float(v)) for v in vals) + ",smr1")
    (tmp_path / "u.csv").write_text("\n".join(lines) + "\n")
    meas = poecal.load_measurements(tmp_path / "u.csv", model)
    np.testing.assert_allclose(meas.q, q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(meas.positions, x, rtol=0, atol=1e-15)
    assert np.all(meas.marker == 0)
    # joint names too: J1..J6 for a model whose joints are j1..j6
    (tmp_path / "j.csv").write_text(lines[0].replace("Q", "J") + "\n" + "\n".join(lines[1:]))
    np.testing.assert_allclose(poecal.load_measurements(tmp_path / "j.csv", model).q, q,
                               rtol=0, atol=1e-15)


# -- column headers as tracker and spreadsheet software write them ------------------------
def _position_file(puma, header, scale_q, scale_x, marker=True):
    """A position file with the given header for known values; returns (text, q, x)."""
    rng = np.random.default_rng(7)
    q = rng.uniform(-1, 1, size=(4, 6))
    x = poecal.marker_positions(puma, q)[:, 2]
    rows = [",".join(repr(float(v)) for v in [*(qi * scale_q), *(xi * scale_x)]) +
            (",smr3" if marker else "") for qi, xi in zip(q, x)]
    return ",".join(header) + "\n" + "\n".join(rows) + "\n", q, x


@pytest.mark.parametrize(("form", "deg"), [("{} [mm]", "{} [deg]"), ("{} (mm)", "{} (deg)"),
                                           ("{}_mm", "{}_deg"), ("{} mm", "{} deg"),
                                           ("{} [MM]", "{} [DEG]"), ("{}_Mm", "{} (°)")])
def test_unit_spellings_of_tracker_exports(tmp_path, puma, form, deg):
    header = [deg.format(f"Q{i}") for i in range(1, 7)] + [form.format(c) for c in "XYZ"]
    text, q, x = _position_file(puma, header + ["Point Name"], np.rad2deg(1.0), 1e3)
    meas = load_measurements(_write(tmp_path, text), puma)
    np.testing.assert_allclose(meas.q, q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(meas.positions, x, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(meas.marker, [2] * 4)


@pytest.mark.parametrize("form", ["{} [m]", "{} (m)", "{}_m", "{} M"])
def test_si_units_spelled_out(tmp_path, puma, form):
    rad = form.replace("m", "rad").replace("M", "RAD")
    header = [rad.format(f"q{i}") for i in range(1, 7)] + [form.format(c) for c in "xyz"]
    text, q, x = _position_file(puma, header, 1.0, 1.0, marker=False)
    meas = load_measurements(_write(tmp_path, text), puma)
    np.testing.assert_array_equal(meas.q, q)  # SI: the numbers as written
    np.testing.assert_array_equal(meas.positions, x)


def test_units_of_joint_names_sigmas_and_degree_sign(tmp_path, scara):
    p = _write(tmp_path, "j1 [°],J2 (deg),j3 [mm],j4 (rad),x (mm),y (mm),z (mm),"
                         "Sigma Position [mm],marker\n90,-45,120,0.5,100,200,-100,0.02,smr1\n")
    m = load_measurements(p, scara)
    np.testing.assert_allclose(m.q, [[np.pi / 2, -np.pi / 4, 0.12, 0.5]], rtol=0, atol=1e-16)
    np.testing.assert_allclose(m.positions, [[0.1, 0.2, -0.1]], rtol=0, atol=1e-17)
    assert m.sigma_position[0] == pytest.approx(2e-5, rel=1e-15)
    p = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z,qx,qy,qz,qw,sigma_rotation [deg]\n"
                         "0,0,0,0,0,0,1,2,3,0,0,0,1,0.5\n", "r.csv")
    assert load_measurements(p, poecal.robots.load("puma560")).sigma_rotation[0] == \
        pytest.approx(np.deg2rad(0.5), abs=1e-18)
    q = load_joints(_write(tmp_path, "Q1 [deg],q2 (rad),q3,q4,q5,q6\n180,1,0,0,0,0\n", "j.csv"),
                    poecal.robots.load("puma560"))
    np.testing.assert_allclose(q, [[np.pi, 1, 0, 0, 0, 0]], rtol=0, atol=1e-16)


@pytest.mark.parametrize("alias", ["marker", "Point", "point name", "Point_Name", "POINTNAME",
                                   "name", "Target", "SMR", "marker name"])
def test_point_name_column_is_the_marker(tmp_path, puma, alias):
    p = _write(tmp_path, f"q1,q2,q3,q4,q5,q6,x,y,z,{alias}\n0,0,0,0,0,0,1,2,3,smr2\n"
                         "0,0,0,0,0,0,1,2,3,\n")
    np.testing.assert_array_equal(load_measurements(p, puma).marker, [1, -1])


HEAD6 = "q1,q2,q3,q4,q5,q6,"
BAD_HEADERS = {
    "x twice": ("x,X [mm],y,z", "column 'X [mm]' and column 'x' are the same coordinate 'x'; "
                                "keep one of them"),
    "x twice, other case": ("X,y,z,x", "column 'x' and column 'X' are the same coordinate 'x'"),
    "marker and point": ("x,y,z,marker,point", "column 'point' and column 'marker' are the "
                                               "same marker (point name)"),
    "two point names": ("x,y,z,Point Name,name", "column 'name' and column 'Point Name' are"),
    "sigma twice": ("x,y,z,sigma_position,sigma_position [mm]",
                    "column 'sigma_position [mm]' and column 'sigma_position' are the same "
                    "sigma_position"),
    "station twice": ("x,y,z,station,Station Name", "column 'Station Name' and column "
                                                    "'station' are the same station"),
    "joint twice": ("x,y,z,Q1 [deg]", "column 'Q1 [deg]' and column 'q1' are the same joint 'j1'"),
    "revolute in mm": ("x,y,z", "column 'q1 [mm]': joint 'j1' is revolute; use q1 (rad) or "
                                "q1_deg"),
    "revolute in m": ("x,y,z", "column 'q1 (m)': joint 'j1' is revolute; use q1 (rad) or q1_deg"),
    "position in degrees": ("x [deg],y,z", "column 'x [deg]': x is a length; use x (m) or x_mm"),
    "old spelling x_deg": ("x_deg,y,z", "column 'x_deg': x is a length; use x (m) or x_mm"),
    "unknown unit": ("X [in],Y [in],Z [in]", "column 'X [in]': X is a length; use X (m) or X_mm"),
    "sigma_rotation in mm": ("x,y,z,qx,qy,qz,qw,sigma_rotation_mm",
                             "column 'sigma_rotation_mm': sigma_rotation is an angle; use "
                             "sigma_rotation (rad) or sigma_rotation_deg"),
    "marker with a unit": ("x,y,z,marker [mm]", "column 'marker [mm]': the marker (point name) "
                                                "has no unit; name the column marker"),
    "quaternion with a unit": ("x,y,z,qx [m],qy,qz,qw", "column 'qx [m]': the quaternion "
                                                        "component 'qx' has no unit"),
    "mixed position units": ("x [mm],y_mm,z (m)", "x, y, z must use the same unit"),
    "time stamp in a measurement file": ("x,y,z,time", "unknown column 'time'; expected joint "
                                                       "columns j1, j2, j3, j4, j5, j6 or q1..q6"),
}


@pytest.mark.parametrize("case", sorted(BAD_HEADERS))
def test_bad_headers_name_file_and_line(tmp_path, puma, case):
    rest, problem = BAD_HEADERS[case]
    head = HEAD6.replace("q1,", "q1 [mm],") if case == "revolute in mm" else \
        HEAD6.replace("q1,", "q1 (m),") if case == "revolute in m" else HEAD6
    cells = len((head + rest).split(","))
    p = _write(tmp_path, "# an export\n" + head + rest + "\n" + ",".join(["1"] * cells) + "\n",
               "bad.csv")
    with pytest.raises(DataError) as e:
        load_measurements(p, puma)
    msg = str(e.value)
    assert msg.startswith(f"{p}: line 2: "), msg
    assert problem in msg, msg
    assert "\n" not in msg


# -- the station column ---------------------------------------------------------------------
def test_station_column(tmp_path, puma):
    p = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z,marker,Station\n"
                         "0,0,0,0,0,0,1,2,3,smr1, east \n"
                         "0,0,0,0,0,0,1,2,3,smr2,Leica AT960 #2\n"
                         "0,0,0,0,0,0,1,2,3,smr1,east\n"
                         "0,0,0,0,0,0,1,2,3,smr3,north\n")
    m = load_measurements(p, puma)
    assert m.station_names == ("east", "Leica AT960 #2", "north")
    np.testing.assert_array_equal(m.station, [0, 1, 0, 2])
    assert m.n_stations == 3
    none = load_measurements(_write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z\n0,0,0,0,0,0,1,2,3\n",
                                    "n.csv"), puma)
    assert none.station is None and none.station_names == ()
    poses = _write(tmp_path, HEAD[:-1] + ",station_name\n" + ROW[:-1] + ",A\n" + ROW[:-1] +
                   ",B\n", "p.csv")
    np.testing.assert_array_equal(load_measurements(poses, puma).station, [0, 1])
    with pytest.raises(DataError, match=r"e.csv: line 3: empty cell in column 'station': every "
                                        "row needs the label of the station"):
        load_measurements(_write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z,station\n"
                                           "0,0,0,0,0,0,1,2,3,A\n0,0,0,0,0,0,1,2,3,  \n",
                                 "e.csv"), puma)


@pytest.mark.parametrize("kind", ["position", "pose"])
def test_station_round_trip(tmp_path, puma, kind):
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, (7, 6))
    station, names = poecal.Measurements.station_index(
        ["B 1", "B 1", "a,2", "B 1", "third", "a,2", "third"])
    if kind == "pose":
        meas = poecal.Measurements.from_poses(q, poecal.forward_kinematics(puma, q),
                                              station=station, station_names=names)
    else:
        meas = poecal.Measurements.from_positions(q, poecal.marker_positions(puma, q)[:, 0],
                                                  marker=[0] * 7, station=station,
                                                  station_names=names)
    path = dump_measurements(meas, puma, tmp_path / "s.csv")
    assert path.read_text().splitlines()[0].endswith(",station")
    back = load_measurements(path, puma)
    assert back.station_names == ("B 1", "a,2", "third")
    np.testing.assert_array_equal(back.station, meas.station)
    np.testing.assert_array_equal(back.q, q)
    again = load_measurements(dump_measurements(back, puma, tmp_path / "t.csv"), puma)
    assert again.station_names == back.station_names
    np.testing.assert_array_equal(again.station, meas.station)
    cells = [r[-1] for r in csv.reader((tmp_path / "t.csv").read_text().splitlines())]
    assert cells == ["station", "B 1", "B 1", "a,2", "B 1", "third", "a,2", "third"]


def test_dump_refuses_stations_a_file_cannot_keep(tmp_path, puma):
    q = np.zeros((3, 6))
    P = poecal.marker_positions(puma, q)[:, 0]
    for station, names, problem in (
            ([0, 0, 0], (" ref",), "station label ' ref' would not read back"),
            ([0, 0, 0], ("",), "station label '' would not read back")):
        meas = poecal.Measurements.from_positions(q, P, station=station, station_names=names)
        with pytest.raises(DataError, match=problem):
            dump_measurements(meas, puma, tmp_path / "x.csv")
        assert not (tmp_path / "x.csv").exists()


def test_a_subset_written_and_read_back_keeps_its_reference_station(tmp_path, puma):
    """The reference station is the first row's, in memory and in a file alike."""
    from poecal.calibration.identification.stations import reference_station

    q = np.zeros((4, 6))
    P = poecal.marker_positions(puma, q)[:, 0]
    meas = poecal.Measurements.from_positions(q, P, station=[0, 1, 0, 1],
                                              station_names=("ref", "other"))
    part = meas.subset([1, 2, 3])  # starts with "other"; the names keep their order
    assert part.station_names == ("ref", "other") and reference_station(part) == "other"
    back = load_measurements(dump_measurements(part, puma, tmp_path / "p.csv"), puma)
    assert back.station_names == ("other", "ref") and reference_station(back) == "other"

