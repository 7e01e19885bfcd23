"""Simulated robots and measurements, for planning, demos and tests.

Randomness comes only from the ``numpy.random.Generator`` passed in.  Arguments of the
wrong type are a TypeError (:mod:`poecal.kinematics.checks`: ``require_model``,
``require_rng``, ``require_type``); counts below their least value, an unknown ``kind`` or marker a
:class:`~poecal.errors.DataError` naming the argument.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.parameters import JointAxes
from poecal.calibration.identification.residuals import marker_points
from poecal.calibration.measurements import Measurements
from poecal.errors import DataError
from poecal.kinematics.checks import (
    file_hint,
    require_array,
    require_count,
    require_model,
    require_names,
    require_rng,
    require_type,
)
from poecal.kinematics.fk import forward_kinematics, marker_positions
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations
from poecal.kinematics.stations import Station
from poecal.lie import se3, so3

__all__ = ["Perturbation", "perturb_model", "random_configurations", "simulate_measurements",
           "simulate_calibration", "Simulation", "TrackerNoise", "ring_of_stations",
           "nearest_station", "facing_station"]


def _require_noise(noise: object) -> None:
    require_type(noise, TrackerNoise, "noise", "a TrackerNoise or None (noise-free)",
                 "e.g. TrackerNoise(position_m=15e-6, position_per_m=6e-6)", optional=True)


def _measured(model: RobotModel, kind: str, markers: list[str] | None) -> list[str]:
    """The marker names a simulation of ``kind`` measures (checked against ``model``)."""
    if kind not in ("pose", "position"):
        raise DataError(f"unknown measurement kind {kind!r}; expected 'pose' or 'position'",
                        where="kind")
    markers = require_names(markers)
    names = list(model.marker_names) if markers is None else markers
    unknown = [n for n in names if n not in model.marker_names]
    if kind == "position" and unknown:
        raise DataError(f"the model {model.name!r} has no marker {unknown[0]!r} (it has "
                        f"{', '.join(model.marker_names) or 'none'})", where="markers")
    return names


@dataclass(frozen=True)
class Perturbation:
    """Size of the geometric errors of a simulated "true" robot (standard deviations).

    ``position_m`` shifts every axis and the tool, ``angle_rad`` tilts every
    axis and the tool; ``offset_rad`` perturbs the joint zero offsets (metres
    for prismatic joints use ``position_m``); ``marker_m`` moves the markers;
    ``base_m``/``base_rad`` move the base frame.
    """

    position_m: float = 5e-3
    angle_rad: float = np.deg2rad(1.0)
    offset_rad: float = np.deg2rad(1.0)
    marker_m: float = 1e-3
    base_m: float = 0.0
    base_rad: float = 0.0


def perturb_model(model: RobotModel, rng: np.random.Generator,
                  size: Perturbation = Perturbation()) -> RobotModel:
    """A "true" robot: ``model`` with random errors of ``size`` on every parameter."""
    require_model(model)
    require_rng(rng)
    require_type(size, Perturbation, "size", "a Perturbation", "e.g. Perturbation(position_m="
                 "5e-3, angle_rad=np.deg2rad(1))")
    axes = JointAxes.build(model)
    units = np.array(axes.units)
    delta = rng.normal(size=axes.size) * np.where(units == "rad", size.angle_rad, size.position_m)
    true = axes.apply(model, delta)
    off_scale = np.array([size.position_m if j.type == "prismatic" else size.offset_rad
                          for j in model.joints])
    true = true.with_offsets(model.offsets + rng.normal(size=model.n_joints) * off_scale)
    tool = np.concatenate([rng.normal(size=3) * size.angle_rad,
                           rng.normal(size=3) * size.position_m])
    true = true.replace(home=true.home @ se3.exp(tool))
    if model.markers:
        moved = {m.name: m.position + (0 if m.fixed else rng.normal(size=3) * size.marker_m)
                 for m in model.markers}
        true = true.with_markers(moved)
    if size.base_m or size.base_rad:
        b = np.concatenate([rng.normal(size=3) * size.base_rad, rng.normal(size=3) * size.base_m])
        true = true.replace(base=se3.exp(b) @ true.base)
    return true


@dataclass(frozen=True)
class TrackerNoise:
    """Measurement noise: position ``a + b * distance`` (m, distance to the instrument
    at the measurement-frame origin), rotation ``rotation_rad`` (rad), per axis."""

    position_m: float = 15e-6
    position_per_m: float = 6e-6
    rotation_rad: float = 5e-5


def facing_station(name: str, position: np.ndarray, target: np.ndarray) -> Station:
    """A tracker station at ``position`` (m) with its x axis towards ``target`` (seen
    from above) and z up, as a tracker stands on the floor facing the robot."""
    x = np.asarray(target, float) - np.asarray(position, float)
    x[2] = 0.0
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, 1.0])
    return Station(name, se3.from_rotation_translation(np.column_stack([x, np.cross(z, x), z]),
                                                       np.asarray(position, float)))


def ring_of_stations(model: RobotModel, k: int, *, radius_m: float = 3.0,
                     height_m: float = 0.5) -> tuple[Station, ...]:
    """``k`` tracker stations on a circle of ``radius_m`` around the robot base, ``height_m``
    above it, ``360/k`` degrees apart, each facing the base (:func:`facing_station`)."""
    c = model.base[:3, 3]
    return tuple(facing_station(f"S{i + 1}", c + radius_m * np.array(
        [np.cos(2 * np.pi * i / k), np.sin(2 * np.pi * i / k), 0.0]) + [0.0, 0.0, height_m], c)
        for i in range(k))


def nearest_station(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """Index into ``model.stations`` of the station nearest the tool point at each ``q``:
    each station measures the part of the workspace in front of it."""
    x = forward_kinematics(model, q, frame="world")[:, :3, 3]
    origins = np.array([s.pose[:3, 3] for s in model.stations])
    return np.argmin(np.linalg.norm(x[:, None] - origins[None], axis=2), axis=1)


def simulate_measurements(true_model: RobotModel, q: np.ndarray, rng: np.random.Generator, *,
                          kind: str = "pose", noise: TrackerNoise | None = TrackerNoise(),
                          markers: list[str] | None = None,
                          station: np.ndarray | None = None) -> Measurements:
    """Measurements of ``true_model`` at configurations ``q`` with ``noise``.

    For ``kind="position"`` every configuration measures every marker in
    ``markers`` (default: all of the model's markers, or the tool origin if it
    has none), one row per marker.  Per-row ``sigma_position`` is the noise
    model's standard deviation at that point (the a priori sigma of each row).
    ``station`` (an index into ``true_model.stations`` per configuration)
    measures each configuration from that station, in its frame; the noise
    grows with the distance from the station.
    """
    require_model(true_model, "true_model")
    require_rng(rng)
    _require_noise(noise)
    names = _measured(true_model, kind, markers)
    q = require_array(q, "q", (None, true_model.n_joints), what="joint values",
                      hint=file_hint(q, "read it with poecal.load_joints({}, model)"),
                      finite=False)  # NaN or absurd readings: refused by Measurements below
    T = forward_kinematics(true_model, q, frame="world")
    labels: dict = {}
    if station is not None:
        station = np.asarray(station, dtype=int)
        X = np.array([se3.inverse(s.pose) for s in true_model.stations])
        T = X[station] @ T
        labels = dict(zip(("station", "station_names"), Measurements.station_index(
            [true_model.stations[i].name for i in station])))
    if kind == "pose":
        poses = T.copy()
        sp = np.full(len(q), 1e-6)
        sr = np.full(len(q), 1e-6)
        if noise is not None:
            dist = np.linalg.norm(T[:, :3, 3], axis=1)
            sp = noise.position_m + noise.position_per_m * dist
            sr = np.full(len(q), noise.rotation_rad)
            poses[:, :3, 3] += rng.normal(size=(len(q), 3)) * sp[:, None]
            poses[:, :3, :3] = so3.exp(rng.normal(size=(len(q), 3)) * sr[:, None]) @ T[:, :3, :3]
        return Measurements.from_poses(q, poses, sigma_position=sp, sigma_rotation=sr, **labels)
    idx = [true_model.marker_names.index(n) for n in names] if names else [-1]
    mk = np.tile(np.array(idx), len(q))
    qq = np.repeat(q, len(idx), axis=0)
    TT = np.repeat(T, len(idx), axis=0)
    x = np.einsum("nij,jn->ni", TT[:, :3, :3], marker_points(true_model, mk)) + TT[:, :3, 3]
    sp = np.full(len(x), 1e-6)
    if noise is not None:
        sp = noise.position_m + noise.position_per_m * np.linalg.norm(x, axis=1)
        x = x + rng.normal(size=x.shape) * sp[:, None]
    if labels:
        labels["station"] = np.repeat(labels["station"], len(idx))
    return Measurements.from_positions(qq, x, mk, sigma_position=sp, **labels)



@dataclass(frozen=True, eq=False)
class Simulation:
    """Simulated calibration data: the hidden true robot and what was measured of it.

    Attributes
    ----------
    true : RobotModel
    measurements : Measurements
        For the calibration.
    holdout : Measurements or None
        Further measurements of the same true robot, for validation.
    """

    true: RobotModel
    measurements: Measurements
    holdout: Measurements | None = None

    def truth_error(self, model: RobotModel, q: np.ndarray | None = None) -> np.ndarray:
        """Distance (m) of ``model``'s predicted points from the true robot's, at ``q``.

        What only a simulation can know: a model's own error, free of measurement
        noise.  The points are the markers (the tool origin if there are none), in
        the measurement frame; ``q`` defaults to the held-out configurations.
        Shape ``(N, k)``.
        """
        q = self.holdout.q if q is None else q  # type: ignore[union-attr]
        pts = None if self.true.markers else np.zeros((1, 3))
        return np.linalg.norm(marker_positions(model, q, pts, frame="world")
                              - marker_positions(self.true, q, pts, frame="world"), axis=-1)


def simulate_calibration(nominal: RobotModel, n_configurations: int, rng: np.random.Generator, *,
                         perturbation: Perturbation = Perturbation(),
                         noise: TrackerNoise | None = TrackerNoise(), kind: str = "pose",
                         markers: list[str] | None = None, margin: float = 0.05,
                         n_holdout: int = 0, stations: int = 0) -> Simulation:
    """A "true" robot near ``nominal`` and its measurements: a calibration's data, simulated.

    The true robot is :func:`perturb_model` of ``nominal`` by ``perturbation``; it
    is measured (:func:`simulate_measurements` with ``noise``, ``kind`` and
    ``markers``) at ``n_configurations`` random configurations a ``margin``
    (fraction of each range) inside the joint limits, then, if ``n_holdout``, at
    that many more configurations for a held-out set.  With ``stations`` >= 2
    the tracker stands at that many places around the robot
    (:func:`ring_of_stations`; the true model carries their poses) and each
    configuration is measured from the nearest one (:func:`nearest_station`).
    """
    require_model(nominal, "nominal")
    n_configurations = require_count(n_configurations, "n_configurations")
    n_holdout = require_count(n_holdout, "n_holdout", 0)
    stations = require_count(stations, "stations", 0)
    require_rng(rng)
    require_type(perturbation, Perturbation, "perturbation", "a Perturbation",
                 "e.g. Perturbation(position_m=5e-3, angle_rad=np.deg2rad(1))")
    _require_noise(noise)
    _measured(nominal, kind, markers)
    true = perturb_model(nominal, rng, perturbation)
    if stations >= 2:
        true = true.replace(stations=ring_of_stations(true, stations))

    def measure(n: int) -> Measurements:
        q = random_configurations(nominal, n, rng, margin=margin)
        st = nearest_station(true, q) if true.stations else None
        return simulate_measurements(true, q, rng, kind=kind, noise=noise, markers=markers,
                                     station=st)

    meas = measure(n_configurations)
    return Simulation(true, meas, measure(n_holdout) if n_holdout else None)
