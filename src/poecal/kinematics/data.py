"""Per-evaluation chain data beside the immutable model (pinocchio's Model/Data split).

One :class:`ChainState` holds, for a batch of ``N`` configurations, the world-
frame prefix poses ``base E_1 ... E_k`` (``E_i = exp([A_i] x_i)``, eq 19) and the
tool pose ``T = base f(q)``, batch-last (see :mod:`poecal.kinematics.batch`).  The
calibration's parameter blocks read their Jacobian columns from it, so the chain
is evaluated once per iteration, not once per block.  It is computed by
:func:`chain_state` and never changes afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from poecal.errors import ModelError
from poecal.kinematics import batch
from poecal.kinematics.fk import check_joints
from poecal.kinematics.joints import joint_variables
from poecal.kinematics.model import RobotModel
from poecal.lie import se3

__all__ = ["ChainState", "Buffers", "chain_state", "station_poses", "scratch"]

_IDENTITY_TWISTS = np.eye(6)


@dataclass(frozen=True, eq=False)
class ChainState:
    """Chain quantities at ``N`` configurations, batch-last.

    Attributes
    ----------
    model : RobotModel
    q : ndarray, shape (N, n)
        Joint readings.
    t : ndarray, shape (n, N)
        Joint variables ``q + offsets`` plus the joint errors
        (:func:`poecal.kinematics.joints.joint_variables`), batch-last.
    prefix : tuple of ndarray, length n + 1
        ``prefix[k]`` = affine block ``(3, 4, N)`` of ``base E_1 ... E_k`` (world
        frame); ``prefix[0]`` is the base.
    T : ndarray, shape (3, 4, N)
        World-frame tool pose ``base f(q)``.
    torques : ndarray, shape (n, N), or None
        Gravity torques at ``q + offsets``, when the chain needed them (a model
        with loads and a non-zero compliance); else None
        (:func:`poecal.kinematics.joints.torques_at` computes them).
    station : ndarray of int, shape (N,), or None
        Index into ``station_names`` of the instrument station whose frame each
        configuration is expressed in (:mod:`poecal.kinematics.stations`): the
        "world" of that column of ``prefix`` and ``T`` is that station's frame,
        ``prefix[0] = inverse(station pose) @ base``.  None: the measurement frame.
    station_names : tuple of str
    """

    model: RobotModel
    q: np.ndarray
    t: np.ndarray
    prefix: tuple[np.ndarray, ...]
    T: np.ndarray
    torques: np.ndarray | None = None
    station: np.ndarray | None = None
    station_names: tuple[str, ...] = ()

    @property
    def n_configurations(self) -> int:
        return int(self.q.shape[0])

    def ad_prefix(self, k: int, G: np.ndarray) -> np.ndarray:
        """``Ad_{prefix[k]} G`` for constant twists: ``(6,)`` -> ``(6, N)``, ``(6, g)`` ->
        ``(6, g, N)``."""
        if G.ndim == 1:
            return batch.adjoint_columns(self.prefix[k], G[:, None])[:, 0]
        return batch.adjoint_columns(self.prefix[k], G)

    def joint_twists(self, joints: tuple[int, ...] | None = None) -> np.ndarray:
        """World twists ``Ad_{prefix[i]} A_i`` of the listed joints (all by default), ``(6, k, N)``:
        the space Jacobian's columns (eq 12) and the joint-offset columns ``r_k`` (eq 21)."""
        S = self.model.screws
        idx = range(self.model.n_joints) if joints is None else joints
        return np.stack([self.ad_prefix(i, S[i]) for i in idx], axis=1)

    def adjoint_tool(self) -> np.ndarray:
        """``Ad_T`` (eq 8) of the world tool poses as columns, ``(6, 6, N)``."""
        return batch.adjoint_columns(self.T, _IDENTITY_TWISTS)

    def poses(self, k: int | None = None) -> np.ndarray:
        """``prefix[k]`` (or the tool pose) as ``(N, 4, 4)`` matrices."""
        return batch.as_poses(self.T if k is None else self.prefix[k])


