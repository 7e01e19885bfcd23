"""Camera files: a camera's intrinsics as ROS and OpenCV write them.

:func:`load_camera` reads three formats, told apart by their content (not the file's
extension), into a :class:`~poecal.kinematics.camera.Camera`:

**ROS camera_info YAML** (what ``camera_calibration`` saves as ``ost.yaml``, and what
``camera_info_manager`` loads)::

    image_width: 1280                 # pixels; optional, but both or neither
    image_height: 720
    camera_name: wrist_camera         # optional: the Camera's name, the text as written
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}   # pixels
    distortion_model: plumb_bob       # plumb_bob, rational_polynomial or equidistant
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}    # no unit
    rectification_matrix: {rows: 3, cols: 3, data: [...]}    # ignored
    projection_matrix: {rows: 3, cols: 4, data: [...]}       # ignored

(``camera_calibration`` writes each matrix as a block, ``rows:``, ``cols:`` and ``data:``
on lines of their own; any YAML layout reads the same.)  ``camera_matrix`` and
``distortion_coefficients`` are required; ``data`` must hold ``rows x cols`` numbers, row
by row.  The camera matrix is in pixels, in OpenCV's pixel coordinates (the centre of the
top-left pixel is (0, 0)), and must be exactly ``[fx, 0, cx, 0, fy, cy, 0, 0, 1]``: a skew
``K[0][1]`` is refused, since OpenCV's projections ignore it (and so would poecal's).
The rectification and projection matrices describe a stereo pair's rectified images,
which poecal does not use: they are not read.  The coefficients are in OpenCV's order,
k1 k2 p1 p2 [k3] for ``plumb_bob``, k1 k2 p1 p2 k3 k4 k5 k6 [s1 s2 s3 s4] for
``rational_polynomial``, k1 k2 k3 k4 for ``equidistant`` (``cv2.fisheye``'s model;
``fisheye`` is read as ``equidistant``), a row or a column; none (``cols: 0, data: []``)
is a lens without distortion.  Without ``distortion_model`` (older ROS files) the count
decides: 4 or 5 coefficients are ``plumb_bob``, 8 or 12 ``rational_polynomial``.
OpenCV's 14-coefficient tilted-sensor model is not supported.

**OpenCV FileStorage YAML, XML or JSON** (``cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)``
after ``cv2.calibrateCamera``): a YAML file that starts with ``%YAML:1.0`` (OpenCV 4) or
``%YAML 1.2`` (OpenCV 5), its matrices tagged ``!!opencv-matrix`` (``rows``, ``cols``,
``dt``, ``data``); an XML file ``<opencv_storage>`` whose matrices are elements such as
``<camera_matrix type_id="opencv-matrix">`` holding ``<rows>``, ``<cols>``, ``<dt>`` and
``<data>`` (the numbers separated by white space), other values the text of an element
(OpenCV's quotes around text with spaces removed); or the JSON (``"type_id":
"opencv-matrix"``).  The camera matrix is the key ``camera_matrix`` (also
``cameraMatrix`` or ``K``), the coefficients ``distortion_coefficients`` (also
``dist_coeffs``, ``distCoeffs`` or ``D``), the image size ``image_width`` and
``image_height`` (also ``width``, ``height``), and ``distortion_model`` and
``camera_name`` as in the ROS file.  ``dt`` (the element type) is not needed: the
numbers are read as written.  The model is the count's (above) unless
``distortion_model`` says ``equidistant`` or ``fisheye`` (``cv2.fisheye.calibrate``
results: 4 coefficients are otherwise plumb_bob's k1 k2 p1 p2).

Other keys (the calibration time, the board, per-view errors and extrinsics that
OpenCV's calibration sample saves) are ignored, except one that looks like a misspelt
key the file lacks (``distortion_coefficents``), which is an error.  Every problem is a
one-line :class:`~poecal.errors.DataError` naming the file and the field (``cam.yaml:
camera_matrix: expected 3x3 (9 numbers), got 8``).

:func:`dump_camera` writes the ROS format, as ``camera_calibration`` does (the keys in its
order, the rectification matrix the identity, the projection matrix ``[K | 0]``; the
image size and the name only when the camera has them, though ROS's own readers expect
both),
every number the shortest text that reads back to the same double, so :func:`load_camera`
gives the same camera back.
"""

