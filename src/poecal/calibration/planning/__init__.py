"""Planning: which configurations to measure (optimal experimental design).

Modules: ``workspace`` (where a plan may go: joint ranges, candidate configurations,
the measurements a plan gives) and ``plan`` (the design space, criteria, DETMAX
exchange and :func:`plan_configurations`).
"""

from poecal.calibration.planning.plan import (
    CRITERIA,
    DesignSpace,
    Plan,
    design_space,
    exchange,
    plan_configurations,
    update_objectives,
)
from poecal.calibration.planning.workspace import (
    Stages,
    Tracker,
    candidate_configurations,
    joint_bounds,
    measured_points,
    planned_measurements,
)

__all__ = ["CRITERIA", "DesignSpace", "Plan", "design_space", "exchange", "update_objectives",
           "plan_configurations", "Tracker", "Stages", "measured_points", "planned_measurements",
           "joint_bounds", "candidate_configurations"]
