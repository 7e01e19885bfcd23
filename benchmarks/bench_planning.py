"""Measurement planning: calibrations from planned against random configurations, held out.

The built-in PUMA 560 with its three tracker reflectors (``poecal.robots.load("puma560")``,
position data, the full parameter set: 33 parameters).  Each seed draws a true
robot (geometric errors of 1 mm and 0.05 deg per axis, tool, offsets and markers)
and 1,000 candidate configurations 5% inside the joint limits.  For every N, the
robot is measured (10 µm tracker noise) at the N configurations of
``poecal.plan_configurations`` (I-optimal, chosen from those candidates) and at N
random ones from the same candidates (``RANDOM_DRAWS`` draws per seed), each set
calibrated with ``poecal.calibrate``; the held-out error is the calibrated model's
marker error against the true robot, noise-free, at 2,000 independent random
configurations within the limits (RMS).  The figures are medians over seeds (and
draws); "N needed" interpolates the median curve (log-log) to the target: the
planned design's median error at ``TARGET_N``.  The plan's own predictions (the
covariance of the linearized calibration) are reported beside them.
"""

from __future__ import annotations

import time

import numpy as np

import poecal

NAME = "planning"

ROBOT = "puma560"
ERRORS = poecal.Perturbation(position_m=1e-3, angle_rad=np.deg2rad(0.05),
                             offset_rad=np.deg2rad(0.05), marker_m=1e-3)
NOISE = poecal.TrackerNoise(position_m=10e-6, position_per_m=0.0, rotation_rad=1e-5)
CANDIDATES = 1000
VALIDATION = 2000
RANDOM_DRAWS = 3
TARGET_N = 12


def heldout_rms(model, true, q) -> float:
    """RMS marker error (m) of ``model`` against the ``true`` robot at ``q``, noise-free."""
    d = (poecal.marker_positions(model, q, frame="world")
         - poecal.marker_positions(true, q, frame="world"))
    return float(np.sqrt(np.mean(np.sum(d**2, axis=-1))))


def fit_heldout(nominal, true, q, rng, qv, noise=NOISE) -> float:
    """The held-out error at ``qv`` of ``nominal`` calibrated on ``true`` measured at ``q``."""
    meas = poecal.simulate_measurements(true, q, rng, kind="position", noise=noise)
    return heldout_rms(poecal.calibrate(nominal, meas).model, true, qv)


def needed(ns, errors, target: float) -> float | None:
    """N at which the median error curve reaches ``target`` (log-log interpolation)."""
    for i, e in enumerate(errors):
        if e <= target:
            if i == 0:
                return float(ns[0])
            x0, x1, y0, y1 = np.log(ns[i - 1]), np.log(ns[i]), np.log(errors[i - 1]), np.log(e)
            return float(np.exp(x0 + (np.log(target) - y0) * (x1 - x0) / (y1 - y0)))
    return None


def run(quick: bool) -> dict:
    nominal = poecal.robots.load(ROBOT)
    seeds = list(range(2 if quick else 5))
    plan_ns = [6, 8, 12, 16, 24]
    random_ns = [6, 8, 12, 16, 24, 32, 48, 64]
    planned: dict[int, list[float]] = {n: [] for n in plan_ns}
    rand: dict[int, list[float]] = {n: [] for n in random_ns}
    predicted: dict[int, list[dict]] = {n: [] for n in plan_ns}
    t_plan = []
    for seed in seeds:
        rng = np.random.default_rng(1000 + seed)
        true = poecal.perturb_model(nominal, rng, ERRORS)
        qv = poecal.random_configurations(nominal, VALIDATION, rng)
        for n in plan_ns:
            t0 = time.perf_counter()
            plan = poecal.plan_configurations(nominal, n, n_candidates=CANDIDATES,
                                              random_draws=10,
                                              rng=np.random.default_rng(seed))
            t_plan.append(time.perf_counter() - t0)
            planned[n].append(fit_heldout(nominal, true, plan.q, rng, qv))
            predicted[n].append({"plan_um": plan.position_std_rms * 1e6,
                                 "random_um": plan.random_position_std_rms * 1e6,
                                 "random_equivalent": plan.random_equivalent})
        cand = plan.space.q  # the same candidates for every n of this seed
        for n in random_ns:
            for _ in range(RANDOM_DRAWS):
                pick = cand[rng.choice(len(cand), n, replace=False)]
                rand[n].append(fit_heldout(nominal, true, pick, rng, qv))
    compared = versus_random(planned, rand, TARGET_N)
    for row in compared["rows"]:
        n = row["n"]
        if n in planned:
            row["planned_heldout_rms_by_seed_m"] = planned[n]
            row["predicted_plan_um"] = float(np.median([p["plan_um"] for p in predicted[n]]))
            row["predicted_random_um"] = float(np.median([p["random_um"] for p in predicted[n]]))
            eq = [p["random_equivalent"] for p in predicted[n]]
            row["predicted_random_equivalent"] = (None if None in eq
                                                  else float(np.median(eq)))
    return {
        "robot": ROBOT, "kind": "position (3 markers)", "parameters": "full",
        "seeds": len(seeds), "random_draws_per_seed": RANDOM_DRAWS,
        "candidates": CANDIDATES, "validation_configurations": VALIDATION,
        "errors": "1 mm, 0.05 deg", "noise_m": NOISE.position_m, "criterion": "I",
        **compared, "plan_s_median": float(np.median(t_plan)),
    }


def versus_random(planned: dict[int, list[float]], rand: dict[int, list[float]],
                  target_n: int) -> dict:
    """Planned against random designs: per N, the median held-out error (m) of each (and
    the random ones' quartiles), the target (the planned median at ``target_n``) and the
    N each needs to reach it (:func:`needed`)."""
    med_p = {n: float(np.median(e)) for n, e in planned.items()}
    med_r = {n: float(np.median(e)) for n, e in rand.items()}
    target = med_p[target_n]
    rows = []
    for n in sorted(set(planned) | set(rand)):
        row: dict = {"n": n}
        if n in planned:
            row["planned_heldout_rms_m"] = med_p[n]
        if n in rand:
            row["random_heldout_rms_m"] = med_r[n]
            row["random_heldout_rms_q25_m"] = float(np.percentile(rand[n], 25))
            row["random_heldout_rms_q75_m"] = float(np.percentile(rand[n], 75))
        rows.append(row)
    return {"rows": rows, "target_n": target_n, "target_heldout_rms_m": target,
            "planned_n_needed": needed(sorted(med_p), [med_p[n] for n in sorted(med_p)],
                                       target),
            "random_n_needed": needed(sorted(med_r), [med_r[n] for n in sorted(med_r)],
                                      target)}


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    print(json.dumps(run("--quick" in sys.argv), indent=2))