from __future__ import annotations

import codecs
import difflib
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from poecal.errors import DataError, ModelError
from poecal.io._parse import OpencvMatrix, parse_json, parse_yaml, yaml_dumper
from poecal.io._schema import Reader, read_text
from poecal.io.atomic import atomic_write_text
from poecal.io.source import Source, read_bytes
from poecal.kinematics.camera import DISTORTION_MODELS, Camera
from poecal.kinematics.checks import require_path, require_type

__all__ = ["load_camera", "dump_camera", "camera_from_dict", "camera_yaml"]

#: Each field and the keys it is read from (the first is the ROS name, the one written).
FIELDS = {
    "camera_matrix": ("camera_matrix", "cameraMatrix", "K"),
    "distortion_coefficients": ("distortion_coefficients", "dist_coeffs", "distCoeffs", "D"),
    "distortion_model": ("distortion_model",),
    "image_width": ("image_width", "width"),
    "image_height": ("image_height", "height"),
    "camera_name": ("camera_name",),
}
#: Keys of the ROS format that are read and ignored.
IGNORED = ("rectification_matrix", "projection_matrix")
#: What ``distortion_model`` may say (``fisheye``: OpenCV's name for equidistant).
MODEL_NAMES = {**{m: m for m in DISTORTION_MODELS}, "fisheye": "equidistant"}
_WHAT = "a camera file (ROS camera_info YAML, or OpenCV FileStorage YAML, XML or JSON)"
_SIZE_KEYS = FIELDS["image_width"] + FIELDS["image_height"]


class _CameraReader(Reader):
    """The schema's field checks, failing with DataError (a camera file is data)."""

    def error(self, message: str, where: str | None) -> DataError:
        return DataError(message, source=self.source, where=where)


# -- reading -----------------------------------------------------------------------------
def load_camera(path: str | os.PathLike) -> Camera:
    """The camera of a ROS camera_info YAML file or an OpenCV FileStorage YAML, XML or JSON
    file (module docstring); every problem a one-line DataError naming the file and field.

    ``path`` may be a :class:`~poecal.io.source.Source` (read once, not reopened)."""
    require_path(path)
    source = os.fspath(path)
    data = read_bytes(path, DataError, what=_WHAT)
    body = data[len(codecs.BOM_UTF8):] if data.startswith(codecs.BOM_UTF8) else data
    if not body.strip():
        raise DataError("file is empty", source=source)
    if body.lstrip().startswith(b"<"):
        return camera_from_dict(_xml_document(body, source), source=source)
    text = read_text(Source(source, data), DataError, what=_WHAT).lstrip("\ufeff")
    try:
        doc = (parse_json(text, source) if text.lstrip().startswith("{")
               else parse_yaml(text, source, opencv=True))
    except ModelError as e:
        raise DataError(e.message, source=e.source, where=e.where) from None
    if isinstance(doc, Mapping) and "camera_name" in doc and doc["camera_name"] is not None \
            and not isinstance(doc["camera_name"], str):
        doc = {**doc, "camera_name": _raw_scalar(text, "camera_name", doc["camera_name"])}
    return camera_from_dict(doc, source=source)


def _raw_scalar(text: str, key: str, value: Any) -> Any:
    """The text of ``key: value`` as written, for a name YAML read as something else
    (``camera_name: 0012`` is the integer 12 to YAML, the name ``0012`` to ROS)."""
    m = re.search(rf"^{re.escape(key)}:[ \t]*([^\s#'\"\[{{][^#\n]*?)[ \t]*(?:#.*)?$", text,
                  re.MULTILINE)
    return m.group(1) if m and not isinstance(value, (list, dict)) else value


