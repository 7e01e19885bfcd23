"""What a controller or driver can take of a calibration: joint offsets with base and tool
frames, and the Universal Robots kinematics file.

Controller offsets (``poecal convert CAL OUT --to offsets --nominal NOMINAL``)
----------------------------------------------------------------------------
Most controllers keep their nominal kinematics and accept only joint zero offsets
and base and tool frames.  :func:`controller_offsets` fits exactly those to the
calibrated model: the calibrated model's noise-free poses at a set of configurations
(the calibration data's, or random ones within the limits) are the data of a
calibration of NOMINAL with the ``offsets+base+tool`` parameter set.  What that
restricted model misses is what the controller cannot absorb; the file says how
much.  The file (YAML, ``poecal_offsets: 1``)::

    poecal_offsets: 1
    model: UR10 calibrated          # the calibrated model's name
    nominal: UR10                   # the controller's (nominal) model
    joints:                         # one per joint, in order
      - {name: shoulder_pan, type: revolute, offset: 1.2e-4, offset_deg: 0.00688}
    base:                           # the robot base frame in the measurement frame
      position_mm: [x, y, z]
      rpy_deg: [roll, pitch, yaw]   # R = Rz(yaw) Ry(pitch) Rx(roll), as in URDF
      quaternion_xyzw: [x, y, z, w]
    tool:                           # the tool frame to use, in the nominal tool frame
      position_mm: [...]            # (M_new = M_nominal @ tool)
      rpy_deg: [...]
      quaternion_xyzw: [...]
    accuracy:                       # against the calibrated model
      configurations: 2000
      nominal: {position_rms_mm: ., position_max_mm: ., rotation_rms_mrad: ., rotation_max_mrad: .}
      offsets: {position_rms_mm: ., position_max_mm: ., rotation_rms_mrad: ., rotation_max_mrad: .}
      kept_percent: 63.2            # 100 (1 - offsets position RMS / nominal position RMS)

``offset`` (rad; m for a prismatic joint) is added to the joint reading before the
nominal kinematics (``q_model = q_reading + offset``); ``offset_deg`` is the same for a
revolute joint, in degrees.  Lengths in mm and angles in degrees or mrad as the keys say.

Universal Robots kinematics (``--to ur-kinematics``)
---------------------------------------------------
The ``kinematics_parameters_file`` of ``ur_description`` (the format the
``ur_calibration`` tool writes): for each joint, the ``origin`` of the joint in the
parent link (``x, y, z`` in metres, ``roll, pitch, yaw`` in radians, URDF order),
with ``base_link -> base_link_inertia`` (a fixed turn of pi about z), joints about
their local z axes, and ``wrist_3_link -> flange -> tool0`` fixed (together the
identity)::

    kinematics:
      shoulder: {x: 0.0, y: 0.0, z: 0.1273, roll: 0.0, pitch: 0.0, yaw: 0.0}
      upper_arm: {...}
      forearm: {...}
      wrist_1: {...}
      wrist_2: {...}
      wrist_3: {...}
      hash: poecal_1a2b3c4d5e6f7a8b

The model's base frame is taken as ``ur_description``'s ``base_link`` (which it is when
the model came from a ``ur_description`` URDF); its six joints are shoulder pan, shoulder
lift, elbow, wrist 1, 2, 3.  A URDF-sourced model keeps its link frames (moved onto
the calibrated axes, so meshes stay where they belong); otherwise each link frame is
the previous one turned least onto the next axis.  The file cannot move ``tool0`` off
the last axis: the calibrated tool frame's remaining offset is written in the header
comment as the TCP to set on the controller (``x, y, z`` m and rotation vector
``rx, ry, rz`` rad, in ``tool0``).  ``hash`` identifies these parameters; the UR driver
warns that it does not match the robot's factory calibration, which is expected.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poecal import io
from poecal.calibration.fit.calibrate import calibrate
from poecal.calibration.identifiability.analysis import expected_rank
from poecal.calibration.identification.spec import ParameterSpec
from poecal.data.measurements import Measurements
from poecal.errors import IdentifiabilityError, ModelError
from poecal.io.urdf_writer import moving_link_frames
from poecal.kinematics.checks import require_path
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.frames import onto_axis
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations
from poecal.lie import se3, so3
from poecal.numbers import short_quantity

__all__ = ["OffsetsExport", "controller_offsets", "dump_offsets", "UrKinematics",
           "ur_kinematics", "dump_ur_kinematics", "pose_deviation", "UR_KEYS"]

UR_KEYS = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
_Z = np.array([0.0, 0.0, 1.0])
_BASE_INERTIA = se3.from_rotation_translation(so3.exp(np.array([0.0, 0.0, np.pi])), np.zeros(3))


def pose_deviation(a: RobotModel, b: RobotModel, q: np.ndarray, frame: str = "world"
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and rotation (rad) distance of ``a``'s tool pose from ``b``'s at ``q``."""
    return se3.distance(forward_kinematics(a, q, frame=frame),
                        forward_kinematics(b, q, frame=frame))


