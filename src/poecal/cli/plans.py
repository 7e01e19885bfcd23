"""What ``poecal plan`` and ``poecal analyze`` share about measurement plans.

The library's argument names translated to option names in errors
(:func:`option_errors`), the plan's joints-only CSV (:func:`joints_csv`), reading a
DATA file that is either a measurement file or a joints-only plan
(:func:`measured_or_planned`), and the plan in words from the typed
:class:`poecal.Plan` (:func:`describe`, numbers through :mod:`poecal.report.numbers`).
Plan's own options are :class:`poecal.cli.plan.options.PlanOptions`.
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterable, Iterator

import numpy as np

import poecal
from poecal.cli.camera import CameraOptions
from poecal.cli.context import Inputs, Outputs, session, shown
from poecal.cli.options import ModelSource
from poecal.errors import DataError
from poecal.io import csv_text
from poecal.report.numbers import short_quantity

__all__ = ["OPTIONS", "CANDIDATE_STAGES", "option_errors", "add_measured",
           "joints_csv", "measured_or_planned", "reading", "describe", "largest_part"]

#: The library's argument names (``PoecalError.where``) -> the options that set them.
OPTIONS = {"n": "-n", "n_candidates": "--pool", "candidates": "--candidates",
           "margin": "--limits-margin", "range": "--range", "cone": "--cone",
           "min_distance": "--min-distance-deg", "markers": "--markers", "kind": "--kind",
           "criterion": "--criterion", "position": "--tracker", "pool": "--pool",
           "start": "--start", "joint_speeds": "--joint-speed-deg-s",
           "cell": "--cell/--floor", "self": "--clearance", "clearance": "--clearance",
           "link_radius": "--link-radius", "floor": "--floor",
           "target": "--target", "setup": "--setup", "camera": "--camera",
           "fraction": "--view-fraction", "margin_px": "--view-margin-px",
           "max_angle": "--max-view-angle-deg", "distance_m": "--view-distance",
           "image": "--view-margin-px", "angle": "--max-view-angle-deg",
           "distance": "--view-distance"}


#: The library's arguments whose errors, with a ``--candidates`` file, are about that file.
CANDIDATE_STAGES = ("candidates", "margin", "range", "cone", "image", "angle", "distance")


@contextlib.contextmanager
def option_errors(model: poecal.RobotModel | None = None, spec: str | None = None,
                  candidates: str | None = None) -> Iterator[None]:
    """Re-raise a library DataError that names an argument as naming its option (and,
    for the candidates and the constraints on them, the ``candidates`` file:
    ``--candidates FILE: ...``), one that names no file nor an option (points the model
    predicts beyond the data's range) as a ModelError naming the model file ``spec`` and
    its largest part, and a ModelError that names no file as one of ``spec``."""
    try:
        yield
    except poecal.ModelError as e:
        if e.source is not None or spec is None:
            raise
        raise poecal.ModelError(e.message, source=spec, where=e.where) from None
    except DataError as e:
        if candidates is not None and e.source is None and e.where in CANDIDATE_STAGES:
            where = None if e.where == "candidates" else OPTIONS[e.where]
            raise DataError(e.message, source=f"--candidates {candidates}",
                            where=where) from None
        if e.where in OPTIONS:
            raise DataError(e.message, source=e.source, where=OPTIONS[e.where]) from None
        if e.source is not None or model is None or str(e.where or "").startswith("--"):
            raise  # about a file, or already about an option
        part, value = largest_part(model)
        raise poecal.ModelError(f"the model predicts points no measurement can hold ({e})"
                                f"; its largest value is {value:g} m: a huge or mistyped "
                                "number?", source=spec, where=part) from None


def largest_part(model: poecal.RobotModel) -> tuple[str, float]:
    """The part of ``model`` with the largest coordinate (m), and that coordinate."""
    parts = [(f"markers.{m.name}", m.position) for m in model.markers]
    parts += [("tool (home)", model.home[:3, 3]), ("base", model.base[:3, 3])]
    parts += [(f"joints[{i}] ({j.name})", j.screw) for i, j in enumerate(model.joints)]
    part, value = max(parts, key=lambda p: float(np.max(np.abs(p[1]))))
    return part, float(np.max(np.abs(value)))


def add_measured(p: argparse.ArgumentParser) -> None:
    """``--kind`` and ``--markers``: what each planned configuration will measure."""
    p.add_argument("--kind", choices=("position", "pose"), default=None,
                   help="what each planned configuration measures: marker positions (laser "
                        "tracker; default when the model has markers) or full tool poses")
    p.add_argument("--markers", metavar="A,B,C",
                   help="markers measured at each configuration (default: all of the "
                        "model's)")


def joints_csv(model: poecal.RobotModel, q: np.ndarray, degrees: bool = False,
               measure: np.ndarray | None = None) -> str:
    """A joints-only CSV of ``q`` ``(N, n)``: the model's joint names (radians / metres, or
    ``_deg`` columns for the revolute joints with ``degrees``) and ``measure``, 1 for a
    configuration to measure, 0 for a via configuration (default: every row 1;
    :mod:`poecal.io.csv_measure`); ``load_joints`` reads it, without the vias."""
    rev = ~model.prismatic & degrees
    header = [f"{name}_deg" if r else name for name, r in zip(model.joint_names, rev)]
    flags = np.ones(len(q), dtype=int) if measure is None else np.asarray(measure, dtype=int)
    values = np.where(rev, np.rad2deg(q), q).tolist()
    return csv_text([*header, "measure"], [[*row, int(f)] for row, f in zip(values, flags)])


@contextlib.contextmanager
def measured_or_planned(source: ModelSource, path: str, *, outputs: Iterable[str | None],
                        kind: str | None, markers: tuple[str, ...],
                        camera: CameraOptions | None = None
                        ) -> Iterator[tuple[Inputs, Outputs, poecal.Measurements, bool]]:
    """:func:`session` over DATA: a measurement file, or else a joints-only file (a plan)
    whose every row is a configuration measured as ``kind`` and ``markers`` say (default:
    the model's markers, or poses without markers; with ``--target``, one image of the
    target each, as the model's camera sees it in ``--setup``).  Yields the session, the
    measurements and whether DATA was a plan; the measurement file's own error if DATA
    is neither."""
    with session(source, data_or_joints=path, outputs=outputs, camera=camera) as (inputs, out):
        planned = inputs.data is None
        if planned:
            with option_errors():
                try:
                    meas = poecal.planned_measurements(
                        inputs.model, inputs.joints, kind, markers or None, target=inputs.target,
                        setup=camera.setup if camera is not None else "eye-in-hand")
                except DataError as e:
                    if e.where != "q":  # a configuration of DATA: the file's problem
                        raise
                    raise DataError(e.message, source=path) from None
        elif kind or markers:
            raise DataError("is a measurement file: its rows say what was measured; "
                            "--kind and --markers go with a joints-only plan", source=path)
        else:
            meas = inputs.data
        yield inputs, out, meas, planned


def _points(model: poecal.RobotModel, index: Iterable[int]) -> str:
    return ", ".join(model.marker_names[k] if k >= 0 else "tool origin" for k in index)


def reading(path: str, model: poecal.RobotModel, meas: poecal.Measurements) -> str:
    """How a joints-only DATA file was read, in words."""
    if meas.kind == "pose":
        return f"{path}: joints only, read as a plan of {len(meas)} poses"
    if meas.kind == "pixel":
        return (f"{path}: joints only, read as a plan of {len(set(meas.view))} images of the "
                f"target ({len(meas)} image points in view)")
    per = dict.fromkeys(meas.marker.tolist())
    return (f"{path}: joints only, read as a plan of {len(meas) // len(per)} configurations "
            f"measuring {_points(model, per)}")


def describe(plan: poecal.Plan, output: str) -> list[str]:
    """The plan in words."""
    sp, n = plan.space, len(plan.q)
    candidates = len(sp.q)
    what = (_points(sp.model, sp.markers) if sp.kind == "position" else
            "an image of the target" if sp.kind == "pixel" else "the tool pose")
    lines = [f"planned {n} configurations ({plan.criterion}-optimal, measuring {what} at "
             f"each) from {candidates} candidates for {sp.rank} identifiable parameters; "
             f"wrote {shown(output)}"]
    if len(plan.stages) > 2:
        lines.append("candidates: " + ", ".join(f"{remaining} {description}"
                                                for _, description, remaining in plan.stages))
    every = n >= candidates  # the only N-subset is the plan's
    lines.append(f"predicted accuracy (1 sigma, RMS over {plan.n_evaluation} random "
                 f"configurations): {short_quantity(plan.position_std_rms, 'um')} planned, "
                 f"{short_quantity(plan.random_position_std_rms, 'um')} for "
                 + (f"all {candidates} candidates (the plan takes every one)" if every else
                    f"{n} random ones (median of {plan.random_draws} draws)"))
    eq = plan.random_equivalent
    lines.append("random configurations for the same predicted accuracy: "
                 + (str(eq) if eq is not None else f"more than all {candidates} candidates"))
    if plan.move_time is not None:
        lines.append(f"move time: {plan.move_time:.1f} s in the order written"
                     + ("" if plan.start is None else " from --start")
                     + f" ({plan.unordered_move_time:.1f} s in the order chosen)")
    else:
        lines.append("move time: unknown (the model has no joint speed limits; give "
                     "--joint-speed-deg-s to order the plan for the least move time)")
    if plan.route is not None and plan.route.n_vias:
        lines.append(f"via configurations: {plan.route.n_vias} (measure 0 in the file), where "
                     "the straight move between two planned ones would collide")
    if plan.criterion != "I":
        lines.append(f"criterion {plan.criterion}: {short_quantity(plan.value, digits=4)} planned, "
                     f"{short_quantity(plan.random_value, digits=4)} random (median)")
    return lines
