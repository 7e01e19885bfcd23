"""Part 5: convergence basin -- the fraction of trials reaching the noise floor.

Seeded PUMA 560 trials at growing sizes of the initial error, with and without a
base error and closed-form registration; a trial converges when the calibrated
model is within 0.1 mm RMS of the true robot at held-out configurations.
"""

from __future__ import annotations

import numpy as np
from _common import heldout_error

import poecal
from poecal.calibration.simulate import (
    Perturbation,
    TrackerNoise,
    perturb_model,
    random_configurations,
    simulate_measurements,
)

NAME = "convergence"
CONV_SIZES = ((1e-3, 0.1), (2e-3, 0.5), (5e-3, 1.0), (10e-3, 2.0), (20e-3, 5.0),
              (50e-3, 10.0), (100e-3, 20.0))


def run(quick: bool = False) -> dict:
    """Fraction of trials reaching the noise floor vs the size of the initial error."""
    nominal = poecal.robots.load("puma560")
    source = "poecal.robots.load('puma560')"
    trials = 6 if quick else 40
    n_poses = 100
    threshold = 0.1e-3
    cases = {"no registration, no base error": (False, False),
             "no registration, base error": (False, True),
             "registration, base error": (True, True)}
    rows = []
    for pos, ang in CONV_SIZES:
        row = {"position_m": pos, "angle_deg": ang}
        for cname, (reg, base_err) in cases.items():
            rng = np.random.default_rng(int(pos * 1e4) + int(ang * 10))
            ok = 0
            for _ in range(trials):
                size = Perturbation(position_m=pos, angle_rad=np.deg2rad(ang),
                                    offset_rad=np.deg2rad(ang),
                                    base_m=pos * 10 if base_err else 0.0,
                                    base_rad=np.deg2rad(ang) * 5 if base_err else 0.0)
                true = perturb_model(nominal, rng, size)
                meas = simulate_measurements(true, random_configurations(nominal, n_poses, rng),
                                             rng, noise=TrackerNoise())
                try:
                    res = poecal.calibrate(nominal, meas, register=reg)
                except poecal.PoecalError:
                    continue
                qh = random_configurations(nominal, 100, rng)
                if np.sqrt(np.mean(heldout_error(res.model, true, qh) ** 2)) < threshold:
                    ok += 1
            row[cname] = ok / trials
        rows.append(row)
    return {"rows": rows, "trials": trials, "poses": n_poses, "threshold_m": threshold,
            "cases": list(cases), "model_source": source,
            "base_error": "10x the position error (m) and 5x the angle error"}