def _stats(pos: np.ndarray, rot: np.ndarray) -> dict:
    return {"position_rms_mm": float(np.sqrt(np.mean(pos**2)) * 1e3),
            "position_max_mm": float(pos.max() * 1e3),
            "rotation_rms_mrad": float(np.sqrt(np.mean(rot**2)) * 1e3),
            "rotation_max_mrad": float(rot.max() * 1e3)}


@dataclass(frozen=True, eq=False)
class OffsetsExport:
    """Joint offsets, base and tool frames for a controller (module docstring).

    Attributes
    ----------
    model : RobotModel
        NOMINAL with the fitted offsets, base and tool: what the controller will do.
    nominal, calibrated : RobotModel
    offsets : ndarray, shape (n,)
        To add to the readings (rad; m for prismatic joints).
    base : ndarray, shape (4, 4)
        The robot base frame in the measurement frame.
    tool : ndarray, shape (4, 4)
        The tool frame correction in the nominal tool frame.
    accuracy : dict
        ``configurations``, ``nominal`` and ``offsets`` error statistics against the
        calibrated model, ``kept_percent``.
    """

    model: RobotModel
    nominal: RobotModel
    calibrated: RobotModel
    offsets: np.ndarray
    base: np.ndarray
    tool: np.ndarray
    accuracy: dict


def controller_offsets(calibrated: RobotModel, nominal: RobotModel,
                       q: np.ndarray | None = None, *, n: int = 2000) -> OffsetsExport:
    """Fit ``nominal``'s joint offsets, base and tool frame to ``calibrated`` (see above).

    ``q``: the configurations to fit and judge on (default ``n`` random ones within
    the limits, seeded); too few distinct ones for the fit are an IdentifiabilityError
    (``where="configurations"``) before any work.
    """
    if nominal.n_joints != calibrated.n_joints or nominal.joint_types != calibrated.joint_types:
        raise ModelError(f"the nominal model's joints ({', '.join(nominal.joint_names)}) do not "
                         f"match the calibrated model's ({', '.join(calibrated.joint_names)})",
                         source=nominal.name)
    if q is None:
        q = random_configurations(calibrated, n, np.random.default_rng(0), margin=0.05)
    q = np.unique(np.asarray(q, dtype=float), axis=0)
    meas = Measurements.from_poses(q, forward_kinematics(calibrated, q, frame="world"))
    need = expected_rank(nominal, meas, ParameterSpec.named("offsets+base+tool"))
    if meas.n_residuals < need:
        k = len(q)
        raise IdentifiabilityError(
            f"{k} distinct configuration{'s give' if k != 1 else ' gives'} {meas.n_residuals} pose "
            f"equations, fewer than the {need} parameters the offsets fit determines (joint "
            f"offsets, base and tool frames): give at least {-(-need // 6)} distinct "
            "configurations", where="configurations")
    fit = calibrate(nominal, meas, parameters="offsets+base+tool", register=True, check_fit=False,
                    max_iterations=100).model
    nom = _stats(*pose_deviation(nominal, calibrated, q))
    off = _stats(*pose_deviation(fit, calibrated, q))
    kept = 100.0 * (1.0 - off["position_rms_mm"] / nom["position_rms_mm"]) \
        if nom["position_rms_mm"] > 0 else 100.0
    return OffsetsExport(model=fit, nominal=nominal, calibrated=calibrated,
                         offsets=fit.offsets - nominal.offsets, base=np.array(fit.base),
                         tool=se3.inverse(nominal.home) @ fit.home,
                         accuracy={"configurations": int(len(q)), "nominal": nom,
                                   "offsets": off, "kept_percent": kept})


def _pose_doc(T: np.ndarray) -> dict:
    return {"position_mm": [float(x) * 1e3 + 0.0 for x in T[:3, 3]],
            "rpy_deg": [float(np.rad2deg(x)) + 0.0 for x in so3.as_rpy_radians(T[:3, :3])],
            "quaternion_xyzw": [float(x) + 0.0 for x in so3.as_quaternion_xyzw(T[:3, :3])]}


