"""A target's pose in one camera view from its points: closed-form start, then refinement.

The camera is OpenCV's: x right, y down, z forward (along the optical axis), and a point
``p`` of the camera frame is seen at the undistorted *normalized* image coordinates
``(p_x / p_z, p_y / p_z)`` -- pixels with the intrinsics and the lens distortion taken
out.  :func:`solve_pnp` returns ``T_cam_target``, the pose with
``x_cam = R x_target + t``: OpenCV's ``rvec``, ``tvec`` of ``solvePnP`` as one 4x4.

The start, in closed form:

* **planar targets** (a checkerboard, a ChArUco board, any points on one plane, in any
  plane of the target frame; "planar" as OpenCV decides it, the least principal variance
  below 1e-3 of the middle one): the plane's own frame from the SVD of the centred points,
  the homography from that plane to the image (Hartley-normalized DLT, >= 4 points),
  decomposed as in Zhang's method with ``K = I`` (``H ~ [r1 r2 t]``), the rotation
  projected onto SO(3).  Of the two signs of ``H`` the one with the target in front;
* **other point sets** (>= 6 points not on one plane): the DLT of the 3x4 projection
  ``P ~ [R | t]`` (Hartley-normalized), its left 3x3 block projected onto SO(3).  From
  few noisy points far away ``P`` can be far from a scaled rotation and the start can
  put points behind the camera; then both signs of ``P`` and the best-fitting plane's
  homography are refined, and the lowest minimum with every point in front is taken.

Then Levenberg-Marquardt on the reprojection error in normalized coordinates (a rotation
vector increment on the left, ``R <- exp([dw]) R``, and ``t <- t + dt``), the cost
OpenCV's ``SOLVEPNP_ITERATIVE`` minimizes in pixels (the same minimum when
``fx = fy``).  A step may not carry a point through the camera's plane, unless the
start already had points behind it.

Which side of a board faces the camera is not refused here: a board can be printed
either way round and the pose is the same rigid motion.  :func:`faces_camera` tells the
caller which side of the target plane the camera is on.  In OpenCV's checkerboard
convention (corners ``(c s, r s, 0)`` in the order ``findChessboardCorners`` returns
them) the camera looks along the board's +z axis, so the printed side's outward normal
is the board's -z axis, the default of :func:`faces_camera`.  A planar target's points
given in mirrored order (columns right to left) are the same board seen from behind: a
valid pose, with :func:`faces_camera` False.

A solution that puts a point at ``z <= 0`` (behind the camera) is refused: points behind
the camera were not seen, so the correspondences are wrong.  Messages name no file:
the caller knows the file and the view and adds them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics.checks import require_array, type_error
from poecal.lie import se3, so3

__all__ = ["solve_pnp", "faces_camera", "PLANAR_RATIO"]

#: A point set is planar when its least principal variance is below this fraction of
#: the middle one (OpenCV's rule in ``cvFindExtrinsicCameraParams2``).
PLANAR_RATIO = 1e-3
#: Points whose second principal spread is below this fraction of the first lie on a line.
_LINE_RATIO = 1e-6
#: A DLT system whose second-smallest singular value is below this fraction of the
#: largest has more than one solution: the points do not determine the pose.
_RANK_RATIO = 1e-10
_MAX_ITERATIONS = 100


def _normalizing(points: np.ndarray) -> np.ndarray:
    """Hartley's similarity for ``(d, N)`` points: centroid to 0, mean distance sqrt(d)."""
    d = points.shape[0]
    c = points.mean(axis=1)
    spread = np.linalg.norm(points - c[:, None], axis=0).mean()
    s = np.sqrt(d) / spread
    T = np.eye(d + 1)
    T[:d, :d] *= s
    T[:d, d] = -s * c
    return T


def _homogeneous(points: np.ndarray) -> np.ndarray:
    return np.vstack([points, np.ones(points.shape[1])])


def _null_vector(M: np.ndarray, unknowns: int, what: str) -> np.ndarray:
    """The unit vector of the one-dimensional null space of the DLT system ``M``."""
    _, s, Vt = np.linalg.svd(M)
    if s.size < unknowns - 1 or s[unknowns - 2] <= _RANK_RATIO * s[0]:
        raise DataError(f"the points do not determine the pose: {what}")
    return Vt[-1]


