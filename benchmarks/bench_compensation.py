"""Part 8: compensation -- batched inverse kinematics, its accuracy on a simulated cell, a peer.

1. Speed: ``poecal.compensate`` of 10,000 program targets of a calibrated 6-axis
   arm (UR10), to 1 µm / 1 µrad, against roboticstoolbox's C++ ``ETS.ik_LM`` on the
   same problem (its model built from roboticstoolbox's own UR10 DH parameters,
   poecal's through :class:`poecal.DHTable`), per target, at equal accuracy
   (``tol=1e-12`` on its ``0.5 |e|^2``, i.e. about 1 µm), over 1,000 targets.
2. Accuracy: a hidden true UR10 (2 mm / 0.2 deg errors), 60 tracker-grade pose
   measurements, the calibrated model; a program of random configurations away
   from singularities, planned on the nominal model.  Reported: the true robot's
   distance from the nominal poses at the programmed and at the compensated
   joint readings.
"""

from __future__ import annotations

import time

import numpy as np
from _common import median_time

import poecal

NAME = "compensation"


def _speed(quick: bool) -> dict:
    import roboticstoolbox as rtb

    r = rtb.models.DH.UR10()
    links = r.links
    model = poecal.DHTable.from_arrays(
        a=[lk.a for lk in links], alpha=[lk.alpha for lk in links], d=[lk.d for lk in links],
        theta_offset=[lk.offset for lk in links], limits=[tuple(q) for q in r.qlim.T],
        convention="standard").to_model()
    rng = np.random.default_rng(8)
    n = 2_000 if quick else 10_000
    q0 = poecal.random_configurations(model, n, rng, margin=0.1)
    T = poecal.forward_kinematics(model, q0, frame="world")
    seed = q0 + rng.normal(size=q0.shape) * 0.005  # compensation-size corrections
    res = poecal.inverse_kinematics(model, T, seed)
    t_poecal = median_time(lambda: poecal.inverse_kinematics(model, T, seed),
                           repeats=3 if quick else 5)
    ets = r.ets()
    m = 200 if quick else 1_000
    sols = []

    def peer():
        sols.clear()
        for i in range(m):
            sols.append(ets.ik_LM(T[i], q0=seed[i], tol=1e-12, ilimit=100, slimit=1))

    t_peer = median_time(peer, repeats=3)
    q_peer = np.array([s.q for s in sols])
    F = poecal.forward_kinematics(model, q_peer, frame="world")
    peer_err = np.linalg.norm(F[:, :3, 3] - T[:m, :3, 3], axis=1)
    return {"targets": n, "poecal_s": t_poecal, "poecal_per_target_s": t_poecal / n,
            "reached": float(res.reached.mean()), "iterations": res.iterations,
            "poecal_max_position_error_m": float(res.position_error.max()),
            "peer_targets": m, "peer_per_target_s": t_peer / m,
            "peer_success": float(np.mean([s.success for s in sols])),
            "peer_max_position_error_m": float(peer_err.max()),
            "peer_over_poecal": (t_peer / m) / (t_poecal / n)}


def _accuracy(quick: bool) -> dict:
    nominal = poecal.robots.load("ur10")
    rng = np.random.default_rng(0)
    sim = poecal.simulate_calibration(
        nominal, 60, rng, kind="pose",
        perturbation=poecal.Perturbation(position_m=2e-3, angle_rad=np.deg2rad(0.2),
                                         offset_rad=np.deg2rad(0.2)))
    cal = poecal.calibrate(nominal, sim.measurements).model
    q = poecal.random_configurations(nominal, 4_000 if quick else 20_000, rng, margin=0.1)
    s = np.linalg.svd(poecal.jacobian_space(nominal, q), compute_uv=False)[:, -1]
    q = q[s > 0.05][: 2_000 if quick else 10_000]
    want = poecal.forward_kinematics(nominal, q, frame="world")[:, :3, 3]
    t0 = time.perf_counter()
    res = poecal.compensate(cal, q, nominal=nominal)
    seconds = time.perf_counter() - t0

    def err(qq):
        return np.linalg.norm(poecal.forward_kinematics(sim.true, qq, frame="world")[:, :3, 3]
                              - want, axis=1)

    before, after = err(q), err(res.q)
    ok = res.reached
    gap = np.linalg.norm(poecal.forward_kinematics(cal, q, frame="world")[:, :3, 3]
                         - poecal.forward_kinematics(sim.true, q, frame="world")[:, :3, 3],
                         axis=1)
    return {"targets": int(len(q)), "seconds": seconds, "reached": int(ok.sum()),
            "before_rms_m": float(np.sqrt(np.mean(before**2))), "before_max_m": float(before.max()),
            "after_rms_m": float(np.sqrt(np.mean(after[ok] ** 2))),
            "after_max_m": float(after[ok].max()),
            "calibration_vs_truth_rms_m": float(np.sqrt(np.mean(gap**2))),
            "unreached_reasons": sorted({r.split(" (")[0] for r in res.reasons if r})}


def run(quick: bool = False) -> dict:
    return {"speed": _speed(quick), "accuracy": _accuracy(quick)}


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=1))
