"""Joining a tracker point export with a controller joint log (io.tracker_join).

The data are simulated UR5 marker positions (3 markers per configuration); the
tracker export and the joint log are written from them with jittered time stamps,
shuffled rows, extra joint-log rows of the robot in motion, and the unit spellings of
tracker software.  The join must give back the simulated measurements.
"""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

import poecal
from poecal.errors import DataError
from poecal.io import dump_measurements, join_tracker, load_measurements

MODEL = poecal.robots.load("ur5")
NAMES = list(MODEL.joint_names)
T0 = 100.0       # time of the first configuration, s
STEP = 2.5       # between configurations, s


@pytest.fixture(scope="module")
def meas() -> poecal.Measurements:
    rng = np.random.default_rng(5)
    q = poecal.random_configurations(MODEL, 8, rng)
    return poecal.simulate_measurements(MODEL, q, rng, kind="position")


def configurations(meas: poecal.Measurements) -> np.ndarray:
    """Configuration number of every row, in order of first appearance."""
    keys: dict = {}
    return np.array([keys.setdefault(tuple(r), len(keys)) for r in meas.q])


def reading_times(meas, rng, jitter=0.004) -> np.ndarray:
    """Each reading 30 ms before to 10 ms after its configuration's log time, in row order."""
    c = configurations(meas)
    return T0 + STEP * c - 0.03 + 0.02 * meas.marker + rng.uniform(-jitter, jitter, len(c))


