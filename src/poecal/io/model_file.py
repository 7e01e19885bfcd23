"""The poecal model file: a POE robot model in YAML (or JSON with the same schema).

Schema (``poecal: 1``)::

    poecal: 1
    name: ABB IRB 120 (nominal)          # optional (default: the file name)
    units: {length: m, angle: rad}       # optional; length m | mm, angle rad | deg
    joints:
      - {name: j1, type: revolute,  axis: [0, 0, 1], point: [0, 0, 0], offset: 0.0,
         limits: [-2.87, 2.87], max_speed: 4.36}   # max_speed optional: rad/s
      - {name: j2, type: prismatic, axis: [0, 1, 0]}
      - {name: j3, type: helical,   axis: [0, 0, 1], point: [0, 0, 0.3], pitch: 0.01}
      - {name: j4, type: revolute,  screw: [0, 0, 1, 0, -0.3, 0]}   # raw (omega, v)
    tool:                                # home pose M of the tool frame, base frame
      position: [0.3, 0, 0.6]
      quaternion: [0, 0, 0, 1]           # x, y, z, w; or rpy: [r, p, y]; or matrix: 3x3;
                                         # none of them = identity rotation
    markers:                             # optional, tool-frame coordinates
      smr1: [0.0, 0.01, 0.05]
      smr2: {position: [0.02, 0.0, 0.05], fixed: true}
      smr3: {position: [-0.02, 0.0, 0.05], normal: [0, 0, 1]}   # normal: optional
    base: {position: [...], quaternion: [...]}   # optional: robot base in measurement frame
    stations:                            # optional: instrument stations (tracker places)
      S1: {position: [0, 0, 0]}          # the reference station: the measurement frame
      S2: {position: [4.5, 2.6, 0.0], matrix: [[-0.5, 0.866, 0], [-0.866, -0.5, 0], [0, 0, 1]]}
    camera: {camera_matrix: {rows: 3, cols: 3, data: [...]}, ...}   # optional (below)
    joint_errors:                        # optional: non-geometric joint errors (below)
      gravity: [0, 0, -9.80665]          # optional (default this): m/s^2, robot base frame
      load_source: urdf                  # optional: none | urdf | user | unit
      loads:                             # optional: the point masses the joints carry
        - {name: link3, mass: 2.5, joint: j3, point: [0.1, 0, 0.4]}
      joints:                            # optional: any subset of the joints, by name
        j2: {compliance: 4.0e-5, harmonics: [1.0e-4, -2.0e-5, 0.0, 3.0e-6]}
        j3: {harmonics: [1.0e-4, 0.0]}   # [a1, b1]: a2 = b2 = 0
    urdf:                                # optional: the URDF the chain was read from
      file: ../ur10.urdf                 # relative to this file's folder, or absolute
      # text: "<robot ...>...</robot>"   # instead of file: the URDF itself (below)
      sha256: 9b1d...                    # of the URDF's bytes when it was read
      base_link: base_link               # the chain's ends
      tip_link: tool0
      marker_links: [smr1, smr2, smr3]   # optional: links fixed to the tip = the markers

Meaning (eq 10 of Okamura & Park): joint ``i`` has the screw
``(omega, -omega x point + pitch * omega)`` (pitch 0 for revolute joints, ``point``
default the origin) or ``(0, axis)`` for a prismatic joint, and
``f(q) = exp([S_1](q_1 + offset_1)) ... exp([S_n](q_n + offset_n)) M``.
``screw: [wx, wy, wz, vx, vy, vz]`` may replace ``axis``/``point``/``pitch``.

``max_speed`` (optional, per joint) is the joint's speed limit, the largest
``|dq/dt|`` of its reading: rad/s for revolute and helical joints, m/s for
prismatic ones (deg/s, mm/s in a deg or mm file), a positive number; without it
the speed is unknown (a URDF's ``<limit velocity>``, 0 there meaning unknown too).
A plan's move times use it (:mod:`poecal.calibration.planning.order`).

A marker given as a mapping takes ``position`` (required), ``fixed`` (true or false,
default false) and ``normal`` (optional): the direction the marker faces in the tool
frame (a reflector's axis, for a tracker's acceptance angle), three finite numbers not
all zero, normalized when read (no unit); without it the direction is unknown.

Units
-----
With ``units: {length: mm, angle: deg}`` these are read in millimetres: ``point``,
``position`` (tool, base, markers), prismatic ``offset`` and ``limits``, the ``v``
part of a revolute/helical ``screw``; and in degrees: revolute/helical ``offset``
and ``limits``, and ``rpy``.  A ``pitch`` is always length per **radian**
(mm/rad in a mm file), like the ``v`` of a screw; a prismatic ``screw``'s ``v`` is
a unit direction and is not scaled.  Axes, quaternions and matrices carry no unit.
In ``joint_errors`` (below) a load ``point`` is a length, and a compliance (per N m,
or per N) and the harmonics are in their joint's unit, like its ``offset``; masses
(kg), gravity (m/s^2), torques (N m) and forces (N) are never scaled.

Joint errors
------------
``joint_errors`` holds a :class:`~poecal.kinematics.joint_errors.JointErrors`: the
joint variable that the geometry sees is
``t_i = q_i + offset_i + compliance_i tau_i(q) + a1_i sin q_i + b1_i cos q_i
+ a2_i sin 2q_i + b2_i cos 2q_i`` (:mod:`poecal.kinematics.joint_errors`), with
``tau_i`` the gravity torque about joint ``i`` (N m; a force in N for a prismatic
joint) of the ``loads``.

* ``gravity``: the gravity vector in the robot base frame (not the measurement
  frame of ``base``), always m/s^2; default ``[0, 0, -9.80665]``.
* ``load_source``: where the loads came from: ``urdf`` (the URDF's ``<inertial>``
  masses, :func:`poecal.io.load_urdf`), ``user`` (a payload, or this file), ``unit``
  (a 1 kg load at the wrist centre standing in for unknown masses: the compliances
  are then per N m of that load), ``none``.  Default ``user`` if ``loads`` are
  given, else ``none``.
* ``loads``: a list of point masses, each with all four keys: ``name`` (text),
  ``mass`` (kg, positive, at most 1e6), ``joint`` (the name of the last joint that
  moves the mass: it and every joint before it carry its weight) and ``point`` (its
  centre of mass in the robot base frame at home, every ``q + offset = 0``; length
  unit).  Default: none (then no joint feels a torque).
* ``joints``: per joint name (any subset; a name not in the chain is an error),
  ``compliance`` (the joint's angle unit per N m: rad/(N m), deg/(N m) in a deg file,
  for revolute and helical joints; m/N, mm/N in a mm file, for prismatic joints) and
  ``harmonics``, the transmission error ``[a1, b1]`` or ``[a1, b1, a2, b2]`` (the
  joint's unit, like ``offset``: rad or deg; m or mm for prismatic joints, which
  poecal's fits give none).  ``sin q`` takes the reading ``q`` in radians whatever
  the file's angle unit.  Everything not given is 0.

:func:`dump_model` writes the section for a model whose ``joint_errors`` is not None
(none without): ``gravity`` and ``load_source`` always, every load, and the joints
with a non-zero compliance or harmonic (two harmonics when ``a2 = b2 = 0``), so an
SI file reads back bit for bit.

Camera
------
``camera`` (optional) holds the intrinsics of the camera of image-point data
(:mod:`poecal.data.kinds.pixel`), in the keys of a ROS camera_info file
(:mod:`poecal.io.camera_file`): ``camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0,
fy, cy, 0, 0, 1]}`` (pixels), ``distortion_model`` (``plumb_bob``,
``rational_polynomial`` or ``equidistant``), ``distortion_coefficients: {rows: 1, cols:
k, data: [...]}`` (OpenCV's order), optional ``image_width`` and ``image_height``
(pixels, both or neither) and ``camera_name``; the units of the file do not apply (pixels
and coefficients have none).  A calibration from pixels writes the camera it used (with
``--refine-intrinsics``, the refined one).  ``--camera CAM.yaml`` replaces it.

Stations
--------
``stations`` maps each instrument station's label (the ``station`` column of a
measurement file, :mod:`poecal.io.measurements_csv`) to its pose: the station's
frame in the measurement frame (the frame ``base`` refers to), a pose like
``base`` (``position`` in the length unit; ``quaternion``, ``rpy`` or
``matrix``, none = identity), so that a reading taken from station ``s`` is
predicted by ``inverse(pose_s) @ base @ f(q)`` (:mod:`poecal.kinematics.stations`).
A calibration on data with a ``station`` column writes every station of the data
(the reference one at the identity), in the order the data first name them;
without the key the model has no stations.  Labels are non-empty text and unique.

Checks
------
``axis`` must be unit within 1e-6 (the message suggests the normalized vector;
it is then normalized exactly), quaternions must have norm 1 within 1e-6,
matrices must be orthonormal within 1e-6 with determinant +1, all numbers finite
and at most 1e9 in magnitude in the file's unit (larger values describe no robot
and would overflow the kinematics; an integer of hundreds of digits is refused
the same way), joint limits at most 1e6 (rad or m, the largest joint reading a
measurement may hold; leave ``limits`` out for an unlimited joint).
Unknown keys are errors (a typo must not be ignored silently), and so is a key
given twice in one mapping (``smr1`` twice under ``markers``, at any level; YAML
merge keys ``<<`` are overrides, not duplicates).  Joint names must be unique and
must not be read by a measurement file as another column (``x``, ``qx``,
``marker``, ``time``, ... or ``q2`` for the first joint: :mod:`poecal.io.names`);
joint and marker names must not begin or end with spaces (a measurement file's
cells are read stripped, so ``" smr2"`` could never match; it is refused, not
stripped).  Every problem is a :class:`poecal.errors.ModelError` ``"<file>:
<field>: <problem>"`` (``"<file>: line <k>: <problem>"`` for the YAML or JSON
syntax, a duplicate key, an integer too long to read; nesting too deep to parse
names the file).

Reading: the file is UTF-8, a byte order mark is ignored (JSON too).  YAML floats
follow YAML 1.2 as well as 1.1: an exponent needs neither a decimal point nor a
sign (``89e-3``, ``1E5``, ``+1e-3``, ``4.0e-5``); ``.nan`` and ``.inf`` are read,
then refused as not finite.  A number in quotes is text, and an error.

``urdf`` records where a model read from a URDF came from, so that writing the model
(say, after calibration) as a ``.urdf`` gives that URDF with only the chain's joint
origins changed (:func:`poecal.io.dump_urdf`); the write checks ``sha256`` against the
file.  It is written by :func:`dump_model` for such models and kept through calibration.
A model file remembers its chain: its joints and markers are the chain, so commands on
it take no ``--base-link``/``--tip-link``/``--marker-links``; ``urdf.base_link``,
``urdf.tip_link`` and ``urdf.marker_links`` say which links of the URDF the chain's ends
and the markers are, so that writing the model as a ``.urdf`` needs no options either
(the URDF written stores them in its ``<poecal_chain>`` element,
:mod:`poecal.io.urdf_stored_chain`).
A URDF that was not read from a file -- standard input (``-``), a pipe
(``<(cat robot.urdf)``, a FIFO), URDF text given to :func:`poecal.io.load_urdf`, an
expanded ``.xacro`` -- has no path to record: its UTF-8 text is stored instead, as
``text`` (exactly one of ``file`` and ``text``; ``sha256`` must be that of the text,
so an edited text is an error).  A URDF that is not UTF-8 is not stored, and the
model file then has no ``urdf`` section.

A file whose top-level key is ``dh: 1`` is a DH table (:mod:`poecal.io.dh`), read by
:func:`poecal.io.load_dh` or, whatever the format, :func:`poecal.load_any_model`.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from poecal.errors import DataError, ModelError
from poecal.io._joint_errors_spec import joint_errors_from_spec, joint_errors_to_spec
from poecal.io._schema import (
    Reader,
    Units,
    floats,
    markers_from_spec,
    markers_to_spec,
    max_speed_from_spec,
    pose_to_spec,
    read_document,
    write_document,
)
from poecal.io._urdf_source_spec import urdf_from_spec, urdf_text, urdf_to_spec
from poecal.io.camera_file import camera_from_dict, camera_yaml
from poecal.io.names import joint_name_problem
from poecal.kinematics.camera import Camera
from poecal.kinematics.checks import require_model, require_path
from poecal.kinematics.model import Joint, RobotModel, Station

__all__ = ["load_model", "dump_model", "model_from_dict", "model_to_dict", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_TOP_KEYS = ("poecal", "name", "units", "joints", "tool", "markers", "base", "stations",
             "joint_errors", "urdf", "camera")
_URDF_KEYS = ("file", "sha256", "base_link", "tip_link", "marker_links")
_JOINT_KEYS = ("name", "type", "axis", "point", "pitch", "screw", "offset", "limits",
               "max_speed")
_TYPES = ("revolute", "prismatic", "helical")


def load_model(path: str | os.PathLike) -> RobotModel:
    """Read a poecal model file (``poecal: 1``, YAML or JSON).

    Parameters
    ----------
    path : path-like
        ``.yaml``/``.yml`` (YAML) or ``.json`` (JSON).

    Returns
    -------
    RobotModel

    Raises
    ------
    ModelError
        One line naming the file, the field and the problem.  A DH table file
        (``dh: 1``) is refused with a pointer to :func:`poecal.load_any_model`,
        which reads every model format.
    """
    return model_from_dict(read_document(path), source=os.fspath(path),
                           default_name=Path(path).stem)


def is_dh_document(doc: Any) -> bool:
    """True for a parsed ``dh: 1`` table (see :mod:`poecal.io.dh`), not a ``poecal: 1`` model."""
    return isinstance(doc, Mapping) and "dh" in doc and "poecal" not in doc


def dump_model(model: RobotModel, path: str | os.PathLike, *,
               units: Mapping[str, str] | None = None,
               inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write ``model`` to ``path`` (JSON if it ends in ``.json``, else YAML), atomically.

    Parameters
    ----------
    units : mapping, optional
        ``{"length": "mm", "angle": "deg"}`` to write in those units; SI by default.
        Only SI files round-trip bit for bit.
    inputs : iterable of path-like
        Files the model came from; overwriting one is refused (OutputError), and so is
        overwriting the URDF the model refers to (``model.urdf.path``, its ``urdf.file``).
    """
    require_path(path)
    require_model(model)
    if model.urdf is not None and model.urdf.path is not None:
        inputs = [*inputs, model.urdf.path]
    return write_document(model_to_dict(model, units=units, folder=Path(path).parent), path,
                          inputs=inputs)


