"""Beyond geometry: compliance, transmission error, term selection and errors in variables.

Three parts, all on simulated PUMA 560s (``poecal.robots.load("puma560")``):

1. ``select``: held-out error of the geometric fit and of the terms chosen by
   ``poecal.select_terms`` (5-fold cross-validation grouped by configuration),
   against the noise floor (the true robot's own error on the same held-out
   data), for true robots that bend under gravity, have gear transmission
   error, both, or neither; the recovered coefficients with their standard
   errors where the truth has joint errors.
2. ``cost``: wall time of ``select_terms`` against one plain ``calibrate`` on
   the same data.
3. ``eiv``: encoder noise Monte Carlo -- the same data fitted as if the joint
   readings were exact (OLS, ``Sigmas()``) and with their noise in the model
   (errors in variables / TLS, ``Sigmas(joint=sigma_q)``): bias of the model
   (mean error over trials) against its Monte Carlo resolution, RMS model error
   and the honesty of ``predicted_accuracy``.
"""

from __future__ import annotations

import time

import numpy as np
from _common import median_time

import poecal
from poecal.calibration.identification.nongeometric import with_unit_load
from poecal.calibration.simulate import (
    Perturbation,
    TrackerNoise,
    perturb_model,
    random_configurations,
    simulate_measurements,
)

NAME = "beyond_geometry"

#: Compliance of the PUMA's shoulder and elbow, rad per N m of a 1 kg load at the wrist centre.
COMPLIANCE = {1: 4e-5, 2: 6e-5}
#: First-harmonic transmission error (a1 sin q + b1 cos q) of every joint, rad.
HARMONICS1 = np.array([[30, -20], [-25, 35], [40, 15], [45, -30], [-35, 25], [30, 40]]) * 1e-6
GEOMETRIC_ERRORS = Perturbation(position_m=1e-3, angle_rad=1e-3, offset_rad=1e-3)
MARGIN = 0.05  # rad inside the joint limits


def _with_errors(model, compliance: bool, harmonics: bool):
    """``model`` with the unit load at the wrist centre and the injected joint errors."""
    if not compliance and not harmonics:
        return model
    model = with_unit_load(model)
    n = model.n_joints
    c = np.zeros(n)
    if compliance:
        for i, v in COMPLIANCE.items():
            c[i] = v
    H = np.zeros((n, 4))
    if harmonics:
        H[:, :2] = HARMONICS1
    return model.replace(joint_errors=model.joint_errors.replace(compliance=c, harmonics=H))


CASES = (  # (key, description, compliance, harmonics, expected terms)
    ("a", "compliance (unit load at the wrist centre)", True, False, ("compliance",)),
    ("b", "transmission error, first harmonics, all joints", False, True, ("harmonics1",)),
    ("c", "compliance + transmission error", True, True, ("compliance", "harmonics1")),
    ("d", "purely geometric", False, False, ()),
)


def _world_positions(model, q):
    return poecal.forward_kinematics(model, q, frame="world")[:, :3, 3]


def _coefficients(res, true) -> list[dict]:
    """Recovered vs injected compliance / harmonic coefficients with standard errors."""
    se = res.standard_errors
    je = true.joint_errors
    rows, pos = [], 0
    for b in res.blocks:
        if b.name in ("compliance", "transmission error"):
            est = b.values(res.model)
            if b.name == "compliance":
                inj = je.compliance[list(b.joints)]
            else:
                inj = je.harmonics[list(b.joints), : 2 * b.order].reshape(-1)
            for k in range(b.size):
                s = float(se[pos + k])
                rows.append({"label": b.labels[k], "unit": b.units[k], "injected": float(inj[k]),
                             "estimated": float(est[k]), "standard_error": s,
                             "z": float((est[k] - inj[k]) / s) if s > 0 else None})
        pos += b.size
    return rows


