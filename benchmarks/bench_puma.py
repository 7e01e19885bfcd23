"""Part 6: the paper's headline on a PUMA 560 -- about 1 cm before, and after calibration
with a modern tracker and with paper-era measurement noise.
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

NAME = "puma"


def run(quick: bool = False) -> dict:
    """PUMA 560: ~1 cm before calibration; after, with a modern tracker and paper-era noise."""
    nominal = poecal.robots.load("puma560")
    source = "poecal.robots.load('puma560')"
    trials = 4 if quick else 20
    n_poses = 50
    noises = {"modern tracker (15 µm + 6 µm/m, 50 µrad)": TrackerNoise(),
              "paper era (0.3 mm, 1 mrad)": TrackerNoise(0.3e-3, 0.0, 1e-3)}
    out = {"poses": n_poses, "trials": trials, "model_source": source, "rows": []}
    for nname, noise in noises.items():
        rng = np.random.default_rng(560)
        before, after, mx = [], [], []
        for _ in range(trials):
            true = perturb_model(nominal, rng, Perturbation(position_m=1e-3,
                                                            angle_rad=np.deg2rad(0.15),
                                                            offset_rad=np.deg2rad(0.15)))
            meas = simulate_measurements(true, random_configurations(nominal, n_poses, rng),
                                         rng, noise=noise)
            res = poecal.calibrate(nominal, meas)
            qh = random_configurations(nominal, 500, rng)
            before.append(np.sqrt(np.mean(heldout_error(nominal, true, qh) ** 2)))
            e = heldout_error(res.model, true, qh)
            after.append(np.sqrt(np.mean(e ** 2)))
            mx.append(e.max())
        out["rows"].append({"noise": nname, "before_rms_m": float(np.median(before)),
                            "after_rms_m": float(np.median(after)),
                            "after_max_m": float(np.median(mx))})
    return out
