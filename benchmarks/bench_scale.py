"""Part 7: wall time and peak memory of a full calibration vs number of measurements.

Each size runs in a fresh subprocess (``python bench_scale.py N REPEATS``) so that
its peak resident memory (``VmHWM``) is that calibration's.  6-DOF PUMA 560, full
poses, the default ``"full"`` parameter set, ILS; sizes 100 to 1,000,000 (the last
timed once).  The 1,000-pose case is also run with the default BLAS threads (the
rest run with one, as ``run.py`` sets).

End to end (full run only): ``poecal calibrate builtin:puma560 DATA.csv -o OUT.yaml``
as a process under ``/usr/bin/time -v`` on CSVs of 100,000 and 1,000,000 poses
(written by ``poecal.io.dump_measurements``), with its wall time and peak RSS
beside those of a process that only reads the CSV
(``poecal.io.load_measurements``): the CSV's share of the whole.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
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
    from _common import simulated_puma

    import poecal

    nominal, meas = simulated_puma(n)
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


def _timed(cmd: list[str], env: dict) -> dict:
    """Wall time and peak RSS of one process, from GNU time's ``-v`` report."""
    proc = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True,
                          env=env)
    out = {"returncode": proc.returncode}
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
    w = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", proc.stderr)
    if m:
        out["peak_rss_bytes"] = int(m.group(1)) * 1024
    if w:
        parts = [float(x) for x in w.group(1).split(":")]
        out["wall_s"] = sum(v * 60 ** i for i, v in enumerate(reversed(parts)))
    if proc.returncode != 0:
        out["error"] = proc.stderr[-1500:]
    return out


def _write_csv(n: int, path: str) -> None:
    import numpy as np

    import poecal
    from poecal.calibration.simulate import (
        perturb_model,
        random_configurations,
        simulate_measurements,
    )

    nominal = poecal.robots.load("puma560")
    rng = np.random.default_rng(n)
    true = perturb_model(nominal, rng)
    for i in range(0, n, 100_000):  # written in parts: the simulation's memory is not ours
        part = simulate_measurements(true, random_configurations(nominal, min(100_000, n - i),
                                                                 rng), rng)
        tmp = path + f".{i}"
        poecal.io.dump_measurements(part, nominal, tmp)
        with open(tmp) as src, open(path, "a") as dst:
            if i:
                src.readline()  # the header once
            dst.write(src.read())
        os.unlink(tmp)


def end_to_end(n: int, env: dict) -> dict:
    """``poecal calibrate`` as a process on an ``n``-pose CSV, and a CSV-only process."""
    with tempfile.TemporaryDirectory() as d:
        data = os.path.join(d, "data.csv")
        _write_csv(n, data)
        size = os.path.getsize(data)
        read = _timed([sys.executable, "-c", "import sys, poecal; poecal.io.load_measurements("
                       "sys.argv[1], poecal.robots.load('puma560'))", data], env)
        whole = _timed([sys.executable, "-m", "poecal", "calibrate", "builtin:puma560", data,
                        "-o", os.path.join(d, "out.yaml"), "-q", "--no-register"], env)
    return {"n": n, "csv_bytes": size, "read_csv": read, "calibrate": whole}


def run(quick: bool = False) -> dict:
    sizes = (100, 1000, 10_000) if quick else (100, 1000, 10_000, 100_000, 1_000_000)
    rows = [_sized(n, 7 if n <= 1000 else (3 if n <= 10_000 else (2 if n <= 100_000 else 1)),
                   dict(os.environ)) for n in sizes]
    default_threads = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = {"rows": rows, "default_threads": [_sized(1000, 7, default_threads)]}
    if not quick:
        out["end_to_end"] = [end_to_end(n, dict(os.environ)) for n in (100_000, 1_000_000)]
    return out


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    print(json.dumps(_child(int(sys.argv[1]), int(sys.argv[2]))))