def _planar_start(obj: np.ndarray, img: np.ndarray, frame: np.ndarray,
                  centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Zhang's decomposition of the homography from the plane (its frame ``frame``,
    origin ``centre``) to the normalized image."""
    plane = (frame.T @ (obj - centre[:, None]))[:2]
    Tp, Ti = _normalizing(plane), _normalizing(img)
    p = Tp @ _homogeneous(plane)
    q = Ti @ _homogeneous(img)
    n = obj.shape[1]
    M = np.zeros((2 * n, 9))
    M[0::2, 0:3] = p.T
    M[1::2, 3:6] = p.T
    M[0::2, 6:9] = -q[0][:, None] * p.T
    M[1::2, 6:9] = -q[1][:, None] * p.T
    h = _null_vector(M, 9, "the plane's points do not fix a homography (all but one of "
                           "them on one line: three of four, say)")
    H = np.linalg.solve(Ti, h.reshape(3, 3) @ Tp)
    scale = 2.0 / (np.linalg.norm(H[:, 0]) + np.linalg.norm(H[:, 1]))
    # H[:, 2] images the plane's origin, the points' centroid: in front when t_z > 0
    scale *= np.sign(H[2, 2]) or 1.0
    r1, r2, t = scale * H[:, 0], scale * H[:, 1], scale * H[:, 2]
    R_plane = so3.project_to_so3(np.column_stack([r1, r2, np.cross(r1, r2)]))
    R = R_plane @ frame.T
    return R, t - R @ centre


def _general_starts(obj: np.ndarray, img: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The DLT of ``P ~ [R | t]`` (normalized coordinates: ``K = I``): ``P`` and ``-P``,
    each's left block projected onto SO(3), the one with more points in front first."""
    To, Ti = _normalizing(obj), _normalizing(img)
    X = (To @ _homogeneous(obj)).T
    q = Ti @ _homogeneous(img)
    n = obj.shape[1]
    M = np.zeros((2 * n, 12))
    M[0::2, 0:4] = X
    M[1::2, 4:8] = X
    M[0::2, 8:12] = -q[0][:, None] * X
    M[1::2, 8:12] = -q[1][:, None] * X
    p = _null_vector(M, 12, "the points are degenerate for the DLT")
    P = np.linalg.solve(Ti, p.reshape(3, 4) @ To)
    # P is known up to sign.  Exact data: one sign has det(P[:, :3]) > 0 and every point
    # in front.  From few noisy points P[:, :3] can be far from a scaled rotation and the
    # two signs' projections onto SO(3) are two different starts: both are tried
    scale = np.linalg.svd(P[:, :3], compute_uv=False).mean()
    starts = [(so3.project_to_so3(s * P[:, :3]), s * P[:, 3] / scale) for s in (1.0, -1.0)]
    return sorted(starts, key=lambda Rt: -np.sum((Rt[0] @ obj + Rt[1][:, None])[2] > 0))


