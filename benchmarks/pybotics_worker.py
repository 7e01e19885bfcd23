"""Runs inside benchmarks/.venv-pybotics (pybotics needs numpy < 2).

Usage: ``python pybotics_worker.py IN.npz OUT.json``.  Reads training joints and
measured positions (mm), calibrates pybotics' UR10 MDH model with its own
workflow (``OptimizationHandler`` + ``optimize_accuracy`` + ``scipy.optimize.
least_squares``, as in pybotics' tests and examples), and writes the predicted
test positions, wall times and the rank of its problem.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import scipy.optimize
from pybotics.optimization import OptimizationHandler, optimize_accuracy
from pybotics.predefined_models import ur10
from pybotics.robot import Robot


def rank_of(J: np.ndarray, rtol: float) -> tuple[int, float]:
    norms = np.linalg.norm(J, axis=0)
    D = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 0.0)
    s = np.linalg.svd(J * D, compute_uv=False)
    rank = int(np.sum(s > rtol * s[0]))
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    return rank, cond


def main(inp: str, outp: str) -> None:
    d = np.load(inp)
    q_train, p_train, q_test = d["q_train"], d["p_train"], d["q_test"]
    q_check = d["q_check"]
    repeats = int(d["repeats"])
    nominal = Robot.from_parameters(ur10())
    check = np.array([nominal.fk(q) for q in q_check])
    times, nfev, result, handler = [], [], None, None
    for _ in range(repeats):
        handler = OptimizationHandler(robot=nominal, kinematic_chain_mask=True, tool_mask=True,
                                      world_mask=True)
        t0 = time.perf_counter()
        result = scipy.optimize.least_squares(
            fun=optimize_accuracy,
            x0=handler.generate_optimization_vector(),
            args=(handler, q_train, p_train),
        )
        times.append(time.perf_counter() - t0)
        nfev.append(int(result.nfev))
    handler.apply_optimization_vector(result.x)
    pred = np.array([handler.robot.fk(q)[:3, 3] for q in q_test])
    rank, cond = rank_of(result.jac, 1e-9)
    rank6, _ = rank_of(result.jac, 1e-6)
    json.dump({
        "times_s": times,
        "nfev": nfev,
        "njev": int(result.njev) if result.njev is not None else None,
        "status": int(result.status),
        "message": str(result.message),
        "parameters": int(result.x.size),
        "rank": rank,
        "rank_rtol_1e-6": rank6,
        "condition_number": cond,
        "pred_test_mm": pred.tolist(),
        "nominal_fk_check": check.tolist(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pybotics": __import__("pybotics").__version__ if hasattr(__import__("pybotics"),
                                                                  "__version__") else "3.1.2",
    }, open(outp, "w"))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