def camera_from_dict(doc: Any, *, source: str = "<camera>") -> Camera:
    """The camera of a parsed camera file (either format of the module docstring; a matrix
    a mapping of ``rows``, ``cols`` and ``data``, tagged or not)."""
    r = _CameraReader(source)
    d = r.mapping(doc, None)
    keys = {field: _key(r, d, field) for field in FIELDS}
    _misspelt(r, d, {f for f, k in keys.items() if k is None})
    if keys["camera_matrix"] is None:
        raise r.error("missing required key 'camera_matrix' (or cameraMatrix, K): the 3x3 "
                      "matrix [fx, 0, cx, 0, fy, cy, 0, 0, 1]", "camera_matrix")
    if keys["distortion_coefficients"] is None:
        raise r.error("missing required key 'distortion_coefficients' (or dist_coeffs, "
                      "distCoeffs, D); write cols: 0, data: [] for a lens without "
                      "distortion", "distortion_coefficients")
    kw = _camera_matrix(r, d[keys["camera_matrix"]], keys["camera_matrix"])
    where = keys["distortion_coefficients"]
    coefficients = _distortion(r, d[where], where)
    model = _model(r, d, keys["distortion_model"], coefficients, where)
    _checked(r, where, lambda: Camera(1.0, 1.0, 0.0, 0.0, model, coefficients))
    width, height = _image_size(r, d, keys["image_width"], keys["image_height"])
    name = d.get(keys["camera_name"]) if keys["camera_name"] else None
    if name is not None and not isinstance(name, str):
        raise r.error(f"expected text, got {name!r}", keys["camera_name"])
    return _checked(r, keys["image_width"] or "image_width", lambda: Camera(
        **kw, distortion_model=model, distortion=coefficients, width=width, height=height,
        name=name))


def _key(r: _CameraReader, d: Mapping, field: str) -> str | None:
    """Which of the field's keys the file uses (None: none); two of them is an error."""
    given = [k for k in FIELDS[field] if k in d]
    if len(given) > 1:
        raise r.error(f"give one of {' and '.join(given)}, not both", given[1])
    return given[0] if given else None


def _misspelt(r: _CameraReader, d: Mapping, missing: set[str]) -> None:
    """An unknown key that looks like a key of a field the file lacks is an error (its
    value would be ignored)."""
    wanted = {k: f for f in missing for k in FIELDS[f]}
    known = {k for ks in FIELDS.values() for k in ks} | set(IGNORED)
    for key in d:
        if not isinstance(key, str) or key in known:
            continue
        close = difflib.get_close_matches(key, list(wanted), n=1, cutoff=0.8)
        if close:
            raise r.error(f"unknown key {key!r} (did you mean {close[0]!r}?); the file has "
                          f"no {wanted[close[0]]}", key)


def _checked(r: _CameraReader, where: str, make) -> Camera:
    """``make()``, its DataError (a value the Camera refuses) naming the file and field."""
    try:
        return make()
    except DataError as e:
        raise r.error(e.message, where) from None


def _matrix(r: _CameraReader, value: Any, where: str) -> tuple[int, int, list[float]]:
    """``(rows, cols, data)`` of a matrix: ``{rows, cols, data}`` (ROS), tagged
    ``!!opencv-matrix`` or with ``type_id: opencv-matrix`` (OpenCV; ``dt`` optional)."""
    if not isinstance(value, Mapping):
        raise r.error("expected a matrix: rows, cols and data (ROS), or an !!opencv-matrix "
                      f"(OpenCV), got {_kind(value)}", where)
    if isinstance(value, OpencvMatrix) and value.kind != "matrix":
        raise r.error(f"expected an !!opencv-matrix, got an !!opencv-{value.kind}", where)
    r.keys(value, where, required=("rows", "cols", "data"), optional=("dt", "type_id"))
    if value.get("type_id", "opencv-matrix") != "opencv-matrix":
        raise r.error(f"expected type_id opencv-matrix, got {value['type_id']!r}",
                      f"{where}.type_id")
    shape = []
    for k in ("rows", "cols"):
        n = value[k]
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise r.error(f"expected a whole number, got {_kind(n)}", f"{where}.{k}")
        shape.append(n)
    data = value["data"]
    if not isinstance(data, (list, tuple)):
        raise r.error(f"expected a list of numbers, got {_kind(data)}", f"{where}.data")
    return shape[0], shape[1], [r.number(x, f"{where}.data[{i}]") for i, x in enumerate(data)]


