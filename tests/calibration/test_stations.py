"""Several tracker stations in one calibration (poecal.calibration.identification.stations)."""

from __future__ import annotations

import numpy as np
import pytest

import poecal
from poecal.calibration.identification.parameters import JointAxes, ToolFrame
from poecal.calibration.identification.residuals import residuals
from poecal.calibration.identification.stations import Stations, register_setup, register_stations
from poecal.calibration.simulate import (
    Perturbation,
    nearest_station,
    perturb_model,
    random_configurations,
    ring_of_stations,
    simulate_calibration,
    simulate_measurements,
)
from poecal.errors import DataError
from poecal.lie import se3, so3

PERTURB = Perturbation(position_m=1e-3, angle_rad=np.deg2rad(0.05), offset_rad=np.deg2rad(0.05),
                       marker_m=1e-3)


def _relative(true: poecal.RobotModel, ref: str) -> dict[str, np.ndarray]:
    """True station poses in the reference station's frame (the calibration's measurement frame)."""
    X0 = se3.inverse(true.station_pose(ref))
    return {s.name: X0 @ s.pose for s in true.stations}


@pytest.fixture(scope="module")
def three_stations():
    nominal = poecal.robots.load("puma560")
    sim = simulate_calibration(nominal, 60, np.random.default_rng(5), perturbation=PERTURB,
                               kind="position", n_holdout=200, stations=3)
    return nominal, sim, poecal.calibrate(nominal, sim.measurements)


def test_stations_far_apart_are_located_and_the_robot_matches_the_truth(three_stations):
    nominal, sim, res = three_stations
    meas = sim.measurements
    assert meas.n_stations == 3 and np.bincount(meas.station).min() >= 10
    # the three stations stand 120 degrees apart around the robot
    yaw = [np.degrees(np.arctan2(s.pose[1, 0], s.pose[0, 0])) for s in sim.true.stations]
    assert np.ptp(np.sort(np.mod(yaw, 360))) > 200
    assert res.converged
    ident = res.identifiability
    assert ident.n_parameters == ident.rank == ident.expected_rank == 33 + 12
    # The calibrated robot, moved into the true reference frame, predicts the true
    # robot's points on held-out configurations to the noise floor: within 3x
    # the predicted 1-sigma accuracy, and far below the nominal error.
    ref = res.station_table()[0]["name"]
    placed = res.model.replace(base=sim.true.station_pose(ref) @ res.model.base)
    err = sim.truth_error(placed)
    q = sim.holdout.q
    pred = np.sqrt(np.mean([res.predicted_accuracy(q, marker=m) ** 2
                            for m in nominal.marker_names]))
    assert np.sqrt(np.mean(err**2)) < 3 * pred
    assert np.sqrt(np.mean(err**2)) < 60e-6
    assert res.after.position_rms < 1.2 * np.sqrt(3) * 35e-6  # the tracker's own noise


def test_station_poses_are_recovered_within_their_standard_errors(three_stations):
    _, sim, res = three_stations
    table = res.station_table()
    ref = [s for s in table if s["reference"]]
    assert len(ref) == 1 and ref[0]["position_std"] is None
    np.testing.assert_array_equal(ref[0]["pose"], np.eye(4))
    truth = _relative(sim.true, ref[0]["name"])
    z = []
    for s in table:
        if s["reference"]:
            continue
        est, true = np.array(s["pose"]), truth[s["name"]]
        dpos = est[:3, 3] - true[:3, 3]
        drot = so3.log(true[:3, :3].T @ est[:3, :3])  # about the station's own axes
        z += list(dpos / s["position_std"]) + list(drot / s["rotation_std"])
        assert np.linalg.norm(dpos) < 5e-4  # metres apart, located to a fraction of a mm
        assert 1e-6 < max(s["position_std"]) < 2e-4
    z = np.array(z)
    assert np.abs(z).max() < 4.0, z
    assert 0.3 < np.sqrt(np.mean(z**2)) < 2.5, z  # the standard errors are honest
    for s in table:  # each station's own residuals sit at the noise floor
        assert s["after"]["position_rms"] < 80e-6
        assert s["readings"] == int(np.sum(sim.measurements.station
                                           == sim.measurements.station_names.index(s["name"])))


