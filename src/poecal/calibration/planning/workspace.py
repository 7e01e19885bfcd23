"""Where a measurement plan may go: joint ranges, the candidate configurations.

The candidates :mod:`poecal.calibration.planning` chooses among are drawn by the one
sampler (:func:`~poecal.kinematics.sampling.random_configurations`; for image points
aimed at the target, :func:`~poecal.calibration.planning.camera.aimed_configurations`)
or given, and kept where the constraints
(:mod:`~poecal.calibration.planning.constraints`) allow them: today's
(:func:`default_constraints`) a margin inside each joint's range (:func:`joint_bounds`;
revolute joints without limits span ``±pi``, prismatic ones must have limits), the
target in the camera's view for image points
(:class:`~poecal.calibration.planning.camera.TargetInView`), and every measured point
(the markers, or the tool point of pose data) within the tracker's range and
line-of-sight cone (:class:`Tracker`), then any more a caller plugs in.
:func:`planned_measurements` turns a plan into the measurements it will give, as the
nominal model predicts them, for
:func:`~poecal.calibration.identifiability.analysis.analyze` (:func:`planned_rows`: with
the configuration each row belongs to, for the design).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from poecal.calibration.identification.residuals import marker_points
from poecal.calibration.measurements import Measurements
from poecal.calibration.planning.camera import (
    TargetInView,
    aimed_configurations,
    view_points,
)
from poecal.calibration.planning.constraints import (
    Constraint,
    Constraints,
    JointLimits,
    Stages,
    Tracker,
    TrackerCone,
    TrackerRange,
)
from poecal.calibration.planning.sight import sight_constraints
from poecal.data.kinds.pixel import MIN_VIEW_POINTS, SETUPS, require_camera
from poecal.errors import DataError, ModelError
from poecal.geometry.cell import Cell
from poecal.geometry.robot import RobotGeometry
from poecal.geometry.target import Target
from poecal.kinematics.checks import require_model, require_names, require_type
from poecal.kinematics.fk import check_joints, forward_kinematics, marker_positions
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import joint_ranges, random_configurations

__all__ = ["Tracker", "Stages", "measured_points", "planned_measurements", "planned_rows",
           "joint_bounds", "default_constraints", "candidate_configurations", "PLANNED_KINDS"]

#: The kinds of data a plan can be made for.
PLANNED_KINDS = ("pose", "position", "pixel")


def measured_points(model: RobotModel, kind: str | None, markers,
                    target: Target | None = None) -> tuple[str, np.ndarray]:
    """The data kind (default: image points given a ``target``, else positions if the
    model has markers, else poses) and the measured points' indices (``[]`` for poses
    and image points; ``[-1]``: the tool origin of a model without markers);
    ``markers`` are names, default all of the model's."""
    markers = require_names(markers)
    require_type(target, Target, "target", "a Target or None",
                 "read one with poecal.load_target(path)", optional=True)
    kind = kind or ("pixel" if target is not None else "position" if model.markers else "pose")
    if kind not in PLANNED_KINDS:
        raise DataError(f"kind must be one of {', '.join(map(repr, PLANNED_KINDS))}, got "
                        f"{kind!r}", where="kind")
    if (kind == "pixel") != (target is not None):
        raise DataError("image points need the target the camera sees (a target, or a "
                        "TargetInView)" if target is None else
                        f"a target goes with image points, not {kind} data", where="kind")
    if kind != "position":
        if markers:
            raise DataError(f"markers go with position data, not {kind} data",
                            where="markers")
        return kind, np.zeros(0, dtype=int)
    names = list(markers or model.marker_names)
    for m in names:
        if m not in model.marker_names:
            raise DataError(f"the model has no marker {m!r} (it has "
                            f"{', '.join(model.marker_names) or 'none'})", where="markers")
    return kind, np.array([model.marker_names.index(m) for m in names] or [-1], dtype=int)


def _tool_points(model: RobotModel, idx: np.ndarray) -> np.ndarray:
    """Tool-frame points ``(k, 3)`` of point indices (``-1``, or none: the tool origin)."""
    return marker_points(model, idx if idx.size else np.array([-1])).T