class Buffers(dict):
    """The working arrays of a run of evaluations, owned by the one who runs them.

    As pinocchio's Data owns the buffers of its Model's algorithms, a ``Buffers``
    owns the large arrays of repeated chain and residual evaluations (a solver's
    iterations, the chunks of one large data set): the caller makes one
    (``work = Buffers()``), passes it as ``work=`` to :func:`chain_state`,
    :func:`~poecal.calibration.identification.residuals.residual_system` and the row maps, and
    each evaluation writes into the arrays of the previous one instead of
    allocating them anew (fresh multi-megabyte arrays are fresh pages, whose page
    faults cost more than the arithmetic at a thousand configurations).  What an
    evaluation returned is therefore valid only until the next evaluation with the
    same buffers.  Keyed by ``(name, shape)``: a chunk of another size gets arrays
    of its own.  (A plain dict works the same; this class names the job.)
    """

    def array(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        """The uninitialized array ``name`` of ``shape``, the same one on every call."""
        return scratch(self, name, shape)

    def holds(self, name: str, shape: tuple[int, ...]) -> bool:
        """Whether :meth:`array` has made the array ``name`` of ``shape`` already."""
        return (name, shape) in self


def scratch(work: Buffers | None, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """An uninitialized array of ``shape``, kept in ``work`` (:class:`Buffers`) under
    ``(name, shape)`` and returned again on the next call (a new array when ``work``
    is None)."""
    if work is None:
        return np.empty(shape)
    a = work.get((name, shape))
    if a is None:
        a = work[(name, shape)] = np.empty(shape)
    return a


def station_poses(model: RobotModel, station: np.ndarray,
                  station_names: tuple[str, ...]) -> np.ndarray:
    """The pose of every named station, ``(S, 4, 4)``, for the stations ``station`` (an
    index per configuration) uses; names nobody uses are the identity.  A used station
    the model has no pose for is a :class:`ModelError` naming them all."""
    used = np.unique(station)
    missing = [station_names[i] for i in used if model.station_pose(station_names[i]) is None]
    if missing:
        known = ", ".join(model.station_names) or "none"
        raise ModelError(f"the model {model.name!r} has no pose for station(s) "
                         f"{', '.join(map(repr, missing))} (it has {known}): calibrate on "
                         "these data to register the stations")
    out = np.tile(np.eye(4), (len(station_names), 1, 1))
    for i in used:
        out[i] = model.station_pose(station_names[i])
    return out


def chain_state(model: RobotModel, q: np.ndarray, *, station: np.ndarray | None = None,
                station_names: tuple[str, ...] = (), work: Buffers | None = None) -> ChainState:
    """Evaluate the chain once at configurations ``q`` of shape ``(N, n)``.

    With ``station`` (an index into ``station_names`` per configuration) each
    configuration is evaluated in its station's frame (see :class:`ChainState`).
    With ``work`` (:class:`Buffers` kept between calls) the exponentials and
    prefixes are written into arrays of the previous call: the state is then valid
    only until the next call with the same ``work``.
    """
    q = check_joints(model, q)
    t, torques = joint_variables(model, q)
    N = q.shape[0]
    if station is None:
        base = np.ascontiguousarray(np.broadcast_to(model.base[:3, :, None], (3, 4, N)))
    else:
        station = np.asarray(station, dtype=int)
        # The robot base in each station's frame, one inverse per station.
        bases = se3.inverse(station_poses(model, station, station_names)) @ model.base
        base = np.ascontiguousarray(np.moveaxis(bases[station, :3], 0, -1))
    shape = (model.n_joints, 3, 4, N)
    prefixes = scratch(work, "prefixes", shape)
    E = batch.exponentials(model, t, out=None if work is None else scratch(work, "exp", shape))
    T = batch.chain(E, model.home, start=base, prefixes=prefixes)
    return ChainState(model=model, q=q, t=t, prefix=(base, *prefixes), T=T, torques=torques,
                      station=station, station_names=tuple(station_names))