def _selection_part(nom, quick: bool) -> dict:
    rng = np.random.default_rng(20240)
    true_geo = perturb_model(nom, rng, GEOMETRIC_ERRORS)
    n_cal, n_hold = 300, 500
    q = random_configurations(nom, n_cal, rng, MARGIN)
    qh = random_configurations(nom, n_hold, rng, MARGIN)
    cases = []
    for i, (key, what, comp, harm, expected) in enumerate(CASES):
        crng = np.random.default_rng(7000 + i)
        true = _with_errors(true_geo, comp, harm)
        meas = simulate_measurements(true, q, crng)
        hold = simulate_measurements(true, qh, crng)
        dev = np.linalg.norm(_world_positions(true, qh) - _world_positions(true_geo, qh), axis=1)
        t0 = time.perf_counter()
        sel = poecal.select_terms(nom, meas, k=5, holdout=hold)
        t_sel = time.perf_counter() - t0
        geo = next(c for c in sel.candidates if c.terms == ())
        chosen = sel.candidates[sel.chosen]
        table = []
        for j, c in enumerate(sel.candidates):
            table.append({"name": c.name, "terms": list(c.terms), "parameters": c.n_parameters,
                          "rank": c.rank, "cv_position_rms_m": c.cv_position_rms,
                          "cv_position_max_m": c.cv_position_max, "score_m2": c.score,
                          "difference_m2": float(sel.difference[j]),
                          "difference_se_m2": float(sel.difference_se[j]),
                          "gain_m2": float(sel.gain[j]), "gain_se_m2": float(sel.gain_se[j]),
                          "supported": bool(sel.supported[j]),
                          "chosen": j == sel.chosen, "best": j == sel.best})
        floor = poecal.validate(true, hold).position_rms
        row = {
            "case": key, "truth": what, "expected_terms": list(expected),
            "chosen_terms": list(sel.terms), "correct": tuple(sel.terms) == tuple(expected),
            "n_calibration": n_cal, "n_holdout": n_hold,
            "joint_error_deflection_rms_m": float(np.sqrt(np.mean(dev**2))),
            "joint_error_deflection_max_m": float(dev.max()),
            "candidates": table, "select_s": t_sel,
            "noise_floor_rms_m": floor,
            "geometric_heldout_rms_m": poecal.validate(geo.result.model, hold).position_rms,
            "chosen_heldout_rms_m": poecal.validate(chosen.result.model, hold).position_rms,
            # noise-free: the fitted model against the true robot at the held-out configurations
            "geometric_vs_truth_rms_m": float(np.sqrt(np.mean(np.sum(
                (_world_positions(geo.result.model, qh) - _world_positions(true, qh))**2, 1)))),
            "chosen_vs_truth_rms_m": float(np.sqrt(np.mean(np.sum(
                (_world_positions(chosen.result.model, qh) - _world_positions(true, qh))**2,
                1)))),
        }
        row["chosen_over_floor"] = row["chosen_heldout_rms_m"] / floor
        row["geometric_over_floor"] = row["geometric_heldout_rms_m"] / floor
        if expected:
            # the fit with exactly the injected terms (the chosen one when selection is right)
            fit = next(c for c in sel.candidates if c.terms == expected)
            res = fit.result if fit.result is not None else poecal.calibrate(nom, meas,
                                                                             terms=expected)
            row["coefficients_terms"] = list(fit.terms)
            row["coefficients"] = _coefficients(res, true)
            z = np.array([r["z"] for r in row["coefficients"] if r["z"] is not None])
            row["coefficients_z_rms"] = float(np.sqrt(np.mean(z**2)))
            row["coefficients_z_max_abs"] = float(np.abs(z).max())
        cases.append(row)
    return {"cases": cases, "seed": 20240, "noise": "TrackerNoise() (15 µm + 6 µm/m, 50 µrad)",
            "geometric_errors": "1 mm / 1 mrad / 1 mrad (Perturbation)",
            "compliance_rad_per_Nm": {str(k): v for k, v in COMPLIANCE.items()},
            "harmonics1_rad": HARMONICS1.tolist(), "k": 5}


def _cost_part(nom, quick: bool) -> dict:
    rng = np.random.default_rng(31)
    true = _with_errors(perturb_model(nom, rng, GEOMETRIC_ERRORS), True, True)
    repeats = 3 if quick else 7
    rows = []
    for n in (300, 1000):
        meas = simulate_measurements(true, random_configurations(nom, n, rng, MARGIN), rng)
        t_cal = median_time(lambda meas=meas: poecal.calibrate(nom, meas), repeats=repeats)
        t_terms = median_time(lambda meas=meas: poecal.calibrate(
            nom, meas, terms=("compliance", "harmonics1")), repeats=repeats)
        t_sel = median_time(lambda meas=meas: poecal.select_terms(nom, meas, k=5),
                            repeats=repeats)
        t_ref = None
        if not quick and n == 300:
            t_ref = median_time(lambda meas=meas: poecal.select_terms(nom, meas, k=5, refit=True),
                                repeats=3)
        rows.append({"n": n, "calibrate_s": t_cal, "calibrate_terms_s": t_terms,
                     "select_s": t_sel, "ratio": t_sel / t_cal,
                     "select_refit_s": t_ref,
                     "refit_ratio": None if t_ref is None else t_ref / t_cal,
                     "profile": _select_profile(nom, meas)})
    return {"rows": rows, "repeats": repeats, "candidates": 6, "k": 5}


