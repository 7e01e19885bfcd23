"""Kinematics benchmark: poecal's batched FK and space Jacobian next to peers.

poecal is timed on batches of 1, 100 and 100,000 random configurations (µs per
configuration, median over repeats).  In the same run, Modern Robotics
(``FKinSpace`` / ``JacobianSpace``, one configuration per call, loop over 1,000
configurations) and pinocchio (``forwardKinematics`` + ``updateFramePlacement``
and ``computeJointJacobians``, one configuration per call on the URDF from
example-robot-data, loop over 10,000 configurations) are timed per call.  Ratios
are peer time / poecal time: above 1 means poecal is faster per configuration.

Run from the project root (see benchmarks/README.md)::

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE PYTHONPATH=src \\
        python benchmarks/bench_kinematics.py

One configuration per call (``single``): the public ``forward_kinematics(model, q)``
and ``jacobian_space(model, q)`` with ``q`` of shape ``(n,)`` (the lean path of
``poecal.kinematics.single``), the batched path on the same configuration as a
``(1, n)`` batch (what a single call cost before), pinocchio's per-call times, and
the floor of a numpy implementation: ``sin`` and ``cos`` of the joint angles and
the balanced product tree of the ``n + 1`` 4x4 factors (``log2`` batched
``np.matmul`` calls, no exponentials, no validation, no output), and the cost of
one numpy call (``np.add`` on the ``n`` joint values), all timed over the same
2,000 configurations in the same run.  Target (issue 12): within 5x of pinocchio
per call for FK and the space Jacobian.  The opt-in numba backend
(``compiled_chain(model, backend="numba")``, ``chain.pose(q)`` and
``chain.jacobian(q)``) is timed in the same run after its build, and the seconds
from a fresh process to a built chain with an empty and a filled numba cache
(the one-time JIT compile) are measured in child processes.

``run()`` returns the results as a dict for ``benchmarks/run.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import numpy as np

import poecal
from poecal import robots
from poecal.kinematics import (
    RobotModel,
    compiled_chain,
    forward_kinematics,
    jacobian_space,
    space_jacobian_and_pose,
)

NAME = "kinematics"
BATCHES = (1, 100, 100_000)
MR_CONFIGS = 1_000
PIN_CONFIGS = 10_000


def _urdf(relative: str) -> Path:
    for f in metadata.files("example-robot-data") or ():
        if str(f).endswith(relative):
            return Path(f.locate())
    raise FileNotFoundError(f"{relative} not found in example-robot-data")


def _pinocchio(urdf: str, n_arm: int):
    """Model, data and the last frame of the arm (fingers and other joints locked)."""
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(_urdf(urdf)))
    lock = list(range(n_arm + 1, full.njoints))
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    return pin, model, model.createData(), model.nframes - 1


# -- timing -----------------------------------------------------------------------------
def _per_item_us(fn: Callable[[], object], items: int, repeats: int) -> tuple[float, float]:
    """(median, min) of ``fn``'s run time over ``repeats``, in µs per item."""
    fn()  # warm up caches and lazy imports
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    ts = np.array(ts) / items * 1e6
    return float(np.median(ts)), float(ts.min())


def _poecal_loop(f: Callable, model: RobotModel, q: np.ndarray, batch: int) -> Callable:
    chunks = [q[i:i + batch] for i in range(0, len(q), batch)]
    if batch == 1:
        chunks = [c[0] for c in chunks]  # a single configuration, shape (n,)

    def go():
        for c in chunks:
            f(model, c)

    return go


