"""Identifiability: what a set of configurations can determine, before or after a fit.

:func:`analyze` answers "are my poses good enough?" without fitting: the rank of
the scaled identification Jacobian against the rank generic data reach
(:func:`expected_rank`), the condition number, the observability indices, the
unidentifiable directions in words, plain-language hints (:func:`data_hints`) and
the accuracy a calibration on these configurations would reach
(:func:`predicted_position_std`).  :func:`poecal.calibrate` reports the same
:class:`Identifiability` at its solution.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from poecal.calibration.identification.camera import Intrinsics
from poecal.calibration.identification.nongeometric import compliance_joints, torque_spans
from poecal.calibration.identification.parameters import Block, hold_priorities
from poecal.calibration.identification.residuals import Sigmas, require_sigmas, residuals
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.identification.stations import estimated_stations, register_stations
from poecal.calibration.identification.svd import (
    DEFAULT_RTOL,
    NullDirection,
    ScaledSVD,
    describe_null_space,
    free_covariance,
    gram,
    null_pivots,
    observability_indices,
    svd_from_gram,
)
from poecal.calibration.measurements import Measurements, takes_measurements
from poecal.calibration.schema import AccuracyDict, IdentifiabilityDict
from poecal.errors import IdentifiabilityError
from poecal.kinematics.cache import per_model
from poecal.kinematics.data import chain_state
from poecal.kinematics.model import RobotModel
from poecal.lie.vectors import cross
from poecal.numbers import short_quantity

__all__ = ["Identifiability", "identifiability_from_svd", "analyze", "expected_rank",
           "data_hints", "term_hints", "predicted_position_std", "PredictedAccuracy",
           "accuracy_summary"]


@dataclass(frozen=True)
class PredictedAccuracy:
    """The predicted 1-sigma position error (m) at ``configurations`` configurations:
    its RMS and its maximum (:func:`predicted_position_std`)."""

    configurations: int
    position_std_rms: float
    position_std_max: float

    @classmethod
    def of(cls, std: np.ndarray) -> PredictedAccuracy:
        """RMS and maximum of the predicted position standard deviations ``std`` (m)."""
        return cls(int(std.size), float(np.sqrt(np.mean(std**2))), float(std.max()))

    def as_dict(self) -> AccuracyDict:
        return {"configurations": self.configurations,
                "position_std_rms": self.position_std_rms,
                "position_std_max": self.position_std_max}


@dataclass(frozen=True, eq=False)
class Identifiability:
    """What the data can determine about the chosen parameters.

    Attributes
    ----------
    n_parameters : int
    rank : int
        Numerical rank of the scaled identification Jacobian on the data.
    expected_rank : int
        Rank the same parameters reach with generic, plentiful data of this kind
        (e.g. ``4r + 2p + 6`` for the full set with full-pose data).
    condition_number : float
    singular_values : ndarray
    observability : dict
        O1-O5.
    null_directions : list of NullDirection
    labels : tuple of str
    unidentifiable : ndarray of bool
        One parameter per unidentifiable direction: these are held at their
        starting value, the others are solved for.
    n_measurements, n_equations : int
        Size of the data (equations: 6 per pose, 3 per position).
    model, blocks, covariance, configurations :
        Set by :func:`analyze` for :meth:`predicted_accuracy`: the model analyzed,
        its parameter blocks, their covariance and the data's distinct
        configurations.
    hints : tuple of str
        Plain-language reasons the data may be deficient.
    """

    n_parameters: int
    rank: int
    expected_rank: int
    condition_number: float
    singular_values: np.ndarray
    observability: dict
    null_directions: list[NullDirection]
    labels: tuple[str, ...]
    unidentifiable: np.ndarray
    n_measurements: int = 0
    n_equations: int = 0
    model: RobotModel | None = None
    blocks: tuple[Block, ...] = ()
    covariance: np.ndarray | None = None
    configurations: np.ndarray | None = None
    hints: tuple[str, ...] = ()

    def predicted_accuracy(self, q: np.ndarray, point: np.ndarray | None = None, *,
                           marker: str | int | None = None) -> np.ndarray:
        """Position std (m) at ``q`` that a calibration on these data would reach.

        From the covariance at the model analyzed (set by :func:`analyze`), with
        the a priori sigmas; unidentifiable parameters contribute nothing.
        """
        if self.covariance is None or self.model is None:
            raise IdentifiabilityError("no covariance: use poecal.analyze()")
        return predicted_position_std(self.model, self.blocks, self.covariance, q, point,
                                      marker=marker)

    @property
    def data_deficient(self) -> bool:
        """True when the data see fewer directions than generic data would."""
        return self.rank < self.expected_rank

    @property
    def unidentifiable_labels(self) -> list[str]:
        """Labels of the parameters held at their starting value."""
        return [lab for lab, bad in zip(self.labels, self.unidentifiable) if bad]

    @cached_property
    def accuracy(self) -> PredictedAccuracy | None:
        """The predicted accuracy at the data's own configurations (set by :func:`analyze`;
        None without the covariance), computed once."""
        if self.covariance is None or self.configurations is None:
            return None
        return PredictedAccuracy.of(self.predicted_accuracy(self.configurations))

    def describe(self) -> list[str]:
        """The unidentifiable directions in words, one line each."""
        return [d.describe() for d in self.null_directions]

    def as_dict(self) -> IdentifiabilityDict:
        d: IdentifiabilityDict = {
            "parameters": self.n_parameters,
            "rank": self.rank,
            "expected_rank": self.expected_rank,
            "data_deficient": self.data_deficient,
            "condition_number": self.condition_number,
            "observability": self.observability,
            "singular_values": self.singular_values.tolist(),
            "unidentifiable_directions": self.describe(),
            "unidentifiable_parameters": self.unidentifiable_labels,
            "hints": list(self.hints),
            "measurements": self.n_measurements,
            "equations": self.n_equations,
        }
        if self.accuracy is not None:
            d["predicted_accuracy"] = self.accuracy.as_dict()
        return d


def accuracy_summary(std: np.ndarray) -> AccuracyDict:
    """RMS and maximum of predicted position standard deviations ``std`` (m), as JSON."""
    return PredictedAccuracy.of(std).as_dict()


def identifiability_from_svd(svd: ScaledSVD, blocks: tuple[Block, ...], meas: Measurements,
                             expected: int) -> Identifiability:
    """:class:`Identifiability` of the scaled SVD ``svd`` of ``blocks`` on ``meas``."""
    s = svd.s[: svd.n_parameters]
    labels = tuple(lab for b in blocks for lab in b.labels)
    priority = hold_priorities(blocks)
    return Identifiability(
        n_parameters=svd.n_parameters,
        rank=svd.rank,
        expected_rank=expected,
        condition_number=svd.condition_number,
        singular_values=s,
        # Singular values below the rank threshold are numerically zero.
        observability=observability_indices(np.where(np.arange(s.size) < svd.rank, s, 0.0),
                                            len(meas)),
        null_directions=describe_null_space(svd, labels, priority=priority),
        labels=labels,
        unidentifiable=np.isin(np.arange(svd.n_parameters), null_pivots(svd, priority)),
        n_measurements=len(meas),
        n_equations=meas.n_residuals,
    )


def expected_rank(model: RobotModel, meas: Measurements, spec: ParameterSpec,
                  sigmas: Sigmas = Sigmas(), rtol: float = DEFAULT_RTOL,
                  rng: np.random.Generator | None = None) -> int:
    """Generic rank of the chosen parameters for data of ``meas``' kind and markers.

    Evaluated on simulated, noise-free data at random configurations within the
    joint limits, for the model with small random errors (0.1 mm, 0.1 mrad):
    nominal designs often have exact coincidences (a tool point on the last
    axis, parallel axes) that a real robot does not, and "expected" means what
    plentiful data on a real robot of this design can determine.  ``rng``
    defaults to a fixed seed, so the answer is repeatable (and cached per model).
    """
    markers = tuple(np.unique(meas.marker).tolist()) if meas.kind == "position" else ()
    # Every station but the reference adds its 6 pose parameters, a refined camera its
    # intrinsics (image points of varied views determine them).
    extra = 6 * len(estimated_stations(meas)) if spec.stations else 0
    if spec.intrinsics:
        extra += Intrinsics.build(model).size
        spec = dataclasses.replace(spec, intrinsics=False)
    kind = meas.measurement_kind.rank_kind
    if rng is None:
        return extra + _expected_rank_seeded(model, kind, markers, spec, sigmas, rtol)
    return extra + _expected_rank(model, kind, markers, spec, sigmas, rtol, rng)


@per_model
def _expected_rank_seeded(model: RobotModel, kind: str, markers: tuple[int, ...],
                          spec: ParameterSpec, sigmas: Sigmas, rtol: float) -> int:
    return _expected_rank(model, kind, markers, spec, sigmas, rtol, np.random.default_rng(12345))


def _expected_rank(model: RobotModel, kind: str, markers: tuple[int, ...], spec: ParameterSpec,
                   sigmas: Sigmas, rtol: float, rng: np.random.Generator) -> int:
    from poecal.calibration.simulate import Perturbation, perturb_model, random_configurations

    generic = perturb_model(model, rng, Perturbation(position_m=1e-4, angle_rad=1e-4,
                                                     offset_rad=0.0, marker_m=1e-4))
    mk = np.array(markers, dtype=int)

    def simulated(n_conf: int) -> Measurements:
        q = random_configurations(generic, n_conf, rng)
        if kind == "pose":
            return Measurements.from_poses(q, np.broadcast_to(np.eye(4), (n_conf, 4, 4)))
        qq = np.repeat(q, len(mk), axis=0)
        return Measurements.from_positions(qq, np.zeros((len(qq), 3)), np.tile(mk, n_conf))

    # 60 configurations, more if needed to keep the problem well overdetermined
    # (blocks such as compliance depend on the configurations, so they are built on them)
    sim = simulated(60)
    blocks = spec.build(generic, sim)
    p = sum(b.size for b in blocks)
    rows_per_conf = 6 if kind == "pose" else 3 * len(mk)
    if 60 * rows_per_conf < 2 * p:
        sim = simulated(int(np.ceil(2 * p / rows_per_conf)))
        blocks = spec.build(generic, sim)
    res = residuals(generic, sim, blocks, sigmas)
    return svd_from_gram(gram(res.J, res.r), rtol).rank


def _few_configurations(model: RobotModel, meas: Measurements, distinct: int,
                        inverse: np.ndarray) -> str:
    """Why ``distinct`` configurations among ``len(meas)`` readings are too few, from the
    counts: several markers (or an image's points) read at each configuration, readings
    repeated."""
    if meas.kind == "pose":
        key = inverse
    else:  # a marker's index, or an image point's id, per configuration
        _, point = np.unique(meas.marker if meas.marker is not None
                             else meas.point_ids.astype(str), return_inverse=True)
        key = inverse * (int(point.max()) + 1) + point.reshape(-1)
    points = len(np.unique(key))  # distinct (configuration, marker) readings
    repeats = len(meas) - points
    what = "image points" if meas.marker is None else "markers"
    parts = []
    if points > distinct:
        each = points / distinct
        parts.append(f"{each:.3g} {what} read at each" if each != int(each)
                     else f"{int(each)} {what} read at each")
    if repeats:
        parts.append(f"{repeats} repeated reading{'s' if repeats > 1 else ''}")
    return (f"only {distinct} distinct configurations among {len(meas)} measurements "
            f"({'; '.join(parts)}): readings at the same configuration add no joint "
            f"geometry; measure at least {2 * model.n_joints} different configurations")


def data_hints(model: RobotModel, meas: Measurements) -> tuple[str, ...]:
    """Plain-language reasons the data may not determine the geometry.

    Joints whose readings never change, too few distinct configurations, and
    measured points lying on the last joint axis (a rotation about it moves
    nothing that is measured).
    """
    hints = []
    span = np.ptp(meas.q, axis=0)
    for j, sp in zip(model.joints, span):
        if sp < 1e-9:
            hints.append(f"joint {j.name} does not move in these data: its axis cannot be "
                         "identified")
    configs, inverse = np.unique(meas.q, axis=0, return_inverse=True)
    distinct = len(configs)
    if distinct < len(meas) and distinct < 2 * model.n_joints:
        hints.append(_few_configurations(model, meas, distinct, inverse.reshape(-1)))
    if meas.kind == "position":
        last = model.joints[-1]
        if last.type != "prismatic":
            st = chain_state(model, meas.q[:1])
            for k in np.unique(meas.marker):
                pt = np.zeros(3) if k < 0 else model.marker_positions[k]
                name = "the tool origin" if k < 0 else f"marker {model.markers[k].name}"
                x = st.T[:, :3, 0] @ pt + st.T[:, 3, 0]  # world point at the first reading
                prefix = st.prefix[-2][:, :, 0]  # frame before the last joint
                axis = prefix[:, :3] @ last.axis
                on = prefix[:, :3] @ last.point + prefix[:, 3]
                d = np.linalg.norm(cross(x - on, axis))
                if d < 1e-3:
                    hints.append(f"{name} lies {short_quantity(d, 'mm', 2)} from joint "
                                 f"{last.name}'s axis: rotating that joint does not move it, "
                                 "so the axis' direction cannot be seen; use points off the "
                                 "axis")
    return tuple(hints)


def term_hints(model: RobotModel, meas: Measurements, spec: ParameterSpec,
               unidentifiable: Sequence[str] = ()) -> tuple[str, ...]:
    """Why non-geometric terms are left out or cannot be determined, in words.

    ``model`` carries the loads the compliance used; ``unidentifiable``: labels of
    the parameters held (:attr:`Identifiability.unidentifiable_labels`).
    """
    hints = []
    if spec.compliance:
        span = torque_spans(model, meas.q)
        chosen = set(compliance_joints(model, meas.q) if spec.compliance_joints is None
                     else spec.compliance_joints)
        for i, j in enumerate(model.joints):
            unit = "N" if j.type == "prismatic" else "N m"
            label = f"joint {j.name}: compliance"
            if i not in chosen:
                hints.append(f"joint {j.name}'s compliance is not estimated: its gravity torque "
                             f"changes by only {span[i]:.3g} {unit} over these data (its axis is "
                             "along gravity or passes through the loads it carries), so it "
                             "cannot be told from a zero offset")
            elif any(lab.startswith(label) for lab in unidentifiable):
                hints.append(f"joint {j.name}'s compliance is not identifiable: its gravity "
                             f"torque changes by {span[i]:.3g} {unit} over these data, in step "
                             "with the geometry; vary the arm's posture against gravity more")
    if spec.harmonics:
        span = np.ptp(meas.q, axis=0)
        for j, sp in zip(model.joints, span):
            label = f"joint {j.name}: transmission error"
            if any(lab.startswith(label) for lab in unidentifiable):
                hints.append(f"joint {j.name}'s transmission error is not fully identifiable: "
                             f"the joint moves over {sp:.3g} rad in these data; a harmonic "
                             "needs most of a turn, or the tool to see that joint's rotation")
    return tuple(hints)


@takes_measurements
def analyze(model: RobotModel, meas: Measurements, parameters: str | ParameterSpec = "full", *,
            sigmas: Sigmas = Sigmas(), rtol: float = DEFAULT_RTOL,
            terms: str | tuple[str, ...] = ()) -> Identifiability:
    """Identifiability of ``parameters`` (and non-geometric ``terms``) from the
    configurations of ``meas``, without fitting.

    Only the joint readings (and which markers are read) matter, so this
    answers "are my poses good enough?" before a measurement campaign.
    """
    require_sigmas(sigmas)
    spec = parameters if isinstance(parameters, ParameterSpec) else ParameterSpec.named(parameters)
    if terms:
        spec = spec.with_terms(terms)
    model, spec = spec.for_data(model, meas)
    model = register_stations(model, meas)  # station poses are needed roughly: closed form
    blocks = spec.build(model, meas)
    res = residuals(model, meas, blocks, sigmas)
    G = gram(res.J, res.r)
    ident = identifiability_from_svd(svd_from_gram(G, rtol), blocks, meas,
                                     expected_rank(model, meas, spec, sigmas, rtol))
    return dataclasses.replace(ident, model=model, blocks=blocks,
                               covariance=free_covariance(G, ~ident.unidentifiable, rtol),
                               configurations=np.unique(meas.q, axis=0),
                               hints=data_hints(model, meas) + term_hints(
                                   model, meas, spec, ident.unidentifiable_labels))


def predicted_position_std(model: RobotModel, blocks: tuple[Block, ...], covariance: np.ndarray,
                           q: np.ndarray, point: np.ndarray | None = None, *,
                           marker: str | int | None = None) -> np.ndarray:
    """Standard deviation (m) of the predicted world position of a tool point at ``q``.

    ``sqrt(trace(J_p C J_p^T))`` with ``J_p`` the derivative of the point's world
    position with respect to the parameters and ``C`` their covariance; shape
    ``(N,)`` for ``q`` of shape ``(N, n)``.  The point is ``point`` (tool frame,
    default the tool origin) or the model's ``marker`` (name or index), whose
    own estimated coordinates then count too.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    mk = -1
    if marker is not None:
        mk = marker if isinstance(marker, int) else model.marker_names.index(marker)
        pt = model.marker_positions[mk]
    else:
        pt = np.zeros(3) if point is None else np.asarray(point, float)
    C = np.asarray(covariance, dtype=float)
    var = np.empty(q.shape[0])
    for lo in range(0, q.shape[0], _STD_CHUNK):  # (chunk, 3, p) at a time: in cache
        var[lo:lo + _STD_CHUNK] = _position_variance(model, blocks, C, q[lo:lo + _STD_CHUNK],
                                                     pt, mk)
    return np.sqrt(np.maximum(var, 0.0))


#: Configurations per block of :func:`predicted_position_std`.
_STD_CHUNK = 8192


def _position_variance(model: RobotModel, blocks: tuple[Block, ...], C: np.ndarray,
                       q: np.ndarray, pt: np.ndarray, mk: int) -> np.ndarray:
    """``trace(J_p C J_p^T)`` per configuration of ``q`` (see :func:`predicted_position_std`)."""
    N = q.shape[0]
    st = chain_state(model, q)
    x = np.einsum("ikn,k->in", st.T[:, :3], pt) + st.T[:, 3]
    cols = []
    for b in blocks:
        tw = b.twist_columns(st)
        if tw is None:
            cols.append(b.marker_columns(st, np.full(N, mk)))
            continue
        cols.append(tw[3:] + cross(tw[:3], x[:, None]))
    J = np.concatenate(cols, axis=1)  # (3, p, N): batch-last, as built
    return np.einsum("ipn,ipn->n", C @ J, J)  # one (p, p) @ (p, N) product per axis