def _camera_matrix(r: _CameraReader, value: Any, where: str) -> dict[str, float]:
    rows, cols, data = _matrix(r, value, where)
    if len(data) != 9 or (rows, cols) != (3, 3):
        got = f"{rows}x{cols}" if len(data) == 9 else str(len(data))
        raise r.error(f"expected 3x3 (9 numbers), got {got}", where)
    K = np.array(data).reshape(3, 3)
    if K[0, 1] != 0.0:
        raise r.error(f"a skew K[0][1] = {K[0, 1]:g} is not supported (OpenCV's projections "
                      "ignore it, and so does poecal's camera model): calibrate without "
                      "skew, or write 0", where)
    if K[1, 0] != 0.0:
        raise r.error(f"K[1][0] must be 0, got {K[1, 0]:g}", where)
    if not np.array_equal(K[2], [0.0, 0.0, 1.0]):
        raise r.error(f"the last row must be 0, 0, 1, got {', '.join(f'{x:g}' for x in K[2])}",
                      where)
    kw = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    _checked(r, where, lambda: Camera(**kw))
    return kw


def _distortion(r: _CameraReader, value: Any, where: str) -> np.ndarray:
    rows, cols, data = _matrix(r, value, where)
    if len(data) != rows * cols:
        raise r.error(f"rows x cols is {rows}x{cols} = {rows * cols} numbers, but data has "
                      f"{len(data)}", f"{where}.data")
    if data and rows != 1 and cols != 1:
        raise r.error(f"expected a row or a column of coefficients, got {rows}x{cols}", where)
    return np.array(data, dtype=float)


def _model(r: _CameraReader, d: Mapping, key: str | None, coefficients: np.ndarray,
           where: str) -> str:
    """The distortion model the file names, or the one its coefficient count implies."""
    if key is not None and d[key] is not None:
        name = d[key]
        if not isinstance(name, str) or name not in MODEL_NAMES:
            raise r.error(f"unknown distortion model {name!r}: poecal reads "
                          f"{', '.join(DISTORTION_MODELS)} (fisheye: equidistant)", key)
        return MODEL_NAMES[name]
    n = coefficients.size
    if n in (0, 4, 5):
        return "plumb_bob"
    if n in (8, 12):
        return "rational_polynomial"
    if n == 14:
        raise r.error("14 distortion coefficients (OpenCV's tilted-sensor model, with tau_x "
                      "tau_y) are not supported", where)
    raise r.error(f"expected 4, 5 (plumb_bob), 8 or 12 (rational_polynomial) distortion "
                  f"coefficients, got {n}; name the model with distortion_model", where)


def _image_size(r: _CameraReader, d: Mapping, wkey: str | None, hkey: str | None
                ) -> tuple[int | None, int | None]:
    sizes = []
    for key in (wkey, hkey):
        v = d.get(key) if key else None
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v <= 0):
            raise r.error(f"expected a positive whole number of pixels, got {_kind(v)}", key)
        sizes.append(v)
    if (sizes[0] is None) != (sizes[1] is None):
        given, missing = (wkey, "image_height") if sizes[0] is not None else (hkey, "image_width")
        raise r.error(f"{given} is given: give both the width and the height of the image, "
                      "or neither", missing)
    return sizes[0], sizes[1]


def _kind(value: Any) -> str:
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} items"
    if isinstance(value, Mapping):
        return "a mapping"
    return "nothing (null)" if value is None else repr(value)


