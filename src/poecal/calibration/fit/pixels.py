"""The JSON parts of image-point data: what the report's reprojection section shows.

For image points (:mod:`poecal.data.kinds.pixel`) a data block of the summary carries,
besides the error sizes every kind has, per row the measured pixel ``uv``, each model's
residual vector ``uv_error`` (projected minus measured pixel, px, from
:func:`~poecal.calibration.identification.residuals.unscaled_residuals`), the image
label ``view`` and the target ``point_ids``; per view (image) the reprojection error
statistics of each model (``views``), each view flagged an outlier when its RMS error
(after the fit, or of the model validated) is beyond :data:`VIEW_OUTLIER_FACTOR` times
the median RMS of the views.  A corner is an outlier by the fit's own rule (its scaled
residual, ``outliers``); a view by this one, which asks whether one image is worse than
the others (a blurred image, a target point detected at the wrong corner, the joint
readings of another image).  The summary's ``camera`` holds the camera's intrinsics.
Keys in :mod:`poecal.calibration.schema` (``PixelBlockDict``, ``ViewDict``,
``CameraDict``).
"""

from __future__ import annotations

import numpy as np

from poecal.calibration.identification.residuals import MeasurementErrors, unscaled_residuals
from poecal.calibration.measurements import Measurements
from poecal.calibration.schema import CameraDict, ErrorStatsDict, IntrinsicsDict, ViewDict
from poecal.kinematics.camera import DISTORTION_LABELS, Camera
from poecal.kinematics.model import RobotModel

__all__ = ["VIEW_OUTLIER_FACTOR", "view_codes", "view_stats", "pixel_block", "camera_dict"]

#: A view is an outlier when its RMS reprojection error exceeds this many times the
#: median RMS of the views (of the same model on the same data).
VIEW_OUTLIER_FACTOR = 3.0


def view_codes(view: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The views in order of first appearance: ``(names (V,), code of each row (m,), first
    row of each view (V,))``."""
    names, first, inverse = np.unique(view.astype(str), return_index=True,
                                      return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return names[order], rank[inverse.reshape(-1)], first[order]


def view_stats(errors: np.ndarray, codes: np.ndarray, n_views: int) -> list[ErrorStatsDict]:
    """Per view, the statistics of the reprojection errors ``errors`` (m,) (px) of its
    rows (``codes`` (m,), from :func:`view_codes`), as :class:`ErrorStats` gives them."""
    n = np.bincount(codes, minlength=n_views)
    rms = np.sqrt(np.bincount(codes, errors**2, n_views) / n)
    mean = np.bincount(codes, errors, n_views) / n
    top = np.full(n_views, -np.inf)
    np.maximum.at(top, codes, errors)
    return [{"n": int(n[k]), "position_rms": float(rms[k]), "position_max": float(top[k]),
             "position_mean": float(mean[k]), "rotation_rms": None, "rotation_max": None,
             "quantity": "pixel"} for k in range(n_views)]


def pixel_block(meas: Measurements, sets: dict[str, tuple[RobotModel, MeasurementErrors]]
                ) -> tuple[dict, dict[str, list]]:
    """The image-point keys of a data block, and each error set's ``uv_error``.

    Parameters
    ----------
    meas : Measurements
        Image points.
    sets : dict
        Per error set (``"before"``, ``"after"`` or ``"errors"``) its model and its
        errors on ``meas`` (the reprojection error of each row, px), as the data block
        reports them.

    Returns
    -------
    (dict, dict)
        The block's keys (``quantity``, ``setup``, ``uv``, ``view``, ``point_ids``,
        ``views``, ``view_outlier_factor``, ``view_median_rms``) and per set its
        residual vectors ``(m, 2)`` (px, projected minus measured) as lists.
    """
    names, codes, first = view_codes(meas.view)
    stats = {k: view_stats(e.position, codes, names.size) for k, (_, e) in sets.items()}
    judged = "after" if "after" in stats else "errors"
    rms = np.array([s["position_rms"] for s in stats[judged]])
    median = float(np.median(rms))
    views: list[ViewDict] = []
    for k, name in enumerate(names):
        v: ViewDict = {"name": str(name), "points": stats[judged][k]["n"],
                       "row": int(meas.rows[first[k]]),
                       "outlier": bool(rms[k] > VIEW_OUTLIER_FACTOR * median)}
        views.append({**v, **{key: s[k] for key, s in stats.items()}})  # type: ignore[misc]
    block = {"quantity": "pixel", "setup": meas.setup, "uv": meas.pixels.tolist(),
             "view": [str(x) for x in meas.view], "point_ids": [str(x) for x in meas.point_ids],
             "views": views, "view_outlier_factor": VIEW_OUTLIER_FACTOR,
             "view_median_rms": median}
    return block, {k: unscaled_residuals(m, meas).tolist() for k, (m, _) in sets.items()}


def _intrinsics(camera: Camera) -> IntrinsicsDict:
    return {"name": camera.name, "fx": camera.fx, "fy": camera.fy, "cx": camera.cx,
            "cy": camera.cy, "distortion_model": camera.distortion_model,
            "distortion": camera.distortion.tolist(),
            "distortion_labels": list(DISTORTION_LABELS[camera.distortion_model]
                                      [:camera.distortion.size]),
            "width": camera.width, "height": camera.height}


def camera_dict(camera: Camera, refined: bool, nominal: Camera | None = None) -> CameraDict:
    """The summary's ``camera``: ``camera``'s intrinsics, whether the fit ``refined`` them
    and, if it did, those of the ``nominal`` camera it started from."""
    return {**_intrinsics(camera), "refined": bool(refined),  # type: ignore[typeddict-item]
            "nominal": _intrinsics(nominal) if refined and nominal is not None else None}