# -- dict <-> model ---------------------------------------------------------------------
def model_from_dict(doc: Any, *, source: str = "<model>", default_name: str = "robot"
                    ) -> RobotModel:
    """Build a :class:`RobotModel` from the parsed document (see the module docstring)."""
    r = Reader(source)
    d = r.mapping(doc, None)
    if is_dh_document(d):
        raise r.error("this is a DH table (dh: 1), not a poecal model; read it with "
                      "poecal.load_any_model or poecal.io.load_dh", None)
    r.keys(d, None, required=("poecal", "joints", "tool"), optional=_TOP_KEYS)
    if d["poecal"] != FORMAT_VERSION or isinstance(d["poecal"], bool):
        raise r.error(f"unsupported format version {d['poecal']!r}; this poecal reads "
                      f"version {FORMAT_VERSION}", "poecal")
    name = r.string(d["name"], "name") if "name" in d else default_name
    units = r.units(d.get("units"))
    joints_doc = d["joints"]
    if not isinstance(joints_doc, list) or not joints_doc:
        raise r.error("expected a non-empty list of joints", "joints")
    joints = tuple(_joint_from_spec(r, j, f"joints[{i}]", units)
                   for i, j in enumerate(joints_doc))
    names = [j.name for j in joints]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise r.error(f"duplicate joint name {n!r} (also joints[{names.index(n)}])",
                          f"joints[{i}].name")
        problem = joint_name_problem(n, i)
        if problem:
            raise r.error(problem, f"joints[{i}].name")
    home = r.pose(d["tool"], "tool", units)
    base = r.pose(d["base"], "base", units) if "base" in d else np.eye(4)
    markers = markers_from_spec(r, d.get("markers"), units)
    stations = _stations_from_spec(r, d["stations"], units) if "stations" in d else ()
    urdf = urdf_from_spec(r, d["urdf"], source) if "urdf" in d else None
    errors = (joint_errors_from_spec(r, d["joint_errors"], joints, units)
              if "joint_errors" in d else None)
    camera = _camera_from_spec(d["camera"], source) if "camera" in d else None
    try:
        return RobotModel(joints, home, name=name, markers=markers, base=base, urdf=urdf,
                          joint_errors=errors, stations=stations, camera=camera)
    except ModelError as e:  # should not happen after the checks above
        raise ModelError(e.message, source=source, where=e.where) from None


