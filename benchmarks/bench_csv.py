"""Part 11: reading measurement files, against a bare ``numpy.loadtxt`` of the same file.

One file of 100,000 simulated full poses of a PUMA 560 (what ``poecal simulate --kind
pose`` writes: joints, pose, sigma_position, sigma_rotation; 15 columns), timed in one
run:

* ``numpy.loadtxt(path, delimiter=",", skiprows=1)``: the floor of reading it;
* ``poecal.load_measurements``: the bulk path (the file as it is) and the
  cell-by-cell path (the same file with a ``#`` comment line at the end, which the
  bulk path leaves to the cell-by-cell reader);
* ``poecal.calibrate`` in process on the loaded measurements (the fit alone);
* the whole ``poecal -q calibrate builtin:puma560 FILE -o OUT.yaml`` process (start-up,
  imports, reading, fit, writing), wall time, and the same with ``--json SUMMARY.json``
  (the summary holds every reading's joints and errors: 1.2 million numbers), and
  ``python -c "import poecal"`` for
  the start-up part -- as an installed copy runs, with a bytecode cache (written by
  one untimed warm-up run into a temporary ``PYTHONPYCACHEPREFIX``; this machine sets
  ``PYTHONDONTWRITEBYTECODE=1``), and also without one, as a source checkout runs here.

Medians over repeats.  The target: the whole process, with and without ``--json``,
within 6x ``numpy.loadtxt``.
A full run also reads 1,000,000 position readings (333,334 configurations x 3
reflectors) in a fresh process and records its peak memory (``VmHWM``) and time.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

NAME = "csv"
HERE = os.path.dirname(os.path.abspath(__file__))
TARGET_RATIO = 6.0


def _peak() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return 0


def _simulated(n: int, kind: str, path: str) -> str:
    from _common import simulated_puma

    import poecal

    nominal, meas = simulated_puma(n, kind)
    poecal.dump_measurements(meas, nominal, path)
    return path


def _installed_env(cache: str) -> dict[str, str]:
    """The environment of an installed copy: with a bytecode cache (pip compiles one at
    install), which ``PYTHONDONTWRITEBYTECODE=1`` on this machine would otherwise deny,
    making every start compile all of poecal's modules again."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = cache
    return env


def _wall(argv: list[str], repeats: int, env: dict[str, str] | None = None,
          warm_up: bool = False) -> tuple[float, list[float]]:
    times = []
    if warm_up:  # writes the bytecode cache; not timed
        subprocess.run(argv, capture_output=True, text=True, env=env)
    for _ in range(repeats):
        t0 = time.perf_counter()
        proc = subprocess.run(argv, capture_output=True, text=True, env=env)
        times.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            raise RuntimeError(f"{argv}: exit {proc.returncode}: {proc.stderr[-1500:]}")
    return statistics.median(times), times


def _reader_memory(path: str) -> dict:
    """Peak memory of reading ``path`` in a fresh process (``python bench_csv.py PATH``)."""
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), path],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return {"error": proc.stderr[-1500:]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _child(path: str) -> dict:
    import poecal

    model = poecal.robots.load("puma560")
    before = _peak()
    t0 = time.perf_counter()
    meas = poecal.load_measurements(path, model)
    return {"rows": len(meas), "time_s": time.perf_counter() - t0,
            "file_bytes": os.path.getsize(path), "peak_rss_bytes": _peak(),
            "peak_before_bytes": before}


def run(quick: bool = False) -> dict:
    import numpy as np
    from _common import median_time

    import poecal

    n = 20_000 if quick else 100_000
    model = poecal.robots.load("puma560")
    out: dict = {"poses": n, "target_ratio": TARGET_RATIO}
    with tempfile.TemporaryDirectory() as tmp:
        path = _simulated(n, "pose", os.path.join(tmp, "poses.csv"))
        slow = os.path.join(tmp, "poses_commented.csv")
        with open(path) as f, open(slow, "w") as g:
            g.write(f.read() + "# a comment: read cell by cell\n")
        out["file_bytes"] = os.path.getsize(path)
        with open(path) as f:
            out["columns"] = f.readline().strip().split(",")
        out["loadtxt_s"] = median_time(
            lambda: np.loadtxt(path, delimiter=",", skiprows=1), repeats=5)
        out["load_s"] = median_time(lambda: poecal.load_measurements(path, model), repeats=5)
        out["load_cell_by_cell_s"] = median_time(lambda: poecal.load_measurements(slow, model),
                                                 repeats=3)
        a, b = poecal.load_measurements(path, model), poecal.load_measurements(slow, model)
        out["bulk_equals_cell_by_cell"] = bool(
            a.q.tobytes() == b.q.tobytes() and a.poses.tobytes() == b.poses.tobytes())
        out["fit_s"] = median_time(lambda: poecal.calibrate(model, a), repeats=3)
        cmd = [sys.executable, "-m", "poecal", "-q", "calibrate", "builtin:puma560", path,
               "-o", os.path.join(tmp, "out.yaml")]
        env = _installed_env(os.path.join(tmp, "pycache"))
        out["process_s"], out["process_runs_s"] = _wall(cmd, 3, env, warm_up=True)
        summary = os.path.join(tmp, "summary.json")
        out["process_json_s"], out["process_json_runs_s"] = _wall(
            [*cmd, "--json", summary], 3, env)
        out["summary_bytes"] = os.path.getsize(summary)
        out["import_s"], _ = _wall([sys.executable, "-c", "import poecal"], 3, env)
        # as this machine runs a source checkout: no bytecode cache, every module compiled
        out["process_no_bytecode_s"], _ = _wall(cmd, 3)
        if not quick:
            big = _simulated(333_334, "position", os.path.join(tmp, "readings.csv"))
            out["million"] = _reader_memory(big)
    out["load_over_loadtxt"] = out["load_s"] / out["loadtxt_s"]
    out["process_over_loadtxt"] = out["process_s"] / out["loadtxt_s"]
    out["process_json_over_loadtxt"] = out["process_json_s"] / out["loadtxt_s"]
    out["cell_by_cell_over_bulk"] = out["load_cell_by_cell_s"] / out["load_s"]
    return out


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    print(json.dumps(_child(sys.argv[1])))