def planned_rows(model: RobotModel, q: np.ndarray, kind: str | None = None, markers=None, *,
                 target: Target | None = None, setup: str = "eye-in-hand"
                 ) -> tuple[Measurements, np.ndarray]:
    """:func:`planned_measurements` and, per row, the configuration of ``q`` it belongs to
    (``(M,)`` indices, ascending)."""
    require_model(model)
    q = check_joints(model, q)
    if q.ndim > 2:
        raise DataError(f"expected an (N, {model.n_joints}) table of joint values (or one "
                        f"configuration), got shape {q.shape}", where="q")
    q = np.atleast_2d(q)
    kind, idx = measured_points(model, kind, markers, target)
    N = np.arange(len(q))
    if kind == "pose":
        return Measurements.from_poses(q, forward_kinematics(model, q, frame="world")), N
    if kind == "pixel":
        return _planned_pixels(model, q, target, setup)
    x = marker_positions(model, q, _tool_points(model, idx), frame="world").reshape(-1, 3)
    return (Measurements.from_positions(np.repeat(q, idx.size, axis=0), x, np.tile(idx, len(q))),
            np.repeat(N, idx.size))


def _planned_pixels(model: RobotModel, q: np.ndarray, target: Target, setup: str
                    ) -> tuple[Measurements, np.ndarray]:
    """The image points the model's camera sees at ``q``: every target point whose pixel
    is in the image, each configuration one view (``"view 1"``, ...)."""
    if setup not in SETUPS:
        raise DataError(f"setup must be one of {', '.join(SETUPS)}, got {setup!r}",
                        where="setup")
    camera = require_camera(model)
    uv, _ = view_points(model, q, target, setup)
    C, P = uv.shape[:2]
    seen = camera.in_image(uv.reshape(-1, 2).T).reshape(C, P)
    counts = seen.sum(axis=1)
    if (few := np.flatnonzero(counts < MIN_VIEW_POINTS)).size:
        i = int(few[0])
        raise DataError(f"configuration {i + 1} sees {counts[i]} of the target's {P} points in "
                        f"the image ({few.size} of the {C} configurations too few); a view needs "
                        f"at least {MIN_VIEW_POINTS}: is the model's base and tool frame the "
                        "camera setup's?", where="q")
    flat = seen.reshape(-1)
    rows = np.repeat(np.arange(C), P)[flat]
    views = np.array([f"view {i + 1}" for i in range(C)], dtype=object)
    meas = Measurements.from_image_points(
        q[rows], uv.reshape(-1, 2)[flat], np.tile(target.points, (C, 1))[flat],
        np.tile(np.array(target.ids, dtype=object), C)[flat], views[rows], setup=setup)
    return meas, rows


def planned_measurements(model: RobotModel, q: np.ndarray, kind: str | None = None,
                         markers=None, *, target: Target | None = None,
                         setup: str = "eye-in-hand") -> Measurements:
    """The measurements a plan ``q`` ``(N, n)`` gives, as the nominal ``model`` predicts.

    ``kind`` defaults to ``"pixel"`` given a ``target``: each configuration is one image,
    every target point its camera sees (:meth:`~poecal.kinematics.camera.Camera.in_image`,
    from the unfolded side of the lens) a row, at the pixel the model predicts in
    ``setup``; the model needs its camera and the setup's frames (``base``, the tool
    frame: :mod:`~poecal.calibration.planning.camera`), and a configuration that sees
    fewer than :data:`~poecal.data.kinds.pixel.MIN_VIEW_POINTS` points is a DataError.
    Else ``"position"`` when the model has markers (every configuration measures
    ``markers``, default all of the model's, one row each), else ``"pose"``.  What
    :func:`~poecal.calibration.identifiability.analysis.analyze` needs of a plan.
    """
    return planned_rows(model, q, kind, markers, target=target, setup=setup)[0]


