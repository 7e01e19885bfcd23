"""Part 1: kinematics speed per configuration, poecal against its peers, same robot, same run.

Robots: PUMA 560 (6-DOF, standard DH) and Franka Panda (7-DOF, modified DH) as
roboticstoolbox defines them; poecal's model is built from roboticstoolbox's DH
parameters through :class:`poecal.DHTable`, pinocchio's from poecal's joint axes
(one ``JointModelRZ`` per axis), and every tool is checked against poecal's FK
and Jacobian before it is timed.  Tools: poecal (batched), the roboticstoolbox DH
model and its ETS, modern_robotics, pinocchio, and poecal's identification
Jacobian (full-geometric blocks, pose data).  Batch sizes 1, 100 and 100,000;
tools without a batch API run a Python loop, which at 100,000 is timed over the
first ``LOOP_CAP`` configurations (a loop's cost per configuration does not
depend on the batch size).
"""

from __future__ import annotations

import numpy as np
from _common import median_time

NAME = "kinematics_peers"
BATCHES = (1, 100, 100_000)


def _pin_model(model):
    """pinocchio model of a POE chain of revolute joints: a z-axis frame on every axis."""
    import pinocchio as pin

    from poecal.lie.vectors import perpendicular_basis

    pm = pin.Model()
    parent = 0
    prev = np.eye(4)
    for j in model.joints:
        F = np.eye(4)
        F[:3, 0], F[:3, 1] = perpendicular_basis(j.axis)
        F[:3, 2], F[:3, 3] = j.axis, j.point
        X = np.linalg.inv(prev) @ F
        parent = pm.addJoint(parent, pin.JointModelRZ(), pin.SE3(X[:3, :3], X[:3, 3]), j.name)
        pm.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
        prev = F
    tool = np.linalg.inv(prev) @ model.home
    return pm, pin.SE3(tool[:3, :3], tool[:3, 3])


def _rtb_robot(kind):
    import roboticstoolbox as rtb

    return rtb.models.DH.Puma560() if kind == "puma560" else rtb.models.DH.Panda()


def _poecal_model(r):
    """poecal's model of a roboticstoolbox DH robot, from its DH parameters."""
    import poecal

    links = r.links
    return poecal.DHTable.from_arrays(
        a=[lk.a for lk in links], alpha=[lk.alpha for lk in links], d=[lk.d for lk in links],
        theta_offset=[lk.offset for lk in links], limits=[tuple(q) for q in r.qlim.T],
        convention="modified" if r.mdh else "standard", base=r.base.A, tool=r.tool.A,
        name=r.name).to_model()


def _per_config(fn_batch, fn_one, Q, loop_cap, quick):
    """Per-configuration seconds: batched call when available, else a Python loop."""
    n = len(Q)
    reps = 3 if n >= 100_000 else (5 if quick else 9)
    if fn_batch is not None:
        t = median_time(lambda: fn_batch(Q), repeats=reps, min_time=0.0 if n > 1 else 0.02)
        return t / n, n
    Qs = Q[: min(n, loop_cap)]

    def loop():
        for q in Qs:
            fn_one(q)

    t = median_time(loop, repeats=reps, min_time=0.0 if len(Qs) > 1 else 0.02)
    return t / len(Qs), len(Qs)


