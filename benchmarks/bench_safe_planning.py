"""Safe planning: time with collision checks, what each constraint removes, and planned vs
random *safe* configurations, held out (issue 20, section 6).

The UR10 of example-robot-data with its collision meshes (``ur10_robot.urdf``, read by
``poecal.io.load_urdf`` from ``world`` to ``tool0``, its meshes found through
``AMENT_PREFIX_PATH``), the three reflectors of poecal's built-in UR10 on ``tool0``, in a
cell: the base plane as floor and a 0.3 x 0.8 x 0.8 m box 0.55 m in front of the base,
2 cm clearance (``poecal.cell_collision``), self-collision between the meshes.

*Timing.*  ``poecal.plan_configurations`` for 20 and 60 configurations from a pool of
2,000 candidates that pass every constraint (drawn until the pool is full), ordered for
the least move time with the URDF's joint speed limits and driven around refused moves
(vias): the whole call, wall clock, one run each; the share of drawn candidates each
constraint removes comes from the plan's ``stages``.

*Planned vs random, both safe.*  Each seed draws a true robot (1 mm, 0.05 deg per axis,
offsets, markers 1 mm) and plans N configurations (I-optimal) from a 1,000-candidate safe
pool; the random designs are ``RANDOM_DRAWS`` draws of N of the same safe candidates.
Each design is measured (10 µm tracker noise), calibrated (``poecal.calibrate``) and its
marker error against the true robot, noise-free, taken at 2,000 safe validation
configurations (RMS).  Medians over seeds and draws; "N needed" interpolates the median
curve (log-log) to the planned design's median error at ``TARGET_N``.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import time
from pathlib import Path

import numpy as np
from bench_planning import fit_heldout, versus_random

import poecal
from poecal.geometry import Box, Cell
from poecal.io import load_urdf, model_collision_geometry

NAME = "safe_planning"

ERRORS = poecal.Perturbation(position_m=1e-3, angle_rad=np.deg2rad(0.05),
                             offset_rad=np.deg2rad(0.05), marker_m=1e-3)
NOISE = poecal.TrackerNoise(position_m=10e-6, position_per_m=0.0, rotation_rad=1e-5)
TIMED_N = (20, 60)
POOL = 2000
CANDIDATES = 1000
VALIDATION = 2000
RANDOM_DRAWS = 3
TARGET_N = 12
PLAN_NS = (6, 8, 12, 16, 24)
RANDOM_NS = (6, 8, 12, 16, 24, 32, 48, 64)
TARGET_S = 30.0


def _ur10() -> tuple[poecal.RobotModel, object]:
    """The meshed UR10 with the built-in UR10's reflectors, and its link geometry."""
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or ():
        if f.as_posix().endswith("ur_description/urdf/ur10_robot.urdf"):
            path = Path(dist.locate_file(f)).resolve()
            break
    else:  # pragma: no cover
        raise RuntimeError("example-robot-data has no UR10 URDF")
    prefix = path.parents[5]  # PREFIX/share/example-robot-data/robots/ur_description/urdf
    model = load_urdf(path, "world", "tool0")
    model = dataclasses.replace(model, markers=poecal.robots.load("ur10").markers)
    geometry = model_collision_geometry(model, environ={"AMENT_PREFIX_PATH": str(prefix)})
    return model, geometry


def _collision(model, geometry):
    pose = np.eye(4)
    pose[:3, 3] = (0.7, 0.0, 0.4)
    cell = Cell("base", 0.0, (Box((0.3, 0.8, 0.8), pose),), source="bench_safe_planning")
    return poecal.cell_collision(model, geometry, cell=cell)


def _removed(stages) -> dict[str, float]:
    """The share of drawn candidates each constraint removed (``Plan.stages``: name,
    description and how many survive it, in order)."""
    drawn = stages[0][2]
    return {name: (before - after) / drawn
            for (_, _, before), (name, _, after) in zip(stages, stages[1:]) if name != "pool"}


def _timing(model, collision) -> list[dict]:
    rows = []
    for n in TIMED_N:
        t0 = time.perf_counter()
        plan = poecal.plan_configurations(model, n, n_candidates=POOL, kind="position",
                                          constraints=(collision,),
                                          rng=np.random.default_rng(n))
        seconds = time.perf_counter() - t0
        blocked = len(plan.route.blocked) if plan.route is not None else 0
        rows.append({"n": n, "plan_s": seconds, "drawn": int(plan.stages[0][2]),
                     "pool": len(plan.space.q), "removed_share": _removed(plan.stages),
                     "vias": int((~plan.route.measure).sum()) if plan.route else 0,
                     "moves_blocked": blocked, "move_time_s": plan.move_time,
                     "unordered_move_time_s": plan.unordered_move_time})
    return rows


def _safe(model, collision, n, rng) -> np.ndarray:
    """``n`` random configurations within the limits that pass the collision checks."""
    out = np.empty((0, len(model.joints)))
    while len(out) < n:
        q = poecal.random_configurations(model, 2 * n, rng)
        ok = np.logical_and.reduce([c.passed for c in collision.check(model, q)])
        out = np.vstack([out, q[ok]])
    return out[:n]


def _versus_random(model, collision, seeds) -> dict:
    planned: dict[int, list[float]] = {n: [] for n in PLAN_NS}
    rand: dict[int, list[float]] = {n: [] for n in RANDOM_NS}
    t_plan = []
    for seed in seeds:
        rng = np.random.default_rng(2000 + seed)
        true = poecal.perturb_model(model, rng, ERRORS)
        qv = _safe(model, collision, VALIDATION, rng)
        cand = _safe(model, collision, CANDIDATES, rng)
        for n in PLAN_NS:
            t0 = time.perf_counter()
            plan = poecal.plan_configurations(model, n, candidates=cand, kind="position",
                                              constraints=(collision,), random_draws=5,
                                              rng=np.random.default_rng(seed))
            t_plan.append(time.perf_counter() - t0)
            planned[n].append(fit_heldout(model, true, plan.q, rng, qv, NOISE))
        for n in RANDOM_NS:
            for _ in range(RANDOM_DRAWS):
                pick = cand[rng.choice(len(cand), n, replace=False)]
                rand[n].append(fit_heldout(model, true, pick, rng, qv, NOISE))
    return {"seeds": len(seeds), "random_draws_per_seed": RANDOM_DRAWS,
            "candidates": CANDIDATES, "validation_configurations": VALIDATION,
            **versus_random(planned, rand, TARGET_N),
            "plan_s_median": float(np.median(t_plan))}


def run(quick: bool) -> dict:
    model, geometry = _ur10()
    collision = _collision(model, geometry)
    out = {"robot": "ur10 (example-robot-data meshes)", "kind": "position (3 markers)",
           "cell": "floor z = 0 (base), box 0.3 x 0.8 x 0.8 m at (0.7, 0, 0.4)",
           "clearance_m": collision.clearance, "noise_m": NOISE.position_m,
           "errors": "1 mm, 0.05 deg", "target_s": TARGET_S, "pool": POOL}
    out["timing"] = _timing(model, collision)
    out["versus_random"] = _versus_random(model, collision, range(1 if quick else 3))
    return out


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    print(json.dumps(run("--quick" in sys.argv), indent=2))
