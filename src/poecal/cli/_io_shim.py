"""Temporary stand-in for :mod:`poecal.io` until it lands on main (delete after the merge).

Only what the CLI needs, with the planned names; formats are minimal.
"""

from __future__ import annotations

import csv
import io as _io
import os
import tempfile
from pathlib import Path

import numpy as np
import yaml

from poecal.calibration.measurements import Measurements
from poecal.errors import DataError, ModelError, OutputError
from poecal.kinematics.fk import forward_kinematics, marker_positions
from poecal.kinematics.model import Joint, Marker, RobotModel
from poecal.lie import so3


class UnitsWarning(UserWarning):
    pass


def check_output_path(path, inputs=()):
    out = Path(path).expanduser().resolve()
    for inp in inputs:
        if inp is not None and Path(inp).expanduser().resolve() == out:
            raise OutputError(f"refusing to overwrite the input file {os.fspath(inp)!r}",
                              source=os.fspath(path))
    if not out.parent.is_dir():
        raise OutputError(f"output folder {os.fspath(out.parent)!r} does not exist",
                          source=os.fspath(path))
    return out


def atomic_write_bytes(path, data: bytes, *, inputs=()):
    out = check_output_path(path, inputs)
    try:
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    except OSError as e:
        raise OutputError(f"cannot write in folder {os.fspath(out.parent)!r}: {e.strerror}",
                          source=os.fspath(path)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return out


def atomic_write_text(path, text: str, *, inputs=()):
    return atomic_write_bytes(path, text.encode(), inputs=inputs)


def _read(path):
    p = Path(path)
    if not p.is_file():
        raise DataError("file not found", source=os.fspath(path))
    return p.read_text()


def model_to_dict(model: RobotModel) -> dict:
    return {"poecal": 1, "name": model.name,
            "joints": [{"name": j.name, "type": j.type, "screw": j.screw.tolist(),
                        "offset": j.offset, **({"limits": list(j.limits)} if j.limits else {})}
                       for j in model.joints],
            "home": np.asarray(model.home).tolist(), "base": np.asarray(model.base).tolist(),
            "markers": {m.name: m.position.tolist() for m in model.markers}}


def load_model(path) -> RobotModel:
    text = _read(path)
    doc = yaml.safe_load(text)
    if not isinstance(doc, dict) or "joints" not in doc:
        raise ModelError("not a poecal model file", source=os.fspath(path))
    try:
        joints = tuple(Joint.from_screw(j["name"], j["screw"], type=j["type"],
                                        offset=j.get("offset", 0.0), limits=j.get("limits"))
                       for j in doc["joints"])
        return RobotModel(joints, doc["home"], name=doc.get("name", "robot"),
                          markers=tuple(Marker(k, v) for k, v in doc.get("markers", {}).items()),
                          base=doc.get("base", np.eye(4)))
    except ModelError as e:
        raise ModelError(e.message, source=os.fspath(path), where=e.where) from None


def dump_model(model: RobotModel, path, *, inputs=()):
    return atomic_write_text(path, yaml.safe_dump(model_to_dict(model), sort_keys=False),
                             inputs=inputs)


def load_urdf(path, base_link=None, tip_link=None):
    raise ModelError("URDF support arrives with poecal.io", source=os.fspath(path))


def dump_urdf(model, path, *, inputs=()):
    raise OutputError("URDF support arrives with poecal.io", source=os.fspath(path))


def _table(path):
    text = _read(path)
    rows = [r for r in csv.reader(_io.StringIO(text)) if r and not r[0].startswith("#")]
    if not rows:
        raise DataError("file is empty", source=os.fspath(path))
    return rows[0], rows[1:]


def load_joints(path, model):
    header, rows = _table(path)
    idx = [header.index(n) for n in model.joint_names]
    return np.array([[float(r[i]) for i in idx] for r in rows])


def load_measurements(path, model) -> Measurements:
    header, rows = _table(path)
    src = os.fspath(path)
    try:
        idx = [header.index(n) for n in model.joint_names]
    except ValueError:
        raise DataError("missing joint columns", source=src) from None
    col = {h: i for i, h in enumerate(header)}
    q = np.array([[float(r[i]) for i in idx] for r in rows])
    x = np.array([[float(r[col[c]]) for c in "xyz"] for r in rows])
    sp = (np.array([float(r[col["sigma_position"]]) for r in rows])
          if "sigma_position" in col else None)
    if "qw" in col:
        quat = np.array([[float(r[col[c]]) for c in ("qx", "qy", "qz", "qw")] for r in rows])
        T = np.tile(np.eye(4), (len(rows), 1, 1))
        T[:, :3, :3] = so3.from_quaternion_xyzw(quat)
        T[:, :3, 3] = x
        return Measurements.from_poses(q, T, sigma_position=sp, source=src)
    mk = np.full(len(rows), -1)
    if "marker" in col:
        names = list(model.marker_names)
        mk = np.array([names.index(r[col["marker"]]) if r[col["marker"]] else -1 for r in rows])
    return Measurements.from_positions(q, x, mk, sigma_position=sp, source=src)


def _csv(header, data):
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in data:
        w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in row])
    return buf.getvalue()


def dump_measurements(meas: Measurements, model: RobotModel, path, *, inputs=()):
    header = list(model.joint_names) + ["x", "y", "z"]
    if meas.kind == "pose":
        header += ["qx", "qy", "qz", "qw"]
        quat = so3.as_quaternion_xyzw(meas.poses[:, :3, :3])
        data = [list(meas.q[i]) + list(meas.poses[i, :3, 3]) + list(quat[i])
                for i in range(len(meas))]
    else:
        header.append("marker")
        data = [list(meas.q[i]) + list(meas.positions[i])
                + [model.markers[meas.marker[i]].name if meas.marker[i] >= 0 else ""]
                for i in range(len(meas))]
    if meas.sigma_position is not None:
        header.append("sigma_position")
        for i, row in enumerate(data):
            row.append(float(meas.sigma_position[i]))
    return atomic_write_text(path, _csv(header, data), inputs=inputs)


def dump_poses(model, q, path, *, kind="pose", frame="world", inputs=()):
    q = np.atleast_2d(np.asarray(q, float))
    header = list(model.joint_names) + ["x", "y", "z"]
    if kind == "pose":
        T = forward_kinematics(model, q, frame=frame)
        quat = so3.as_quaternion_xyzw(T[:, :3, :3])
        header += ["qx", "qy", "qz", "qw"]
        data = [list(q[i]) + list(T[i, :3, 3]) + list(quat[i]) for i in range(len(q))]
    else:
        P = marker_positions(model, q, frame=frame)
        header.append("marker")
        data = [list(q[i]) + list(P[i, k]) + [m.name]
                for i in range(len(q)) for k, m in enumerate(model.markers)]
    return atomic_write_text(path, _csv(header, data), inputs=inputs)