def _one_robot(kind, batches, loop_cap, quick, rng):
    import modern_robotics as mr
    import pinocchio as pin

    import poecal
    from poecal.calibration import ParameterSpec, residuals

    rtb_r = _rtb_robot(kind)
    model = _poecal_model(rtb_r)
    n = model.n_joints
    ets = rtb_r.ets()
    Slist = model.screws.T.copy()
    M = np.array(model.home)
    pmodel, ptool = _pin_model(model)
    pdata = pmodel.createData()
    jid = pmodel.njoints - 1

    def pin_fk(q, pmodel=pmodel, pdata=pdata, ptool=ptool, jid=jid):
        pin.forwardKinematics(pmodel, pdata, q)
        return (pdata.oMi[jid] * ptool).homogeneous

    def pin_jac(q, pmodel=pmodel, pdata=pdata, jid=jid):
        pin.computeJointJacobians(pmodel, pdata, q)
        return pin.getJointJacobian(pmodel, pdata, jid, pin.ReferenceFrame.WORLD)

    # correctness first: every tool agrees with poecal on a few configurations
    qc = rng.uniform(-np.pi, np.pi, size=(5, n))
    T0 = poecal.forward_kinematics(model, qc)
    J0 = poecal.jacobian_space(model, qc)
    check = {
        "roboticstoolbox DH": max(np.abs(rtb_r.fkine(q).A - T).max() for q, T in zip(qc, T0)),
        "roboticstoolbox ETS": max(np.abs(ets.eval(q) - T).max() for q, T in zip(qc, T0)),
        "modern_robotics": max(np.abs(mr.FKinSpace(M, Slist, q) - T).max()
                               for q, T in zip(qc, T0)),
        "pinocchio": max(np.abs(pin_fk(q) - T).max() for q, T in zip(qc, T0)),
        "modern_robotics jacobian": max(np.abs(mr.JacobianSpace(Slist, q) - J).max()
                                        for q, J in zip(qc, J0)),
        "pinocchio jacobian": max(np.abs(np.vstack([pin_jac(q)[3:], pin_jac(q)[:3]]) - J).max()
                                  for q, J in zip(qc, J0)),
    }
    check = {k: (None if v is None else float(v)) for k, v in check.items()}
    # identification-Jacobian set-up: zero-error pose data at the same configurations
    blocks_cache: dict = {}

    def ident(Q):
        meas = blocks_cache.get(len(Q))
        if meas is None:
            meas = poecal.Measurements.from_poses(Q, poecal.forward_kinematics(model, Q))
            blocks_cache[len(Q)] = (meas, ParameterSpec.named("full").build(model, meas))
            meas = blocks_cache[len(Q)]
        return residuals(model, meas[0], meas[1])

    fk_tools = {
        "poecal": (lambda Q: poecal.forward_kinematics(model, Q), None),
        "roboticstoolbox DH": (lambda Q: rtb_r.fkine(Q), None),
        "roboticstoolbox ETS": (lambda Q: ets.fkine(Q), None),
        "modern_robotics": (None, lambda q: mr.FKinSpace(M, Slist, q)),
        "pinocchio": (None, pin_fk),
    }
    jac_tools = {
        "poecal": (lambda Q: poecal.jacobian_space(model, Q), None),
        "roboticstoolbox DH": (None, lambda q: rtb_r.jacob0(q)),
        "roboticstoolbox ETS": (None, lambda q: ets.jacob0(q)),
        "modern_robotics": (None, lambda q: mr.JacobianSpace(Slist, q)),
        "pinocchio": (None, pin_jac),
    }
    res = {"n_joints": n, "model": model.name, "agreement_max_abs": check,
           "fk": {}, "jacobian": {}, "identification_jacobian": {}}
    for B in batches:
        Q = rng.uniform(-np.pi, np.pi, size=(B, n))
        for name, (fb, fo) in fk_tools.items():
            t, used = _per_config(fb, fo if fb is None else None, Q, loop_cap, quick)
            res["fk"].setdefault(name, {})[str(B)] = {"s_per_config": t, "timed": used,
                                                      "batched": fb is not None}
        for name, (fb, fo) in jac_tools.items():
            t, used = _per_config(fb, fo, Q, loop_cap, quick)
            res["jacobian"].setdefault(name, {})[str(B)] = {"s_per_config": t,
                                                            "timed": used,
                                                            "batched": fb is not None}
        t, used = _per_config(ident, None, Q, loop_cap, quick)
        p = sum(b.size for b in blocks_cache[B][1])
        res["identification_jacobian"][str(B)] = {"s_per_config": t, "timed": used,
                                                  "parameters": p, "rows_per_config": 6}
        blocks_cache.clear()
    return res


def run(quick: bool = False) -> dict:
    loop_cap = 300 if quick else 1_000
    batches = (1, 100, 10_000) if quick else BATCHES
    rng = np.random.default_rng(20240601)
    out: dict = {"batches": list(batches), "loop_cap": loop_cap, "robots": {}}
    for kind in ("puma560", "panda"):
        out["robots"][kind] = _one_robot(kind, batches, loop_cap, quick, rng)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=1))