def _residuals(R: np.ndarray, t: np.ndarray, obj: np.ndarray, img: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Reprojection residuals ``(2, N)`` and the camera-frame points ``(3, N)``."""
    p = R @ obj + t[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        return p[:2] / p[2] - img, p


def _jacobian(p: np.ndarray, Rx: np.ndarray) -> np.ndarray:
    """``d residual / d (dw, dt)``, shape ``(N, 2, 6)``, at the camera-frame points
    ``p = R x + t`` for the increment ``R <- exp([dw]) R``, ``t <- t + dt``
    (``Rx = R x``)."""
    n = p.shape[1]
    z = p[2]
    dproj = np.zeros((n, 2, 3))
    dproj[:, 0, 0] = dproj[:, 1, 1] = 1.0 / z
    dproj[:, 0, 2] = -p[0] / z**2
    dproj[:, 1, 2] = -p[1] / z**2
    dp = np.empty((n, 3, 6))
    dp[:, :, :3] = -so3.hat(Rx.T)  # d(exp([dw]) R x)/d dw = -[R x]
    dp[:, :, 3:] = np.eye(3)
    return dproj @ dp


def _cost(r: np.ndarray, p: np.ndarray, in_front: bool) -> float:
    """The sum of squares; infinite for a pose that puts a point behind the camera when
    ``in_front`` (a step must not carry a point through the camera's plane)."""
    c = float(np.sum(r * r))
    return c if np.isfinite(c) and (not in_front or np.all(p[2] > 0)) else np.inf


def _refine(R: np.ndarray, t: np.ndarray, obj: np.ndarray, img: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Levenberg-Marquardt from ``(R, t)``; returns ``R, t``, residuals and points."""
    r, p = _residuals(R, t, obj, img)
    # a start with points behind the camera (a DLT from few noisy points) is refined
    # without the guard, as OpenCV does, and judged by the caller at the end
    in_front = bool(np.all(p[2] > 0))
    cost = _cost(r, p, in_front)
    if not np.isfinite(cost):
        return R, t, r, p
    damping = 1e-6
    for _ in range(_MAX_ITERATIONS):
        J = _jacobian(p, p - t[:, None])
        A = np.einsum("nki,nkj->ij", J, J)
        g = np.einsum("nki,kn->i", J, r)
        while True:
            step = -np.linalg.solve(A + damping * np.diag(np.diag(A)), g)
            R_new = so3.exp(step[:3]) @ R
            t_new = t + step[3:]
            r_new, p_new = _residuals(R_new, t_new, obj, img)
            cost_new = _cost(r_new, p_new, in_front)
            if cost_new <= cost or damping > 1e8:
                break
            damping *= 10.0
        if cost_new > cost:  # no step along the gradient lowers the cost: a minimum
            break
        small = np.linalg.norm(step) <= 1e-15 * (1.0 + np.linalg.norm(t))
        done = small or cost - cost_new <= 1e-30 + 1e-16 * cost
        R, t, r, p, cost = R_new, t_new, r_new, p_new, cost_new
        damping = max(damping / 10.0, 1e-12)
        if done:
            break
    return so3.project_to_so3(R), t, r, p


def _best_minimum(starts: list[tuple[np.ndarray, np.ndarray]], obj: np.ndarray,
                  img: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The refinement of the first start that has every point in front (its minimum has
    too), else the lowest minimum with every point in front of all the starts' (else the
    first start's, for the caller's refusal)."""
    best, best_cost = None, np.inf
    for R, t in starts:
        in_front = bool(np.all((R @ obj + t[:, None])[2] > 0))
        R, t, r, p = _refine(R, t, obj, img)
        cost = float(np.sum(r * r)) if np.all(p[2] > 0) else np.inf
        if best is None or cost < best_cost:
            best, best_cost = (R, t, r, p), cost
        if in_front:
            break
    return best


def _checked_points(object_points: ArrayLike, normalized: ArrayLike
                    ) -> tuple[np.ndarray, np.ndarray]:
    obj = require_array(object_points, "object_points", (3, None),
                        what="target coordinates (m), one column a point")
    img = require_array(normalized, "normalized", (2, None),
                        what="normalized image coordinates, one column a point")
    if obj.shape[1] != img.shape[1]:
        raise DataError(f"{obj.shape[1]} target points but {img.shape[1]} image points; "
                        "each column of one is the same point as that column of the other")
    if obj.shape[1] < 4:
        raise DataError(f"a pose needs at least 4 points, got {obj.shape[1]}")
    return obj, img


def _principal_plane(obj: np.ndarray, img: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, bool]:
    """The frame (a rotation, its z the normal) and the centre of the points' best-fitting
    plane, and whether they lie on it (:data:`PLANAR_RATIO`); the degenerate refused."""
    centre = obj.mean(axis=1)
    U, s, _ = np.linalg.svd(obj - centre[:, None], full_matrices=False)
    if s[0] <= 1e-12 * (1.0 + np.abs(centre).max()):
        raise DataError("the target points all coincide")
    if s[1] <= _LINE_RATIO * s[0]:
        raise DataError("the target points lie on one line: a line does not fix a pose")
    spread = np.linalg.svd(img - img.mean(axis=1, keepdims=True), compute_uv=False)
    if spread[1] <= _LINE_RATIO * spread[0]:
        raise DataError("the image points lie on one line (or coincide): the target is "
                        "seen edge-on, or the points are not its image")
    planar = bool(s[2] ** 2 < PLANAR_RATIO * s[1] ** 2)
    if not planar and obj.shape[1] < 6:
        raise DataError(f"points not on one plane need at least 6 for a pose, got "
                        f"{obj.shape[1]}")
    frame = U.copy()
    frame[:, 2] = np.cross(U[:, 0], U[:, 1])  # a proper rotation: right-handed
    return frame, centre, planar


def solve_pnp(object_points: ArrayLike, normalized: ArrayLike) -> tuple[np.ndarray, float]:
    """The target's pose in the camera from its points and their normalized images.

    Closed-form start (homography for planar targets, DLT otherwise) refined by
    Levenberg-Marquardt on the reprojection error; see the module docstring.

    Parameters
    ----------
    object_points : array_like, shape (3, N)
        The points in the target frame (m).  At least 4 on one plane, or at least 6 not
        on one plane.
    normalized : array_like, shape (2, N)
        Their undistorted normalized image coordinates ``(x/z, y/z)`` in OpenCV's camera
        frame (x right, y down, z forward); column ``i`` is point ``i``.

    Returns
    -------
    T_cam_target : ndarray, shape (4, 4)
        ``x_cam = R x_target + t`` (OpenCV's ``rvec``, ``tvec``), rotation orthonormal.
    rms : float
        ``sqrt(sum |residual_i|^2 / N)``: the root-mean-square distance (normalized
        units, multiply by the focal length for pixels) between the observed and the
        reprojected points.

    Raises
    ------
    DataError
        Fewer than 4 points; fewer than 6 points not on one plane; points that coincide
        or lie on a line; images that do not determine the pose (a board seen edge-on);
        a solution with a point at ``z <= 0`` (behind the camera).

    Examples
    --------
    >>> obj = np.array([[0, .1, .1, 0], [0, 0, .1, .1], [0, 0, 0, 0]], float)
    >>> T, rms = solve_pnp(obj, (obj[:2] - .05) / 1.0)  # the board 1 m ahead
    >>> np.round(T[:3, 3], 6).tolist(), rms < 1e-12
    ([-0.05, -0.05, 1.0], True)
    """
    obj, img = _checked_points(object_points, normalized)
    frame, centre, planar = _principal_plane(obj, img)
    starts = [_planar_start(obj, img, frame, centre)]
    if not planar:
        starts = _general_starts(obj, img) + starts  # the best plane's homography last
    R, t, r, p = _best_minimum(starts, obj, img)
    behind = np.flatnonzero(~(p[2] > 0))
    if behind.size:
        i = int(behind[0])
        raise DataError(f"the pose puts {behind.size} of {obj.shape[1]} points behind the "
                        f"camera (point {i} at z = {p[2, i]:.3g} m): the image points do not "
                        "match the target points (order, or the wrong target)")
    rms = float(np.sqrt(np.sum(r * r) / obj.shape[1]))
    return se3.from_rotation_translation(R, t), rms


def faces_camera(T_cam_target: ArrayLike, normal: ArrayLike = (0.0, 0.0, -1.0),
                 point: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Whether the camera is on the side of the target plane that ``normal`` points to.

    The plane passes through ``point`` with normal ``normal`` (both in the target frame);
    the camera centre is on its ``normal`` side when
    ``(R n) . (0 - (R point + t)) > 0``.  The default is OpenCV's checkerboard convention:
    the board's z axis points away from the camera, so the printed face's outward normal
    is -z and a board seen from its printed side gives True.

    Parameters
    ----------
    T_cam_target : array_like, shape (..., 4, 4)
        Target poses in the camera (as :func:`solve_pnp` returns them).
    normal : array_like, shape (3,)
        The outward normal of the face, target frame (need not be unit).
    point : array_like, shape (3,)
        A point of the target plane, target frame (m).

    Returns
    -------
    ndarray of bool, shape (...)
    """
    if T_cam_target is None or isinstance(T_cam_target, (str, bytes, dict)):
        raise type_error(T_cam_target, "T_cam_target", "(..., 4, 4) poses")
    try:
        T = np.asarray(T_cam_target, dtype=float)
    except (TypeError, ValueError):
        raise DataError("expected (..., 4, 4) poses, got entries that are not numbers",
                        where="T_cam_target") from None
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise DataError(f"expected (..., 4, 4) poses, got shape {T.shape}",
                        where="T_cam_target")
    n = require_array(normal, "normal", (3,))
    x = require_array(point, "point", (3,))
    R, t = T[..., :3, :3], T[..., :3, 3]
    n_cam = R @ n
    x_cam = R @ x + t
    return np.einsum("...i,...i->...", n_cam, -x_cam) > 0
