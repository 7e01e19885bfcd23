"""Rehearse a measurement campaign: the files a tracker and a controller would write.

Stands in for step 3 of the README's "Measurement campaign" (driving the robot
through the plan and measuring it): the "true" robot (a model file, e.g. the
hidden truth of ``poecal simulate --truth``) is moved through the configurations
of PLAN.csv and its reflectors are measured by a tracker standing at
``--tracker X,Y,Z`` (robot base frame, metres) and looking at the robot.  It writes

* ``tracker-export.csv`` as tracker software exports points: ``Point Name``,
  ``X [mm]``, ``Y [mm]``, ``Z [mm]`` in the tracker's own frame, ``Time`` (ISO 8601);
* ``joint-log.csv`` as a controller logs its joints at 2 Hz, also while moving:
  ``<joint> [deg]`` columns and ``timestamp`` (ISO 8601).

The robot stops 4 s at each configuration; the reflectors are read 1 s apart
while it stands (time stamps jittered by up to 10 ms against the log's clock).
With ``--bag DIR`` it also records what a ROS system would, as a ROS 2 bag (MCAP,
written with rosbags: ``pip install 'poecal[ros]'``): ``sensor_msgs/JointState`` on
``/joint_states`` at 100 Hz through the stops and the moves, and each reflector's
``geometry_msgs/PointStamped`` (m, ``frame_id`` ``tracker``) on ``/tracker/<name>``,
stamped when measured and recorded 20 ms later.
Run from any folder, as any command: TRUE.yaml and PLAN.csv are paths from the
current folder, and the two exports are written into it (or ``--out-dir DIR``)::

    python path/to/examples/rehearse_campaign.py TRUE.yaml PLAN.csv [--tracker 2.5,0,0.8] \\
        [--seed 0] [--bag DIR]
"""

from __future__ import annotations

import argparse
import csv
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np

import poecal
from poecal.calibration.simulate import facing_station, simulate_measurements

STOP_S = 4.0
LOG_HZ = 2.0
BAG_HZ = 100.0
LATENCY_NS = 20_000_000
START = datetime(2026, 12, 16, 9, 0, 0)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("true_model")
    p.add_argument("plan")
    p.add_argument("--tracker", default="2.5,0,0.8")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out-dir", type=Path, default=Path("."))
    p.add_argument("--bag", type=Path, help="also record a ROS 2 bag (MCAP) into this folder")
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    true = poecal.load_any_model(args.true_model)
    q = poecal.io.load_joints(args.plan, true)
    station = facing_station("tracker", np.array([float(v) for v in args.tracker.split(",")]),
                             true.base[:3, 3])
    true = true.replace(stations=(station,))
    meas = simulate_measurements(true, q, rng, kind="position",
                                 station=np.zeros(len(q), dtype=int))
    k = len(true.markers) or 1
    points = []
    for i in range(len(meas)):
        conf, mk = divmod(i, k)
        t = conf * 2 * STOP_S + 0.5 + mk + rng.uniform(-0.01, 0.01)
        name = true.markers[meas.marker[i]].name if meas.marker[i] >= 0 else "tool"
        points.append([name, *(meas.positions[i] * 1e3), (START + timedelta(seconds=t))])
    export, log = args.out_dir / "tracker-export.csv", args.out_dir / "joint-log.csv"
    with open(export, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["Point Name", "X [mm]", "Y [mm]", "Z [mm]", "Time"])
        w.writerows([n, f"{x:.4f}", f"{y:.4f}", f"{z:.4f}", t.isoformat(timespec="milliseconds")]
                    for n, x, y, z, t in points)
    times = np.arange(0.0, len(q) * 2 * STOP_S, 1.0 / LOG_HZ)
    joints = trajectory(q, times)
    with open(log, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([f"{n} [deg]" for n in true.joint_names] + ["timestamp"])
        for t, row in zip(times, joints):
            w.writerow([repr(float(v)) for v in np.rad2deg(row)]
                       + [(START + timedelta(seconds=float(t))).isoformat(timespec="milliseconds")])
    print(f"wrote {export} ({len(points)} points) and {log} "
          f"({len(times)} rows at {LOG_HZ:g} Hz)")
    if args.bag:
        record_bag(args.bag, true.joint_names, q, points)
        print(f"recorded {args.bag} (/joint_states at {BAG_HZ:g} Hz, {len(points)} points)")


def trajectory(q: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The joints at ``times`` (s): each stop, then a move linear in joint space."""
    conf = np.minimum((times // (2 * STOP_S)).astype(int), len(q) - 1)
    phase = times - conf * 2 * STOP_S
    nxt = np.minimum(conf + 1, len(q) - 1)
    s = np.clip((phase - STOP_S) / STOP_S, 0.0, 1.0)[:, None]
    return (1 - s) * q[conf] + s * q[nxt]


def record_bag(folder: Path, joint_names, q: np.ndarray, points: list) -> None:
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise SystemExit("--bag needs rosbags: pip install 'poecal[ros]'") from None

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T, H = ts.types["builtin_interfaces/msg/Time"], ts.types["std_msgs/msg/Header"]
    JS, PT = "sensor_msgs/msg/JointState", "geometry_msgs/msg/PointStamped"
    epoch = int(START.replace(tzinfo=timezone.utc).timestamp()) * 10**9  # naive = UTC here

    def header(ns: int) -> object:
        return H(stamp=T(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="tracker")

    times = np.arange(0.0, len(q) * 2 * STOP_S, 1.0 / BAG_HZ)
    messages = [(epoch + round(t * 1e9), "/joint_states", JS, ts.types[JS](
        header=header(epoch + round(t * 1e9)), name=list(joint_names), position=row,
        velocity=np.zeros(0), effort=np.zeros(0))) for t, row in zip(times, trajectory(q, times))]
    for name, x, y, z, when in points:
        ns = epoch + round((when - START).total_seconds() * 1e9)
        xyz = ts.types["geometry_msgs/msg/Point"](x=x / 1e3, y=y / 1e3, z=z / 1e3)
        messages.append((ns, f"/tracker/{name}", PT, ts.types[PT](header=header(ns), point=xyz)))
    messages.sort(key=lambda m: m[0])
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for stamp, topic, mt, msg in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, mt, typestore=ts)
            w.write(conns[topic], stamp + LATENCY_NS, ts.serialize_cdr(msg, mt))


if __name__ == "__main__":
    with poecal.one_line_warnings():  # "poecal: warning: ...", as the command line prints
        main()
