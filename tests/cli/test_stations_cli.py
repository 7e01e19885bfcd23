"""Several tracker stations from the command line: simulate, calibrate, validate."""

from __future__ import annotations

import csv
import json

import numpy as np

import poecal
from poecal.lie import se3


def test_three_stations_end_to_end(cli, tmp_path):
    data, cal, truth = tmp_path / "data.csv", tmp_path / "cal.yaml", tmp_path / "true.yaml"
    r = cli("simulate", "builtin:puma560", "-o", data, "--poses", 45, "--stations", 3,
            "--perturb-mm", 1, "--perturb-deg", 0.05, "--seed", 4, "--truth", truth)
    assert r.code == 0 and "from 3 stations" in r.out, r.err
    with open(data) as f:
        rows = list(csv.DictReader(f))
    assert {row["station"] for row in rows} == {"S1", "S2", "S3"}

    r = cli("calibrate", "builtin:puma560", data, "-o", cal, "--json", tmp_path / "s.json",
            "--report", tmp_path / "r.html")
    assert r.code == 0, r.err
    assert "stations (pose in the measurement frame" in r.out
    assert r.out.count("reference (held)") == 1
    summary = json.loads((tmp_path / "s.json").read_text())
    st = summary["stations"]
    assert len(st) == 3 and sum(s["reference"] for s in st) == 1
    assert sum(s["readings"] for s in st) == len(rows)
    assert summary["identifiable"] == summary["expected_identifiable"] == 33 + 12
    assert summary["data"]["calibration"]["station"] == [row["station"] for row in rows]
    assert all(s["after"]["position_rms"] < 80e-6 for s in st)
    html = (tmp_path / "r.html").read_text()
    assert "<h2>Stations</h2>" in html and 'data-key="stations.1.position_std.0"' in html

    r = cli("analyze", "builtin:puma560", data)  # the station parameters are counted
    assert r.code == 0 and "45 parameters" in r.out and "rank 45 (expected 45" in r.out, r.err

    # The model file carries the stations; with them, validate predicts the station data
    model = poecal.load_model(cal)
    true = poecal.load_model(truth)
    ref = next(s["name"] for s in st if s["reference"])
    for s in model.stations:
        T = se3.inverse(true.station_pose(ref)) @ true.station_pose(s.name)
        assert np.linalg.norm(s.pose[:3, 3] - T[:3, 3]) < 5e-4
    r = cli("validate", cal, data)
    assert r.code == 0, r.err
    assert f"{summary['after']['position_rms'] * 1e3:.3g} mm" in r.out


def test_station_data_without_their_poses_or_column(cli, tmp_path):
    data = tmp_path / "data.csv"
    assert cli("simulate", "builtin:puma560", "-o", data, "--poses", 30, "--stations", 2,
               "--seed", 1).code == 0
    # the nominal model does not know where the stations stood
    r = cli("validate", "builtin:puma560", data)
    assert r.code == 2 and "data.csv: " in r.err and "no pose for station" in r.err
    # the same readings without the station column cannot be fitted: said, nothing written
    with open(data) as f:
        rows = list(csv.reader(f))
    col = rows[0].index("station")
    merged = tmp_path / "merged.csv"
    merged.write_text("\n".join(",".join(r[:col] + r[col + 1:]) for r in rows) + "\n")
    r = cli("calibrate", "builtin:puma560", merged, "-o", tmp_path / "cal.yaml")
    assert r.code == 2 and "'station' column" in r.err and "merged.csv" in r.err
    assert not (tmp_path / "cal.yaml").exists()
    assert cli("simulate", "builtin:puma560", "-o", data, "--stations", 0).code == 2
