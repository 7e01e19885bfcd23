"""Joining a ROS bag's joint states and tracker readings (io.rosbag, ``poecal join MODEL BAG``).

The bags are written with rosbags' own writers -- ROS 2 sqlite3 and MCAP, ROS 1 -- from
a simulated PUMA 560: the robot stands still at each configuration (joint states at
100 Hz with a micro-radian servo jitter), then moves to the next; the tracker publishes
each marker's point while it stands, recorded 0.7 s after its header stamp (by then the
robot moves: only the header stamps give the right joints).  The joint states name the
joints in two shuffled orders, with a gripper joint the model lacks, and a few messages
name the gripper alone.  The same readings written as a tracker export and a joint log
must join, through the CSV path, to the same measurements, and calibrate the same.
"""

from __future__ import annotations

import os
import re
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

import poecal
from poecal.errors import DataError
from poecal.io import DroppedReadingsWarning, join_bag, join_tracker
from poecal.lie import so3

MODEL = poecal.robots.load("puma560")
NAMES = list(MODEL.joint_names)
T0 = 1_714_550_400 * 10**9          # the first stop's start, ns (header stamps: 2024)
STILL, MOVE, DT = 800_000_000, 400_000_000, 10_000_000  # ns: stops, moves, 100 Hz
LAG = 700_000_000                   # a reading is recorded 0.7 s after its stamp
N_CONF = 12
TOPICS = {"smr1": "/tracker/smr1", "smr2": "/tracker/smr2", "smr3": "/tracker/smr3"}
JS, PT = "sensor_msgs/msg/JointState", "geometry_msgs/msg/PointStamped"
PS, TF = "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TransformStamped"
TS = {"ros2": get_typestore(Stores.ROS2_HUMBLE), "ros1": get_typestore(Stores.ROS1_NOETIC)}
STORAGES = ("sqlite3", "mcap", "ros1")


# -- a simulated recording ---------------------------------------------------------------

def start(k: int) -> int:
    return T0 + k * (STILL + MOVE)


