"""The ``measure`` column: via configurations (0) skipped by load_joints, load_measurements,
join_tracker and the commands on them, with counts; bad values are one-line errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import poecal
from poecal.errors import DataError
from poecal.io import ViaRowsWarning, join_tracker, load_joints, load_measurements

UR5 = poecal.robots.load("ur5")
PUMA = poecal.robots.load("puma560")


def _write(tmp_path, text, name="j.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


JOINTS = ("q1,q2,q3,q4,q5,q6,measure\n"
          "0.1,0,0,0,0,0,1\n"
          "0.2,0,0,0,0,0,0\n"
          "0.3,0,0,0,0,0,1\n"
          "0.4,0,0,0,0,0,0\n")


@pytest.mark.parametrize("text", [JOINTS, JOINTS.replace("\n0.2", "\n# a comment\n0.2")])
def test_load_joints_skips_vias_and_says_how_many(tmp_path, text):
    with pytest.warns(ViaRowsWarning) as w:
        q = load_joints(_write(tmp_path, text), PUMA)
    np.testing.assert_array_equal(q[:, 0], [0.1, 0.3])
    (msg,) = [str(x.message) for x in w]
    assert "j.csv: skipped 2 via rows (measure 0: lines" in msg and msg.endswith("2 rows read")


def test_all_measured_reads_every_row_without_a_warning(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = load_joints(_write(tmp_path, JOINTS.replace(",0\n", ",1\n")), PUMA)
    assert q.shape == (4, 6)


@pytest.mark.parametrize("cell", ["2", "1.0", "yes", "", "-1", "nan"])
def test_bad_measure_values_name_file_line_and_column(tmp_path, cell):
    text = JOINTS.replace("0.3,0,0,0,0,0,1", f"0.3,0,0,0,0,0,{cell}")
    with pytest.raises(DataError) as e:
        load_joints(_write(tmp_path, text), PUMA)
    msg = str(e.value)
    assert "\n" not in msg
    assert "j.csv: line 4: column 'measure':" in msg and "is not 0 or 1" in msg


def test_only_vias_is_an_error(tmp_path):
    with pytest.raises(DataError, match="via configurations only"):
        load_joints(_write(tmp_path, JOINTS.replace(",1\n", ",0\n")), PUMA)


def test_measure_has_no_unit(tmp_path):
    with pytest.raises(DataError, match="measure flag has no unit"):
        load_joints(_write(tmp_path, JOINTS.replace("measure", "measure_mm")), PUMA)


def test_load_measurements_skips_vias_with_every_column(tmp_path):
    rng = np.random.default_rng(1)
    meas = poecal.simulate_measurements(UR5, poecal.random_configurations(UR5, 4, rng), rng,
                                        kind="position")
    p = poecal.io.dump_measurements(meas, UR5, tmp_path / "m.csv")
    lines = p.read_text().splitlines()
    flags = [1, 0] * (len(lines) // 2)
    body = [f"{ln},{f}" for ln, f in zip(lines[1:], flags)]
    p.write_text("\n".join([lines[0] + ",Measure", *body]) + "\n")
    with pytest.warns(ViaRowsWarning, match=f"skipped {flags.count(0)} via rows"):
        back = load_measurements(p, UR5)
    keep = np.array(flags[:len(meas)]) == 1
    np.testing.assert_array_equal(back.q, meas.q[keep])
    np.testing.assert_allclose(back.positions, meas.positions[keep], atol=1e-12)
    np.testing.assert_array_equal(back.rows, np.arange(2, len(meas) + 2)[keep])


def test_join_drops_via_rows_of_the_joint_log(tmp_path):
    rng = np.random.default_rng(2)
    q = poecal.random_configurations(UR5, 3, rng)
    meas = poecal.simulate_measurements(UR5, q, rng, kind="position")
    names = list(UR5.marker_names)
    tracker = ["x,y,z,point,seq"] + [
        f"{x!r},{y!r},{z!r},{names[k]},{i // len(names) + 1}"
        for i, ((x, y, z), k) in enumerate(zip(meas.positions.tolist(), meas.marker.tolist()))]
    via = q[0] * 0.5
    log = ["q1,q2,q3,q4,q5,q6,seq,measure",
           ",".join(map(repr, q[0].tolist())) + ",1,1",
           ",".join(map(repr, via.tolist())) + ",99,0",
           ",".join(map(repr, q[1].tolist())) + ",2,1",
           ",".join(map(repr, q[2].tolist())) + ",3,1"]
    t, j = _write(tmp_path, "\n".join(tracker) + "\n", "t.csv"), \
        _write(tmp_path, "\n".join(log) + "\n", "log.csv")
    with pytest.warns(ViaRowsWarning, match="log.csv: skipped 1 via row \\(measure 0: line 3\\)"):
        joined = join_tracker(t, j, UR5, by="order")
    assert len(joined.measurements) == len(meas)
    # by row order too: the via row would shift every pair
    log_order = [ln.rsplit(",", 2)[0] + "," + ln.rsplit(",", 1)[1] for ln in log]
    log_order[0] = "q1,q2,q3,q4,q5,q6,measure"
    tracker_order = [ln.rsplit(",", 1)[0] for ln in tracker]
    t2 = _write(tmp_path, "\n".join(tracker_order[:1] + tracker_order[1::len(names)]) + "\n",
                "t2.csv")
    with pytest.warns(ViaRowsWarning):
        joined = join_tracker(t2, _write(tmp_path, "\n".join(log_order) + "\n", "l2.csv"),
                              UR5, by="order")
    np.testing.assert_array_equal(joined.measurements.q, q)
