"""Shared helpers of the benchmarks: timing, machine description, robot tables.

Robot tables are kept here as plain DH/MDH numbers so every tool (poecal,
roboticstoolbox, modern_robotics, pinocchio, pybotics) is built from the same
geometry.  ``poe_from_dh`` is a small DH -> POE conversion used until (and as a
cross-check of) poecal's own importers.
"""

from __future__ import annotations

import gc
import os
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np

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
    try:
        import scipy

        info["scipy"] = scipy.__version__
    except ImportError:
        pass
    try:
        from threadpoolctl import threadpool_info

        info["threadpools"] = [
            {k: p.get(k) for k in ("internal_api", "version", "num_threads", "architecture",
                                   "threading_layer")}
            for p in threadpool_info()
        ]
    except ImportError:
        info["threadpools"] = "threadpoolctl not installed"
    try:
        cfg = np.show_config(mode="dicts")  # numpy >= 2
        blas = cfg.get("Build Dependencies", {}).get("blas", {})
        info["blas"] = f"{blas.get('name')} {blas.get('version', '')}".strip()
    except Exception:  # noqa: BLE001 - older numpy
        info["blas"] = "unknown"
    info["env"] = {k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE",
                                                  "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    return info


# --------------------------------------------------------------------------------------
# robot tables (metres, radians)

#: PUMA 560, standard DH (Corke's table, as in roboticstoolbox ``models.DH.Puma560``):
#: rows (d, a, alpha, theta_offset)
PUMA560_DH = np.array([
    [0.67183, 0.0, np.pi / 2, 0.0],
    [0.0, 0.4318, 0.0, 0.0],
    [0.15005, 0.0203, -np.pi / 2, 0.0],
    [0.4318, 0.0, np.pi / 2, 0.0],
    [0.0, 0.0, -np.pi / 2, 0.0],
    [0.0, 0.0, 0.0, 0.0],
])

#: UR10, modified DH as in pybotics ``predefined_models.ur10`` (mm there):
#: rows (alpha_{i-1}, a_{i-1}, theta_offset, d)
UR10_MDH = np.array([
    [0.0, 0.0, 0.0, 0.118],
    [np.pi / 2, 0.0, np.pi, 0.0],
    [0.0, 0.6127, 0.0, 0.0],
    [0.0, 0.5716, 0.0, 0.1639],
    [-np.pi / 2, 0.0, 0.0, 0.1157],
    [np.pi / 2, 0.0, np.pi, 0.0922],
])

#: Franka Panda, modified DH (roboticstoolbox ``models.DH.Panda``):
#: rows (alpha_{i-1}, a_{i-1}, theta_offset, d); flange 0.107 + tool 0.1 handled as tool.
PANDA_MDH = np.array([
    [0.0, 0.0, 0.0, 0.333],
    [-np.pi / 2, 0.0, 0.0, 0.0],
    [np.pi / 2, 0.0, 0.0, 0.316],
    [np.pi / 2, 0.0825, 0.0, 0.0],
    [-np.pi / 2, -0.0825, 0.0, 0.384],
    [np.pi / 2, 0.0, 0.0, 0.0],
    [np.pi / 2, 0.088, 0.0, 0.107],
])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def dh_link(d: float, a: float, alpha: float, theta: float) -> np.ndarray:
    """Standard DH: ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``."""
    return rot_z(theta) @ trans(z=d) @ trans(x=a) @ rot_x(alpha)


def mdh_link(alpha: float, a: float, theta: float, d: float) -> np.ndarray:
    """Modified DH: ``Rx(alpha) Tx(a) Rz(theta) Tz(d)``."""
    return rot_x(alpha) @ trans(x=a) @ rot_z(theta) @ trans(z=d)


def _batch_rz(t: np.ndarray) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    T = np.zeros(t.shape + (4, 4))
    T[..., 0, 0] = c
    T[..., 0, 1] = -s
    T[..., 1, 0] = s
    T[..., 1, 1] = c
    T[..., 2, 2] = 1
    T[..., 3, 3] = 1
    return T


def dh_fk(table: np.ndarray, q: np.ndarray, *, modified: bool,
          tool: np.ndarray | None = None, base: np.ndarray | None = None) -> np.ndarray:
    """Vectorized (M)DH forward kinematics, ``q`` of shape ``(N, n)`` -> ``(N, 4, 4)``."""
    q = np.atleast_2d(q)
    T = np.broadcast_to(np.eye(4) if base is None else base, (len(q), 4, 4)).copy()
    for i, row in enumerate(table):
        if modified:
            alpha, a, th, d = row
            T = T @ (rot_x(alpha) @ trans(x=a)) @ _batch_rz(q[:, i] + th) @ trans(z=d)
        else:
            d, a, alpha, th = row
            T = T @ _batch_rz(q[:, i] + th) @ (trans(z=d) @ trans(x=a) @ rot_x(alpha))
    if tool is not None:
        T = T @ tool
    return T


def joint_frames(table: np.ndarray, *, modified: bool) -> tuple[list[np.ndarray], np.ndarray]:
    """Frames (base frame, at q = 0) whose z axes are the joint axes, and the flange."""
    T = np.eye(4)
    frames = []
    for row in table:
        if modified:
            alpha, a, th, d = row
            T = T @ rot_x(alpha) @ trans(x=a)
            frames.append(T.copy())
            T = T @ rot_z(th) @ trans(z=d)
        else:
            d, a, alpha, th = row
            frames.append(T.copy())
            T = T @ rot_z(th) @ trans(z=d) @ trans(x=a) @ rot_x(alpha)
    return frames, T


def poe_from_dh(table: np.ndarray, *, modified: bool, name: str = "robot",
                tool: np.ndarray | None = None, limits: np.ndarray | None = None):
    """A ``poecal.RobotModel`` equal to the (M)DH chain (revolute joints)."""
    from poecal import Joint, RobotModel

    frames, flange = joint_frames(table, modified=modified)
    joints = []
    for i, F in enumerate(frames):
        lim = None if limits is None else (float(limits[i, 0]), float(limits[i, 1]))
        joints.append(Joint.revolute(f"j{i + 1}", F[:3, 2], F[:3, 3], limits=lim,
                                     normalize=True))
    home = flange if tool is None else flange @ tool
    return RobotModel(tuple(joints), home, name=name)


def builtin_or(name: str, fallback: Callable[[], object]):
    """``poecal.robots.load(name)`` when that built-in exists, else ``fallback()``."""
    import poecal

    try:
        return poecal.robots.load(name), "poecal.robots.load"
    except Exception:  # noqa: BLE001 - not landed yet
        return fallback(), "benchmarks DH->POE"


def puma560():
    return poe_from_dh(PUMA560_DH, modified=False, name="PUMA 560 (DH)")


def ur10():
    return poe_from_dh(UR10_MDH, modified=True, name="UR10 (pybotics MDH)")


def panda():
    return poe_from_dh(PANDA_MDH, modified=True, name="Panda (MDH)")


def fmt_time(s: float) -> str:
    if s < 1e-6:
        return f"{s * 1e9:.0f} ns"
    if s < 1e-3:
        return f"{s * 1e6:.2f} µs"
    if s < 1:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"
