"""Hostile measurement CSVs (issue 12): long cells and unclosed quotes, stray quotes,
numbers Python's ``float`` reads but a measurement file must not, two columns for one
quantity, joint values outside the limits, and the bulk reader against the
cell-by-cell one."""

from __future__ import annotations

import csv
import warnings

import numpy as np
import pytest

import poecal
from poecal.errors import DataError
from poecal.io import load_joints, load_measurements
from poecal.io.csv_table import NUMBER, is_number, read_table
from poecal.io.csv_values import JointLimitWarning
from poecal.io.targets_csv import load_targets
from poecal.io.tracker_join import join_tracker

HEAD = "q1,q2,q3,q4,q5,q6,x,y,z,qx,qy,qz,qw\n"
ROW = "0.1,0.2,0.3,0.4,0.5,0.6,1,2,3,0,0,0,1\n"


@pytest.fixture(scope="module")
def puma():
    return poecal.robots.load("puma560")


def _write(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _error(path, model, load=load_measurements) -> str:
    with pytest.raises(DataError) as e:
        load(path, model)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}: "), msg
    return msg


# -- 1. cells over the csv module's limit, unclosed quotes ------------------------------
def test_a_cell_over_the_field_limit_is_one_line_naming_line_and_column(tmp_path, puma):
    big = "1" * (csv.field_size_limit() + 10)
    p = _write(tmp_path, HEAD + ROW * 3 + f"0,0,0,0,0,0,1,{big},3,0,0,0,1\n" + ROW)
    assert _error(p, puma) == (f"{p}: line 5: column 8 ('y'): a cell of more than 131,072 "
                               "characters")


def test_an_unclosed_quote_is_named_where_it_opens(tmp_path, puma):
    # the quote swallows the rest of the file, more than the csv module's field limit
    p = _write(tmp_path, HEAD + ROW * 2 + '0,0,0,"0,0,0,1,2,3,0,0,0,1\n' + ROW * 20_000)
    msg = _error(p, puma)
    assert msg == (f"{p}: line 4: column 4 ('q4'): the quote (\") that opens this cell is not "
                   "closed on its line (it grows past 131,072 characters); remove the stray "
                   "quote or close it")


def test_an_unclosed_quote_short_of_the_limit_runs_to_the_end_of_the_file(tmp_path, puma):
    p = _write(tmp_path, HEAD + ROW + '0,0,0,0,0,0,1,2,"3,0,0,0,1\n' + ROW * 5)
    assert _error(p, puma) == (f"{p}: line 3: column 9 ('z'): the quote (\") that opens this "
                               "cell is not closed on its line (it runs on to line 8, the end "
                               "of the file); remove the stray quote or close it")


def test_a_stray_quote_on_line_11_is_reported_on_line_11_not_where_the_cell_ends(tmp_path,
                                                                                   puma):
    lines = [HEAD] + [ROW] * 9 + ['0.1,0.2,"0.3,0.4,0.5,0.6,1,2,3,0,0,0,1\n'] + [ROW] * 169
    lines.append('0.1,0.2,0.3",0.4,0.5,0.6,1,2,3,0,0,0,1\n')  # line 181 closes it
    lines += [ROW] * 5
    p = _write(tmp_path, "".join(lines))
    assert _error(p, puma) == (f"{p}: line 11: column 3 ('q3'): the quote (\") that opens "
                               "this cell is not closed on its line (it runs on to line 181); "
                               "remove the stray quote or close it")


