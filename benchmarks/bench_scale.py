"""Part 7: wall time and peak memory of a full calibration vs number of measurements.

Each size runs in a fresh subprocess (``python bench_scale.py N REPEATS``) so that
its peak resident memory (``VmHWM``) is that calibration's.  6-DOF PUMA 560, full
poses, the default ``"full"`` parameter set, ILS.  The 1,000-pose case is also run
with the default BLAS threads (the rest run with one, as ``run.py`` sets).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

NAME = "scale"
HERE = os.path.dirname(os.path.abspath(__file__))


def _status_bytes(field: str) -> int:
    """``VmHWM``/``VmRSS`` of this process from /proc (``ru_maxrss`` would include the
    parent's peak: Linux keeps it across fork and exec)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    return 0


def _child(n: int, repeats: int) -> dict:
    import numpy as np

    import poecal
    from poecal.calibration.simulate import (
        Perturbation,
        perturb_model,
        random_configurations,
        simulate_measurements,
    )

    nominal = poecal.robots.load("puma560")
    rng = np.random.default_rng(n)
    true = perturb_model(nominal, rng, Perturbation(position_m=1e-3, angle_rad=np.deg2rad(0.1),
                                                    offset_rad=np.deg2rad(0.1)))
    meas = simulate_measurements(true, random_configurations(nominal, n, rng), rng)
    rss_before = _status_bytes("VmHWM")
    times = []
    res = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = poecal.calibrate(nominal, meas, register=False)
        times.append(time.perf_counter() - t0)
    peak = _status_bytes("VmHWM")
    return {"n": n, "time_s": float(np.median(times)), "times_s": times,
            "peak_rss_bytes": peak, "rss_before_calibration_bytes": rss_before,
            "iterations": res.iterations, "after_rms_m": res.after.position_rms}


def _sized(n: int, repeats: int, env: dict) -> dict:
    proc = subprocess.run([sys.executable, os.path.join(HERE, "bench_scale.py"), str(n),
                           str(repeats)], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        return {"n": n, "error": proc.stderr[-1500:]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(quick: bool = False) -> dict:
    sizes = (100, 1000, 10_000) if quick else (100, 1000, 10_000, 100_000)
    rows = [_sized(n, 7 if n <= 1000 else (3 if n <= 10_000 else 2), dict(os.environ))
            for n in sizes]
    default_threads = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    return {"rows": rows, "default_threads": [_sized(1000, 7, default_threads)]}


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    print(json.dumps(_child(int(sys.argv[1]), int(sys.argv[2]))))
