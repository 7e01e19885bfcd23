"""Shared helpers of the benchmarks: timing and the machine's description.

The protocol: every study is a module ``bench_<study>.py`` with ``NAME`` (its key in
``docs/benchmarks.json``) and ``run(quick: bool) -> dict``; ``run.py`` runs them in
order and ``report.py`` writes the page.  Robots are built through the library
(``poecal.robots.load``, ``poecal.robots.dh_table``, ``poecal.DHTable``), so a study
measures poecal's own models; peers get the same geometry from poecal's URDF or
from their own model of the robot, checked against poecal's FK in the same run.
"""

from __future__ import annotations

import gc
import os
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np

#: The PUMA 560 of roboticstoolbox (base at the floor, d1 = 0.6718 m): poecal's built-in
#: table (Corke's, base at the shoulder) with the first link's offset along z.
PUMA560_D1 = 0.67183


def puma560_floor():
    """poecal's PUMA 560 DH table with the base on the floor (``d1`` = :data:`PUMA560_D1`),
    without the built-in's tracker reflectors (the studies using it measure full poses)."""
    import dataclasses

    import poecal

    t = poecal.robots.dh_table("puma560")
    rows = (dataclasses.replace(t.rows[0], d=PUMA560_D1),) + t.rows[1:]
    return dataclasses.replace(t, rows=rows, markers=())


# --------------------------------------------------------------------------------------
# timing


def median_time(fn: Callable[[], object], *, repeats: int = 7, number: int = 1,
                min_time: float = 0.0, max_total: float = 30.0) -> float:
    """Median wall time (s) of one call of ``fn`` over ``repeats`` runs of ``number`` calls.

    With ``min_time`` the inner count grows until one run lasts at least that long
    (for microsecond-scale calls).  Stops early after ``max_total`` seconds (at
    least 3 runs).
    """
    fn()  # warm up
    if min_time > 0:
        while True:
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            if time.perf_counter() - t0 >= min_time or number >= 1 << 20:
                break
            number *= 2
    times = []
    start = time.perf_counter()
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for i in range(repeats):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            times.append((time.perf_counter() - t0) / number)
            if i >= 2 and time.perf_counter() - start > max_total:
                break
    finally:
        if gc_was:
            gc.enable()
    return statistics.median(times)


def fmt_time(s: float) -> str:
    if s < 1e-6:
        return f"{s * 1e9:.0f} ns"
    if s < 1e-3:
        return f"{s * 1e6:.2f} µs"
    if s < 1:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"


# --------------------------------------------------------------------------------------
# machine


def machine_info() -> dict:
    info: dict = {"python": platform.python_version(), "platform": platform.platform()}
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info["cpu"] = cpu
    info["cores"] = os.cpu_count()
    try:
        with open("/proc/meminfo") as f:
            kb = int(f.readline().split()[1])
        info["memory_gib"] = round(kb / 2**20, 1)
    except (OSError, ValueError, IndexError):
        pass
    info["numpy"] = np.__version__
    import scipy
    from threadpoolctl import threadpool_info

    info["scipy"] = scipy.__version__
    info["threadpools"] = [
        {k: p.get(k) for k in ("internal_api", "version", "num_threads", "architecture",
                               "threading_layer")}
        for p in threadpool_info()
    ]
    blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    info["blas"] = f"{blas.get('name')} {blas.get('version', '')}".strip()
    info["env"] = {k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE",
                                                  "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    return info


def simulated_puma(n: int, kind: str = "pose"):
    """``(nominal, measurements)``: ``n`` random configurations of a PUMA 560 perturbed by
    1 mm / 0.1 deg (seeded by ``n``), measured as ``kind`` with the default tracker noise."""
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
    return nominal, simulate_measurements(true, random_configurations(nominal, n, rng), rng,
                                          kind=kind)


def heldout_error(model, true, q: np.ndarray) -> np.ndarray:
    """Tool-origin distance (m) of ``model`` from the ``true`` robot at ``q`` (world frame)."""
    import poecal

    a = poecal.forward_kinematics(model, q, frame="world")[:, :3, 3]
    b = poecal.forward_kinematics(true, q, frame="world")[:, :3, 3]
    return np.linalg.norm(a - b, axis=1)