def _bench_robot(label: str, model: RobotModel, urdf: str, repeats: int,
                 rng: np.random.Generator) -> list[dict]:
    n = model.n_joints
    q = rng.uniform(-np.pi, np.pi, (max(BATCHES), n))
    rows: list[dict] = []

    # Peers: one configuration per call.
    import modern_robotics as mr

    S, M = model.screws.T.copy(), np.array(model.home)
    qm = q[:MR_CONFIGS]
    mr_fk = _per_item_us(lambda: [mr.FKinSpace(M, S, x) for x in qm], MR_CONFIGS,
                         max(3, repeats // 2))
    mr_jac = _per_item_us(lambda: [mr.JacobianSpace(S, x) for x in qm], MR_CONFIGS,
                          max(3, repeats // 2))
    check = max(np.abs(forward_kinematics(model, x) - mr.FKinSpace(M, S, x)).max() for x in qm)

    pin, pmodel, pdata, frame = _pinocchio(urdf, n)
    qp = [np.ascontiguousarray(x) for x in q[:PIN_CONFIGS]]

    def pin_fk():
        for x in qp:
            pin.forwardKinematics(pmodel, pdata, x)
            pin.updateFramePlacement(pmodel, pdata, frame)

    def pin_jac():
        for x in qp:
            pin.computeJointJacobians(pmodel, pdata, x)

    p_fk = _per_item_us(pin_fk, PIN_CONFIGS, repeats)
    p_jac = _per_item_us(pin_jac, PIN_CONFIGS, repeats)

    single = _single(model, q[:2_000], repeats)
    single.update({"robot": label, "dof": n, "pinocchio_fk_us": p_fk[0],
                   "pinocchio_jacobian_us": p_jac[0]})
    single["fk_over_pinocchio"] = single["fk_us"] / p_fk[0]
    single["jacobian_over_pinocchio"] = single["jacobian_us"] / p_jac[0]
    single["floor_over_pinocchio_fk"] = single["numpy_floor_us"] / p_fk[0]
    if single.get("numba"):
        single["numba_fk_over_pinocchio"] = single["numba_fk_us"] / p_fk[0]
        single["numba_jacobian_over_pinocchio"] = single["numba_jacobian_us"] / p_jac[0]
    for op, f, peer_mr, peer_pin in [("fk", forward_kinematics, mr_fk, p_fk),
                                     ("space_jacobian", space_jacobian_and_pose, mr_jac, p_jac)]:
        for batch in BATCHES:
            # Small batches: loop over enough calls to reach 2,000 configurations.
            total = max(batch, 2_000)
            med, best = _per_item_us(_poecal_loop(f, model, q[:total], batch), total, repeats)
            rows.append({
                "robot": label, "dof": n, "op": op, "batch": batch,
                "poecal_us": med, "poecal_us_min": best,
                "mr_us": peer_mr[0], "pinocchio_us": peer_pin[0],
                "mr_over_poecal": peer_mr[0] / med, "pinocchio_over_poecal": peer_pin[0] / med,
                "pinocchio_urdf": urdf, "max_abs_diff_vs_mr_fk": float(check),
            })
    return rows, single


def _single(model: RobotModel, q: np.ndarray, repeats: int) -> dict:
    """Per-call µs of one configuration: lean path, batched path, numpy floor."""
    qs = [np.ascontiguousarray(x) for x in q]
    qb = [x[None] for x in qs]

    def loop(f, args):
        def go():
            for x in args:
                f(model, x)
        return go

    size = 1 << int(np.ceil(np.log2(model.n_joints + 1)))
    stack = np.tile(np.eye(4), (size, 1, 1)) + 1e-3

    def floor():  # trig of the joints and the product tree: no numpy FK needs less
        for x in qs:
            np.sin(x)
            np.cos(x)
            X = stack
            while X.shape[0] > 1:
                X = X[0::2] @ X[1::2]

    def one_call():
        for x in qs:
            np.add(x, x)

    N = len(qs)
    out = {
        "fk_us": _per_item_us(loop(forward_kinematics, qs), N, repeats)[0],
        "jacobian_us": _per_item_us(loop(jacobian_space, qs), N, repeats)[0],
        "fk_batched_path_us": _per_item_us(loop(forward_kinematics, qb), N, repeats)[0],
        "jacobian_batched_path_us": _per_item_us(loop(jacobian_space, qb), N, repeats)[0],
        "numpy_floor_us": _per_item_us(floor, N, repeats)[0],
        "numpy_call_us": _per_item_us(one_call, N, repeats)[0],
        "configurations": N,
    }
    out["max_abs_diff_single_vs_batched"] = float(max(
        max(np.abs(forward_kinematics(model, x) - forward_kinematics(model, y)[0]).max(),
            np.abs(jacobian_space(model, x) - jacobian_space(model, y)[0]).max())
        for x, y in zip(qs[:200], qb[:200])))
    out.update(_numba_single(model, qs, repeats))
    return out


def _numba_single(model: RobotModel, qs: list[np.ndarray], repeats: int) -> dict:
    """The opt-in backend ``compiled_chain(model, backend="numba")``, timed after its
    build (numba import and the kernel compiled or loaded from numba's cache)."""
    try:
        t0 = time.perf_counter()
        chain = compiled_chain(model, backend="numba")
        build_s = time.perf_counter() - t0
    except ImportError as e:
        return {"numba": None, "numba_missing": str(e)}

    def loop(f):
        def go():
            for x in qs:
                f(x)
        return go

    N = len(qs)
    return {
        "numba": metadata.version("numba"), "numba_build_s": build_s,
        "numba_fk_us": _per_item_us(loop(chain.pose), N, repeats)[0],
        "numba_jacobian_us": _per_item_us(loop(chain.jacobian), N, repeats)[0],
        "numba_max_abs_diff_vs_numpy": float(max(
            max(np.abs(chain.pose(x) - forward_kinematics(model, x)).max(),
                np.abs(chain.jacobian(x) - jacobian_space(model, x)).max()) for x in qs[:200])),
    }


_COMPILE = """
import time
t0 = time.perf_counter()
from poecal import robots
from poecal.kinematics import compiled_chain
compiled_chain(robots.load("ur5"), backend="numba")
print(time.perf_counter() - t0)
"""


def _numba_compile_s() -> dict:
    """Seconds from a fresh process to a built numba chain (import poecal, import numba,
    the kernel): with an empty numba cache (the one-time JIT compile) and again with
    the cache it left."""
    import subprocess
    import sys
    import tempfile

    try:
        import numba  # noqa: F401
    except ImportError:
        return {}
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for key in ("cold_s", "cached_s"):
            r = subprocess.run([sys.executable, "-c", _COMPILE], capture_output=True,
                               text=True, env=env, check=True)
            out[key] = float(r.stdout.split()[-1])
    return out


def run(quick: bool = False, repeats: int | None = None, seed: int = 0) -> dict:
    """Time everything once; returns ``{"meta": ..., "rows": [...]}`` (times in µs/config)."""
    repeats = (3 if quick else 7) if repeats is None else repeats
    rng = np.random.default_rng(seed)
    rows, s_ur5 = _bench_robot("UR5", robots.load("ur5"), "ur_description/urdf/ur5_robot.urdf",
                               repeats, rng)
    more, s_panda = _bench_robot("Panda", robots.load("panda"),
                                 "panda_description/urdf/panda.urdf", repeats, rng)
    rows += more
    meta = {
        "poecal": poecal.__version__, "numpy": np.__version__,
        "modern_robotics": metadata.version("modern_robotics"),
        "pinocchio": metadata.version("pin"), "python": platform.python_version(),
        "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
        "repeats": repeats, "statistic": "median over repeats",
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"),
    }
    meta["numba"] = s_ur5.get("numba")
    meta["numba_process_to_chain"] = _numba_compile_s()
    return {"meta": meta, "rows": rows, "single": [s_ur5, s_panda]}


def format_table(result: dict) -> str:
    head = (f"{'robot':6s} {'op':15s} {'batch':>7s} {'poecal':>9s} {'(min)':>8s} {'MR':>9s} "
            f"{'pinocchio':>9s} {'MR/poecal':>10s} {'pin/poecal':>10s}")
    lines = ["µs per configuration (median over repeats); ratio > 1: poecal is faster", head,
             "-" * len(head)]
    for r in result["rows"]:
        lines.append(
            f"{r['robot']:6s} {r['op']:15s} {r['batch']:7d} {r['poecal_us']:9.3f} "
            f"{r['poecal_us_min']:8.3f} {r['mr_us']:9.2f} {r['pinocchio_us']:9.3f} "
            f"{r['mr_over_poecal']:10.1f} {r['pinocchio_over_poecal']:10.2f}")
    m = result["meta"]
    lines.append(f"numpy {m['numpy']}, pinocchio {m['pinocchio']}, modern_robotics "
                 f"{m['modern_robotics']}, {m['cpus']} CPUs; OPENBLAS_CORETYPE="
                 f"{m['OPENBLAS_CORETYPE']} OPENBLAS_L2_SIZE={m['OPENBLAS_L2_SIZE']}")
    lines.append("max |poecal FK - MR FKinSpace| over the MR configurations: "
                 + ", ".join(f"{r['robot']} {r['max_abs_diff_vs_mr_fk']:.1e}"
                             for r in result["rows"] if r["op"] == "fk" and r["batch"] == 1))
    lines.append("one configuration per call, µs (median): poecal (numpy lean path) / batched "
                 "path on (1, n) / numpy floor (trig + product tree) / poecal numba backend "
                 "(opt-in) / pinocchio")
    for s in result.get("single", []):
        nb = {k: s.get("numba_" + k, float("nan")) for k in
              ("fk_us", "jacobian_us", "fk_over_pinocchio", "jacobian_over_pinocchio")}
        lines.append(
            f"{s['robot']:6s} FK {s['fk_us']:.2f} / {s['fk_batched_path_us']:.2f} / "
            f"{s['numpy_floor_us']:.2f} / {nb['fk_us']:.2f} / {s['pinocchio_fk_us']:.3f} "
            f"({s['fk_over_pinocchio']:.1f}x, numba {nb['fk_over_pinocchio']:.1f}x "
            f"pinocchio); Jacobian {s['jacobian_us']:.2f} / {s['jacobian_batched_path_us']:.2f} "
            f"/ {nb['jacobian_us']:.2f} / {s['pinocchio_jacobian_us']:.3f} "
            f"({s['jacobian_over_pinocchio']:.1f}x, numba "
            f"{nb['jacobian_over_pinocchio']:.1f}x pinocchio)")
    c = m.get("numba_process_to_chain") or {}
    if c:
        lines.append(f"numba backend, fresh process to a built chain: {c['cold_s']:.2f} s with "
                     f"an empty numba cache (JIT compile), {c['cached_s']:.2f} s cached")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", type=Path, help="also write the results to this file")
    args = ap.parse_args()
    result = run(repeats=args.repeats)
    print(format_table(result))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