def _select_profile(nom, meas) -> dict:
    """Where one ``select_terms`` call spends its time (cProfile, cumulative; inflated by
    the profiler, so only the shares mean something)."""
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    poecal.select_terms(nom, meas, k=5)
    prof.disable()
    st = pstats.Stats(prof).stats  # {(file, line, func): (cc, nc, tt, ct, callers)}
    total = sum(v[2] for v in st.values())

    def cum(file_end: str, func: str) -> float:
        return sum(v[3] for (f, _, fn), v in st.items()
                   if fn == func and f.replace("\\", "/").endswith(file_end))

    fits = cum("calibration/fit/calibrate.py", "calibrate")  # the geometric and the chosen fit
    cv = cum("calibration/selection.py", "select_terms") - fits  # the linearized folds
    return {"total_profiled_s": total, "fits_share": fits / total if total else None,
            "cross_validation_share": cv / total if total else None}


def _rms_and_se(per_trial_ms: np.ndarray) -> tuple[float, float]:
    """RMS from per-trial mean squares, and its standard error (delta method)."""
    m = float(np.mean(per_trial_ms))
    se = float(np.std(per_trial_ms, ddof=1) / np.sqrt(len(per_trial_ms)))
    r = np.sqrt(m)
    return float(r), se / (2 * r)


def _bias_stats(E: np.ndarray) -> dict:
    """E: (T, C, 3) error vectors of T trials at C fixed configurations."""
    T = E.shape[0]
    b = E.mean(axis=0)  # (C, 3)
    spread2 = np.sum(E.var(axis=0, ddof=1), axis=1)  # (C,)
    bias_rms = float(np.sqrt(np.mean(np.sum(b**2, axis=1))))
    spread_rms = float(np.sqrt(np.mean(spread2)))
    mc = spread_rms / np.sqrt(T)  # RMS of the Monte Carlo noise in the estimated mean
    return {"bias_rms_m": bias_rms, "spread_rms_m": spread_rms, "mc_se_of_mean_m": float(mc),
            "bias_over_mc_se": bias_rms / mc if mc > 0 else None,
            # E|mean|^2 = |bias|^2 + spread^2 / T: the bias with the Monte Carlo noise removed
            "bias_debiased_rms_m": float(np.sqrt(max(bias_rms**2 - mc**2, 0.0)))}


def _debiased_b2(E: np.ndarray) -> float:
    T = E.shape[0]
    b = E.mean(axis=0)
    return float(np.mean(np.sum(b**2, 1)) - np.mean(np.sum(E.var(axis=0, ddof=1), 1)) / T)