def write(path, header, rows) -> None:
    fmt = [[repr(float(x)) if isinstance(x, (float, np.floating)) else str(x) for x in r]
           for r in rows]
    path.write_text(",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in fmt))


def write_pair(tmp_path, meas, *, rng=None, mm=False, deg=False, shuffle=True,
               motion=True, stamp=lambda t: t, tracker_time="Time [s]",
               joint_time="timestamp", point="Point Name", extra=None):
    """TRACKER.csv and JOINTS.csv of ``meas``; returns their paths."""
    rng = rng or np.random.default_rng(1)
    unit = " [mm]" if mm else " [m]"
    scale = 1e3 if mm else 1.0
    times = reading_times(meas, rng)
    head = [point, "X" + unit, "Y" + unit, "Z" + unit, tracker_time] + list(extra or {})
    rows = [[MODEL.marker_names[k], *(p * scale), stamp(t)] for k, p, t in
            zip(meas.marker, meas.positions, times)]
    for col in (extra or {}).values():
        for r, v in zip(rows, col):
            r.append(v)
    perm = rng.permutation(len(rows)) if shuffle else np.arange(len(rows))
    write(tmp_path / "tracker.csv", head, [rows[i] for i in perm])
    c = configurations(meas)
    q = meas.q[np.unique(c, return_index=True)[1]]
    jrows = []
    for k, qk in enumerate(q):
        t = T0 + STEP * k
        jrows.append([*(np.rad2deg(qk) if deg else qk), stamp(t)])
        if motion:  # the robot on its way to the next configuration
            jrows += [[*(qk + 0.1), stamp(t + 0.5)], [*(qk + 0.2), stamp(t + 1.0)]]
    jperm = rng.permutation(len(jrows)) if shuffle else np.arange(len(jrows))
    jhead = [f"{n} (deg)" if deg else n for n in NAMES] + [joint_time]
    write(tmp_path / "joints.csv", jhead, [jrows[i] for i in jperm])
    return tmp_path / "tracker.csv", tmp_path / "joints.csv"


def test_time_join_gives_back_the_measurements(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas)
    j = join_tracker(tracker, joints, MODEL, by="time", tolerance_s=0.05)
    got = j.measurements
    # time order = the simulated order; metres and radians written with repr: exact
    np.testing.assert_array_equal(got.q, meas.q)
    np.testing.assert_array_equal(got.positions, meas.positions)
    np.testing.assert_array_equal(got.marker, meas.marker)
    assert got.sigma_position is None and got.station is None
    assert j.matched_by == "time" and j.configurations == 8 and j.dropped.size == 0
    assert 0.025 < j.largest_gap_s <= 0.034
    # rows are the tracker's lines, joint_lines the joint log's, each pair the same reading
    lines = (tmp_path / "tracker.csv").read_text().splitlines()
    jlines = (tmp_path / "joints.csv").read_text().splitlines()
    for i in (0, 7, 23):
        cells = lines[got.rows[i] - 1].split(",")
        assert cells[0] == MODEL.marker_names[meas.marker[i]]
        assert float(cells[1]) == meas.positions[i, 0]
        assert [float(x) for x in jlines[j.joint_lines[i] - 1].split(",")[:6]] == list(meas.q[i])
    assert got.source == str(tracker)


def test_time_join_in_mm_and_degrees(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas, mm=True, deg=True)
    got = join_tracker(tracker, joints, MODEL, by="time").measurements
    np.testing.assert_allclose(got.q, meas.q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(got.positions, meas.positions, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(got.marker, meas.marker)


@pytest.mark.parametrize("zone", ["aware", "naive"])
def test_iso_8601_date_times(tmp_path, meas, zone):
    base = datetime(2024, 5, 1, 12, 0, 0, tzinfo=timezone.utc)
    if zone == "naive":
        base = base.replace(tzinfo=None)
    tracker, joints = write_pair(
        tmp_path, meas, stamp=lambda t: (base + timedelta(seconds=t)).isoformat())
    if zone == "aware":  # the tracker's clock in local time (+02:00), the log in UTC (Z)
        cest = timezone(timedelta(hours=2))
        text = tracker.read_text().splitlines()
        rows = [r.split(",") for r in text[1:]]
        for r in rows:
            r[4] = datetime.fromisoformat(r[4]).astimezone(cest).isoformat(sep=" ")
        tracker.write_text("\n".join([text[0]] + [",".join(r) for r in rows]) + "\n")
        joints.write_text(joints.read_text().replace("+00:00", "Z"))
        assert "+02:00" in tracker.read_text() and "Z\n" in joints.read_text()
    tracker.write_text(tracker.read_text().replace("Time [s]", "Timestamp"))
    got = join_tracker(tracker, joints, MODEL, by="time").measurements
    np.testing.assert_array_equal(got.q, meas.q)
    np.testing.assert_array_equal(got.positions, meas.positions)


def test_millisecond_time_stamps(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas, stamp=lambda t: t * 1000, tracker_time="t_ms",
                                 joint_time="Time (ms)")
    got = join_tracker(tracker, joints, MODEL, by="time", tolerance_s=0.05).measurements
    np.testing.assert_array_equal(got.q, meas.q)
    # the first marker of every configuration is read 26-34 ms before its log time
    with pytest.raises(DataError, match="8 of 24 tracker rows match no row"):
        join_tracker(tracker, joints, MODEL, by="time", tolerance_s=0.02)


def test_order_join_by_sequence_numbers(tmp_path, meas):
    c = configurations(meas)
    # sequence numbers 1..8 in both files (the jittered times rounded to configurations)
    tracker, joints = write_pair(tmp_path, meas, motion=False, tracker_time="seq",
                                 joint_time="Index", stamp=lambda t: round((t - T0) / STEP) + 1)
    assert sorted(int(r.split(",")[4]) for r in tracker.read_text().splitlines()[1:]) == \
        sorted(c + 1)
    j = join_tracker(tracker, joints, MODEL, by="order")
    assert j.matched_by == "sequence" and j.largest_gap_s is None
    np.testing.assert_array_equal(j.measurements.q, meas.q)
    # sequence order, ties in the tracker's row order: the markers of one configuration
    # keep the (shuffled) order of the file
    np.testing.assert_array_equal(configurations(j.measurements), c)
    rows = j.measurements.rows
    assert all(np.all(np.diff(rows[c == k]) > 0) for k in range(8))
    assert sorted(rows) == list(range(2, 26))
    # a sequence number the joint log lacks
    joints.write_text("\n".join(r for r in joints.read_text().splitlines()
                                if not r.endswith(",4")) + "\n")
    with pytest.raises(DataError, match=r"3 of 24 tracker rows match no row of the joint log "
                                        r".*joints.csv with its sequence number: line \d+ "
                                        r"\(seq 4\), line \d+ \(seq 4\), line \d+ \(seq 4\); "
                                        "leave these rows out$"):
        join_tracker(tracker, joints, MODEL, by="order")


def test_order_join_by_rows(tmp_path, meas):
    one = meas.subset(meas.marker == 1)  # one reading per configuration, in order
    tracker, joints = write_pair(tmp_path, one, motion=False, shuffle=False)
    j = join_tracker(tracker, joints, MODEL, by="order")
    assert j.matched_by == "row order"
    np.testing.assert_array_equal(j.measurements.q, one.q)
    np.testing.assert_array_equal(j.measurements.positions, one.positions)
    write_pair(tmp_path, meas, motion=False, shuffle=False)  # 24 readings, 8 log rows
    with pytest.raises(DataError, match=r"tracker.csv has 24 rows and .*joints.csv has 8: "
                                        "matched by row order"):
        join_tracker(tracker, joints, MODEL, by="order")


def test_station_and_sigma_pass_through_and_round_trip(tmp_path, meas):
    labels = np.where(configurations(meas) < 3, "north", "SE 2")
    tracker, joints = write_pair(tmp_path, meas, extra={"Station": labels,
                                                        "sigma_position_mm": [0.02] * 24})
    got = join_tracker(tracker, joints, MODEL, by="time").measurements
    assert got.station_names == ("north", "SE 2")
    np.testing.assert_array_equal(got.station, (labels == "SE 2").astype(int))
    np.testing.assert_allclose(got.sigma_position, 2e-5, rtol=1e-15)
    back = load_measurements(dump_measurements(got, MODEL, tmp_path / "data.csv"), MODEL)
    assert back.station_names == got.station_names
    np.testing.assert_array_equal(back.station, got.station)
    np.testing.assert_array_equal(back.positions, got.positions)


def test_several_markers_at_one_configuration_and_equal_ties(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas, motion=False, shuffle=False)
    # the log row of configuration 0 written twice: equally near, same readings, no problem
    text = joints.read_text().splitlines()
    joints.write_text("\n".join(text[:2] + [text[1]] + text[2:]) + "\n")
    j = join_tracker(tracker, joints, MODEL, by="time")
    assert j.configurations == 8
    np.testing.assert_array_equal(j.joint_lines[:3], [2, 2, 2])  # the first of the two


def test_unmatched_rows_are_listed_by_line(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas, shuffle=False)
    rows = tracker.read_text().splitlines()
    for k in (3, 9, 10, 11, 12, 13, 20):  # 7 readings 0.4 s late
        r = rows[k].split(",")
        r[4] = repr(float(r[4]) + 0.4)
        rows[k] = ",".join(r)
    tracker.write_text("\n".join(rows) + "\n")
    with pytest.raises(DataError) as e:
        join_tracker(tracker, joints, MODEL, by="time")
    msg = str(e.value)
    assert msg.startswith(f"{tracker}: 7 of 24 tracker rows match no row of the joint log "
                          f"{joints} within 0.05 s: line 4 (nearest 0.")
    assert "line 10 (nearest" in msg and "line 13 (nearest" in msg and "and 2 more" in msg
    assert "line 14 (" not in msg and "\n" not in msg
    j = join_tracker(tracker, joints, MODEL, by="time", drop_unmatched=True)
    np.testing.assert_array_equal(j.dropped, [4, 10, 11, 12, 13, 14, 21])
    assert len(j.measurements) == 17 and not np.isin(j.measurements.rows, j.dropped).any()


def test_no_match_at_all_hints_at_the_clocks(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas, stamp=lambda t: t)
    text = tracker.read_text().splitlines()
    rows = [r.split(",") for r in text[1:]]
    for r in rows:
        r[4] = repr(float(r[4]) + 3600)
    tracker.write_text("\n".join([text[0]] + [",".join(r) for r in rows]) + "\n")
    with pytest.raises(DataError, match="24 of 24 tracker rows .* do both clocks count from "
                                        "the same origin"):
        join_tracker(tracker, joints, MODEL, by="time", drop_unmatched=True)


def test_ambiguous_match(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas, motion=False, shuffle=False)
    # a log row 0.1 s after configuration 0's with other readings; a reading half way
    text = joints.read_text().splitlines()
    other = ",".join(repr(float(x) + 0.1) for x in text[1].split(",")[:6])
    joints.write_text("\n".join(text[:2] + [other + f",{T0 + 0.1!r}"] + text[2:]) + "\n")
    rows = tracker.read_text().splitlines()
    r = rows[2].split(",")
    r[4] = repr(T0 + 0.05)
    rows[2] = ",".join(r)
    tracker.write_text("\n".join(rows) + "\n")
    with pytest.raises(DataError) as e:
        join_tracker(tracker, joints, MODEL, by="time", tolerance_s=0.1)
    assert str(e.value) == (f"{tracker}: line 3: ambiguous match: the reading is as near in "
                            f"time (0.05 s) to line 2 as to line 3 of the joint log {joints}, "
                            "and they hold different joint readings")


def test_a_marker_twice_at_one_configuration(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas, motion=False, shuffle=False)
    text = joints.read_text().splitlines()
    joints.write_text("\n".join(text[:3] + text[4:]) + "\n")  # configuration 2 not logged
    with pytest.raises(DataError, match=r"tracker.csv: line 8: marker 'smr1' is measured again "
                                        r"at the configuration of line 5 \(both match line 3 "
                                        r"of the joint log .*joints.csv\): a configuration is "
                                        "missing from the joint log"):
        join_tracker(tracker, joints, MODEL, by="time", tolerance_s=3.0)


def test_sequence_numbers_repeat_in_the_joint_log(tmp_path, meas):
    one = meas.subset(meas.marker == 0)
    tracker, joints = write_pair(tmp_path, one, motion=False, extra={"n": [1, 2, 3, 4, 5, 6, 7,
                                                                           8]})
    text = joints.read_text().splitlines()
    joints.write_text(text[0].replace("timestamp", "seq") + "\n" + "".join(
        ",".join(r.split(",")[:6]) + f",{min(k, 5)}\n" for k, r in enumerate(text[1:], 1)))
    with pytest.raises(DataError, match=r"joints.csv: line 7: sequence number 5 appears twice "
                                        r"in column 'seq' \(lines 6 and 7\)"):
        join_tracker(tracker, joints, MODEL, by="order")


def add_column(path, name, values) -> None:
    lines = path.read_text().splitlines()
    path.write_text("".join(f"{r},{v}\n" for r, v in zip(lines, [name, *values])))


BAD = {
    "no time column in the tracker export": (
        lambda t, j: t.write_text(t.read_text().replace("Time [s]", "when")), "tracker",
        "line 1: unknown column 'when'"),
    "tracker time column missing": (
        lambda t, j: t.write_text("\n".join(",".join(r.split(",")[:4])
                                            for r in t.read_text().splitlines()) + "\n"),
        "tracker", "line 1: no time stamp column (time, timestamp, t, stamp, time [s], ...)"),
    "joint log missing a joint": (
        lambda t, j: j.write_text("\n".join(",".join(r.split(",")[:5] + r.split(",")[6:])
                                            for r in j.read_text().splitlines()) + "\n"),
        "joints", "line 1: missing joint column(s) wrist_3: the model"),
    "mixed units": (
        lambda t, j: t.write_text(t.read_text().replace("Y [m]", "Y [mm]")), "tracker",
        "line 1: x, y, z must use the same unit"),
    "a second x column": (
        lambda t, j: t.write_text(t.read_text().replace("Time [s]", "x")), "tracker",
        "line 1: column 'x' and column 'X [m]' are the same coordinate 'x'; keep one of them"),
    "a second point name column": (
        lambda t, j: t.write_text(t.read_text().replace("Time [s]", "marker")), "tracker",
        "line 1: column 'marker' and column 'Point Name' are the same marker (point name)"),
    "a time with a unit it does not take": (
        lambda t, j: t.write_text(t.read_text().replace("Time [s]", "Time [h]")), "tracker",
        "line 1: column 'Time [h]': Time is a time; use Time (s) or Time_ms"),
    "a joint in the wrong unit": (
        lambda t, j: j.write_text(j.read_text().replace("elbow,", "elbow [mm],")), "joints",
        "line 1: column 'elbow [mm]': joint 'elbow' is revolute; use elbow (rad) or elbow_deg"),
    "unknown marker": (
        lambda t, j: t.write_text(t.read_text().replace("smr2", "SMR-7", 1)), "tracker",
        "marker 'SMR-7' is not in the model"),
    "time not a time": (
        lambda t, j: j.write_text(j.read_text().replace(f"{T0!r}", "noon", 1)), "joints",
        "column 'timestamp': 'noon' is neither a number of seconds nor an ISO 8601 date-time"),
    "seconds against date-times": (
        lambda t, j: j.write_text("\n".join(
            r if k == 0 else ",".join(r.split(",")[:6] + [
                (datetime(2024, 1, 1) + timedelta(seconds=float(r.split(",")[6]))).isoformat()])
            for k, r in enumerate(j.read_text().splitlines())) + "\n"), None,
        "the time stamps of {t} are numbers of seconds, those of {j} date-times without a "
        "time zone: both files need the same kind"),
    "two kinds in one file": (
        lambda t, j: j.write_text(j.read_text().replace(f",{T0!r}\n", ",2024-05-01T12:00:00\n")),
        "joints", "line 3: column 'timestamp': line 2 holds a date-time without a time zone, "
                  "this line a number of seconds ('100.5'); use one kind of time stamp"),
    "empty station": (
        lambda t, j: add_column(t, "station", [""] + ["A"] * 23), "tracker",
        "line 2: empty cell in column 'station': every row needs the label of the station"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_the_file(tmp_path, meas, case):
    edit, which, problem = BAD[case]
    tracker, joints = write_pair(tmp_path, meas, shuffle=False)
    edit(tracker, joints)
    with pytest.raises(DataError) as e:
        join_tracker(tracker, joints, MODEL, by="time")
    msg = str(e.value)
    if which is not None:
        assert msg.startswith(f"{tracker if which == 'tracker' else joints}: "), msg
    assert problem.format(t=tracker, j=joints) in msg, msg
    assert "\n" not in msg


def test_bad_arguments(tmp_path, meas):
    tracker, joints = write_pair(tmp_path, meas)
    with pytest.raises(DataError, match="by must be 'time' or 'order', got 'nearest'"):
        join_tracker(tracker, joints, MODEL, by="nearest")
    for tol in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(DataError, match="time tolerance must be a positive number"):
            join_tracker(tracker, joints, MODEL, by="time", tolerance_s=tol)