def dump_offsets(export: OffsetsExport, path: str | os.PathLike, *,
                 inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write an :class:`OffsetsExport` (format in the module docstring) atomically."""
    require_path(path)
    joints = []
    for j, o in zip(export.nominal.joints, export.offsets):
        row = {"name": j.name, "type": j.type, "offset": float(o) + 0.0}
        if j.type != "prismatic":
            row["offset_deg"] = float(np.rad2deg(o)) + 0.0
        joints.append(row)
    doc = {"poecal_offsets": 1, "model": export.calibrated.name, "nominal": export.nominal.name,
           "joints": joints, "base": _pose_doc(export.base), "tool": _pose_doc(export.tool),
           "accuracy": export.accuracy}
    return io.write_document(doc, path, inputs=inputs)


@dataclass(frozen=True, eq=False)
class UrKinematics:
    """The ``ur_description`` kinematics of a calibrated 6R model (module docstring).

    Attributes
    ----------
    origins : tuple of ndarray (4, 4)
        Each joint's origin in its parent link.
    tcp : ndarray, shape (4, 4)
        The calibrated tool frame in the file's ``tool0``: set it as the TCP.
    kinematics : dict
        The ``kinematics:`` mapping of the file.
    """

    origins: tuple[np.ndarray, ...]
    tcp: np.ndarray
    kinematics: dict

    def tool0(self, q: np.ndarray) -> np.ndarray:
        """``base_link -> tool0`` of the file's chain at readings ``q`` (N, 6), (N, 4, 4)."""
        T = np.broadcast_to(_BASE_INERTIA, (len(q), 4, 4))
        for k, O in enumerate(self.origins):
            T = T @ O @ se3.exp(np.outer(q[:, k], [0, 0, 1, 0, 0, 0]))
        return T


def ur_kinematics(model: RobotModel) -> UrKinematics:
    """The ``ur_description`` kinematics parameters of a 6R model (module docstring)."""
    if model.n_joints != 6 or any(j.type != "revolute" for j in model.joints):
        raise ModelError("the UR kinematics file describes 6 revolute joints; the model has "
                         f"{', '.join(model.joint_types)}", source=model.name)
    m = model.with_offsets_folded()
    if model.urdf is not None:  # its link frames, turned (if need be) so z is the axis
        frames = [onto_axis(F, _Z, j.axis, j.point)
                  for F, j in zip(moving_link_frames(model), m.joints)]
    else:
        frames, prev = [], _BASE_INERTIA
        for j in m.joints:
            frames.append(onto_axis(prev, _Z, j.axis, j.point))
            prev = frames[-1]
    frames[-1] = onto_axis(m.home, _Z, m.joints[-1].axis, m.joints[-1].point)  # nearest tool0
    parents = [_BASE_INERTIA] + frames[:-1]
    origins = tuple(se3.inverse(P) @ C for P, C in zip(parents, frames))
    kin: dict = {}
    for key, O in zip(UR_KEYS, origins):
        rpy = so3.as_rpy_radians(O[:3, :3])
        kin[key] = {k: float(v) + 0.0 for k, v in zip(("x", "y", "z", "roll", "pitch", "yaw"),
                                                       [*O[:3, 3], *rpy])}
    digest = hashlib.sha256(repr(sorted((k, sorted(v.items())) for k, v in kin.items()))
                            .encode()).hexdigest()[:16]
    kin["hash"] = f"poecal_{digest}"
    return UrKinematics(origins=origins, tcp=se3.inverse(frames[-1]) @ m.home, kinematics=kin)


def dump_ur_kinematics(model: RobotModel, path: str | os.PathLike, *,
                       inputs: Iterable[str | os.PathLike] = ()) -> tuple[Path, UrKinematics]:
    """Write :func:`ur_kinematics` of ``model`` (with a header comment) atomically."""
    require_path(path)
    import yaml

    uk = ur_kinematics(model)
    tcp_p = uk.tcp[:3, 3]
    tcp_r = so3.log(uk.tcp[:3, :3])
    stamp = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    head = [
        f"poecal: calibrated kinematics of {model.name!r} for ur_description "
        f"(kinematics_parameters_file), {stamp}",
        "chain: base_link -> base_link_inertia (rpy 0 0 pi) -> shoulder ... wrist_3 -> "
        "wrist_3_link = tool0",
        f"tool: the calibrated tool frame is {short_quantity(np.linalg.norm(tcp_p), 'mm', 4)} "
        f"and {short_quantity(np.linalg.norm(tcp_r), 'mrad', 4)} from this file's tool0; set "
        "the TCP to",
        "  x y z (m) rx ry rz (rad) = " + " ".join(f"{v:.9g}" for v in (*tcp_p, *tcp_r)),
    ]
    text = "".join(f"# {line}\n" for line in head) + yaml.safe_dump(
        {"kinematics": uk.kinematics}, sort_keys=False, default_flow_style=False)
    return io.atomic_write_text(path, text, inputs=inputs), uk
