"""The JSON parts of a data block beyond the error sizes: points and error vectors.

What the report's 3D view (:mod:`poecal.report.view3d`) draws, and the reprojection
section's vectors (:mod:`poecal.calibration.fit.pixels`).  A data block gets

* ``xyz`` (m, ``(p, 3)``): the measured points.  Marker positions: each row's measured
  point; tool poses: each row's measured tool origin; both as read, in the frame of the
  row's station (the measurement frame without a ``station`` column).  At most
  :data:`VIEW_POINTS` of them: of ``m`` rows, rows ``0, k, 2k, ...`` with the stride
  ``k = ceil(m / VIEW_POINTS)`` (1 up to that many rows), so ``xyz[i]`` is row ``i k``
  of the block's per-row keys (``rows``, ``marker``, ``station``, ``position``...); the
  block's ``xyz_step`` is ``k``.  (What the 3D view draws; a summary of 100,000 readings
  stays the size of its error sizes.)  Image points: one
  point per view (image), in the order of the block's ``views``: the tool origin (the
  camera eye-in-hand, the target eye-to-hand) in the world frame (the target's frame
  eye-in-hand, the camera's eye-to-hand), from the view's image alone by PnP
  (:meth:`~poecal.data.kinds.base.MeasurementKind.as_poses`) with the camera of the model
  validated or calibrated, every view (``xyz_step`` 1).  Left out when a view's PnP
  fails.
* in each error set (``before``, ``after``; ``errors`` for a validation) ``xyz_error`` (m,
  ``(p, 3)``): the model's point minus ``xyz`` in the same frame.  Per row the last three
  residual rows of the kind
  (:func:`~poecal.calibration.identification.residuals.unscaled_residuals`: a marker's or
  a pose's ``p_model - p_measured``), so its norm is the row's ``position`` error; per
  view the model's tool origin (``base @ f(q)`` at the view's joint reading) minus the
  PnP one.
* for image points the keys of :func:`~poecal.calibration.fit.pixels.pixel_block` and in
  each error set ``uv_error``.

Keys in :mod:`poecal.calibration.schema` (``DataBlockDict``, ``ErrorsDict``).
"""

from __future__ import annotations

import numpy as np

from poecal.calibration.fit.pixels import pixel_block
from poecal.calibration.identification.residuals import MeasurementErrors, unscaled_residuals
from poecal.calibration.measurements import Measurements
from poecal.errors import DataError
from poecal.kinematics.fk import forward_kinematics
from poecal.kinematics.model import RobotModel

__all__ = ["data_vectors", "measured_points", "VIEW_POINTS"]

#: Points a data block carries at most (every k-th row beyond; ``xyz_step``).
VIEW_POINTS = 5000


def measured_points(meas: Measurements, model: RobotModel
                    ) -> tuple[np.ndarray, np.ndarray | None]:
    """``(xyz (p, 3), first row of each point (p,) or None)``: the measured points of the
    3D view, as the module docstring says; a DataError when a view's PnP fails.

    ``first`` is None for points and poses (one point per row) and, for image points,
    the index of each view's first row (views in order of first appearance), whose joint
    reading the view's pose is predicted at.
    """
    views = meas.measurement_kind.as_poses(model, meas)
    if views is None:  # points or poses: as measured
        xyz = meas.positions if meas.positions is not None else meas.poses[:, :3, 3]
        return np.asarray(xyz, dtype=float), None
    # as_poses orders the views as np.unique(meas.view) does; the summary's views go in
    # order of first appearance.
    _, first = np.unique(meas.view, return_index=True)
    order = np.argsort(first, kind="stable")
    return views[1][order, :3, 3], first[order]


def _vectors(meas: Measurements, model: RobotModel, xyz: np.ndarray,
             first: np.ndarray | None) -> np.ndarray:
    if first is None:
        return unscaled_residuals(model, meas)[:, -3:]
    return forward_kinematics(model, meas.q[first], frame="world")[:, :3, 3] - xyz


def data_vectors(meas: Measurements, models: tuple[RobotModel | None, RobotModel],
                 before: MeasurementErrors | None, after: MeasurementErrors
                 ) -> tuple[dict, dict[str, dict]]:
    """The keys a data block adds beyond its error sizes, and those of each error set.

    Parameters
    ----------
    meas : Measurements
    models : (RobotModel or None, RobotModel)
        The model of ``before`` (None for a validation) and of ``after``.
    before, after : MeasurementErrors or None, MeasurementErrors
        Their errors on ``meas``, as the block reports them (``before`` None: a
        validation, whose one set is ``errors``).

    Returns
    -------
    (dict, dict)
        The block's keys (``xyz``; for image points also those of
        :func:`~poecal.calibration.fit.pixels.pixel_block`) and per error set
        (``"before"``, ``"after"`` or ``"errors"``) its keys (``xyz_error``; ``uv_error``).
    """
    sets = {"errors": (models[1], after)} if before is None else {
        "before": (models[0], before), "after": (models[1], after)}
    block: dict = {}
    per_set: dict[str, dict] = {k: {} for k in sets}
    if meas.kind == "pixel":
        block, uv = pixel_block(meas, sets)  # type: ignore[arg-type]
        for k, vectors in uv.items():
            per_set[k]["uv_error"] = vectors
    step = 1 if meas.kind == "pixel" else max(1, -(-len(meas) // VIEW_POINTS))
    if step > 1:
        meas = meas.subset(slice(None, None, step))
    try:
        points = measured_points(meas, models[1])
    except DataError:  # a view PnP cannot solve: no 3D points (the fit needs none)
        points = None
    if points is not None:
        xyz, first = points
        block["xyz"], block["xyz_step"] = xyz.tolist(), step
        for k, (model, _) in sets.items():
            per_set[k]["xyz_error"] = _vectors(meas, model, xyz, first).tolist()
    return block, per_set