def joint_bounds(model: RobotModel, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Joint ranges less ``margin`` (fraction of each range at each end, ``0 <= margin <
    0.5``; :func:`poecal.kinematics.sampling.joint_ranges`); revolute joints without
    limits span ``±pi``, prismatic ones need limits."""
    if not 0 <= margin < 0.5:
        raise DataError(f"must be at least 0 and below 0.5, got {margin:g}", where="margin")
    for i, j in enumerate(model.joints):
        if j.limits is None and j.type == "prismatic":
            raise ModelError(f"prismatic joint {j.name!r} has no limits: give its limits in "
                             "the model to plan within them", where=f"joints[{i}] ({j.name})")
    return joint_ranges(model, margin)


def _view_target(view: TargetInView | None) -> Target | None:
    """The target of a ``view`` (checked: a TargetInView or None)."""
    require_type(view, TargetInView, "view", "a TargetInView or None",
                 "e.g. poecal.TargetInView(poecal.load_target(path))", optional=True)
    return None if view is None else view.target


def default_constraints(model: RobotModel, *, margin: float = 0.0,
                        tracker: Tracker | None = None, kind: str | None = None,
                        markers=None, robot: RobotGeometry | None = None,
                        cell: Cell | None = None, view: TargetInView | None = None
                        ) -> Constraints:
    """Today's constraints of a plan: :class:`JointLimits` less ``margin``; the ``view``
    (:class:`~poecal.calibration.planning.camera.TargetInView`: image points of its
    target); with a ``tracker``, :class:`TrackerRange` and (given its ``cone_axis``)
    :class:`TrackerCone` on the measured points (``kind`` and ``markers`` as in
    :func:`measured_points`), then
    :func:`~poecal.calibration.planning.sight.sight_constraints`: the reflectors'
    acceptance angle (markers with a normal) and, given the ``robot``'s link geometry or
    a ``cell``, the line of sight."""
    _, idx = measured_points(model, kind, markers, _view_target(view))
    items: list[Constraint] = [JointLimits(margin)] + ([view] if view is not None else [])
    if tracker is not None:
        points = _tool_points(model, idx)
        items.append(TrackerRange(tracker, points))
        if tracker.cone_axis is not None:
            items.append(TrackerCone(tracker, points))
        items += sight_constraints(model, tracker, idx, points, robot=robot, cell=cell)
    return Constraints(tuple(items))


def candidate_configurations(model: RobotModel, n: int, rng: np.random.Generator, *,
                             margin: float = 0.05, tracker: Tracker | None = None,
                             kind: str | None = None, markers=None,
                             given: np.ndarray | None = None,
                             constraints: Iterable[Constraint] = (),
                             robot: RobotGeometry | None = None,
                             cell: Cell | None = None, view: TargetInView | None = None
                             ) -> tuple[np.ndarray, Stages]:
    """Candidates ``(C, n_joints)`` and ``(constraint, description, remaining)`` per stage.

    ``given`` candidates are filtered; else batches of ``n`` draws of the sampler within
    the limits less ``margin`` (with a ``view``: configurations aimed at its target,
    :func:`~poecal.calibration.planning.camera.aimed_configurations`; at most 10
    batches) are filtered until ``n`` survive, by the
    :func:`default_constraints` and then ``constraints``, in order
    (:meth:`Constraints.select`).  The counts are totals over the batches (``"drawn"``
    can be a multiple of ``n``); when more than ``n`` survive, a last stage ``("pool",
    ..., n)`` says that the first ``n`` are kept, so the last count is always the
    number of candidates returned.
    """
    measured_points(model, kind, markers, _view_target(view))
    joint_bounds(model, margin)
    allowed = default_constraints(model, margin=margin, tracker=tracker, kind=kind,
                                  markers=markers, robot=robot, cell=cell, view=view
                                  ) + Constraints(tuple(constraints))
    drawn = "drawn" if view is None else "aimed at the target"
    kept: list[np.ndarray] = []
    counts: np.ndarray | None = None
    for _ in range(1 if given is not None else 10):
        q = (np.asarray(given, float) if given is not None else
             random_configurations(model, n, rng, margin) if view is None else
             aimed_configurations(model, view, n, rng, margin))
        ok, checked = allowed.select(model, q)
        stages = (("n_candidates", drawn, len(q)) if given is None else
                  ("candidates", "given", len(q)),) + checked
        now = np.array([c for _, _, c in stages])  # the same stages in every batch
        counts = now if counts is None else counts + now
        kept.append(q[ok])
        if sum(map(len, kept)) >= n:
            break
    q = np.concatenate(kept)
    out = tuple((a, b, int(c)) for (a, b, _), c in zip(stages, counts))
    if given is None and len(q) > n:  # the last batch overshot: the first n are the pool
        q = q[:n]
        out += (("pool", "kept (the pool size)", n),)
    return q, out
