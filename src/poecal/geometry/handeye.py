"""Closed-form hand-eye and robot-world/hand-eye frames: where the camera and the target are.

A camera on a robot (or a target on it) adds two unknown rigid frames to a calibration.
These solvers give them in closed form from poses, as the start of the fit:

* :func:`hand_eye_park_martin`, ``A_i X = X B_i`` from relative motions (Park and Martin
  1994, "Robot sensor calibration: solving AX = XB on the Euclidean group");
* :func:`robot_world_shah`, ``A_i X = Z B_i`` from absolute poses (Shah 2013, "Solving the
  robot-world/hand-eye calibration problem using the Kronecker product");
* :func:`robot_world_li`, the same equation solved as one linear system for both
  rotations and both translations (Li, Wang and Wu 2010, "Simultaneous robot-world and
  hand-eye calibration using dual-quaternions and Kronecker product", its Kronecker
  form);
* :func:`eye_in_hand_frames`, :func:`eye_to_hand_frames`: poecal's two setups, from the
  robot's flange poses and the per-view target poses of :func:`~poecal.geometry.pnp.solve_pnp`.

Each solver is the estimator of OpenCV's ``calibrateHandEye(method=CALIB_HAND_EYE_PARK)``
and ``calibrateRobotWorldHandEye(method=CALIB_ROBOT_WORLD_HAND_EYE_SHAH / _LI)`` (the
same equations, the same least squares, the same projections onto SO(3)), so on the
same poses they agree to round-off.  Poses are 4x4 ``T_a_b`` (``x_a = T_a_b x_b``:
OpenCV's ``b2a``, "transforms a point expressed in frame b to frame a").  Every input
pose is checked to be rigid and re-orthonormalized; every output rotation is orthonormal.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from poecal.errors import DataError
from poecal.kinematics.checks import require_array, require_choice
from poecal.kinematics.rigid import first_non_rigid, rigid_rows
from poecal.lie import se3, so3

__all__ = ["hand_eye_park_martin", "robot_world_shah", "robot_world_li",
           "eye_in_hand_frames", "eye_to_hand_frames", "METHODS"]

#: The closed-form methods of :func:`eye_in_hand_frames` and :func:`eye_to_hand_frames`.
METHODS = ("shah", "li", "park")
#: Below this fraction of the largest, a singular value counts as zero: the poses leave
#: a direction of the unknowns to round-off (all rotations about one axis, say).
_RANK_RATIO = 1e-9
_AXES = ("the motions between the poses rotate about parallel axes only, or not at all; "
         "they must rotate about at least two different axes")


def _poses(T: object, arg: str, minimum: int) -> np.ndarray:
    """``T`` as a checked ``(K, 4, 4)`` batch of rigid transforms, re-orthonormalized."""
    x = require_array(T, arg, (None, 4, 4), what="4x4 poses")
    if len(x) < minimum:
        raise DataError(f"need at least {minimum} poses, got {len(x)}", where=arg)
    bad = first_non_rigid(x)
    if bad is not None:
        raise DataError(bad[1], where=f"{arg}[{bad[0]}]")
    return rigid_rows(x)


def _pair(A: object, B: object, names: tuple[str, str], minimum: int
          ) -> tuple[np.ndarray, np.ndarray]:
    a, b = _poses(A, names[0], minimum), _poses(B, names[1], minimum)
    if len(a) != len(b):
        raise DataError(f"{len(a)} poses in {names[0]} but {len(b)} in {names[1]}; "
                        "pose i of one goes with pose i of the other", where=names[1])
    return a, b


def _onto_so3(M: np.ndarray) -> np.ndarray:
    """The rotation nearest ``s M`` with ``s = sign(det M)``: a rotation estimated up to
    scale and sign (OpenCV's ``normalizeRotation``)."""
    return so3.project_to_so3(np.sign(np.linalg.det(M)) * M)


def _lstsq(C: np.ndarray, d: np.ndarray, what: str, why: str = _AXES) -> np.ndarray:
    """The least-squares solution of ``C x = d``, refused when ``C`` is rank deficient."""
    x, _, _, s = np.linalg.lstsq(C, d, rcond=None)
    if s.size < C.shape[1] or s[-1] <= _RANK_RATIO * s[0]:
        raise DataError(f"the poses do not determine {what}: {why}")
    return x


def _park_martin(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    alpha = so3.log(A[:, :3, :3])  # (K, 3): axis times angle of each motion
    beta = so3.log(B[:, :3, :3])
    M = beta.T @ alpha  # sum_i beta_i alpha_i^T
    s = np.linalg.svd(M, compute_uv=False)
    if not s[0] > 0 or s[1] <= _RANK_RATIO * s[0]:
        raise DataError(f"the motions do not determine the rotation of X: {_AXES}")
    # (M^T M)^(-1/2) M^T is the orthogonal polar factor of M^T; with two or more
    # independent axes the nearest rotation is unique, and the SVD is its stable form
    R = so3.project_to_so3(M.T)
    C = (np.eye(3) - A[:, :3, :3]).reshape(-1, 3)
    d = (A[:, :3, 3] - B[:, :3, 3] @ R.T).reshape(-1)
    return se3.from_rotation_translation(R, _lstsq(C, d, "the translation of X"))


def hand_eye_park_martin(A: ArrayLike, B: ArrayLike) -> np.ndarray:
    """``X`` of ``A_i X = X B_i`` (Park and Martin 1994).

    The rotation from the motions' rotation vectors ``alpha_i = log R_Ai``,
    ``beta_i = log R_Bi``: ``M = sum_i beta_i alpha_i^T``, ``R_X = (M^T M)^(-1/2) M^T``;
    then the translation from the stacked ``(I - R_Ai) t_X = t_Ai - R_X t_Bi`` by least
    squares.

    For a camera on a flange (OpenCV's ``calibrateHandEye``): ``X = T_flange_cam``
    (``cam2gripper``), ``A_i = T_flange_j^-1 T_flange_i`` from the flange poses
    ``T_base_flange`` (``gripper2base``) and ``B_i = T_cam_target_j T_cam_target_i^-1``
    from the target poses (``target2cam``) of two views ``i, j``.

    Parameters
    ----------
    A, B : array_like, shape (K, 4, 4)
        Relative motions, ``K >= 2``, pair ``i`` taken in the same motion; at least two
        of them rotating about different axes.

    Returns
    -------
    X : ndarray, shape (4, 4)

    Raises
    ------
    DataError
        Shapes, poses that are not rigid, fewer than 2 motions, or rotation axes all
        parallel (no rotation at all included): ``X`` is then not unique.
    """
    a, b = _pair(A, B, ("A", "B"), 2)
    return _park_martin(a, b)


def _kron_rows(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``sum_i R_Bi (x) R_Ai`` (Kronecker product), ``(9, 9)``."""
    return np.einsum("nij,nkl->ikjl", B[:, :3, :3], A[:, :3, :3]).reshape(9, 9)


def _unvec_columns(v: np.ndarray) -> np.ndarray:
    """The 3x3 matrix whose column-major vectorization is ``v``."""
    return v.reshape(3, 3).T


def robot_world_shah(A: ArrayLike, B: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``X, Z`` of ``A_i X = Z B_i`` (Shah 2013).

    ``R_Ai R_X = R_Z R_Bi`` is ``(R_Bi (x) R_Ai) vec R_X = vec R_Z`` (column-major
    ``vec``), so ``vec R_X`` and ``vec R_Z`` are the first right and left singular
    vectors of ``sum_i R_Bi (x) R_Ai``, each projected onto SO(3); then both translations
    from the stacked ``-R_Ai t_X + t_Z = t_Ai - R_Z t_Bi`` by least squares.

    In OpenCV's ``calibrateRobotWorldHandEye`` terms: ``A_i = T_cam_world``
    (``R_world2cam``, ``t_world2cam``: the target, the "world", in the camera),
    ``B_i = T_gripper_base`` (``R_base2gripper``: the inverse of the flange pose),
    ``X = T_world_base`` (``base2world``), ``Z = T_cam_gripper`` (``gripper2cam``).

    Parameters
    ----------
    A, B : array_like, shape (K, 4, 4)
        Absolute poses, ``K >= 3``, pose ``i`` of both taken at the same time; the
        relative motions between them must rotate about at least two different axes.

    Returns
    -------
    X, Z : ndarray, shape (4, 4)

    Raises
    ------
    DataError
        Shapes, poses that are not rigid, fewer than 3 poses, or motions that leave
        ``X`` and ``Z`` undetermined.
    """
    a, b = _pair(A, B, ("A", "B"), 3)
    return _shah(a, b)


def _shah(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    U, s, Vt = np.linalg.svd(_kron_rows(a, b))
    # exact data: s[0] = K with a one-dimensional singular space; more than one
    # rotation pair satisfies every equation when s[1] reaches s[0] as well
    if s[0] - s[1] <= _RANK_RATIO * s[0]:
        raise DataError(f"the poses do not determine the rotations of X and Z: {_AXES}")
    RX = _onto_so3(_unvec_columns(Vt[0]))
    RZ = _onto_so3(_unvec_columns(U[:, 0]))
    K = len(a)
    C = np.zeros((K, 3, 6))
    C[:, :, :3] = -a[:, :3, :3]
    C[:, :, 3:] = np.eye(3)
    d = a[:, :3, 3] - b[:, :3, 3] @ RZ.T
    t = _lstsq(C.reshape(-1, 6), d.reshape(-1), "the translations of X and Z")
    return se3.from_rotation_translation(RX, t[:3]), se3.from_rotation_translation(RZ, t[3:])


def robot_world_li(A: ArrayLike, B: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``X, Z`` of ``A_i X = Z B_i`` as one linear system (Li, Wang and Wu 2010).

    With row-major ``vec``, each pose gives 12 equations linear in the 24 unknowns
    ``(vec R_X, vec R_Z, t_X, t_Z)``::

        (R_Ai (x) I) vec R_X - (I (x) R_Bi^T) vec R_Z              = 0     (9 rows)
                     (I (x) t_Bi^T) vec R_Z - R_Ai t_X + t_Z        = t_Ai  (3 rows)

    solved by least squares; the rotations are then projected onto SO(3) and the
    translations kept as solved (the paper's and OpenCV's ``CALIB_ROBOT_WORLD_HAND_EYE_LI``
    estimator: the rotations' scale comes from the translations, so it is the less
    robust of the two to noise; :func:`robot_world_shah` is the default).  The scale is
    lost altogether when ``t_Ai = R_Ai u - w`` for fixed ``u, w``: one point of A's
    second frame (the target) at one place of its first (the camera) in every pose, as
    for a camera always aimed at one point of the board from one distance; refused.

    Frames as in :func:`robot_world_shah`: ``A_i = T_cam_world`` (OpenCV ``world2cam``),
    ``B_i = T_gripper_base`` (``base2gripper``), ``X = T_world_base`` (``base2world``),
    ``Z = T_cam_gripper`` (``gripper2cam``).

    Parameters
    ----------
    A, B : array_like, shape (K, 4, 4)
        Absolute poses, ``K >= 3``.

    Returns
    -------
    X, Z : ndarray, shape (4, 4)

    Raises
    ------
    DataError
        Shapes, poses that are not rigid, fewer than 3 poses, or a rank-deficient system.
    """
    a, b = _pair(A, B, ("A", "B"), 3)
    return _li(a, b)


def _li(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    K, eye = len(a), np.eye(3)
    RA, RB = a[:, :3, :3], b[:, :3, :3]
    C = np.zeros((K, 12, 24))
    C[:, :9, :9] = np.einsum("nij,kl->nikjl", RA, eye).reshape(K, 9, 9)  # R_A (x) I
    C[:, :9, 9:18] = -np.einsum("ij,nlk->nikjl", eye, RB).reshape(K, 9, 9)  # I (x) R_B^T
    C[:, 9:, 9:18] = np.einsum("ij,nl->nijl", eye, b[:, :3, 3]).reshape(K, 3, 9)
    C[:, 9:, 18:21] = -RA
    C[:, 9:, 21:24] = eye
    d = np.zeros((K, 12))
    d[:, 9:] = a[:, :3, 3]
    x = _lstsq(C.reshape(-1, 24), d.reshape(-1), "X and Z by Li's linear system",
               _AXES + "; or one point of the first frame of A (the target) stays at one "
               "place in every A_i (a camera aimed at one point of the target from one "
               "distance), which leaves the system's scale free: use method 'shah'")
    X = se3.from_rotation_translation(_onto_so3(x[:9].reshape(3, 3)), x[18:21])
    Z = se3.from_rotation_translation(_onto_so3(x[9:18].reshape(3, 3)), x[21:24])
    return X, Z


def _mean_pose(T: np.ndarray) -> np.ndarray:
    """The rotation nearest the mean rotation matrix and the mean translation."""
    return se3.from_rotation_translation(so3.project_to_so3(T[:, :3, :3].mean(axis=0)),
                                         T[:, :3, 3].mean(axis=0))


def _views(T_base_flange: object, T_cam_target: object, method: object
           ) -> tuple[np.ndarray, np.ndarray, str, np.ndarray, np.ndarray]:
    """The checked poses, the method, and the view pairs ``i < j`` of Park's motions."""
    F, C = _pair(T_base_flange, T_cam_target, ("T_base_flange", "T_cam_target"), 3)
    m = require_choice(method, "method", METHODS)
    i, j = np.triu_indices(len(F), 1)
    return F, C, m, i, j


def eye_in_hand_frames(T_base_flange: ArrayLike, T_cam_target: ArrayLike,
                       method: str = "shah") -> tuple[np.ndarray, np.ndarray]:
    """The camera on the flange and the fixed target in the base, from ``K`` views.

    View ``i``: ``T_cam_target_i = T_cam_flange T_flange_base_i T_base_target``, i.e.
    ``A_i X = Z B_i`` with ``A_i = T_cam_target_i``, ``B_i = T_base_flange_i^-1``,
    ``X = T_target_base``, ``Z = T_cam_flange``.

    Parameters
    ----------
    T_base_flange : array_like, shape (K, 4, 4)
        The robot's (nominal) flange poses in its base, ``K >= 3``.  OpenCV's
        ``gripper2base``.
    T_cam_target : array_like, shape (K, 4, 4)
        The target's pose in the camera in the same views (:func:`~poecal.geometry.pnp.solve_pnp`).
        OpenCV's ``target2cam``.
    method : {"shah", "li", "park"}
        :func:`robot_world_shah`, :func:`robot_world_li`, or :func:`hand_eye_park_martin`
        on the relative motions of every pair of views ``i < j`` (OpenCV's
        ``calibrateHandEye`` pairs: ``A = T_base_flange_j^-1 T_base_flange_i``,
        ``B = T_cam_target_j T_cam_target_i^-1``), the target then the mean of its ``K``
        estimates ``(T_base_flange_i X T_cam_target_i)^-1`` (rotation: the mean matrix
        projected onto SO(3)).

    Returns
    -------
    T_flange_cam : ndarray, shape (4, 4)
        The camera in the flange frame (OpenCV's ``cam2gripper``).
    T_target_base : ndarray, shape (4, 4)
        The robot's base in the target frame.

    Raises
    ------
    DataError
        Shapes, poses that are not rigid, fewer than 3 views, an unknown method, or
        views that do not determine the frames (rotations about one axis only).
    """
    F, C, m, i, j = _views(T_base_flange, T_cam_target, method)
    if m == "park":
        X = _park_martin(se3.inverse(F[j]) @ F[i], C[j] @ se3.inverse(C[i]))
        return X, _mean_pose(se3.inverse(F @ X @ C))
    X, Z = (_shah if m == "shah" else _li)(C, se3.inverse(F))
    return se3.inverse(Z), X


def eye_to_hand_frames(T_base_flange: ArrayLike, T_cam_target: ArrayLike,
                       method: str = "shah") -> tuple[np.ndarray, np.ndarray]:
    """The target on the flange and the fixed camera's view of the base, from ``K`` views.

    View ``i``: ``T_cam_target_i = T_cam_base T_base_flange_i T_flange_target``, i.e.
    ``A_i X = Z B_i`` with ``A_i = T_cam_target_i``, ``B_i = T_base_flange_i``,
    ``X = T_target_flange``, ``Z = T_cam_base``.  (OpenCV's ``calibrateHandEye`` takes
    the same case with ``base2gripper`` passed for ``gripper2base`` and returns
    ``cam2base``, ``T_cam_base^-1``.)

    Parameters
    ----------
    T_base_flange : array_like, shape (K, 4, 4)
        The robot's (nominal) flange poses in its base, ``K >= 3``.
    T_cam_target : array_like, shape (K, 4, 4)
        The target's pose in the camera in the same views (:func:`~poecal.geometry.pnp.solve_pnp`).
    method : {"shah", "li", "park"}
        As in :func:`eye_in_hand_frames`; "park" solves
        ``(T_base_flange_j^-1 T_base_flange_i) X = X (T_cam_target_j^-1 T_cam_target_i)``
        for ``X = T_flange_target`` over every pair ``i < j``, then the camera is the mean
        of its ``K`` estimates ``T_cam_target_i X^-1 T_base_flange_i^-1``.

    Returns
    -------
    T_flange_target : ndarray, shape (4, 4)
        The target in the flange frame.
    T_cam_base : ndarray, shape (4, 4)
        The robot's base in the camera frame.

    Raises
    ------
    DataError
        As :func:`eye_in_hand_frames`.
    """
    F, C, m, i, j = _views(T_base_flange, T_cam_target, method)
    if m == "park":
        X = _park_martin(se3.inverse(F[j]) @ F[i], se3.inverse(C[j]) @ C[i])
        return X, _mean_pose(C @ se3.inverse(X) @ se3.inverse(F))
    X, Z = (_shah if m == "shah" else _li)(C, F)
    return se3.inverse(X), Z