def test_without_the_station_column_the_fit_is_refused(three_stations):
    nominal, sim, _ = three_stations
    m = sim.measurements
    merged = poecal.Measurements.from_positions(m.q, m.positions, m.marker,
                                                sigma_position=m.sigma_position, source="d.csv")
    with pytest.raises(DataError, match="d.csv: .*misses the data by .* 'station' column"):
        poecal.calibrate(nominal, merged)
    # the check can be turned off for studies, and then the fit is plainly wrong
    bad = poecal.calibrate(nominal, merged, check_fit=False)
    assert bad.after.position_rms > 0.05


def test_a_few_gross_outliers_do_not_trip_the_fit_check(three_stations):
    """The check looks at the median error: gross outliers are the robust loss's business."""
    nominal, sim, _ = three_stations
    m = sim.measurements
    x = np.array(m.positions)
    x[::40] += 0.5  # 5 readings half a metre off
    bad = poecal.Measurements.from_positions(m.q, x, m.marker, sigma_position=m.sigma_position,
                                             station=m.station, station_names=m.station_names)
    res = poecal.calibrate(nominal, bad, loss="cauchy")
    assert res.after.position_rms > 0.05  # the RMS is the outliers'
    assert np.median(res.data.after.position) < 1e-4  # the rest fit to the noise
    assert len(res.outliers) >= 5


def test_pose_data_from_two_stations():
    nominal = poecal.robots.load("ur5")
    sim = simulate_calibration(nominal, 40, np.random.default_rng(2), perturbation=PERTURB,
                               kind="pose", n_holdout=50, stations=2)
    res = poecal.calibrate(nominal, sim.measurements, holdout=sim.holdout)
    assert res.identifiability.rank == res.identifiability.expected_rank
    assert res.holdout.after_stats.position_rms < 1.3 * res.after.position_rms + 2e-5
    assert res.holdout.after_stats.position_rms < 0.1e-3
    ref = res.station_table()[0]["name"]
    truth = _relative(sim.true, ref)
    other = res.station_table()[1]
    dist = se3.distance(np.array(other["pose"]), truth[other["name"]])
    assert dist[0] < 4 * max(other["position_std"]) and dist[1] < 4 * max(other["rotation_std"])


@pytest.mark.parametrize("kind", ["pose", "position"])
def test_station_columns_match_finite_differences(kind, block_fd):
    rng = np.random.default_rng(3)
    model = poecal.robots.load("puma560")
    model = model.replace(stations=ring_of_stations(model, 3, radius_m=2.0))
    q = random_configurations(model, 12, rng)
    true = perturb_model(model, rng, PERTURB).replace(stations=model.stations)
    meas = simulate_measurements(true, q, rng, kind=kind, station=nearest_station(model, q))
    # tilt the model's stations so the columns are taken away from the identity
    moved = Stations.build(model, ("S2", "S3")).apply(model, rng.normal(size=12) * 1e-2)
    blocks = (Stations.build(moved, ("S2", "S3")), JointAxes.build(moved), ToolFrame.build(moved))
    J = residuals(moved, meas, blocks).J
    fd = block_fd(moved, meas, blocks, 1e-7)
    for col, (label, f) in enumerate(fd):
        scale = max(np.abs(J[:, col]).max(), 1e-3)
        np.testing.assert_allclose(J[:, col], f, rtol=0, atol=2e-6 * scale, err_msg=label)
    assert all(np.abs(f).max() > 0.1 for _, f in fd[:12])  # every station column moves rows


def test_a_station_with_too_few_readings_is_named(three_stations):
    nominal, sim, _ = three_stations
    m = sim.measurements
    keep = np.flatnonzero(m.station != 1)
    two = np.flatnonzero(m.station == 1)[:2]
    part = m.subset(np.sort(np.concatenate([keep, two])))
    part = poecal.Measurements.from_positions(part.q, part.positions, part.marker,
                                              station=part.station,
                                              station_names=part.station_names,
                                              source="d.csv", rows=part.rows)
    name = m.station_names[1]
    with pytest.raises(DataError, match=f"d.csv: line {m.rows[two[0]]}: station '{name}' has 2 "
                                        "reading"):
        poecal.calibrate(nominal, part)