def joint_track(q: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns) and positions (k, n) at 100 Hz: still at each row of ``q`` (with a
    jitter of 1e-6 rad), moving linearly between them."""
    stamps = np.arange(T0, start(len(q) - 1) + STILL + DT, DT)
    k = np.minimum((stamps - T0) // (STILL + MOVE), len(q) - 1)
    s = np.clip((stamps - start(0) - k * (STILL + MOVE) - STILL) / MOVE, 0.0, 1.0)
    nxt = np.minimum(k + 1, len(q) - 1)
    pos = q[k] + (q[nxt] - q[k]) * s[:, None] + rng.uniform(-1e-6, 1e-6, (len(stamps), len(q[0])))
    return stamps, pos


def joint_messages(stamps, pos, rng, names=NAMES) -> list:
    """(receive ns, topic, type, fields) of the joint states: two shuffled name orders
    with an extra 'gripper' joint, and every 50th tick a gripper-only message."""
    orders = [list(rng.permutation(names)) for _ in range(2)]
    for o in orders:
        o.insert(int(rng.integers(0, len(o) + 1)), "gripper")
    out = []
    for i, (t, p) in enumerate(zip(stamps, pos)):
        o = orders[i % 2]
        vals = {n: v for n, v in zip(names, p)} | {"gripper": 0.012}
        out.append((int(t) + 2_000_000, "/joint_states", JS,
                    {"stamp": int(t), "names": o, "q": [vals[n] for n in o]}))
        if i % 50 == 25:
            out.append((int(t) + 7_000_000, "/joint_states", JS,
                        {"stamp": int(t) + 5_000_000, "names": ["gripper"], "q": [0.012]}))
    return out


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(23)
    true = poecal.perturb_model(MODEL, rng)
    q = poecal.random_configurations(MODEL, N_CONF, rng)
    sim = poecal.simulate_measurements(true, q, rng, kind="position")
    conf = np.repeat(np.arange(N_CONF), 3)
    assert np.array_equal(sim.q, q[conf]) and np.array_equal(sim.marker, np.tile([0, 1, 2], N_CONF))
    stamps, pos = joint_track(q, rng)
    # each marker read 0.203, 0.403, 0.603 s into its stop: 3 ms off a joint-state tick
    rstamp = np.array([start(c) + 203_000_000 + 200_000_000 * m
                       for c, m in zip(conf, sim.marker)])
    # recorded 0.7 s late, the first two markers of a stop arrive while the robot moves
    late = (rstamp + LAG - T0) % (STILL + MOVE)
    assert np.all((late[sim.marker < 2] > STILL) & (late[sim.marker < 2] < STILL + MOVE))
    readings = [(int(t) + LAG, TOPICS[MODEL.marker_names[m]], PT,
                 {"stamp": int(t), "xyz": p}) for t, m, p in zip(rstamp, sim.marker, sim.positions)]
    return {"q": q, "sim": sim, "true": true, "stamps": stamps, "pos": pos, "rstamp": rstamp,
            "joints": joint_messages(stamps, pos, rng), "readings": readings}


def _header(ts, ns: int, frame: str):
    H, T = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    extra = {"seq": 0} if "seq" in H.__dataclass_fields__ else {}
    return H(stamp=T(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame, **extra)


def build(ts, msgtype: str, f: dict):
    t = ts.types
    h = _header(ts, f["stamp"], f.get("frame", "tracker"))
    if msgtype == JS:
        return t[JS](header=h, name=list(f["names"]), position=np.array(f["q"], dtype=float),
                     velocity=np.zeros(0), effort=np.zeros(0))
    x, y, z = (float(v) for v in f["xyz"])
    if msgtype == PT:
        return t[PT](header=h, point=t["geometry_msgs/msg/Point"](x=x, y=y, z=z))
    qx, qy, qz, qw = (float(v) for v in f["quat"])
    rot = t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw)
    if msgtype == PS:
        return t[PS](header=h, pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=x, y=y, z=z), orientation=rot))
    return t[TF](header=h, child_frame_id=f.get("child", "tool0"),
                 transform=t["geometry_msgs/msg/Transform"](
                     translation=t["geometry_msgs/msg/Vector3"](x=x, y=y, z=z), rotation=rot))


def write_bag(path: Path, storage: str, messages: list) -> Path:
    """A bag of ``messages`` (receive ns, topic, type, fields), written in receive order."""
    messages = sorted(messages, key=lambda m: m[0])
    types = {topic: mt for _, topic, mt, _ in messages}
    if storage == "ros1":
        ts = TS["ros1"]
        with Writer1(path) as w:
            conns = {tp: w.add_connection(tp, mt, typestore=ts) for tp, mt in types.items()}
            for rec, tp, mt, f in messages:
                w.write(conns[tp], rec, ts.serialize_ros1(build(ts, mt, f), mt))
        return path
    ts = TS["ros2"]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer2(path, version=9, storage_plugin=plugin) as w:
        conns = {tp: w.add_connection(tp, mt, typestore=ts) for tp, mt in types.items()}
        for rec, tp, mt, f in messages:
            w.write(conns[tp], rec, ts.serialize_cdr(build(ts, mt, f), mt))
    return path


def bag_path(tmp: Path, storage: str) -> Path:
    return tmp / ("rec.bag" if storage == "ros1" else f"rec_{storage}")


def write_csv_pair(tmp: Path, scene) -> tuple[Path, Path]:
    """The same readings as a tracker export and a joint log (header stamps, s)."""
    sim = scene["sim"]
    rows = sorted(zip(scene["rstamp"], sim.marker, sim.positions), key=lambda r: r[0])
    (tmp / "tracker.csv").write_text("Point Name,X,Y,Z,time\n" + "".join(
        f"{MODEL.marker_names[m]}," + ",".join(repr(float(x)) for x in p) + f",{int(t) / 1e9!r}\n"
        for t, m, p in rows))
    (tmp / "joints.csv").write_text(",".join(NAMES) + ",time\n" + "".join(
        ",".join(repr(float(v)) for v in p) + f",{int(t) / 1e9!r}\n"
        for t, p in zip(scene["stamps"], scene["pos"])))
    return tmp / "tracker.csv", tmp / "joints.csv"


@pytest.fixture(scope="module")
def bags(scene, tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bags")
    return {s: write_bag(bag_path(d, s), s, scene["joints"] + scene["readings"])
            for s in STORAGES}


def join(bag, **kw) -> poecal.io.BagJoin:
    return join_bag(bag, MODEL, joint_topic="/joint_states", **({"marker_topics": TOPICS} | kw))


# -- the join ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def csv_join(scene, tmp_path_factory):
    tracker, joints = write_csv_pair(tmp_path_factory.mktemp("csv"), scene)
    return join_tracker(tracker, joints, MODEL, by="time", tolerance_s=0.05).measurements


@pytest.mark.parametrize("storage", STORAGES)
def test_bag_join_equals_the_csv_join(bags, scene, csv_join, storage):
    j = join(bags[storage])
    got, sim = j.measurements, scene["sim"]
    assert len(got) == len(csv_join) == 3 * N_CONF
    np.testing.assert_allclose(got.q, csv_join.q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(got.positions, csv_join.positions, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(got.marker, csv_join.marker)
    # and both are the simulated readings at their configurations (within the jitter)
    np.testing.assert_allclose(got.positions, sim.positions, rtol=0, atol=1e-15)
    np.testing.assert_allclose(got.q, sim.q, rtol=0, atol=1.001e-6)
    assert got.source == os.fspath(bags[storage]) and got.kind == "position"
    assert j.ignored_joints == ("gripper",)
    assert j.skipped_joint_states == sum(f["names"] == ["gripper"] for *_, f in scene["joints"])
    assert j.frame == "tracker" and j.dropped.size == 0 and j.configurations == 3 * N_CONF
    np.testing.assert_allclose(j.stamps, np.sort(scene["rstamp"]) / 1e9, rtol=0, atol=1e-6)
    assert 0.0029 < j.largest_gap_s < 0.0031  # 3 ms to the nearest tick
    assert j.largest_motion < 2e-6             # the servo jitter alone


def test_calibrations_from_bag_and_csv_agree(bags, csv_join, scene):
    a = poecal.calibrate(MODEL, join(bags["mcap"]).measurements)
    b = poecal.calibrate(MODEL, csv_join)
    q = poecal.random_configurations(MODEL, 20, np.random.default_rng(1))
    pa, pb = poecal.marker_positions(a.model, q), poecal.marker_positions(b.model, q)
    np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-9)
    # and the calibration found the perturbed robot (to the tracker's noise)
    assert np.abs(pa - poecal.marker_positions(scene["true"], q)).max() < 2e-4


def test_storage_files_alone_and_a_sqlite3_bag_without_definitions(bags, tmp_path, csv_join):
    for ext in ("mcap", "db3"):
        storage = "mcap" if ext == "mcap" else "sqlite3"
        (f,) = bags[storage].glob(f"*.{ext}")
        np.testing.assert_allclose(join(f).measurements.q, csv_join.q, rtol=0, atol=1e-15)
    # a bag of ROS 2 Humble's sqlite3 storage: no message definitions stored
    old = tmp_path / "humble"
    old.mkdir()
    for f in bags["sqlite3"].iterdir():
        (old / f.name.replace(bags["sqlite3"].name, "humble")).write_bytes(f.read_bytes())
    meta = old / "metadata.yaml"
    meta.write_text(meta.read_text().replace(bags["sqlite3"].name, "humble"))
    with sqlite3.connect(next(old.glob("*.db3"))) as db:
        db.execute("DELETE FROM message_definitions")
    np.testing.assert_allclose(join(old).measurements.positions, csv_join.positions,
                               rtol=0, atol=1e-15)


def moving_bag(tmp, scene, storage="mcap"):
    """The recording plus two readings taken in moves and one long after the last joint state."""
    extra = [start(2) + STILL + 150_000_000, start(5) + STILL + 250_000_000,
             start(N_CONF - 1) + STILL + 900_000_000]
    more = [(t + LAG, "/tracker/smr2", PT, {"stamp": t, "xyz": [1.0, 0.5, 0.2]}) for t in extra]
    return write_bag(bag_path(tmp, storage), storage, scene["joints"] + scene["readings"] + more)


def test_readings_while_moving_are_refused_or_dropped(tmp_path, scene, csv_join):
    bag = moving_bag(tmp_path, scene)
    with pytest.raises(DataError) as e:
        join(bag)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{bag}: 3 of 39 readings without a still robot")
    assert "(2 taken while a joint moved 0.0001 rad (m) or more within ±0.05 s, 1 without a " \
           "joint state within 0.05 s)" in msg
    assert ": /tracker/smr2 at 1714550403.35 s (joint 'j" in msg  # the first in time
    assert "/tracker/smr2 at 1714550414.9 s (nearest joint state 0.9 s away); leave them out " \
        "with drop_unmatched (--drop-unmatched)" in msg
    with pytest.warns(DroppedReadingsWarning, match=r"left out 3 of 39 readings without a still"):
        j = join(bag, drop_unmatched=True)
    np.testing.assert_allclose(j.measurements.q, csv_join.q, rtol=0, atol=1e-15)
    assert j.dropped_topics == ("/tracker/smr2",) * 3
    np.testing.assert_allclose(j.dropped * 1e9 - T0, np.array([
        start(2) + STILL + 150_000_000, start(5) + STILL + 250_000_000,
        start(N_CONF - 1) + STILL + 900_000_000]) - T0, rtol=0, atol=1e3)
    # a threshold below the servo jitter refuses every reading, even with drop_unmatched
    with pytest.raises(DataError, match=r"39 of 39 readings without a still robot .*\(38 taken .*"
                       r"; no reading is left$"):
        join(bag, still_rad=1e-7, drop_unmatched=True)


def test_window_motion_is_the_largest_range_in_the_window():
    rng = np.random.default_rng(0)
    js = np.sort(rng.uniform(0, 10, 300))
    q = rng.normal(size=(300, 4))
    ts = np.concatenate([rng.uniform(-1, 11, 200), [-5.0, 20.0]])  # two with no joint state
    span, joint = poecal.io.rosbag.window_motion(ts, js, q, 0.2)
    for i, t in enumerate(ts):  # brute force
        w = q[np.abs(js - t) <= 0.2]
        if not len(w):
            assert np.isnan(span[i]) and joint[i] == -1
            continue
        r = w.max(axis=0) - w.min(axis=0)
        np.testing.assert_allclose(span[i], r.max(), rtol=0, atol=1e-15)
        assert joint[i] == int(np.argmax(r))


def test_a_reading_midway_between_two_joint_states_takes_the_earlier(tmp_path, scene):
    t = start(3) + 205_000_000  # 5 ms from the ticks at 200 and 210 ms of the fourth stop
    mid = [(t + LAG, "/tracker/smr1", PT, {"stamp": t, "xyz": [0.5, 0.1, 0.9]})]
    bag = write_bag(tmp_path / "mid", "mcap", scene["joints"] + mid)
    j = join(bag, marker_topics={"smr1": "/tracker/smr1"})
    k = int(np.flatnonzero(scene["stamps"] == t - 5_000_000)[0])
    assert np.any(scene["pos"][k] != scene["pos"][k + 1])  # the servo jitter
    np.testing.assert_allclose(j.measurements.q, scene["pos"][k:k + 1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(j.largest_gap_s, 0.005, rtol=0, atol=1e-9)


def test_no_joint_state_near_any_reading_hints_at_the_clocks(tmp_path, scene):
    late = [(r + 3600 * 10**9, tp, mt, f | {"stamp": f["stamp"] + 3600 * 10**9})
            for r, tp, mt, f in scene["readings"]]
    bag = write_bag(tmp_path / "late", "sqlite3", scene["joints"] + late)
    with pytest.raises(DataError, match=r"36 of 36 readings .* 36 without a joint state .*"
                       r"are both stamped by one clock\?$"):
        join(bag, drop_unmatched=True)


@pytest.mark.parametrize("msgtype", [PS, TF])
@pytest.mark.parametrize("storage", ["mcap", "ros1"])
def test_poses(tmp_path, scene, msgtype, storage):
    rng = np.random.default_rng(4)
    sim = poecal.simulate_measurements(scene["true"], scene["q"], rng, kind="pose")
    quat = so3.as_quaternion_xyzw(sim.poses[:, :3, :3])
    poses = [(start(k) + 303_000_000 + LAG, "/tracker/pose", msgtype,
              {"stamp": start(k) + 303_000_000, "xyz": T[:3, 3], "quat": qu * (1 + 2e-4)})
             for k, (T, qu) in enumerate(zip(sim.poses, quat))]
    bag = write_bag(bag_path(tmp_path, storage), storage, scene["joints"] + poses)
    got = join_bag(bag, MODEL, joint_topic="/joint_states", pose_topic="/tracker/pose")
    m = got.measurements
    assert m.kind == "pose" and len(m) == N_CONF
    np.testing.assert_allclose(m.poses, sim.poses, rtol=0, atol=1e-12)  # normalized
    np.testing.assert_allclose(m.q, scene["q"], rtol=0, atol=1.001e-6)
    # the measurement file reads back as the same poses
    poecal.io.dump_measurements(m, MODEL, tmp_path / "poses.csv")
    back = poecal.io.load_measurements(tmp_path / "poses.csv", MODEL)
    np.testing.assert_allclose(back.poses, sim.poses, rtol=0, atol=1e-12)


def test_markerless_model_takes_one_topic_as_its_tool_point(bags, csv_join):
    bare = MODEL.replace(markers=())
    j = join_bag(bags["mcap"], bare, joint_topic="/joint_states",
                 marker_topics={"tcp": "/tracker/smr1"})
    np.testing.assert_array_equal(j.measurements.marker, -1)
    np.testing.assert_allclose(j.measurements.positions, csv_join.positions[csv_join.marker == 0],
                               rtol=0, atol=1e-15)
    j = join(bags["mcap"], marker_topics={"": "/tracker/smr3"})  # the tool-frame origin
    np.testing.assert_array_equal(j.measurements.marker, -1)


# -- bad bags and bad arguments: one line each ---------------------------------------------

def _with(scene, joints=None, readings=None):
    return (scene["joints"] if joints is None else joints) + \
        (scene["readings"] if readings is None else readings)


def _missing_joint(scene):
    js = [(r, tp, mt, {"stamp": f["stamp"], "names": [n for n in f["names"] if n != "j3"],
                       "q": [v for n, v in zip(f["names"], f["q"]) if n != "j3"]})
          for r, tp, mt, f in scene["joints"]]
    return _with(scene, joints=js)


def _zero_reading_stamp(scene):
    rd = list(scene["readings"])
    rd[4] = (rd[4][0], rd[4][1], rd[4][2], rd[4][3] | {"stamp": 0})
    return _with(scene, readings=rd)


def _zero_joint_stamps(scene):
    return _with(scene, joints=[(r, tp, mt, f | {"stamp": 0}) for r, tp, mt, f in scene["joints"]])


def _two_frames(scene):
    rd = [(r, tp, mt, f | {"frame": "tracker2"}) if tp == "/tracker/smr3" else (r, tp, mt, f)
          for r, tp, mt, f in scene["readings"]]
    return _with(scene, readings=rd)


BAD_BAGS = {
    "missing topic": (None, {"marker_topics": {"smr1": "/tracker/smr9"}},
                      r"the point topic '/tracker/smr9' is not in the bag; it has /joint_states "
                      r"\(sensor_msgs/msg/JointState\), /tracker/smr1 \(geometry_msgs/msg/"
                      r"PointStamped\), /tracker/smr2 .*, /tracker/smr3 \(geometry_msgs/msg/"
                      r"PointStamped\)$"),
    "wrong type": (None, {"joint_topic": "/tracker/smr1",
                          "marker_topics": {"smr2": "/tracker/smr2"}},
                   r"the joint topic '/tracker/smr1' holds geometry_msgs/msg/PointStamped, not "
                   r"sensor_msgs/msg/JointState$"),
    "model joint missing": (_missing_joint, {},
                            r"topic '/joint_states': message 1 \(received at \d+\.\d+ s\) has no "
                            r"joint 'j3' of the model \(1 of its 6 joints missing; the message "
                            r"names .*gripper"),
    "zero stamp": (_zero_reading_stamp, {},
                   r"topic '/tracker/smr2': message 2 \(received at \d+\.\d+ s\) has no header "
                   r"stamp \(0\): poecal joins by header stamps, never the time"),
    "joint states unstamped": (_zero_joint_stamps, {},
                               r"topic '/joint_states': message 1 .* has no header stamp"),
    "two frames": (_two_frames, {},
                   r"the readings are in 2 frames \(header.frame_id\): /tracker/smr1 in "
                   r"'tracker'; /tracker/smr2 in 'tracker'; /tracker/smr3 in 'tracker2'; "),
}


@pytest.mark.parametrize("case", sorted(BAD_BAGS))
def test_bad_bags_are_one_line_errors(tmp_path, scene, case):
    edit, kw, problem = BAD_BAGS[case]
    bag = write_bag(tmp_path / "b", "mcap", (edit or _with)(scene))
    with pytest.raises(DataError) as e:
        join_bag(bag, MODEL, **({"joint_topic": "/joint_states", "marker_topics": TOPICS} | kw))
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{bag}: "), msg
    assert re.search(problem, msg), msg


def _fifo(p: Path) -> Path:
    os.mkfifo(p)
    return p


def _corrupt(tmp: Path, bags) -> Path:
    p = _dir(tmp / "c")
    for f in bags["mcap"].iterdir():
        data = f.read_bytes()
        name = f.name.replace(bags["mcap"].name, p.name)
        (p / name).write_bytes(data[:200] if f.suffix == ".mcap" else
                               data.decode().replace(bags["mcap"].name, p.name).encode())
    return p


NOT_BAGS = {
    "missing": (lambda p, b: p / "nope", r"file not found \(expected a ROS bag: a ROS 2 bag "),
    "a csv file": (lambda p, b: _text(p / "t.csv"), r"not a ROS bag \(expected a ROS 2 bag "
                   r"folder \(with metadata.yaml\), its .mcap or .db3 storage file, or a ROS 1 "
                   r".bag file\)$"),
    "text named .bag": (lambda p, b: _text(p / "t.bag"), r"not a ROS 1 bag \(#ROSBAG V2.0\) "),
    "ROS 1 bag named .dat": (lambda p, b: _copy(b["ros1"], p / "r.dat"),
                             r"a ROS 1 bag \(#ROSBAG V2.0\) named .dat: .* rename it to end in "
                             r".bag$"),
    "old ROS 1 format": (lambda p, b: _text(p / "o.bag", "#ROSBAG V1.2\n"),
                         r"a ROS 1 bag of format 1.2; only format 2.0 is read"),
    "empty folder": (lambda p, b: _dir(p / "e"), r"empty folder, not a ROS bag"),
    "folder without metadata": (lambda p, b: _storage_only(p / "s", b),
                                r"a folder without metadata.yaml, not a ROS 2 bag .*; to read its "
                                r"storage file alone, give .*\.db3$"),
    "a FIFO": (lambda p, b: _fifo(p / "f.bag"), r"not a regular file or folder \(a pipe or"),
    "corrupt mcap": (_corrupt, r"cannot read the ROS bag: "),
}


def _text(p: Path, text: str = "x,y\n1,2\n") -> Path:
    p.write_text(text)
    return p


def _copy(src: Path, p: Path) -> Path:
    p.write_bytes(src.read_bytes())
    return p


def _dir(p: Path) -> Path:
    p.mkdir()
    return p


def _storage_only(p: Path, bags) -> Path:
    p.mkdir()
    (f,) = bags["sqlite3"].glob("*.db3")
    return _copy(f, p / f.name).parent


@pytest.mark.parametrize("case", sorted(NOT_BAGS))
def test_not_a_bag_is_one_line_naming_the_path(tmp_path, bags, case):
    make, problem = NOT_BAGS[case]
    path = make(tmp_path, bags)
    with pytest.raises(DataError) as e:
        join(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}: "), msg
    assert re.search(problem, msg), msg


def test_without_rosbags(bags, monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)  # import fails
    with pytest.raises(DataError, match=r": reading ROS bags needs rosbags: pip install "
                       r"'poecal\[ros\]'$"):
        join(bags["mcap"])


@pytest.mark.parametrize("kw, problem", [
    ({"marker_topics": {"smr9": "/tracker/smr1"}},
     r"marker 'smr9' \(topic '/tracker/smr1'\) is not in the model \(it has smr1, smr2, smr3\); "
     r"give the topic without a name for the tool-frame origin"),
    ({"marker_topics": {}}, r"no measurement topic: give the PointStamped topics"),
    ({"pose_topic": "/tracker/pose"}, r"marker topics and a pose topic"),
    ({"marker_topics": {"smr1": "/t", "smr2": "/t"}}, r"topic '/t' is given for two markers"),
    ({"marker_topics": None, "pose_topic": "/joint_states"},
     r"topic '/joint_states' is given as the joint topic and a measurement topic"),
    ({"tolerance_s": 0.0}, r"the time tolerance must be a positive number of seconds, got 0.0"),
    ({"still_rad": float("nan")}, r"the still threshold must be a positive number"),
])
def test_bad_arguments(bags, kw, problem):
    with pytest.raises(DataError, match=problem):
        join(bags["mcap"], **kw)


def test_wrong_argument_types_are_type_errors(bags):
    with pytest.raises(TypeError, match="joint_topic: expected a topic name"):
        join_bag(bags["mcap"], MODEL, joint_topic=None, marker_topics=TOPICS)
    with pytest.raises(TypeError, match="marker_topics: expected a mapping"):
        join_bag(bags["mcap"], MODEL, joint_topic="/joint_states", marker_topics=["/t"])
    with pytest.raises(TypeError, match="tolerance_s: expected a number of seconds"):
        join(bags["mcap"], tolerance_s="0.1")


# -- the command line ----------------------------------------------------------------------

def test_cli_bag_form_writes_what_the_csv_form_writes(cli, bags, scene, tmp_path):
    tracker, joints = write_csv_pair(tmp_path, scene)
    r = cli("join", "builtin:puma560", tracker, joints, "-o", tmp_path / "csv.csv", "--by", "time")
    assert r.code == 0, r.err
    for storage in STORAGES:
        out = tmp_path / f"{storage}.csv"
        r = cli("join", "builtin:puma560", bags[storage], "-o", out, "--joint-topic",
                "/joint_states", *[a for n, t in TOPICS.items() for a in ("--marker-topic",
                                                                         f"{n}={t}")])
        assert r.code == 0 and r.err == "", r.err
        assert r.out.splitlines() == [
            "ignored 1 joint of /joint_states the model lacks: gripper",
            f"skipped {r.out.split('skipped ')[1].split()[0]} messages of /joint_states naming "
            "none of the model's joints",
            "joined 36 readings of 3 topics with 36 joint states of /joint_states by header "
            f"stamp (largest time gap 3 ms); wrote {out}"]
        a = poecal.load_measurements(out, MODEL)
        b = poecal.load_measurements(tmp_path / "csv.csv", MODEL)
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-15)
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(a.marker, b.marker)


def test_cli_drop_unmatched_warns(cli, tmp_path, scene):
    bag = moving_bag(tmp_path, scene, "ros1")
    args = ["join", "builtin:puma560", bag, "-o", tmp_path / "d.csv", "--joint-topic",
            "/joint_states", "-q"] + [a for n, t in TOPICS.items()
                                     for a in ("--marker-topic", f"{n}={t}")]
    r = cli(*args)
    assert r.code == 2 and len(r.err_lines) == 1 and "Traceback" not in r.err
    assert r.err_lines[0].startswith(f"poecal: error: {bag}: 3 of 39 readings without a still")
    assert not (tmp_path / "d.csv").exists()
    r = cli(*args, "--drop-unmatched")
    assert r.code == 0 and len(r.err_lines) == 1, r.err
    assert r.err_lines[0].startswith(f"poecal: warning: {bag}: left out 3 of 39 readings")
    assert len(poecal.load_measurements(tmp_path / "d.csv", MODEL)) == 36


@pytest.mark.parametrize("extra, problem", [
    (["--marker-topic", "smr1=/tracker/nope"], r": the point topic '/tracker/nope' is not in"),
    (["--marker-topic", "smr1=/tracker/smr1", "--by", "order"],
     r"--by: a ROS bag is joined by time"),
    (["--marker-topic", "smr1=/a", "--marker-topic", "smr1=/b"],
     r"--marker-topic: marker 'smr1' is given twice"),
    (["--marker-topic", "smr1="], r"--marker-topic: expected \[NAME=\]TOPIC, got 'smr1='"),
    (["--pose-topic", "/tracker/smr1"],
     r"the pose topic '/tracker/smr1' holds geometry_msgs/msg/PointStamped, not "
     r"geometry_msgs/msg/PoseStamped or geometry_msgs/msg/TransformStamped"),
    (["--marker-topic", "smr1=/tracker/smr1", "--still-rad", "0"], r"--still-rad: must be above 0"),
])
def test_cli_bag_errors_are_one_line(cli, bags, tmp_path, extra, problem):
    r = cli("join", "builtin:puma560", bags["sqlite3"], "-o", tmp_path / "x.csv",
            "--joint-topic", "/joint_states", *extra)
    assert r.code == 2 and len(r.err_lines) == 1 and r.out == "", r.err
    assert re.search(problem, r.err_lines[0]), r.err
    assert not (tmp_path / "x.csv").exists()


def test_cli_options_of_the_other_form(cli, bags, tmp_path, scene):
    tracker, joints = write_csv_pair(tmp_path, scene)
    for opt, val in (("--joint-topic", "/joint_states"), ("--marker-topic", "/x"),
                     ("--pose-topic", "/p"), ("--still-rad", "1e-3")):
        r = cli("join", "builtin:puma560", tracker, joints, "-o", tmp_path / "x.csv", "--by",
                "time", opt, val)
        assert r.code == 2 and r.err_lines == [
            f"poecal: error: {opt}: belongs to the ROS bag form (poecal join MODEL BAG ...); a "
            "tracker export and a joint log take --by, --tolerance-s and --drop-unmatched"]
    r = cli("join", "builtin:puma560", bags["mcap"], "-o", tmp_path / "x.csv")
    assert r.code == 2 and r.err_lines == [
        f"poecal: error: {bags['mcap']}: give JOINTS.csv, the joint log, or for a ROS bag "
        "--joint-topic TOPIC, its sensor_msgs/JointState topic"]


def test_cli_not_a_bag(cli, tmp_path):
    (tmp_path / "empty").mkdir()
    r = cli("join", "builtin:puma560", tmp_path / "empty", "-o", tmp_path / "x.csv",
            "--joint-topic", "/joint_states", "--marker-topic", "smr1=/tracker/smr1")
    assert r.code == 2 and "Traceback" not in r.err and r.err_lines == [
        f"poecal: error: {tmp_path / 'empty'}: empty folder, not a ROS bag (expected a ROS 2 "
        "bag folder (with metadata.yaml), its .mcap or .db3 storage file, or a ROS 1 .bag file)"]


def test_cli_refuses_to_write_into_the_bag(cli, bags, tmp_path):
    for target in (bags["sqlite3"] / "metadata.yaml", bags["ros1"]):
        before = target.read_bytes()
        r = cli("join", "builtin:puma560", bags["sqlite3"] if target.name == "metadata.yaml"
                else bags["ros1"], "-o", target, "--joint-topic", "/joint_states",
                "--marker-topic", "smr1=/tracker/smr1")
        assert r.code == 2 and len(r.err_lines) == 1, r.err
        assert "refusing to overwrite the input file" in r.err and "a file of the ROS bag" in r.err
        assert target.read_bytes() == before
