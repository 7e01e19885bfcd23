"""Part 4: statistical efficiency -- held-out error against the covariance's prediction.

Seeded PUMA 560 Monte Carlo: "true" robots from ``perturb_model``, full-pose data
from ``simulate_measurements``; held-out errors are the calibrated model against
the true robot at configurations not used in the fit (noise-free), which is what
the covariance's ``predicted_accuracy`` predicts.
"""

from __future__ import annotations

import time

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

NAME = "efficiency"


def run(quick: bool = False) -> dict:
    """Held-out RMS vs covariance-predicted RMS, over poses and noise levels."""
    nominal = poecal.robots.load("puma560")
    source = "poecal.robots.load('puma560')"
    poses = (10, 50, 200) if quick else (10, 20, 50, 100, 200, 500)
    trials = 8 if quick else 100
    noises = {"tracker (15 µm + 6 µm/m)": TrackerNoise(),
              "5x tracker": TrackerNoise(75e-6, 30e-6, 2.5e-4)}
    rows = []
    t_start = time.perf_counter()
    for k, (nname, noise) in enumerate(noises.items()):
        for n in poses:
            rng = np.random.default_rng(1000 * (k + 1) + n)
            err2, pred2, fails = [], [], 0
            for _ in range(trials):
                true = perturb_model(nominal, rng, Perturbation(position_m=1e-3,
                                                                angle_rad=np.deg2rad(0.1),
                                                                offset_rad=np.deg2rad(0.1)))
                meas = simulate_measurements(true, random_configurations(nominal, n, rng), rng,
                                             noise=noise)
                try:
                    res = poecal.calibrate(nominal, meas, register=False)
                except poecal.PoecalError:
                    fails += 1
                    continue
                qh = random_configurations(nominal, 200, rng)
                err2.append(np.mean(heldout_error(res.model, true, qh) ** 2))
                pred2.append(np.mean(res.predicted_accuracy(qh) ** 2))
            rms, prms = float(np.sqrt(np.mean(err2))), float(np.sqrt(np.mean(pred2)))
            rows.append({"noise": nname, "poses": n, "trials": len(err2), "failed": fails,
                         "heldout_rms_m": rms, "predicted_rms_m": prms, "ratio": rms / prms})
    return {"rows": rows, "model_source": source, "seconds": time.perf_counter() - t_start}
