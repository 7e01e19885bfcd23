"""Part 3: DH versus POE on nearly parallel axes (the paper's central claim).

A PUMA 560 (axes 2 and 3 parallel) and a variant whose axis 3 is tilted by 0.01
degree about the common normal (``alpha_2 = 0.01 deg``).  The true robots get
realistic errors in POE form (every axis moved by ~0.5 mm and tilted by ~0.05
deg, offsets and tool perturbed), so axes 2 and 3 of the real robot are skew.

The DH calibration is the textbook one, written here: all standard DH
parameters ``(d, a, alpha, theta)`` of every joint plus a base and a tool frame
(6 each), fitted to full-pose measurements with ``scipy.optimize.least_squares``
(MINPACK Levenberg-Marquardt, finite-difference Jacobian).  poecal runs its
``"full"`` set on the same data.  Reported: the rank of each problem at the
nominal model, held-out error, and how far the DH link offsets ``d, a`` move from
nominal.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.optimize
from _common import puma560_floor

import poecal
from poecal.calibration.simulate import (
    Perturbation,
    TrackerNoise,
    perturb_model,
    simulate_measurements,
)
from poecal.lie import se3, so3

NAME = "dh_vs_poe"
SIGMA_P = 20e-6
SIGMA_R = 5e-5


def _dh_predict(p, table0: poecal.DHTable, q):
    """FK of ``table0`` with ``p`` = (d, a, alpha, theta) per row, base twist, tool twist."""
    n = table0.n_joints
    dp = p[: 4 * n].reshape(n, 4)
    rows = tuple(dataclasses.replace(r, d=r.d + dd, a=r.a + da, alpha=r.alpha + dal,
                                     theta_offset=r.theta_offset + dth)
                 for r, (dd, da, dal, dth) in zip(table0.rows, dp))
    table = dataclasses.replace(table0, rows=rows, base=se3.exp(p[4 * n: 4 * n + 6]),
                                tool=se3.exp(p[4 * n + 6: 4 * n + 12]))
    return poecal.io.dh_forward_kinematics(table, q)


def _pose_residual(T, poses):
    rot = so3.log(T[:, :3, :3] @ np.swapaxes(poses[:, :3, :3], -1, -2)) / SIGMA_R
    pos = (T[:, :3, 3] - poses[:, :3, 3]) / SIGMA_P
    return np.concatenate([rot, pos], axis=1).ravel()


def _scaled_rank(J, rtol=1e-9):
    norms = np.linalg.norm(J, axis=0)
    D = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
    s = np.linalg.svd(J * D, compute_uv=False)
    return int(np.sum(s > rtol * s[0])), float(s[0] / max(s[-1], 1e-300))


def _dh_jac_fd(table0, q, poses, p, h=1e-7):
    r0 = _pose_residual(_dh_predict(p, table0, q), poses)
    J = np.empty((r0.size, p.size))
    for k in range(p.size):
        dp = np.zeros_like(p)
        dp[k] = h
        J[:, k] = (_pose_residual(_dh_predict(p + dp, table0, q), poses) - r0) / h
    return J


def _case(name, table: poecal.DHTable, rng, n_train, n_test):
    nominal = table.to_model(name=name)
    true = perturb_model(nominal, rng, Perturbation(position_m=0.5e-3,
                                                    angle_rad=np.deg2rad(0.05),
                                                    offset_rad=np.deg2rad(0.05)))
    noise = TrackerNoise(position_m=SIGMA_P, position_per_m=0.0, rotation_rad=SIGMA_R)
    q = rng.uniform(-np.pi, np.pi, size=(n_train + n_test, 6))
    meas = simulate_measurements(true, q[:n_train], rng, noise=noise)
    q_te = q[n_train:]
    T_true_te = poecal.forward_kinematics(true, q_te, frame="world")

    def held(T):
        return {"heldout_rms_m": float(np.sqrt(np.mean(np.sum(
            (T[:, :3, 3] - T_true_te[:, :3, 3]) ** 2, axis=1)))),
                "heldout_max_m": float(np.max(np.linalg.norm(
                    T[:, :3, 3] - T_true_te[:, :3, 3], axis=1)))}

    # ---- poecal
    t0 = time.perf_counter()
    res = poecal.calibrate(nominal, meas, parameters="full", register=False)
    t_poe = time.perf_counter() - t0
    ident0 = poecal.analyze(nominal, meas, "full")
    poe = {"time_s": t_poe, "parameters": res.identifiability.n_parameters,
           "rank_at_nominal": ident0.rank, "condition_at_nominal": ident0.condition_number,
           "rank_at_solution": res.identifiability.rank, "iterations": res.iterations,
           **held(poecal.forward_kinematics(res.model, q_te, frame="world"))}

    # ---- DH: 4n DH parameters + base (6) + tool (6), LM from nominal
    p0 = np.zeros(4 * 6 + 12)
    J0 = _dh_jac_fd(table, meas.q, meas.poses, p0)
    rank0, cond0 = _scaled_rank(J0)
    t0 = time.perf_counter()
    sol = scipy.optimize.least_squares(
        lambda p: _pose_residual(_dh_predict(p, table, meas.q), meas.poses), p0,
        method="lm", x_scale="jac", max_nfev=4000)
    t_dh = time.perf_counter() - t0
    rank1, cond1 = _scaled_rank(sol.jac)
    dtab = sol.x[:24].reshape(6, 4)  # (d, a, alpha, theta) per row
    dh = {"time_s": t_dh, "parameters": p0.size, "rank_at_nominal": rank0,
          "condition_at_nominal": cond0, "rank_at_solution": rank1,
          "condition_at_solution": cond1, "nfev": int(sol.nfev), "status": int(sol.status),
          "max_abs_delta_d_m": float(np.abs(dtab[:, 0]).max()),
          "max_abs_delta_a_m": float(np.abs(dtab[:, 1]).max()),
          "delta_d_m": dtab[:, 0].tolist(), "delta_a_m": dtab[:, 1].tolist(),
          **held(_dh_predict(sol.x, table, q_te))}
    before = held(poecal.forward_kinematics(nominal, q_te, frame="world"))
    return {"robot": name, "before": before, "poecal": poe, "dh": dh,
            "n_train": n_train, "n_test": n_test}


def run(quick: bool = False) -> dict:
    n_train, n_test = (60, 100) if quick else (200, 300)
    rng = np.random.default_rng(11)
    puma = puma560_floor()
    # alpha_2 + 0.01 deg: axis 3 no longer parallel to axis 2
    rows = list(puma.rows)
    rows[1] = dataclasses.replace(rows[1], alpha=rows[1].alpha + np.deg2rad(0.01))
    tilted = dataclasses.replace(puma, rows=tuple(rows))
    cases = [
        _case("PUMA 560, axes 2 and 3 parallel", puma, rng, n_train, n_test),
        _case("PUMA 560, axis 3 tilted 0.01 deg", tilted, rng, n_train, n_test),
    ]
    return {"cases": cases, "sigma_position_m": SIGMA_P, "sigma_rotation_rad": SIGMA_R}


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=1))
