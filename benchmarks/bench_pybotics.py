"""Part 2: calibration against pybotics on the same data.

A UR10 (pybotics' MDH table), 1,000 random poses, 70/30 train/test split,
tool-position measurements with 0.05 mm noise per axis, every geometric
parameter free in both tools: pybotics' 24 MDH parameters + tool (6) + world
frame (6); poecal's ``"full"`` set (4 per joint + tool).  The true robot is the
nominal MDH table (poecal's built-in UR10 table, which is pybotics') with random
errors in every parameter, plus tool and base errors, so both tools can
represent it exactly.  Data are generated here (the table's direct DH forward
kinematics, :func:`poecal.io.dh_forward_kinematics`, cross-checked against
pybotics' own ``fk``) and handed to the pybotics environment in an .npz file.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import poecal
from poecal.lie import se3, so3

NAME = "pybotics"
HERE = os.path.dirname(os.path.abspath(__file__))
NOISE_M = 0.05e-3
_X, _Z = np.eye(3)[0], np.eye(3)[2]


def _shift_turn(p, first: np.ndarray, a: float, second: np.ndarray, b: float) -> np.ndarray:
    """``Trans(p) Rot(first, a) Rot(second, b)``."""
    return se3.from_rotation_translation(so3.exp(first * a) @ so3.exp(second * b), p)


def _true_robot(rng) -> poecal.DHTable:
    """The built-in UR10 table with random errors in every parameter, tool and base."""
    nominal = poecal.robots.dh_table("ur10")
    rows = nominal.rows
    alpha = np.array([r.alpha for r in rows]) + rng.normal(size=6) * np.deg2rad(0.1)
    a = np.array([r.a for r in rows]) + rng.normal(size=6) * 0.5e-3
    theta = np.array([r.theta_offset for r in rows]) + rng.normal(size=6) * np.deg2rad(0.1)
    d = np.array([r.d for r in rows]) + rng.normal(size=6) * 0.5e-3
    tool = _shift_turn(rng.normal(size=3) * 0.5e-3, _X, rng.normal() * 1e-3, _Z,
                       rng.normal() * 1e-3)
    base = _shift_turn(rng.normal(size=3) * 0.5e-3, _Z, rng.normal() * 1e-3, _X,
                       rng.normal() * 1e-3)
    return poecal.DHTable.from_arrays(a=a, alpha=alpha, d=d, theta_offset=theta,
                                      convention="modified", base=base, tool=tool)


def run(quick: bool = False) -> dict:
    """``POECAL_BENCH_PYBOTICS_PYTHON``: the interpreter of the pybotics environment."""

    n_poses = 200 if quick else 1000
    repeats_poecal = 3 if quick else 7
    repeats_pyb = 1 if quick else 3
    rng = np.random.default_rng(7)
    true = _true_robot(rng)
    q = rng.uniform(-np.pi, np.pi, size=(n_poses, 6))
    x_true = poecal.io.dh_forward_kinematics(true, q)[:, :3, 3]
    x_meas = x_true + rng.normal(size=x_true.shape) * NOISE_M
    n_train = int(0.7 * n_poses)
    idx = rng.permutation(n_poses)
    tr, te = idx[:n_train], idx[n_train:]

    def stats(pred, truth, meas):
        e_meas = np.linalg.norm(pred - meas, axis=1)
        e_true = np.linalg.norm(pred - truth, axis=1)
        return {"heldout_mean_m": float(e_meas.mean()), "heldout_max_m": float(e_meas.max()),
                "heldout_rms_m": float(np.sqrt(np.mean(e_meas**2))),
                "vs_truth_rms_m": float(np.sqrt(np.mean(e_true**2)))}

    # -------- poecal
    nominal = poecal.robots.load("ur10")
    nominal_dh = poecal.io.dh_forward_kinematics(poecal.robots.dh_table("ur10"), q[:5])
    model_gap = float(np.abs(poecal.forward_kinematics(nominal, q[:5]) - nominal_dh).max())
    meas = poecal.Measurements.from_positions(q[tr], x_meas[tr],
                                              sigma_position=np.full(n_train, NOISE_M))
    times = []
    res = None
    for _ in range(repeats_poecal):
        t0 = time.perf_counter()
        res = poecal.calibrate(nominal, meas, parameters="full", register=False)
        times.append(time.perf_counter() - t0)
    pred = poecal.forward_kinematics(res.model, q[te], frame="world")[:, :3, 3]
    before = poecal.forward_kinematics(nominal, q[te], frame="world")[:, :3, 3]
    out = {
        "n_poses": n_poses, "n_train": n_train, "n_test": len(te), "noise_m": NOISE_M,
        "nominal_heldout": stats(before, x_true[te], x_meas[te]),
        "poecal": {"time_s": float(np.median(times)), "times_s": times,
                   "parameters": res.identifiability.n_parameters,
                   "rank": res.identifiability.rank,
                   "expected_rank": res.identifiability.expected_rank,
                   "condition_number": res.identifiability.condition_number,
                   "iterations": res.iterations, "converged": res.converged,
                   "model_source": "poecal.robots.load('ur10')",
                   "nominal_vs_mdh_max_abs": model_gap,
                   **stats(pred, x_true[te], x_meas[te])},
    }
    # -------- pybotics (its own environment, numpy < 2)
    py = os.environ.get("POECAL_BENCH_PYBOTICS_PYTHON")
    if not py or not os.path.exists(py):
        out["pybotics"] = {"skipped": f"no pybotics environment ({py})"}
        return out
    with tempfile.TemporaryDirectory() as tmp:
        inp, outp = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.json")
        np.savez(inp, q_train=q[tr], p_train=x_meas[tr] * 1e3, q_test=q[te], q_check=q[:5],
                 repeats=repeats_pyb)
        t0 = time.perf_counter()
        proc = subprocess.run([py, os.path.join(HERE, "pybotics_worker.py"), inp, outp],
                              capture_output=True, text=True, env=dict(os.environ))
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            out["pybotics"] = {"error": proc.stderr[-2000:]}
            return out
        pb = json.load(open(outp))
    chk = np.array(pb.pop("nominal_fk_check"))
    chk[:, :3, 3] *= 1e-3
    pred_pb = np.array(pb.pop("pred_test_mm")) * 1e-3
    pb.update(stats(pred_pb, x_true[te], x_meas[te]))
    pb["time_s"] = float(np.median(pb["times_s"]))
    pb["subprocess_wall_s"] = wall
    pb["nominal_vs_mdh_max_abs"] = float(np.abs(chk - nominal_dh).max())
    out["pybotics"] = pb
    out["speedup"] = pb["time_s"] / out["poecal"]["time_s"]
    out["heldout_rms_ratio_poecal_over_pybotics"] = (out["poecal"]["heldout_rms_m"]
                                                      / pb["heldout_rms_m"])
    return out


if __name__ == "__main__":
    if len(sys.argv) > 1:
        os.environ["POECAL_BENCH_PYBOTICS_PYTHON"] = sys.argv[1]
    print(json.dumps(run(quick=True), indent=1))