def _camera_from_spec(spec: Any, source: str) -> Camera:
    """The ``camera`` section: a camera_info mapping (:mod:`poecal.io.camera_file`), its
    problems a ModelError naming ``camera.<field>``."""
    try:
        return camera_from_dict(spec, source=source)
    except DataError as e:
        raise ModelError(e.message, source=source,
                         where="camera" + (f".{e.where}" if e.where else "")) from None


def _camera_to_spec(camera: Camera) -> dict[str, Any]:
    """The ``camera`` section of ``camera``: its camera_info keys but the two matrices
    poecal does not read (rectification, projection)."""
    doc = yaml.safe_load(camera_yaml(camera))
    for key in ("rectification_matrix", "projection_matrix"):
        del doc[key]
    return doc


def _stations_from_spec(r: Reader, spec: Any, units: Units) -> tuple[Station, ...]:
    d = r.mapping(spec, "stations")
    out = []
    for label, pose in d.items():
        where = f"stations.{label}"
        if not isinstance(label, str) or not label.strip():
            raise r.error(f"a station label must be non-empty text, got {label!r}", "stations")
        out.append(Station(label, r.pose(pose, where, units)))
    return tuple(out)


def _joint_from_spec(r: Reader, spec: Any, where: str, units: Units) -> Joint:
    d = r.mapping(spec, where)
    r.keys(d, where, required=("name", "type"), optional=_JOINT_KEYS)
    name = r.string(d["name"], f"{where}.name")
    jtype = d["type"]
    if jtype not in _TYPES:
        raise r.error(f"unknown joint type {jtype!r}; expected one of {', '.join(_TYPES)}",
                      f"{where}.type")
    rotational = jtype != "prismatic"
    scale = functools.partial(units.to_si, prismatic=not rotational)
    offset = scale(r.number(d["offset"], f"{where}.offset")) if "offset" in d else 0.0
    limits = r.limits(d["limits"], f"{where}.limits", scale) if "limits" in d else None
    speed = max_speed_from_spec(r, d, f"{where}.max_speed", scale)

    if "screw" in d:
        for k in ("axis", "point", "pitch"):
            if k in d:
                raise r.error(f"give either screw or axis/point/pitch, not both ({k!r} found)",
                              f"{where}.{k}")
        s = r.vector(d["screw"], 6, f"{where}.screw")
        if rotational:
            s[3:] = units.to_length(s[3:])
        try:
            return Joint(name, jtype, s, offset, limits, speed)
        except ModelError as e:
            raise r.error(e.message, f"{where}.screw") from None

    if "axis" not in d:
        raise r.error("missing required key 'axis' (or give 'screw')", f"{where}.axis")
    axis = r.unit_vector(d["axis"], f"{where}.axis")
    if jtype == "prismatic":
        for k in ("point", "pitch"):
            if k in d:
                raise r.error(f"a prismatic joint has no {k}", f"{where}.{k}")
        return Joint.prismatic(name, axis, offset=offset, limits=limits, normalize=True,
                               max_speed=speed)
    point = (units.to_length(r.vector(d["point"], 3, f"{where}.point")) if "point" in d
             else np.zeros(3))
    if jtype == "revolute":
        if "pitch" in d:
            raise r.error("a revolute joint has no pitch; use type: helical", f"{where}.pitch")
        return Joint.revolute(name, axis, point, offset=offset, limits=limits, normalize=True,
                              max_speed=speed)
    if "pitch" not in d:
        raise r.error("missing required key 'pitch' for a helical joint", f"{where}.pitch")
    pitch = float(units.to_length(r.number(d["pitch"], f"{where}.pitch")))
    return Joint.helical(name, axis, point, pitch=pitch, offset=offset, limits=limits,
                         normalize=True, max_speed=speed)