def test_a_model_without_the_stations_cannot_validate_station_data(three_stations):
    nominal, sim, res = three_stations
    with pytest.raises(DataError, match="no pose for station"):
        poecal.validate(nominal, sim.measurements)
    # the calibrated model knows them: its errors are the fit's
    assert poecal.validate(res.model, sim.measurements).position_rms == pytest.approx(
        res.after.position_rms, rel=1e-9)


def test_registration_places_new_stations_in_closed_form():
    nominal = poecal.robots.load("puma560")
    true = nominal.replace(stations=ring_of_stations(nominal, 3))
    rng = np.random.default_rng(9)
    q = random_configurations(nominal, 20, rng)
    meas = simulate_measurements(true, q, rng, kind="position", noise=None,
                                 station=nearest_station(true, q))
    ref = meas.station_names[0]
    # New stations alone: located against the model's own base (the reference is not moved).
    located = register_stations(nominal, meas)
    np.testing.assert_array_equal(located.station_pose(ref), np.eye(4))
    others = meas.subset(np.flatnonzero(meas.station != 0))
    assert poecal.validate(located, others).position_max < 1e-9
    # The whole setup: the base onto the reference station, then the others onto the robot.
    setup = register_setup(nominal, meas)
    np.testing.assert_allclose(setup.base, se3.inverse(true.station_pose(ref)), atol=1e-9)
    for name, T in _relative(true, ref).items():
        np.testing.assert_allclose(setup.station_pose(name), T, atol=1e-9)
    assert poecal.validate(setup, meas).position_max < 1e-9


def test_a_subset_without_one_station_calibrates(three_stations):
    """A subset keeps every station name; a station without readings is neither located
    nor estimated, and registration must not ask for its pose."""
    nominal, sim, _ = three_stations
    m = sim.measurements
    part = m.subset(np.flatnonzero(m.station != 2))
    assert part.station_names == m.station_names
    res = poecal.calibrate(nominal, part, register=True)
    assert [s["name"] for s in res.station_table()] == [n for n in m.station_names[:2]]
    assert m.station_names[2] not in res.model.station_names
    assert res.after.position_rms < 80e-6


def test_cross_validation_folds_keep_the_stations(three_stations):
    nominal, sim, _ = three_stations
    cv = poecal.cross_validate(nominal, sim.measurements, k=3)
    assert cv.after.position_rms < 100e-6


def test_station_model_file_round_trip(tmp_path, three_stations):
    _, _, res = three_stations
    path = tmp_path / "cal.yaml"
    poecal.dump_model(res.model, path)
    back = poecal.load_model(path)
    assert back.station_names == res.model.station_names
    for a, b in zip(back.stations, res.model.stations):
        np.testing.assert_array_equal(a.pose, b.pose)
    poecal.dump_model(res.model, tmp_path / "mm.yaml", units={"length": "mm", "angle": "deg"})
    mm = poecal.load_model(tmp_path / "mm.yaml")
    for a, b in zip(mm.stations, res.model.stations):
        np.testing.assert_allclose(a.pose, b.pose, atol=1e-12)
    text = path.read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("stations:", "stations:\n  '': {position: [0, 0, 0]}"))
    with pytest.raises(poecal.ModelError, match="bad.yaml: stations: .*non-empty"):
        poecal.load_model(bad)
    bad.write_text(text.replace("stations:", "stations:\n  S9: {position: [0, 0]}"))
    with pytest.raises(poecal.ModelError, match="bad.yaml: stations.S9"):
        poecal.load_model(bad)


def test_measurements_reject_inconsistent_station_labels():
    q, x = np.zeros((2, 6)), np.zeros((2, 3))
    with pytest.raises(DataError, match="station index 2 is not one of the 2"):
        poecal.Measurements.from_positions(q, x, station=[0, 2], station_names=("a", "b"))
    with pytest.raises(DataError, match="station_names given without"):
        poecal.Measurements.from_positions(q, x, station_names=("a",))
    with pytest.raises(DataError, match="repeat"):
        poecal.Measurements.from_positions(q, x, station=[0, 1], station_names=("a", "a"))
    idx, names = poecal.Measurements.station_index(["B", "A", "B"])
    assert idx.tolist() == [0, 1, 0] and names == ("B", "A")
