"""The JSON summary of a calibration or validation run.

Everything the HTML report shows is in this dictionary first; the HTML is
rendered from it (:mod:`poecal.report.html`), so the report and the JSON can
never disagree.  All numbers are SI (metres, radians); non-finite numbers
become ``null`` so the file is strict JSON.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Sequence

import numpy as np

import poecal
from poecal.calibration import measurement_errors

__all__ = ["calibration_summary", "validation_summary", "geometry", "to_jsonable", "lookup"]


def to_jsonable(x):
    """Plain Python types; NaN and infinity become ``None``."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def lookup(summary: dict, key: str):
    """``lookup(s, "after.position_rms")`` -- a dotted path into the summary."""
    node = summary
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def _per_measurement(model: poecal.RobotModel, meas: poecal.Measurements) -> dict:
    e = measurement_errors(model, meas)
    out = {"position": e["position"]}
    if "rotation" in e:
        out["rotation"] = e["rotation"]
    return out


def _data_block(before: poecal.RobotModel | None, after: poecal.RobotModel,
                meas: poecal.Measurements, model_for_names: poecal.RobotModel) -> dict:
    names = model_for_names.marker_names
    d = {
        "source": meas.source,
        "kind": meas.kind,
        "rows": meas.rows,
        "q": meas.q,
        "marker": ([names[i] if i >= 0 else "" for i in meas.marker]
                   if meas.kind == "position" else None),
    }
    if before is None:
        d["errors"] = _per_measurement(after, meas)
    else:
        d["before"] = _per_measurement(before, meas)
        d["after"] = _per_measurement(after, meas)
    return d


def _angle(R: np.ndarray) -> float:
    return float(np.linalg.norm(poecal.so3.log(R)))


def geometry(nominal: poecal.RobotModel, calibrated: poecal.RobotModel) -> dict:
    """Per joint axis direction and point, tool, markers and base: nominal vs calibrated."""
    joints = []
    for jn, jc in zip(nominal.joints, calibrated.joints):
        cosang = float(np.clip(jn.axis @ jc.axis, -1.0, 1.0))
        row = {"name": jn.name, "type": jn.type,
               "axis_nominal": jn.axis, "axis_calibrated": jc.axis,
               "axis_change_rad": math.acos(cosang),
               "offset_nominal": jn.offset, "offset_calibrated": jc.offset}
        if jn.type != "prismatic":
            # Distance of the nominal axis point from the calibrated axis line.
            d = jn.point - jc.point
            row.update(point_nominal=jn.point, point_calibrated=jc.point,
                       point_change_m=float(np.linalg.norm(d - (d @ jc.axis) * jc.axis)))
        joints.append(row)
    tool = {"position_nominal": nominal.home[:3, 3], "position_calibrated": calibrated.home[:3, 3],
            "position_change_m": float(np.linalg.norm(calibrated.home[:3, 3]
                                                      - nominal.home[:3, 3])),
            "rotation_change_rad": _angle(nominal.home[:3, :3].T @ calibrated.home[:3, :3])}
    markers = []
    for mn in nominal.markers:
        mc = calibrated.marker(mn.name)
        markers.append({"name": mn.name, "fixed": mn.fixed, "position_nominal": mn.position,
                        "position_calibrated": mc.position,
                        "change_m": float(np.linalg.norm(mc.position - mn.position))})
    base = {"position_nominal": nominal.base[:3, 3], "position_calibrated": calibrated.base[:3, 3],
            "position_change_m": float(np.linalg.norm(calibrated.base[:3, 3]
                                                      - nominal.base[:3, 3])),
            "rotation_change_rad": _angle(nominal.base[:3, :3].T @ calibrated.base[:3, :3])}
    return {"joints": joints, "tool": tool, "markers": markers, "base": base}


def _parameter_rows(result: poecal.CalibrationResult) -> list[dict]:
    """``result.parameter_table()`` with the starting and calibrated value of each parameter.

    Offsets and marker coordinates have a value of their own; the axis, tool and
    base parameters are deviations from the starting model, so they start at 0.
    """
    start = result.start
    values = []
    for b in result.blocks:
        if b.name == "joint offsets":
            values += [start.offsets[i] for i in b.joints]
        elif b.name == "markers":
            values += list(np.concatenate([start.markers[i].position for i in b.markers]))
        else:
            values += [0.0] * b.size
    rows = []
    for row, v0 in zip(result.parameter_table(), values):
        rows.append({**row, "nominal": float(v0), "calibrated": float(v0 + row["change"])})
    return rows


def _accuracy(result: poecal.CalibrationResult, q: np.ndarray) -> dict:
    q = np.unique(np.asarray(q), axis=0)
    s = result.predicted_accuracy(q)
    return {"configurations": int(len(q)), "position_std_rms": float(np.sqrt(np.mean(s**2))),
            "position_std_max": float(s.max())}


def _header(command: str, inputs: Sequence[dict], options: dict | None) -> dict:
    return {
        "command": command,
        "poecal_version": poecal.__version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "inputs": list(inputs),
        "cli_options": dict(options or {}),
    }


def calibration_summary(result: poecal.CalibrationResult, meas: poecal.Measurements, *,
                        holdout: poecal.Measurements | None = None,
                        inputs: Sequence[dict] = (), options: dict | None = None,
                        command: str = "calibrate") -> dict:
    """``result.summary()`` plus what the report shows: per-measurement errors, the
    held-out set, geometry, predicted accuracy and the inputs (with hashes)."""
    s = {**_header(command, inputs, options), **result.summary()}
    s["kind"] = meas.kind
    s["model_name"] = result.nominal.name
    s["parameter_table"] = _parameter_rows(result)
    s["identifiability"]["unidentifiable_parameters"] = [
        lab for lab, bad in zip(result.labels, result.identifiability.unidentifiable) if bad]
    s["outliers"] = [{"index": int(i), "row": int(meas.rows[i]),
                      "scaled_error": float(result.scaled_errors[i])} for i in result.outliers]
    s["data"] = {"calibration": _data_block(result.nominal, result.model, meas, result.nominal)}
    s["predicted_accuracy"] = {"calibration": _accuracy(result, meas.q)}
    if holdout is not None:
        s["holdout"] = {"poses": len(holdout),
                        "before": poecal.validate(result.nominal, holdout).as_dict(),
                        "after": poecal.validate(result.model, holdout).as_dict()}
        s["data"]["holdout"] = _data_block(result.nominal, result.model, holdout, result.nominal)
        s["predicted_accuracy"]["holdout"] = _accuracy(result, holdout.q)
    s["geometry"] = geometry(result.nominal, result.model)
    return to_jsonable(s)


def validation_summary(model: poecal.RobotModel, meas: poecal.Measurements, *,
                       inputs: Sequence[dict] = (), options: dict | None = None) -> dict:
    """Error statistics of ``model`` on ``meas`` (no fit), with per-measurement errors."""
    s = _header("validate", inputs, options)
    s.update(kind=meas.kind, model_name=model.name, poses=len(meas),
             errors=poecal.validate(model, meas).as_dict(),
             data={"calibration": _data_block(None, model, meas, model)})
    return to_jsonable(s)