def model_to_dict(model: RobotModel, *, units: Mapping[str, str] | None = None,
                  folder: str | os.PathLike | None = None) -> dict[str, Any]:
    """The model as a plain dict of the file schema (floats, lists, strings).

    ``folder``: where the document will live; a URDF source's path is written relative
    to it (absolute without it).

    Joints are written as ``axis``/``point`` (/``pitch``) when that reproduces the
    screw bit for bit, otherwise as ``screw`` (lossless in SI).  The tool and base
    rotations are written as matrices (a quaternion would round off).  Joint errors
    are written when ``model.joint_errors`` is not None (module docstring).
    """
    u = Reader("<units>").units(dict(units)) if units is not None else Units()
    out: dict[str, Any] = {"poecal": FORMAT_VERSION, "name": model.name}
    if not u.is_si:
        out["units"] = u.as_dict()
    out["joints"] = [_joint_to_spec(j, u) for j in model.joints]
    out["tool"] = pose_to_spec(model.home, u)
    if model.markers:
        out["markers"] = markers_to_spec(model.markers, u)
    if not np.array_equal(model.base, np.eye(4)):
        out["base"] = pose_to_spec(model.base, u)
    if model.stations:
        out["stations"] = {st.name: pose_to_spec(st.pose, u) for st in model.stations}
    if model.joint_errors is not None:
        out["joint_errors"] = joint_errors_to_spec(model.joint_errors, model.joints, u)
    if model.camera is not None:
        out["camera"] = _camera_to_spec(model.camera)
    if model.urdf is not None and (model.urdf.path is not None or urdf_text(model.urdf)):
        out["urdf"] = urdf_to_spec(model.urdf, None if folder is None else Path(folder))
    return out


def _joint_to_spec(j: Joint, u: Units) -> dict[str, Any]:
    rotational = j.type != "prismatic"
    to_file = functools.partial(u.from_si, prismatic=not rotational)
    spec: dict[str, Any] = {"name": j.name, "type": j.type}
    spec["axis"] = floats(j.axis)
    if rotational and np.any(j.point != 0):
        spec["point"] = floats(u.from_length(j.point))
    if j.type == "helical":
        spec["pitch"] = float(u.from_length(j.pitch))
    if u.is_si:
        rebuilt = _joint_from_spec(Reader("<check>"), spec, "joint", u)
        if not np.array_equal(rebuilt.screw, j.screw):
            spec = {"name": j.name, "type": j.type, "screw": floats(j.screw)}
    if j.offset != 0.0:
        spec["offset"] = to_file(j.offset)
    if j.limits is not None:
        spec["limits"] = [to_file(j.limits[0]), to_file(j.limits[1])]
    if j.max_speed is not None:
        spec["max_speed"] = to_file(j.max_speed)
    return spec
