"""A calibrated camera: OpenCV's projection model, batched, with analytic Jacobians.

In :mod:`poecal.kinematics` because a :class:`~poecal.kinematics.model.RobotModel`
carries its camera (``RobotModel.camera``); the lens math is :mod:`poecal.kinematics.lens`.

:class:`Camera` maps points in the camera frame (metres; z along the optical axis, x to
the right and y down the image, OpenCV's convention) to pixels exactly as OpenCV does:
``cv2.projectPoints`` (rvec = tvec = 0) for ``plumb_bob`` and ``rational_polynomial``,
``cv2.fisheye.projectPoints`` for ``equidistant``.  Pixel coordinates are OpenCV's: the
centre of the top-left pixel is (0, 0).  The formulas, from OpenCV's documentation
("Camera Calibration and 3D Reconstruction", the detailed description of the calib3d
module, https://docs.opencv.org/4.x/d9/d0c/group__calib3d.html; and the fisheye camera
model, https://docs.opencv.org/4.x/db/d58/group__calib3d__fisheye.html), for a point
``(X, Y, Z)`` with ``Z > 0``::

    a = X / Z,  b = Y / Z,  r^2 = a^2 + b^2

    plumb_bob, rational_polynomial (distortion k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4;
    plumb_bob stops at k3, the rest count as 0):
        c  = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
        x" = a c + 2 p1 a b + p2 (r^2 + 2 a^2) + s1 r^2 + s2 r^4
        y" = b c + p1 (r^2 + 2 b^2) + 2 p2 a b + s3 r^2 + s4 r^4

    equidistant (cv2.fisheye; distortion k1 k2 k3 k4):
        theta   = atan(r)
        theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
        x" = (theta_d / r) a,  y" = (theta_d / r) b          (theta_d / r -> 1 at r = 0)

    u = fx x" + cx,  v = fy y" + cy

Coefficients are in OpenCV's order.  plumb_bob takes 4 or 5 of them (k1 k2 p1 p2 [k3]),
rational_polynomial 8 or 12 (the last four the thin prism s1..s4), equidistant 4; none
at all is the model with every coefficient 0 (for plumb_bob and rational_polynomial the
ideal pinhole; for equidistant the ideal fisheye, ``theta_d = theta``).  They are kept as
given, so the intrinsic vector (:attr:`Camera.intrinsics`) has ``4 + len(distortion)``
entries.  OpenCV's 14-coefficient tilted-sensor model (tau_x, tau_y) is not supported.

No skew: OpenCV's own projections ignore ``K[0, 1]`` (``cv2.projectPoints`` reads fx, fy,
cx, cy from K; ``cv2.fisheye.projectPoints`` takes the skew as a separate ``alpha``
argument), so a camera matrix with a skew term would be projected as if it had none;
the camera files refuse one (:mod:`poecal.io.camera_file`).

Arrays are batch-last: points ``(3, N)`` in, pixels ``(2, N)`` out (a single point
``(3,)`` gives ``(2,)``).  A point with ``Z <= 0`` (behind the camera, or in its plane)
has no image: its pixel and Jacobians are NaN, and the caller decides what to refuse
(OpenCV projects it anyway: through ``1/Z``, mirrored, and ``Z = 0`` as ``Z = 1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics.lens import (
    fisheye_distort,
    fisheye_undistort,
    pinhole_distort,
    pinhole_undistort,
)
from poecal.kinematics.values import MAX_COORDINATE

__all__ = ["Camera", "DISTORTION_MODELS", "DISTORTION_LABELS", "DISTORTION_COUNTS"]

DISTORTION_MODELS = ("plumb_bob", "rational_polynomial", "equidistant")
#: Each model's coefficients in OpenCV's order (a camera has a prefix of them).
DISTORTION_LABELS = {
    "plumb_bob": ("k1", "k2", "p1", "p2", "k3"),
    "rational_polynomial": ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6",
                            "s1", "s2", "s3", "s4"),
    "equidistant": ("k1", "k2", "k3", "k4"),
}
#: How many coefficients each model takes (0: no distortion).
DISTORTION_COUNTS = {"plumb_bob": (0, 4, 5), "rational_polynomial": (0, 8, 12),
                     "equidistant": (0, 4)}


def _type_error(obj: object, arg: str, expected: str) -> TypeError:
    """``ARG: expected EXPECTED, got TYPE`` (the form of :mod:`poecal.kinematics.checks`,
    which imports the model, which holds a camera: hence not imported from there)."""
    shown = f" ({obj!r})" if isinstance(obj, str) and len(obj) <= 40 else ""
    return TypeError(f"{arg}: expected {expected}, got {type(obj).__name__}{shown}")


def _pixels_or_points(values: Any, rows: int, arg: str) -> tuple[np.ndarray, bool]:
    """``values`` as a float ``(rows, N)`` array, and whether it was one ``(rows,)`` column."""
    if values is None or isinstance(values, (str, bytes, dict)):
        raise _type_error(values, arg, f"a ({rows}, N) array of numbers")
    try:
        x = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"expected a ({rows}, N) array of numbers, got entries that are not "
                        "numbers", where=arg) from None
    if x.shape == (rows,):
        return x.reshape(rows, 1), True
    if x.ndim != 2 or x.shape[0] != rows:
        raise DataError(f"expected a ({rows}, N) array (batch last) or one ({rows},) column, "
                        f"got shape {x.shape}", where=arg)
    return x, False


def _bounded(value: Any, what: str, *, positive: bool = False) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                      np.floating)):
        raise TypeError(f"{what}: expected a number, got {type(value).__name__} {value!r}")
    x = float(value)
    if positive and not x > 0.0:  # NaN too
        raise DataError(f"{what} must be a positive number, got {x:g}", where="camera")
    if not math.isfinite(x):
        raise DataError(f"{what} must be a finite number, got {x:g}", where="camera")
    if abs(x) > MAX_COORDINATE:
        raise DataError(f"{what} must be at most {MAX_COORDINATE:g} in size, got {x:g}",
                        where="camera")
    return x


def _size(value: Any, what: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise _type_error(value, what, "a whole number of pixels (int) or None")
    if not 0 < value <= MAX_COORDINATE:
        raise DataError(f"{what} must be a positive number of pixels, got {value}",
                        where="camera")
    return int(value)


def _coefficients(values: Any, model: str) -> np.ndarray:
    if isinstance(values, (str, bytes, dict)) or values is None:
        raise _type_error(values, "distortion", "a sequence of numbers (OpenCV's order)")
    try:
        d = np.array(values, dtype=float).ravel()  # (1, 5) and (5, 1), as OpenCV gives them
    except (TypeError, ValueError):
        raise DataError("distortion must be numbers, got entries that are not numbers",
                        where="camera") from None
    counts, labels = DISTORTION_COUNTS[model], DISTORTION_LABELS[model]
    if d.size not in counts:
        takes = (f"{model} takes {' or '.join(str(n) for n in counts[1:])} distortion "
                 f"coefficients ({' '.join(labels)}) or none")
        if d.size == 14 and model != "equidistant":
            raise DataError("14 distortion coefficients (OpenCV's tilted-sensor model, with "
                            f"tau_x tau_y) are not supported; {takes}", where="camera")
        raise DataError(f"{takes}, got {d.size}", where="camera")
    for i, x in enumerate(d):
        if not abs(x) <= MAX_COORDINATE:
            raise DataError(f"distortion[{i}] ({labels[i]}) must be a finite number of at most "
                            f"{MAX_COORDINATE:g} in size, got {x:g}", where="camera")
    d.flags.writeable = False
    return d


@dataclass(frozen=True, eq=False)
class Camera:
    """A camera's intrinsics: focal lengths ``fx``, ``fy`` and principal point ``cx``,
    ``cy`` (pixels), the lens distortion (``distortion_model``, one of
    :data:`DISTORTION_MODELS`, and its coefficients in OpenCV's order, read-only), the
    image size ``width`` x ``height`` (pixels; both or neither) and a ``name``.

    Bad values are a :class:`~poecal.errors.DataError` naming the field (``camera: fx
    must be a positive number, got -3``); values of the wrong type a ``TypeError``.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: str = "plumb_bob"
    distortion: np.ndarray = ()  # type: ignore[assignment]
    width: int | None = None
    height: int | None = None
    name: str | None = None

    def __post_init__(self):
        for f in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, f, _bounded(getattr(self, f), f,
                                                 positive=f in ("fx", "fy")))
        if not isinstance(self.distortion_model, str):
            raise _type_error(self.distortion_model, "distortion_model",
                              f"a model name ({', '.join(DISTORTION_MODELS)})")
        if self.distortion_model not in DISTORTION_MODELS:
            raise DataError(f"distortion_model must be one of {', '.join(DISTORTION_MODELS)}, "
                            f"got {self.distortion_model!r}", where="camera")
        object.__setattr__(self, "distortion",
                           _coefficients(self.distortion, self.distortion_model))
        object.__setattr__(self, "width", _size(self.width, "width"))
        object.__setattr__(self, "height", _size(self.height, "height"))
        if (self.width is None) != (self.height is None):
            raise DataError("give both width and height of the image, or neither",
                            where="camera")
        if self.name is not None and not isinstance(self.name, str):
            raise _type_error(self.name, "name", "a string or None")

    # -- the parameters --------------------------------------------------------------
    @property
    def matrix(self) -> np.ndarray:
        """The camera matrix ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` (read-only)."""
        K = np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])
        K.flags.writeable = False
        return K

    @property
    def intrinsic_labels(self) -> tuple[str, ...]:
        """The names of :attr:`intrinsics`: ``("fx", "fy", "cx", "cy", "k1", ...)``."""
        n = self.distortion.size
        return ("fx", "fy", "cx", "cy") + DISTORTION_LABELS[self.distortion_model][:n]

    @property
    def intrinsics(self) -> np.ndarray:
        """``[fx, fy, cx, cy, *distortion]``, shape ``(P,)`` with ``P = 4 +
        len(distortion)`` (a new array)."""
        return np.concatenate([[self.fx, self.fy, self.cx, self.cy], self.distortion])

    def with_intrinsics(self, values: ArrayLike) -> Camera:
        """The same model, image size and name with the intrinsics ``values`` (shape
        ``(P,)``, in the order of :attr:`intrinsic_labels`), checked as at construction."""
        if values is None or isinstance(values, (str, bytes, dict)):
            raise _type_error(values, "values", f"a ({len(self.intrinsic_labels)},) array")
        try:
            v = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise DataError("expected numbers, got entries that are not numbers",
                            where="values") from None
        if v.shape != (len(self.intrinsic_labels),):
            raise DataError(f"expected {len(self.intrinsic_labels)} intrinsics "
                            f"({' '.join(self.intrinsic_labels)}), got shape {v.shape}",
                            where="values")
        return Camera(float(v[0]), float(v[1]), float(v[2]), float(v[3]),
                      self.distortion_model, v[4:], self.width, self.height, self.name)

    def _all_coefficients(self) -> np.ndarray:
        """The distortion padded with zeros to the model's full length (12 or 4)."""
        full = np.zeros(4 if self.distortion_model == "equidistant" else 12)
        full[:self.distortion.size] = self.distortion
        return full

    # -- projection ------------------------------------------------------------------
    def project(self, p_cam: ArrayLike) -> np.ndarray:
        """The pixels of points in the camera frame.

        Parameters
        ----------
        p_cam : array_like, shape (3, N) or (3,)
            Points in the camera frame, metres.

        Returns
        -------
        numpy.ndarray, shape (2, N) or (2,)
            ``(u, v)`` in pixels, as ``cv2.projectPoints`` (``cv2.fisheye.projectPoints``
            for ``equidistant``) gives them; NaN for a point with ``Z <= 0``.
        """
        return self._project(p_cam, jacobians=False)[0]

    def projection_jacobians(self, p_cam: ArrayLike
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pixels and their derivatives (analytic), for the points ``p_cam``.

        Parameters
        ----------
        p_cam : array_like, shape (3, N) or (3,)
            Points in the camera frame, metres.

        Returns
        -------
        uv : numpy.ndarray, shape (2, N)
            As :meth:`project`.
        d_point : numpy.ndarray, shape (2, 3, N)
            ``d(u, v) / d(X, Y, Z)``, pixels per metre.
        d_intrinsics : numpy.ndarray, shape (2, P, N)
            ``d(u, v) / d intrinsics``, in the order of :attr:`intrinsic_labels`.

        A single point ``(3,)`` gives ``(2,)``, ``(2, 3)`` and ``(2, P)``; every entry
        is NaN for a point with ``Z <= 0``.
        """
        return self._project(p_cam, jacobians=True)

    def _project(self, p_cam: ArrayLike, *, jacobians: bool):
        p, single = _pixels_or_points(p_cam, 3, "p_cam")
        z = np.where(p[2] > 0.0, p[2], np.nan)  # behind the camera: NaN all through
        a, b = p[0] / z, p[1] / z
        k = self._all_coefficients()
        if self.distortion_model == "equidistant":
            xd, yd, d_ab, d_k = fisheye_distort(k, a, b, jacobians)
        else:
            xd, yd, d_ab, d_k = pinhole_distort(k, a, b, jacobians)
        uv = np.stack([self.fx * xd + self.cx, self.fy * yd + self.cy])
        if not jacobians:
            return (uv[:, 0] if single else uv,)
        f = np.array([self.fx, self.fy])[:, None]
        d_ab = d_ab * f[:, :, None]                     # (2, 2, N): d(u, v) / d(a, b)
        d_point = np.empty((2, 3, p.shape[1]))
        d_point[:, 0] = d_ab[:, 0] / z
        d_point[:, 1] = d_ab[:, 1] / z
        d_point[:, 2] = -(d_ab[:, 0] * a + d_ab[:, 1] * b) / z
        n = self.distortion.size
        d_intr = np.zeros((2, 4 + n, p.shape[1]))
        d_intr[0, 0], d_intr[1, 1] = xd, yd
        d_intr[0, 2], d_intr[1, 3] = 1.0, 1.0
        d_intr[:, 4:] = d_k[:, :n] * f[:, :, None]
        d_intr[:, :, np.isnan(z)] = np.nan
        if single:
            return uv[:, 0], d_point[..., 0], d_intr[..., 0]
        return uv, d_point, d_intr

    # -- back from pixels ------------------------------------------------------------
    def normalize(self, uv: ArrayLike) -> np.ndarray:
        """The undistorted normalized coordinates ``(X/Z, Y/Z)`` of pixels: the inverse of
        :meth:`project` on the rays in front of the camera.

        Like ``cv2.undistortPoints`` (``cv2.fisheye.undistortPoints``) without ``R`` and
        ``P``, but solved by Newton's method on the model itself to about 1e-15 instead of
        a fixed number of iterations.

        Parameters
        ----------
        uv : array_like, shape (2, N) or (2,)
            Pixels.

        Returns
        -------
        numpy.ndarray, shape (2, N) or (2,)
            ``(X/Z, Y/Z)``; NaN for a pixel no ray in front of the camera projects to
            (beyond the radius where the lens model folds back, or NaN).
        """
        q, single = _pixels_or_points(uv, 2, "uv")
        xd, yd = (q[0] - self.cx) / self.fx, (q[1] - self.cy) / self.fy
        k = self._all_coefficients()
        if self.distortion_model == "equidistant":
            out = fisheye_undistort(k, xd, yd)
        else:
            out = pinhole_undistort(k, xd, yd)
        return out[:, 0] if single else out

    def in_image(self, uv: ArrayLike) -> np.ndarray:
        """Whether each pixel is on the image: ``-0.5 <= u <= width - 0.5`` and ``-0.5 <=
        v <= height - 0.5`` (the outer edges of the border pixels); without an image size,
        every finite pixel.  NaN (a point behind the camera) is never on it.

        Parameters
        ----------
        uv : array_like, shape (2, N) or (2,)

        Returns
        -------
        numpy.ndarray of bool, shape (N,) (or a scalar for one pixel)
        """
        q, single = _pixels_or_points(uv, 2, "uv")
        if self.width is None or self.height is None:
            ok = np.isfinite(q).all(axis=0)
        else:
            ok = ((q[0] >= -0.5) & (q[0] <= self.width - 0.5)
                  & (q[1] >= -0.5) & (q[1] <= self.height - 0.5))
        return ok[0] if single else ok