# -- OpenCV's XML ------------------------------------------------------------------------
def _xml_document(data: bytes, source: str) -> dict[str, Any]:
    """The top-level entries of an OpenCV FileStorage XML file as the YAML reader gives
    them: matrices as :class:`OpencvMatrix`, the image size as integers, other text as
    text (OpenCV's quotes removed)."""
    try:
        root = ET.fromstring(data)  # expat: no external entities, as for URDFs
    except ET.ParseError as e:
        line = e.position[0] if getattr(e, "position", None) else None
        raise DataError(f"invalid XML: {e}", source=source,
                        where=f"line {line}" if line else None) from None
    if root.tag != "opencv_storage":
        raise DataError(f"not an OpenCV FileStorage file: the root element is <{root.tag}>, "
                        "expected <opencv_storage>", source=source)
    doc: dict[str, Any] = {}
    for el in root:
        if el.tag in doc:
            raise DataError(f"<{el.tag}> is given twice", source=source, where=el.tag)
        doc[el.tag] = _xml_value(el, source)
    return doc


def _xml_value(el: ET.Element, source: str) -> Any:
    if el.get("type_id") == "opencv-matrix":
        m = OpencvMatrix()
        for child in el:
            where = f"{el.tag}.{child.tag}"
            text = (child.text or "").strip()
            if child.tag in m:
                raise DataError(f"<{child.tag}> is given twice", source=source, where=where)
            if child.tag == "data":
                m["data"] = [_xml_number(x, source, f"{where}[{i}]")
                             for i, x in enumerate(text.split())]
            elif child.tag in ("rows", "cols"):
                m[child.tag] = int(text) if re.fullmatch(r"\d+", text) else text
            else:
                m[child.tag] = text
        return m
    if len(el):
        return {child.tag: child.text for child in el}
    text = (el.text or "").strip()
    if len(text) >= 2 and text[0] == text[-1] == '"':  # OpenCV quotes text with spaces
        text = text[1:-1]
    if el.tag in _SIZE_KEYS and re.fullmatch(r"[+-]?\d+", text):
        return int(text)
    return text


def _xml_number(text: str, source: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise DataError(f"expected a number, got {text!r}", source=source, where=where) from None


# -- writing -----------------------------------------------------------------------------
def _matrix_lines(key: str, M: np.ndarray) -> list[str]:
    """``key: {rows, cols, data}`` in ROS's block layout, each number the shortest text that
    reads back to the same double (``+ 0.0``: no ``-0.0``)."""
    data = ", ".join(repr(float(x) + 0.0) for x in M.ravel())
    return [f"{key}:", f"  rows: {M.shape[0]}", f"  cols: {M.shape[1]}", f"  data: [{data}]"]


def camera_yaml(camera: Camera) -> str:
    """The ROS camera_info YAML text of ``camera`` (as :func:`dump_camera` writes it)."""
    import yaml

    require_type(camera, Camera, "camera", "a Camera", "read one with poecal.load_camera(path)")
    K = camera.matrix
    lines = []
    if camera.width is not None:
        lines += [f"image_width: {camera.width}", f"image_height: {camera.height}"]
    if camera.name is not None:
        lines.append(yaml.dump({"camera_name": camera.name}, Dumper=yaml_dumper(),
                               width=float("inf"), allow_unicode=False).rstrip("\n"))
    lines += _matrix_lines("camera_matrix", K)
    lines.append(f"distortion_model: {camera.distortion_model}")
    lines += _matrix_lines("distortion_coefficients", camera.distortion.reshape(1, -1))
    lines += _matrix_lines("rectification_matrix", np.eye(3))
    lines += _matrix_lines("projection_matrix", np.hstack([K, np.zeros((3, 1))]))
    return "\n".join(lines) + "\n"


def dump_camera(camera: Camera, path: str | os.PathLike, *,
                inputs: Iterable[str | os.PathLike] = ()) -> Path:
    """Write ``camera`` to ``path`` as ROS camera_info YAML (module docstring), atomically;
    overwriting one of ``inputs`` is refused (OutputError).  Returns the path written."""
    if not isinstance(camera, Camera):  # the object first, then the path, as dump_model
        raise TypeError(f"dump_camera(camera, path): expected a Camera first, got "
                        f"{type(camera).__name__}")
    require_path(path)
    return atomic_write_text(path, camera_yaml(camera), inputs=inputs)
