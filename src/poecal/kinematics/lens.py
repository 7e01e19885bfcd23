"""OpenCV's lens models as plain batched functions: normalized -> distorted coordinates.

The math behind :class:`poecal.kinematics.camera.Camera` (whose docstring gives the
formulas and cites OpenCV's documentation).  Coordinates are normalized image coordinates,
``a = X/Z, b = Y/Z`` (undistorted) and ``x", y"`` (distorted, before ``fx, fy, cx, cy``),
each an array of any shape (one entry per point).  :func:`pinhole_distort` is the
rational model with thin prism (``cv2.projectPoints``: 12 coefficients, plumb_bob and
shorter vectors padded with zeros), :func:`fisheye_distort` ``cv2.fisheye``'s model (4
coefficients); each also gives its derivatives.  The ``*_undistort`` functions invert
them by Newton's method (to about 1e-15, where ``cv2.undistortPoints`` stops after a
fixed number of fixed-point steps).
"""

from __future__ import annotations

import numpy as np

__all__ = ["pinhole_distort", "fisheye_distort", "pinhole_undistort", "fisheye_undistort"]

_NEWTON_STEPS = 40  # Newton converges in 3-6 steps for real lenses
_SMALL_R = 1e-4     # fisheye: below this radius, (d s / d r) / r from its series


def pinhole_distort(k: np.ndarray, a: np.ndarray, b: np.ndarray, jacobians: bool = False):
    """``x", y"`` of the rational model with thin prism (k: 12 coefficients, OpenCV's order);
    with ``jacobians``, ``d(x", y")/d(a, b)`` ``(2, 2, N)`` and ``d(x", y")/dk``
    ``(2, 12, N)``."""
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = k
    r2 = a * a + b * b
    r4 = r2 * r2
    r6 = r4 * r2
    num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    c = num / den
    ab = a * b
    xd = a * c + 2.0 * p1 * ab + p2 * (r2 + 2.0 * a * a) + s1 * r2 + s2 * r4
    yd = b * c + p1 * (r2 + 2.0 * b * b) + 2.0 * p2 * ab + s3 * r2 + s4 * r4
    if not jacobians:
        return xd, yd, None, None
    dc = ((k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)) * den
          - num * (k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2))) / (den * den)  # dc / d(r^2)
    sx = s1 + 2.0 * s2 * r2
    sy = s3 + 2.0 * s4 * r2
    d_ab = np.empty((2, 2) + a.shape)
    d_ab[0, 0] = c + 2.0 * a * a * dc + 2.0 * p1 * b + 6.0 * p2 * a + 2.0 * a * sx
    d_ab[0, 1] = 2.0 * ab * dc + 2.0 * p1 * a + 2.0 * p2 * b + 2.0 * b * sx
    d_ab[1, 0] = 2.0 * ab * dc + 2.0 * p1 * a + 2.0 * p2 * b + 2.0 * a * sy
    d_ab[1, 1] = c + 2.0 * b * b * dc + 6.0 * p1 * b + 2.0 * p2 * a + 2.0 * b * sy
    d_k = np.zeros((2, 12) + a.shape)
    for i, rn in ((0, r2), (1, r4), (4, r6)):          # k1, k2, k3: numerator
        d_k[0, i], d_k[1, i] = a * rn / den, b * rn / den
    for i, rn in ((5, r2), (6, r4), (7, r6)):          # k4, k5, k6: denominator
        d_k[0, i], d_k[1, i] = -a * c * rn / den, -b * c * rn / den
    d_k[0, 2], d_k[1, 2] = 2.0 * ab, r2 + 2.0 * b * b  # p1
    d_k[0, 3], d_k[1, 3] = r2 + 2.0 * a * a, 2.0 * ab  # p2
    d_k[0, 8], d_k[0, 9], d_k[1, 10], d_k[1, 11] = r2, r4, r2, r4  # s1..s4
    return xd, yd, d_ab, d_k


