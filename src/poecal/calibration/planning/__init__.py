"""Planning: which configurations to measure (optimal experimental design).

Modules, in the order a plan is made: ``constraints`` (pluggable checks on candidate
configurations and on the moves between them: the joint limits, the tracker's range
and cone), ``camera`` (the target in the camera's view: :class:`TargetInView`, and
candidates aimed at the target), ``collision`` (the cell and the robot itself:
:class:`CellCollision`, on configurations and moves), ``sight`` (the reflectors'
acceptance angle, the beam's line of sight), ``workspace`` (where a plan may go: joint
ranges, the candidates the constraints leave, the measurements a plan gives),
``design`` (the linearized calibration at the candidates and the I, D, O1, O3
criteria), ``exchange`` (DETMAX) ``order`` (the order to drive the plan in: the least
total move time) and ``plan`` (:func:`plan_configurations` -> :class:`Plan`).
"""

from poecal.calibration.planning.camera import TargetInView, aimed_configurations
from poecal.calibration.planning.collision import CellCollision, cell_collision
from poecal.calibration.planning.constraints import (
    Check,
    Condition,
    Constraint,
    Constraints,
    JointLimits,
    TrackerCone,
    TrackerRange,
)
from poecal.calibration.planning.design import (
    CRITERIA,
    DesignSpace,
    design_space,
    update_objectives,
)
from poecal.calibration.planning.exchange import exchange
from poecal.calibration.planning.order import drive_order, joint_speeds, move_times, path_time
from poecal.calibration.planning.plan import Plan, plan_configurations
from poecal.calibration.planning.sight import (
    TrackerAcceptance,
    TrackerSight,
    sight_constraints,
)
from poecal.calibration.planning.workspace import (
    Stages,
    Tracker,
    candidate_configurations,
    default_constraints,
    joint_bounds,
    measured_points,
    planned_measurements,
    planned_rows,
)

__all__ = ["CRITERIA", "DesignSpace", "Plan", "design_space", "exchange", "update_objectives",
           "plan_configurations", "Tracker", "Stages", "measured_points", "planned_measurements",
           "joint_bounds", "candidate_configurations", "default_constraints", "Check",
           "Constraint", "Constraints", "JointLimits", "TrackerRange", "TrackerCone", "Condition",
           "drive_order", "joint_speeds", "move_times", "path_time",
           "CellCollision", "cell_collision", "TrackerAcceptance", "TrackerSight",
           "sight_constraints", "TargetInView", "aimed_configurations", "planned_rows"]
