"""Parts 4-6: statistical efficiency, convergence basin, and the paper's PUMA 560 headline.

All seeded; the "true" robots come from ``perturb_model`` and the data from
``simulate_measurements`` (full poses).  Held-out errors are the calibrated
model against the true robot at configurations not used in the fit (noise-free),
which is what the covariance's ``predicted_accuracy`` predicts.
"""

from __future__ import annotations

import time

import numpy as np
from _common import builtin_or, puma560


def _nominal():
    return builtin_or("puma560", puma560)


def _heldout(model, true, q):
    import poecal

    a = poecal.forward_kinematics(model, q, frame="world")[:, :3, 3]
    b = poecal.forward_kinematics(true, q, frame="world")[:, :3, 3]
    return np.linalg.norm(a - b, axis=1)


def efficiency(quick: bool = False) -> dict:
    """Held-out RMS vs covariance-predicted RMS, over poses and noise levels."""
    import poecal
    from poecal.calibration.simulate import (
        Perturbation,
        TrackerNoise,
        perturb_model,
        random_configurations,
        simulate_measurements,
    )

    nominal, source = _nominal()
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
                err2.append(np.mean(_heldout(res.model, true, qh) ** 2))
                pred2.append(np.mean(res.predicted_accuracy(qh) ** 2))
            rms, prms = float(np.sqrt(np.mean(err2))), float(np.sqrt(np.mean(pred2)))
            rows.append({"noise": nname, "poses": n, "trials": len(err2), "failed": fails,
                         "heldout_rms_m": rms, "predicted_rms_m": prms, "ratio": rms / prms})
    return {"rows": rows, "model_source": source, "seconds": time.perf_counter() - t_start}


CONV_SIZES = ((1e-3, 0.1), (2e-3, 0.5), (5e-3, 1.0), (10e-3, 2.0), (20e-3, 5.0),
              (50e-3, 10.0), (100e-3, 20.0))


def convergence(quick: bool = False) -> dict:
    """Fraction of trials reaching the noise floor vs the size of the initial error."""
    import poecal
    from poecal.calibration.simulate import (
        Perturbation,
        TrackerNoise,
        perturb_model,
        random_configurations,
        simulate_measurements,
    )

    nominal, source = _nominal()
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
                if np.sqrt(np.mean(_heldout(res.model, true, qh) ** 2)) < threshold:
                    ok += 1
            row[cname] = ok / trials
        rows.append(row)
    return {"rows": rows, "trials": trials, "poses": n_poses, "threshold_m": threshold,
            "cases": list(cases), "model_source": source,
            "base_error": "10x the position error (m) and 5x the angle error"}


def puma_headline(quick: bool = False) -> dict:
    """PUMA 560: ~1 cm before calibration; after, with a modern tracker and paper-era noise."""
    import poecal
    from poecal.calibration.simulate import (
        Perturbation,
        TrackerNoise,
        perturb_model,
        random_configurations,
        simulate_measurements,
    )

    nominal, source = _nominal()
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
            before.append(np.sqrt(np.mean(_heldout(nominal, true, qh) ** 2)))
            e = _heldout(res.model, true, qh)
            after.append(np.sqrt(np.mean(e ** 2)))
            mx.append(e.max())
        out["rows"].append({"noise": nname, "before_rms_m": float(np.median(before)),
                            "after_rms_m": float(np.median(after)),
                            "after_max_m": float(np.median(mx))})
    return out


def run(quick: bool = False) -> dict:
    return {"efficiency": efficiency(quick), "convergence": convergence(quick),
            "puma": puma_headline(quick)}