def fisheye_distort(k: np.ndarray, a: np.ndarray, b: np.ndarray, jacobians: bool = False):
    """``x", y"`` of OpenCV's fisheye model (k: 4 coefficients); with ``jacobians``,
    ``d(x", y")/d(a, b)`` ``(2, 2, N)`` and ``d(x", y")/dk`` ``(2, 4, N)``.

    With ``s = theta_d / r`` (1 at ``r = 0``), ``x" = s a``; the derivative of ``s`` enters
    as ``g = (ds/dr) / r``, whose closed form cancels for small ``r``: below
    :data:`_SMALL_R` it comes from the series ``s = 1 + (k1 - 1/3) r^2 + (1/5 - k1 + k2)
    r^4 + O(r^6)``."""
    k1, k2, k3, k4 = k
    r2 = a * a + b * b
    r = np.sqrt(r2)
    t = np.arctan(r)
    t2 = t * t
    poly = 1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))
    rs = np.where(r > 0.0, r, 1.0)
    t_over_r = np.where(r > 0.0, t / rs, 1.0)  # theta / r
    s = t_over_r * poly
    xd, yd = s * a, s * b
    if not jacobians:
        return xd, yd, None, None
    dpoly = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
    small = r < _SMALL_R
    rb = np.where(small, 1.0, r)  # the closed form only where r is not small
    tb = np.where(small, np.pi / 4.0, t)
    pb = np.where(small, 1.0, poly)
    db = np.where(small, 1.0, dpoly)
    g = np.where(small, 2.0 * (k1 - 1.0 / 3.0) + 4.0 * (0.2 - k1 + k2) * r2,
                 (db * rb / (1.0 + rb * rb) - tb * pb) / (rb * rb * rb))
    d_ab = np.empty((2, 2) + a.shape)
    d_ab[0, 0] = s + g * a * a
    d_ab[0, 1] = d_ab[1, 0] = g * a * b
    d_ab[1, 1] = s + g * b * b
    d_k = np.empty((2, 4) + a.shape)
    power = t_over_r
    for i in range(4):
        power = power * t2  # d s / d k_(i+1) = theta^(2i+3) / r
        d_k[0, i], d_k[1, i] = power * a, power * b
    return xd, yd, d_ab, d_k


def pinhole_undistort(k: np.ndarray, xd: np.ndarray, yd: np.ndarray) -> np.ndarray:
    """``(a, b)`` ``(2, ...)`` with ``pinhole_distort(k, a, b) = (xd, yd)``: Newton's method
    from ``(xd, yd)``; NaN where it finds no root on the unfolded side of the model (the
    determinant of ``d(x", y")/d(a, b)`` positive, the ray on the pixel's side)."""
    a, b = xd.copy(), yd.copy()
    with np.errstate(all="ignore"):  # a pixel beyond the fold diverges: NaN at the end
        for _ in range(_NEWTON_STEPS):
            x, y, J, _ = pinhole_distort(k, a, b, True)
            det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
            ex, ey = x - xd, y - yd
            da = (J[1, 1] * ex - J[0, 1] * ey) / det
            db = (J[0, 0] * ey - J[1, 0] * ex) / det
            a, b = a - da, b - db
            if not np.any(np.abs(da) + np.abs(db) > 1e-15 * (1.0 + np.abs(a) + np.abs(b))):
                break
        x, y, J, _ = pinhole_distort(k, a, b, True)
        det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
        # a root beyond the fold can have det > 0 with the ray flipped through the centre
        # (c < 0: r - 0.5 r^3 = 0.9 at r = -1.74): the ray must point the pixel's way
        ok = (np.abs(x - xd) + np.abs(y - yd) <= 1e-12 * (1.0 + np.abs(xd) + np.abs(yd))) \
            & (det > 0.0) & (a * xd + b * yd >= 0.0)
    return np.where(ok, np.stack([a, b]), np.nan)


def _theta_d(k: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``theta_d(theta)`` of the fisheye model and its derivative."""
    k1, k2, k3, k4 = k
    t2 = t * t
    return (t * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))),
            1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4))))


def fisheye_undistort(k: np.ndarray, xd: np.ndarray, yd: np.ndarray) -> np.ndarray:
    """``(a, b)`` ``(2, ...)`` of the fisheye model: ``theta`` from ``theta_d = |(xd, yd)|``
    by Newton's method, then ``r = tan(theta)`` along the pixel's direction; NaN where no
    ``theta`` in ``[0, pi/2)`` on the increasing branch of ``theta_d(theta)`` gives it."""
    td = np.hypot(xd, yd)
    t = td.copy()
    with np.errstate(all="ignore"):
        for _ in range(_NEWTON_STEPS):
            f, df = _theta_d(k, t)
            step = (f - td) / df
            t = t - step
            if not np.any(np.abs(step) > 1e-15 * (1.0 + np.abs(t))):
                break
        f, df = _theta_d(k, t)
        ok = (np.abs(f - td) <= 1e-12 * (1.0 + td)) & (df > 0.0) & (t >= 0.0) \
            & (t < 0.5 * np.pi)
        scale = np.where(td > 0.0, np.tan(t) / np.where(td > 0.0, td, 1.0), 1.0)
    return np.where(ok, np.stack([xd * scale, yd * scale]), np.nan)
