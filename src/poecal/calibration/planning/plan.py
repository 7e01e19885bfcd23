"""Measurement planning: which N configurations to measure (optimal experimental design).

:func:`plan_configurations` draws candidate configurations and keeps those the
constraints allow (:mod:`~poecal.calibration.planning.workspace`,
:mod:`~poecal.calibration.planning.constraints`), linearizes the calibration at them
(:mod:`~poecal.calibration.planning.design`: the identifiable subspace and the I, D,
O1, O3 criteria), chooses ``N`` by DETMAX (:mod:`~poecal.calibration.planning.exchange`)
and compares the plan with random ``N``-subsets of the same candidates (:class:`Plan`),
which it gives in the order to drive it (:mod:`~poecal.calibration.planning.order`).
For image points, a :class:`~poecal.calibration.planning.camera.TargetInView` (``view=``)
says what the camera must see; the candidates are aimed at the target and the nominal
model must carry the camera and the setup's frames (:mod:`~poecal.calibration.planning.camera`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from poecal.calibration.identification.residuals import Sigmas, require_sigmas
from poecal.calibration.identification.spec import ParameterSpec
from poecal.calibration.planning.camera import TargetInView
from poecal.calibration.planning.constraints import Check, Constraint, Constraints
from poecal.calibration.planning.design import CRITERIA, DesignSpace, design_space
from poecal.calibration.planning.exchange import exchange
from poecal.calibration.planning.order import joint_speeds, middle_turn, path_time
from poecal.calibration.planning.safe_order import safe_order
from poecal.calibration.planning.vias import Route, route_through
from poecal.calibration.planning.workspace import (
    Stages,
    Tracker,
    candidate_configurations,
    default_constraints,
    joint_bounds,
)
from poecal.calibration.schema import PlanDict
from poecal.errors import DataError
from poecal.geometry.cell import Cell
from poecal.geometry.robot import RobotGeometry
from poecal.kinematics import checks
from poecal.kinematics.model import RobotModel
from poecal.kinematics.sampling import random_configurations

__all__ = ["Plan", "plan_configurations"]


@dataclass(frozen=True, eq=False)
class Plan:
    """A measurement plan and what it is predicted to achieve (:func:`plan_configurations`).

    Attributes
    ----------
    q : ndarray, shape (N, n)
        The configurations to measure (rad; m for prismatic joints), in the order to drive
        them when the joint speeds are known (:attr:`move_time` not None); then a revolute
        joint whose range spans a turn or more is at the angle, whole turns away from the
        candidate's, nearest the middle of its range (the same pose, no needless spin:
        :func:`~poecal.calibration.planning.order.middle_turn`).
    criterion : str
    value : float
        The plan's criterion (:meth:`DesignSpace.value`).
    position_std_rms : float
        ``sqrt(I)``: the RMS predicted 1-sigma position error over the workspace (m).
    random_value, random_position_std_rms : float
        The same, median over ``random_draws`` random N-subsets of the candidates.
    random_draws : int
        Subsets drawn per count: ``random_draws``, or 1 when the plan takes every candidate
        (then the only N-subset is the plan's).
    random_equivalent : int or None
        The fewest random candidates whose median ``sqrt(I)`` reaches
        ``position_std_rms``; None if not even all of them do.
    stages : tuple of (constraint, description, remaining)
        The candidates left after each constraint.
    excursions : int
        DETMAX excursions that improved the design.
    n_evaluation : int
        Configurations the I-criterion averages over.
    space : DesignSpace
    moves : tuple of Check
        The constraints' verdicts on the moves between consecutive configurations of
        ``q`` (:meth:`Constraints.check_moves`; :class:`~poecal.calibration.planning.collision.
        CellCollision` checks them).
    move_time : float or None
        Seconds to drive ``q`` in its order, from ``start`` when given
        (:func:`~poecal.calibration.planning.order.path_time`); None when the joint
        speeds are unknown (then ``q`` is in the order DETMAX chose them).
    unordered_move_time : float or None
        The same for the order DETMAX chose them in, for comparison.
    start : ndarray, shape (n,), or None
        The configuration the robot starts from, if given.
    route : Route or None
        What to drive: ``q`` with a via configuration in every move the constraints
        refuse (:func:`~poecal.calibration.planning.vias.route_through`) and the moves
        no via repaired (:attr:`Route.blocked`); ``move_time`` is this route's.
    """

    q: np.ndarray
    criterion: str
    value: float
    position_std_rms: float
    random_value: float
    random_position_std_rms: float
    random_draws: int
    random_equivalent: int | None
    stages: Stages
    excursions: int
    n_evaluation: int
    space: DesignSpace
    moves: tuple[Check, ...] = ()
    move_time: float | None = None
    unordered_move_time: float | None = None
    start: np.ndarray | None = None
    route: Route | None = None

    def as_dict(self) -> PlanDict:
        sp = self.space
        return {
            "kind": sp.kind, "markers": ["" if k < 0 else sp.model.marker_names[k]
                                         for k in sp.markers],
            "configurations": len(self.q), "parameters": int(sp.basis.shape[0]),
            "rank": sp.rank, "expected_rank": sp.expected_rank, "candidates": len(sp.q),
            "constraints": [{"constraint": a, "description": b, "remaining": c}
                            for a, b, c in self.stages],
            "criterion": self.criterion, "value": self.value,
            "position_std_rms": self.position_std_rms, "random_value": self.random_value,
            "random_position_std_rms": self.random_position_std_rms,
            "random_draws": self.random_draws, "random_equivalent": self.random_equivalent,
            "evaluation_configurations": self.n_evaluation, "excursions": self.excursions,
            "move_time": self.move_time, "unordered_move_time": self.unordered_move_time,
            "start": None if self.start is None else self.start.tolist(),
            "q": self.q.tolist(), "route": None if self.route is None else {
                "q": self.route.q.tolist(), "measure": self.route.measure.tolist(),
                "blocked": list(self.route.blocked), "reasons": list(self.route.reasons)}}


def _random_median(space: DesignSpace, n: int, rng: np.random.Generator, draws: int,
                   criterion: str) -> float:
    """Median criterion of ``draws`` random ``n``-subsets of the candidates."""
    C = len(space.q)
    return float(np.median([space.value(rng.choice(C, n, replace=False), criterion)
                            for _ in range(draws if n < C else 1)]))


#: Relative tolerance of "reaches the plan's accuracy": the same configurations in another
#: order sum to another last bit (all the candidates when the plan takes them all).
REACH_RTOL = 1e-9


def _random_equivalent(space: DesignSpace, n: int, accuracy: float, rng: np.random.Generator,
                       draws: int) -> int | None:
    """Fewest random candidates (>= n) whose median ``sqrt(I)`` reaches ``accuracy``
    (within :data:`REACH_RTOL`): doubling, then bisection; None if all the candidates
    do not."""
    C = len(space.q)

    def good(m: int) -> bool:
        return np.sqrt(_random_median(space, m, rng, draws, "I")) <= accuracy * (1 + REACH_RTOL)

    lo, hi = n - 1, n
    while not good(hi):
        if hi == C:
            return None
        lo, hi = hi, min(2 * hi, C)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if good(mid) else (mid, hi)
    return hi


def plan_configurations(model: RobotModel, n: int, *, kind: str | None = None, markers=None,
                        parameters: str | ParameterSpec = "full", criterion: str = "I",
                        candidates: np.ndarray | None = None, n_candidates: int = 2000,
                        margin: float = 0.05, tracker: Tracker | None = None,
                        min_distance: float = 0.0, sigmas: Sigmas = Sigmas(),
                        n_evaluation: int = 500, random_draws: int = 20,
                        rng: np.random.Generator | None = None,
                        constraints: Iterable[Constraint] = (), start: np.ndarray | None = None,
                        joint_speeds: np.ndarray | None = None,
                        robot: RobotGeometry | None = None, cell: Cell | None = None,
                        view: TargetInView | None = None) -> Plan:
    """``n`` configurations to measure to calibrate ``parameters`` (module docstring).

    Candidates: ``candidates`` ``(C, n_joints)`` or ``n_candidates`` random draws, kept
    ``margin`` (fraction of each range) inside the joint limits, seen by the ``tracker``
    (range, cone; reflectors with a normal within its acceptance angle; with the
    ``robot``'s link geometry or a ``cell``, the beam clear of them: the ``sight``
    module) and allowed by the ``constraints`` (more :class:`Constraint`, after those);
    chosen ones ``min_distance`` (rad) apart.  With a ``view``
    (:class:`~poecal.calibration.planning.camera.TargetInView`) the plan is for image
    points of its target in its setup: the candidates are aimed at the target and the
    view is the constraint after the joint limits (the model needs its camera and the
    setup's frames: from ``calibrate --parameters frames`` on a few images, or given).
    ``I`` averages over ``n_evaluation`` random configurations (the tool point's
    predicted error: the camera's, eye-in-hand); ``kind``, ``markers`` as in
    :func:`planned_measurements`; ``rng`` defaults to seed 0.  The plan is ordered for
    the least move time from ``start`` (``(n_joints,)``, optional) with
    ``joint_speeds`` (rad/s, m/s: one or one per joint) or the model's
    :attr:`~RobotModel.max_speeds` (the ``order`` module; neither: DETMAX's order,
    ``move_time`` None, and a ``start`` is an error), and driven around every move the
    constraints refuse (:attr:`Plan.route`, the ``vias`` module); :attr:`Plan.moves`
    holds their verdicts on the straight moves.  Errors name the argument at fault in
    ``where``.
    """
    checks.require_model(model)
    n = checks.require_count(n, "n")
    if candidates is not None:
        candidates = checks.require_array(
            candidates, "candidates", (None, model.n_joints), what="joint values",
            hint=checks.file_hint(candidates, "read it with poecal.load_joints({}, model)"))
    n_candidates = checks.require_count(n_candidates, "n_candidates")
    speeds = _speeds(model, joint_speeds, start)
    if start is not None:
        start = checks.require_array(start, "start", (model.n_joints,), what="joint values")
    margin = checks.require_number(margin, "margin", 0.0, 0.5, below=True)
    checks.require_type(tracker, Tracker, "tracker", "a Tracker or None", "e.g. poecal."
                        "Tracker(position=(2.5, 0, 0.8), range_m=(1.5, 6))", optional=True)
    min_distance = checks.require_number(min_distance, "min_distance", 0.0, unit="rad")
    require_sigmas(sigmas)
    n_evaluation = checks.require_count(n_evaluation, "n_evaluation")
    random_draws = checks.require_count(random_draws, "random_draws")
    rng = checks.require_rng(rng, default_seed=0)
    if criterion not in CRITERIA:
        raise DataError(f"unknown criterion {criterion!r}; choose {', '.join(CRITERIA)}",
                        where="criterion")
    more = Constraints(tuple(checks.require_type(
        constraints, Iterable, "constraints", "a sequence of Constraint",
        "e.g. [poecal.calibration.planning.Condition(...)]")))
    q, stages = candidate_configurations(model, n_candidates, rng, margin=margin,
                                         tracker=tracker, kind=kind, markers=markers,
                                         given=candidates, constraints=more, robot=robot,
                                         cell=cell, view=view)
    today = default_constraints(model, margin=margin, tracker=tracker, kind=kind,
                                markers=markers, robot=robot, cell=cell, view=view)
    # the draw and today's constraints (each reason of a view) are always told
    _require_left(stages, n, 1 + len(today) + (len(view.reasons) - 1 if view else 0))
    seen = {} if view is None else {"target": view.target, "setup": view.setup}  # checked
    space = design_space(model, q, evaluation=random_configurations(model, n_evaluation, rng),
                         kind=kind, markers=markers, parameters=parameters, sigmas=sigmas,
                         **seen)
    k = space.rows.shape[1]
    if n * k < space.rank:
        raise DataError(f"{n} configurations give {n * k} equations for {space.rank} "
                        f"identifiable parameters; plan at least {-(-space.rank // k)}", where="n")
    design, accepted = exchange(space, n, criterion, min_distance=min_distance)
    acc = float(np.sqrt(space.value(design, "I")))
    rand = np.random.default_rng(rng.integers(2**63))
    random_acc = float(np.sqrt(_random_median(space, n, rand, random_draws, "I")))
    random_value = (random_acc**2 if criterion == "I" else
                    _random_median(space, n, rand, random_draws, criterion))
    allowed = today + more
    chosen, route, times = _drive(model, space.q[design], allowed, space.q,
                                  joint_bounds(model, margin), speeds, start)
    return Plan(chosen, criterion, space.value(design, criterion), acc, random_value,
                random_acc, random_draws if n < len(space.q) else 1,
                _random_equivalent(space, n, acc, rand, random_draws),
                stages, accepted, n_evaluation, space,
                allowed.check_moves(model, chosen[:-1], chosen[1:]), *times,
                None if start is None else np.array(start), route)


def _require_left(stages: Stages, n: int, told: int) -> None:
    """A DataError naming the first stage that leaves fewer than ``n`` candidates, telling
    the stages up to it (at least the first ``told``: the later ones only up to it)."""
    for k, (name, _, left) in enumerate(stages):
        if left < n:
            shown = stages[:max(k + 1, told)]
            said = ", ".join(f"{c} {d}" for _, d, c in shown)
            raise DataError(f"only {shown[-1][2]} candidate configurations are left ({said}); "
                            f"{n} are needed", where=name)


def _drive(model: RobotModel, chosen: np.ndarray, allowed: Constraints, pool: np.ndarray,
           bounds: tuple[np.ndarray, np.ndarray], speeds: np.ndarray | None,
           start: np.ndarray | None
           ) -> tuple[np.ndarray, Route, tuple[float | None, float | None]]:
    """The plan in the order to drive it, its route (vias where the straight moves are
    refused) and the move times of the route and of DETMAX's order (None without speeds)."""
    if speeds is None:
        route = route_through(model, chosen, allowed, pool, start=start, bounds=bounds)
        return route.q[route.measure], route, (None, None)
    unordered = path_time(chosen, speeds, start)
    chosen = middle_turn(model, chosen, *bounds)
    chosen = chosen[safe_order(model, chosen, allowed, speeds, start)]
    route = route_through(model, chosen, allowed, middle_turn(model, pool, *bounds),
                          speeds=speeds, start=start, bounds=bounds)
    return route.q[route.measure], route, (path_time(route.q, speeds, start), unordered)


def _speeds(model: RobotModel, given: np.ndarray | None, start: np.ndarray | None
            ) -> np.ndarray | None:
    """The joint speeds to order the plan with; None (no order) when unknown and no
    ``start`` asks for one."""
    if given is None and start is None and np.isnan(model.max_speeds).any():
        return None
    return joint_speeds(model, given)