def _eiv_part(nom, quick: bool) -> dict:
    rng = np.random.default_rng(4242)
    true = perturb_model(nom, rng, GEOMETRIC_ERRORS)
    trials = 8 if quick else 100
    n_poses, n_hold = 200, 500
    tracker = TrackerNoise(10e-6, 0.0, 50e-6)
    tracker_sigmas = (tracker.position_m, tracker.rotation_rad)  # OLS and TLS weigh it alike
    sigmas_q = (50e-6, 200e-6, 1000e-6)
    qh = random_configurations(nom, n_hold, rng, MARGIN)
    Ph = _world_positions(true, qh)
    q0 = np.zeros((1, nom.n_joints))
    P0 = _world_positions(true, q0)[0]
    boot_rng = np.random.default_rng(99)
    n_boot = 400
    rows = []
    for sq in sigmas_q:
        srng = np.random.default_rng(int(sq * 1e6))
        E = {"ols": [], "tls": []}
        ms = {"ols": [], "tls": []}
        honesty = {"ols": [], "tls": []}
        home = {"ols": [], "tls": []}
        fails = {"ols": 0, "tls": 0}
        times = {"ols": [], "tls": []}
        for _ in range(trials):
            q = random_configurations(nom, n_poses, srng, MARGIN)
            sim = simulate_measurements(true, q, srng, noise=tracker)
            readings = q + srng.normal(size=q.shape) * sq
            noisy = poecal.Measurements.from_poses(readings, sim.poses)
            fits = {}
            for name, sig in (("ols", poecal.Sigmas(*tracker_sigmas)),
                              ("tls", poecal.Sigmas(*tracker_sigmas, joint=sq))):
                t0 = time.perf_counter()
                try:
                    fits[name] = poecal.calibrate(nom, noisy, sigmas=sig)
                except poecal.PoecalError:
                    fits[name] = None
                times[name].append(time.perf_counter() - t0)
            if any(f is None for f in fits.values()):  # keep the trials paired
                for name, f in fits.items():
                    fails[name] += f is None
                continue
            for name, res in fits.items():
                e = _world_positions(res.model, qh) - Ph  # (C, 3)
                d2 = np.sum(e**2, axis=1)
                E[name].append(e)
                ms[name].append(np.mean(d2))
                honesty[name].append(np.mean(d2 / res.predicted_accuracy(qh) ** 2))
                home[name].append(_world_positions(res.model, q0)[0] - P0)
        row = {"sigma_q_rad": sq, "trials": len(ms["ols"]), "failed": fails, "methods": {}}
        for name in ("ols", "tls"):
            Em = np.array(E[name])
            rms, rms_se = _rms_and_se(np.array(ms[name]))
            H = np.array(home[name])
            hb = H.mean(axis=0)
            h_se = H.std(axis=0, ddof=1) / np.sqrt(len(H))
            row["methods"][name] = {
                **_bias_stats(Em), "model_rms_m": rms, "model_rms_se_m": rms_se,
                "honesty_rms": float(np.sqrt(np.mean(honesty[name]))),
                "home_tool_bias_m": hb.tolist(), "home_tool_bias_se_m": h_se.tolist(),
                "home_tool_bias_norm_m": float(np.linalg.norm(hb)),
                "home_tool_spread_m": float(np.sqrt(np.sum(H.var(axis=0, ddof=1)))),
                "median_calibrate_s": float(np.median(times[name])),
            }
        # paired comparisons, TLS vs OLS
        m_o, m_t = np.array(ms["ols"]), np.array(ms["tls"])
        ro, rt = row["methods"]["ols"]["model_rms_m"], row["methods"]["tls"]["model_rms_m"]
        # RMS difference and its paired standard error (delta method on the two means)
        g = (m_o / (2 * ro)) - (m_t / (2 * rt))
        row["model_rms_diff_m"] = ro - rt
        row["model_rms_diff_se_m"] = float(np.std(g, ddof=1) / np.sqrt(len(g)))
        Eo, Et = np.array(E["ols"]), np.array(E["tls"])
        diff = _debiased_b2(Eo) - _debiased_b2(Et)  # OLS minus TLS squared bias (m^2)
        T = Eo.shape[0]
        boot = np.empty(n_boot)
        for k in range(n_boot):
            idx = boot_rng.integers(0, T, T)
            boot[k] = _debiased_b2(Eo[idx]) - _debiased_b2(Et[idx])
        row["bias2_diff_m2"] = diff
        row["bias2_diff_se_m2"] = float(np.std(boot, ddof=1))
        # the difference of the mean error fields, OLS minus TLS, against its own MC noise
        D = Eo - Et
        row["bias_field_diff_rms_m"] = float(np.sqrt(np.mean(np.sum(D.mean(0)**2, 1))))
        row["bias_field_diff_mc_se_m"] = float(np.sqrt(np.mean(np.sum(D.var(0, ddof=1), 1)) / T))
        rows.append(row)
    return {"rows": rows, "trials": trials, "poses": n_poses, "holdout_configurations": n_hold,
            "tracker": "10 µm, 50 µrad per axis", "bootstrap": n_boot,
            "geometric_errors": "1 mm / 1 mrad / 1 mrad (Perturbation), one true robot"}


def run(quick: bool = False) -> dict:
    nom = poecal.robots.load("puma560")
    out: dict = {"model_source": "poecal.robots.load('puma560')", "seconds": {}}
    for key, fn in (("select", _selection_part), ("cost", _cost_part), ("eiv", _eiv_part)):
        t0 = time.perf_counter()
        out[key] = fn(nom, quick)
        out["seconds"][key] = time.perf_counter() - t0
    return out


if __name__ == "__main__":
    import json
    import sys

    res = run("--quick" in sys.argv)
    print(json.dumps(res, indent=1, default=str))
