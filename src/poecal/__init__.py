"""poecal: kinematic calibration of serial robot arms with the product-of-exponentials formula.

Implements Okamura & Park, "Kinematic Calibration and the Product of Exponentials
Formula".  Twists are ``(omega, v)``; lengths in metres, angles in radians.

This is the public API; the command line (:mod:`poecal.cli`) uses only it.  The
layers, bottom up: :mod:`poecal.lie` -> :mod:`poecal.kinematics` ->
:mod:`poecal.calibration` -> :mod:`poecal.io` -> :mod:`poecal.robots` ->
:mod:`poecal.models` -> this package -> :mod:`poecal.report` -> :mod:`poecal.cli`
(docs/architecture.md).
"""

import sys as _sys

if _sys.argv[:1] == ["-m"]:  # perhaps `python -m poecal`: handle Ctrl-C before the imports
    import poecal_cli as _launcher

    if _launcher.started_as_module():
        _launcher.install()

from poecal import io, models, robots  # noqa: E402
from poecal.calibration import (
    CRITERIA,
    LOSSES,
    METHODS,
    SUBSETS,
    TERMS,
    CalibrationResult,
    CrossValidation,
    DataErrors,
    ErrorStats,
    Identifiability,
    MeasurementErrors,
    ParameterSpec,
    Perturbation,
    Plan,
    Selection,
    Sigmas,
    Simulation,
    Tracker,
    TrackerNoise,
    analyze,
    calibrate,
    cross_validate,
    measurement_errors,
    perturb_model,
    plan_configurations,
    planned_measurements,
    random_configurations,
    refit_base,
    select_terms,
    simulate_calibration,
    simulate_measurements,
    validate,
    with_gravity,
    with_payload,
    with_unit_load,
)
from poecal.calibration.calibrate import reach_m
from poecal.calibration.compliance_notes import compliance_lines
from poecal.calibration.measurements import Measurements
from poecal.calibration.nongeometric import GRAVITY_RANGE, MIN_LOAD_KG
from poecal.calibration.redundancy import Redundancy, require_redundancy
from poecal.errors import (
    DataError,
    IdentifiabilityError,
    ModelError,
    OutputError,
    PoecalError,
    one_line_warnings,
)
from poecal.io import (
    DHTable,
    UnitsWarning,
    dump_measurements,
    dump_model,
    dump_poses,
    dump_urdf,
    load_dh,
    load_joints,
    load_measurements,
    load_model,
    load_targets,
    load_urdf,
)
from poecal.kinematics import (
    IKResult,
    Joint,
    JointErrors,
    Load,
    Marker,
    RobotModel,
    compensate,
    forward_kinematics,
    forward_kinematics_body,
    inverse_kinematics,
    jacobian_body,
    jacobian_space,
    marker_positions,
)
from poecal.lie import se3, so3
from poecal.models import dump_any_model, load_any_model

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "se3",
    "so3",
    "Joint",
    "Marker",
    "RobotModel",
    "JointErrors",
    "Load",
    "Measurements",
    "calibrate",
    "select_terms",
    "Selection",
    "TERMS",
    "with_payload",
    "with_gravity",
    "with_unit_load",
    "cross_validate",
    "CrossValidation",
    "validate",
    "refit_base",
    "analyze",
    "plan_configurations",
    "Plan",
    "Tracker",
    "CRITERIA",
    "planned_measurements",
    "CalibrationResult",
    "DataErrors",
    "ErrorStats",
    "MeasurementErrors",
    "measurement_errors",
    "Identifiability",
    "ParameterSpec",
    "SUBSETS",
    "LOSSES",
    "METHODS",
    "Sigmas",
    "Perturbation",
    "TrackerNoise",
    "perturb_model",
    "random_configurations",
    "simulate_measurements",
    "simulate_calibration",
    "Simulation",
    "forward_kinematics",
    "forward_kinematics_body",
    "jacobian_space",
    "jacobian_body",
    "marker_positions",
    "inverse_kinematics",
    "compensate",
    "IKResult",
    "robots",
    "io",
    "load_any_model",
    "dump_any_model",
    "load_model",
    "dump_model",
    "load_urdf",
    "dump_urdf",
    "load_dh",
    "DHTable",
    "load_measurements",
    "load_joints",
    "dump_measurements",
    "dump_poses",
    "load_targets",
    "UnitsWarning",
    "PoecalError",
    "ModelError",
    "DataError",
    "IdentifiabilityError",
    "OutputError",
    "one_line_warnings",
    # what the command line asks of the library beyond the verbs above
    "models",
    "reach_m",
    "compliance_lines",
    "GRAVITY_RANGE",
    "MIN_LOAD_KG",
    "Redundancy",
    "require_redundancy",
]