def test_a_quote_in_the_header_and_quoted_cells_on_one_line_still_read(tmp_path, puma):
    p = _write(tmp_path, '"q1","q2",q3,q4,q5,q6,x,y,z,qx,qy,qz,qw\n"0.1",0.2,0.3,0.4,0.5,0.6,'
                         '1,2,3,0,0,0,1\n')
    m = load_measurements(p, puma)
    np.testing.assert_array_equal(m.q[0], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    p = _write(tmp_path, '"q1,q2,q3,q4,q5,q6,x,y,z,qx,qy,qz,qw\n' + ROW, "h.csv")
    assert _error(p, puma).startswith(f"{p}: line 1: column 1: the quote (\") that opens")


def test_the_command_line_prints_one_line_and_exits_2(cli, tmp_path, puma):
    p = _write(tmp_path, HEAD + ROW * 10 + '0,0,"0,0,0,0,1,2,3,0,0,0,1\n' + ROW * 20_000)
    r = cli("calibrate", "builtin:puma560", p, "-o", tmp_path / "out.yaml")
    assert r.code == 2, r.err
    assert r.err_lines == [f"poecal: error: {p}: line 12: column 3 ('q3'): the quote (\") "
                           "that opens this cell is not closed on its line (it grows past "
                           "131,072 characters); remove the stray quote or close it"]
    assert not (tmp_path / "out.yaml").exists()


# -- 3. numbers: plain ASCII decimals only ----------------------------------------------
@pytest.mark.parametrize("cell", ["1_0.5", "1_000", "١٢", "１２", "٣.٥", "0x10", "1,5", "1e",
                                  ".", "--1", "1.5.2", "²"])
def test_only_plain_decimal_numbers_are_numbers(tmp_path, puma, cell):
    p = _write(tmp_path, HEAD + ROW + f'0.1,0.2,0.3,0.4,0.5,0.6,"{cell}",2,3,0,0,0,1\n')
    msg = _error(p, puma)
    assert msg.startswith(f"{p}: line 3: column 'x': {cell!r} is not a number"), msg
    try:
        float(cell)
    except ValueError:
        assert msg == f"{p}: line 3: column 'x': {cell!r} is not a number"
    else:  # Python would read it: say what a number is
        assert msg.endswith("(write plain decimal numbers: digits 0-9, a '.', an optional sign "
                            "and exponent such as -1.5e-3; no '_' and no other digits)")


@pytest.mark.parametrize("cell", ["nan", "NaN", "-nan", "inf", "+Inf", "-infinity",
                                  "INFINITY", "1e999", "-1E400"])
def test_nan_and_infinity_are_refused_as_non_finite(tmp_path, puma, cell):
    p = _write(tmp_path, HEAD + ROW * 2 + f"0.1,0.2,0.3,0.4,0.5,0.6,1,2,{cell},0,0,0,1\n")
    assert _error(p, puma) == f"{p}: line 4: column 'z' is {cell} (NaN or infinity)"


@pytest.mark.parametrize("cell,value", [("1", 1.0), ("-2.5", -2.5), ("+3.", 3.0),
                                        (".5", 0.5), ("1e-3", 1e-3), ("2E+01", 20.0),
                                        ("-0", -0.0), ("007", 7.0), ("1e-400", 0.0),
                                        (" 4.25 ", 4.25), ("\xa05", 5.0)])
def test_plain_decimal_numbers_read_exactly(tmp_path, puma, cell, value):
    p = _write(tmp_path, HEAD + f"0.1,0.2,0.3,0.4,0.5,0.6,{cell},2,3,0,0,0,1\n")
    x = load_measurements(p, puma).poses[0, 0, 3]
    assert x == value and np.signbit(x) == np.signbit(value)


def test_what_the_bulk_reader_accepts_the_cell_by_cell_reader_reads_the_same():
    """numpy's parser (the bulk path) may refuse more than NUMBER, never accept a finite
    value that the cell-by-cell reader refuses or reads otherwise."""
    rng = np.random.default_rng(0)
    alphabet = list("0123456789+-.eE _iInNfFaty") + ["\xa0", "\u0661", "\uff11", "\t"]
    for _ in range(3000):
        s = "".join(rng.choice(alphabet, rng.integers(1, 7)))
        try:
            x = np.loadtxt([s], delimiter=",", comments=None, quotechar=None, ndmin=2)[0, 0]
        except ValueError:
            continue
        if np.isfinite(x):
            assert NUMBER.fullmatch(s.strip()), repr(s)
            assert float(s.strip()) == x and np.signbit(float(s.strip())) == np.signbit(x)


def test_is_number_follows_the_same_rule():
    assert is_number("1.5e3") and is_number("-inf") and is_number("nan")
    assert not is_number("1_0") and not is_number("１") and not is_number("")


# -- 4. two columns for one quantity ----------------------------------------------------
@pytest.mark.parametrize("header,problem", [
    ("q1,q2,q3,q4,q5,q6,x,y,z,X", "column 'X' and column 'x' are the same coordinate 'x'"),
    ("q1,q2,q3,q4,q5,q6,x,y,z,marker,Marker",
     "column 'Marker' and column 'marker' are the same marker (point name)"),
    ("q1,q2,q3,q4,q5,q6,x,y,z,x_mm,y_mm,z_mm",
     "column 'x_mm' and column 'x' are the same coordinate 'x'"),
    ("q1,q2,q3,q4,q5,q6,x,y,z,sigma_position,sigma_position_mm",
     "column 'sigma_position_mm' and column 'sigma_position' are the same sigma_position"),
    ("q1,q2,q3,q4,q5,q6,Q1,x,y,z", "column 'Q1' and column 'q1' are the same joint 'j1'"),
    ("q1,q2,q3,q4,q5,q6,x,y,z,marker,point",
     "column 'point' and column 'marker' are the same marker (point name)"),
])
def test_two_columns_for_one_quantity_are_an_error(tmp_path, puma, header, problem):
    n = header.count(",") + 1
    p = _write(tmp_path, header + "\n" + ",".join(["0"] * n) + "\n")
    msg = _error(p, puma)
    assert msg.startswith(f"{p}: line 1: {problem}"), msg


# -- 5. joint values outside the model's limits -----------------------------------------
def _limits_file(tmp_path, puma, header="q1,q2,q3,q4,q5,q6", scale=1.0):
    rng = np.random.default_rng(3)
    lo = np.array([j.limits[0] for j in puma.joints])
    hi = np.array([j.limits[1] for j in puma.joints])
    q = lo + (hi - lo) * rng.uniform(0.1, 0.9, (300, 6))
    out = rng.choice(300, 12, replace=False)
    q[out[:6], 1] = hi[1] + 0.05   # just past q2's upper limit
    q[out[6:], 4] = lo[4] - 0.01   # just past q5's lower limit
    q[55, 2] = hi[2] + 0.4         # the worst: line 57
    rows = "".join(",".join(repr(float(v * scale)) for v in r) + "\n" for r in q)
    return _write(tmp_path, header + "\n" + rows, "j.csv"), q, hi


def test_joint_values_outside_the_limits_warn_with_the_count_and_the_worst_row(tmp_path,
                                                                                puma):
    p, q, hi = _limits_file(tmp_path, puma)
    with pytest.warns(JointLimitWarning) as rec:
        got = load_joints(p, puma)
    np.testing.assert_array_equal(got, q)  # read as they are
    assert len(rec) == 1
    assert str(rec[0].message) == (
        f"{p}: 13 of 300 rows have joint values outside the model's limits; worst: line 57, "
        f"joint 'j3' (column 'q3') = {q[55, 2]:.3g} rad, 0.4 rad beyond its upper limit "
        f"{hi[2]:.3g} rad")


def test_the_limit_warning_gives_the_files_units_and_comes_from_measurements_too(tmp_path,
                                                                                  puma):
    names = ",".join(f"{n}_deg" for n in puma.joint_names)
    p, q, hi = _limits_file(tmp_path, puma, names, scale=180 / np.pi)
    with pytest.warns(JointLimitWarning, match=r"13 of 300 rows .* worst: line 57, joint 'j3' "
                                               r"\(column 'j3_deg'\) = [0-9.]+ deg, 22.9 deg "
                                               r"beyond its upper limit [0-9.]+ deg$"):
        load_joints(p, puma)
    text = p.read_text().splitlines()
    meas = _write(tmp_path, text[0] + ",x,y,z\n" + "".join(f"{r},1,2,3\n" for r in text[1:]))
    with pytest.warns(JointLimitWarning, match=f"^{meas}: 13 of 300 rows"):
        load_measurements(meas, puma)


def test_joint_values_within_the_limits_do_not_warn(tmp_path, puma):
    p = _write(tmp_path, HEAD + ROW * 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_measurements(p, puma)


def test_the_command_line_prints_the_limit_warning(cli, tmp_path, puma):
    p, _, _ = _limits_file(tmp_path, puma)
    r = cli("fk", "builtin:puma560", p, "-o", tmp_path / "fk.csv")
    assert r.code == 0, r.err
    assert any(ln.startswith(f"poecal: warning: {p}: 13 of 300 rows have joint values outside")
               for ln in r.err_lines), r.err


# -- 6/7. the bulk reader gives what the cell-by-cell reader gives ----------------------
def _varied(puma, rng, n=400):
    """Rows of every kind of number the format allows, with marker and station labels."""
    q = rng.uniform(-0.7, 0.7, (n, 6))
    cells = []
    for i in range(n):
        x = rng.normal(size=3) * 1e3
        row = [repr(float(v)) for v in q[i]]
        row += [f"{x[0]:.6e}", f"{x[1]:+.3f}", f" {x[2]:.1f} "]
        row += [rng.choice(["smr1", "smr2", " smr3", ""]), rng.choice(["S1", "S2 ", "Z"])]
        row += [f"{rng.uniform(0.01, 0.05):.4E}"]
        cells.append(row)
    cells[3][6], cells[4][7], cells[5][8] = "-0", ".5", "7."
    header = ",".join(f"{n}_deg" if k == 1 else n for k, n in enumerate(puma.joint_names))
    header += ",X [mm],y_mm,z (mm),Point Name,station,sigma_position_mm"
    return "# exported\n" + header + "\n" + "".join(",".join(r) + "\n" for r in cells)


def _same(a, b):
    for name in ("q", "positions", "marker", "station", "sigma_position", "rows"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)
        assert x.tobytes() == y.tobytes(), name  # bit for bit (-0.0 too)
    assert a.station_names == b.station_names


@pytest.mark.parametrize("sep", [",", ";", "\t"])
def test_bulk_and_cell_by_cell_reading_give_bit_identical_arrays(tmp_path, puma, sep):
    text = _varied(puma, np.random.default_rng(7))
    text = text.replace(",", sep) if sep != "," else text
    fast = _write(tmp_path, "\ufeff" + text.replace("\n", "\r\n") + "\n\n", "fast.csv")
    slow = _write(tmp_path, text + "# a comment makes it read cell by cell\n", "slow.csv")
    t = read_table(fast)
    t.load([9, 10])
    assert t.block is not None  # the bulk path was taken
    t = read_table(slow)
    assert t.block is None and len(t.rows) == 400
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _same(load_measurements(fast, puma), load_measurements(slow, puma))


def test_bulk_reading_of_poses_targets_and_joins_matches_too(tmp_path, puma):
    rng = np.random.default_rng(2)
    q = rng.uniform(-0.7, 0.7, (50, 6))
    meas = poecal.Measurements.from_poses(q, poecal.forward_kinematics(puma, q),
                                          sigma_position=1e-4, sigma_rotation=2e-4)
    path = poecal.dump_measurements(meas, puma, tmp_path / "p.csv")
    slow = _write(tmp_path, path.read_text() + "#\n", "p2.csv")
    a, b = load_measurements(path, puma), load_measurements(slow, puma)
    assert a.poses.tobytes() == b.poses.tobytes()
    assert a.sigma_rotation.tobytes() == b.sigma_rotation.tobytes()
    path = poecal.dump_poses(puma, q, tmp_path / "t.csv")
    slow = _write(tmp_path, path.read_text() + "#\n", "t2.csv")
    ta, tb = load_targets(path, puma), load_targets(slow, puma)
    assert ta.q.tobytes() == tb.q.tobytes() and ta.poses.tobytes() == tb.poses.tobytes()
    tracker = _write(tmp_path, "seq,x,y,z\n" + "".join(f"{i},{i * 0.01},0.5,0.25\n"
                                                        for i in range(50)), "tr.csv")
    log = _write(tmp_path, "seq," + ",".join(puma.joint_names) + "\n" + "".join(
        f"{i}," + ",".join(repr(float(v)) for v in q[i]) + "\n" for i in range(50)), "log.csv")
    j = join_tracker(tracker, log, puma, by="order")
    np.testing.assert_array_equal(j.measurements.q, q)
    np.testing.assert_array_equal(j.measurements.positions[:, 0], np.arange(50) * 0.01)


@pytest.mark.parametrize("bad,where,problem", [
    ("0.1,0.2,0.3,0.4,0.5,0.6,1,2,3,0,0,0\n", "line 5", "row has 12 cells, the header has 13"),
    ("0.1,0.2,zz,0.4,0.5,0.6,1,2,3,0,0,0,1\n", "line 5", "column 'q3': 'zz' is not a number"),
    ("0.1,0.2,0.3,0.4,0.5,0.6,1,2,3,0,0,0.5,1\n", "line 5", "quaternion (qx, qy, qz, qw) has "
                                                            "norm 1.11803"),
    ("0.1,0.2,0.3,0.4,0.5,0.6,1,2,3,0,0,0,nan\n", "line 5", "column 'qw' is nan"),
    (",,,,,,,,,,,,\n", None, None),  # a blank row is skipped
])
def test_the_bulk_reader_falls_back_to_name_the_bad_cell(tmp_path, puma, bad, where, problem):
    p = _write(tmp_path, HEAD + ROW * 3 + bad + ROW * 3)
    if problem is None:
        np.testing.assert_array_equal(load_measurements(p, puma).rows, [2, 3, 4, 6, 7, 8])
        return
    assert _error(p, puma).startswith(f"{p}: {where}: {problem}")


@pytest.mark.parametrize("seq", ["1e300", "2.5"])
def test_a_sequence_number_too_large_or_fractional_is_named(tmp_path, puma, seq):
    tracker = _write(tmp_path, f"seq,x,y,z\n0,0.1,0.5,0.25\n{seq},0.2,0.5,0.25\n", "tr.csv")
    log = _write(tmp_path, "seq,q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0,0\n1,0,0,0,0,0,0\n", "log.csv")
    with pytest.raises(DataError) as e:
        join_tracker(tracker, log, puma, by="order")
    assert str(e.value) == (f"{tracker}: line 3: column 'seq': {seq!r} is not a sequence "
                            "number (an integer)")


# -- issue 12 red-team round: joints-only files ------------------------------------------
JHEAD = "q1,q2,q3,q4,q5,q6\n"
JROW = "0.1,0.2,0.3,0.4,0.5,0.6\n"


@pytest.mark.parametrize("bad, problem", [
    ("0.1,1e300,0.3,0.4,0.5,0.6\n", "column 'q2' is 1e+300 (SI: rad or m), beyond ±1e+06"),
    ("0.1,0.2,0.3,0.4,0.5,-2e6\n", "column 'q6' is -2e+06 (SI: rad or m), beyond ±1e+06"),
])
def test_load_joints_refuses_a_huge_reading_with_file_and_line(tmp_path, puma, bad, problem):
    p = _write(tmp_path, JHEAD + JROW * 2 + bad + JROW, "j.csv")
    assert _error(p, puma, load_joints) == f"{p}: line 4: {problem}"  # before: "row 6", no file


@pytest.mark.parametrize("cell, problem", [
    ("nan", "column 'q2' is nan (NaN or infinity)"),
    ("1_0", "column 'q2': '1_0' is not a number"),
    ("١", "column 'q2': '١' is not a number"),
    ("1e300", "column 'q2' is 1e+300 (SI: rad or m), beyond ±1e+06"),
    ("0.2,9", "row has 7 cells, the header has 6"),
])
def test_analyze_on_a_plan_names_the_bad_cell(cli, tmp_path, cell, problem):
    p = _write(tmp_path, JHEAD + JROW * 2 + f"0.1,{cell},0.3,0.4,0.5,0.6\n" + JROW * 30, "j.csv")
    r = cli("analyze", "builtin:puma560", p)
    assert r.code == 2
    # before: "line 1: missing position column(s) x, y, z"
    assert r.err_lines[-1].startswith(f"poecal: error: {p}: line 4: {problem}"), r.err


def test_analyze_keeps_the_measurement_error_for_a_measurement_file(cli, tmp_path):
    p = _write(tmp_path, HEAD + ROW * 2 + "0.1,0.2,0.3,0.4,0.5,0.6,1_0,2,3,0,0,0,1\n")
    r = cli("analyze", "builtin:puma560", p)
    assert r.err_lines[-1].startswith(f"poecal: error: {p}: line 4: column 'x': '1_0'"), r.err


def test_fk_refuses_a_huge_joint_value(cli, tmp_path):
    p = _write(tmp_path, JHEAD + JROW + "0.1,0.2,1e300,0.4,0.5,0.6\n", "j.csv")
    r = cli("fk", "builtin:puma560", p)
    assert r.code == 2 and r.out == ""  # before: x = 8.6e+281, status 0
    assert r.err_lines == [f"poecal: error: {p}: line 3: column 'q3' is 1e+300 (SI: rad or m), "
                           "beyond ±1e+06"]
