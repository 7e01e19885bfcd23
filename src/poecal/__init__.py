"""poecal: kinematic calibration of serial robot arms with the product-of-exponentials formula.

Implements Okamura & Park, "Kinematic Calibration and the Product of Exponentials
Formula".  Twists are ``(omega, v)``; lengths in metres, angles in radians.
"""

from poecal import io, robots
from poecal.calibration import (
    SUBSETS,
    CalibrationResult,
    CrossValidation,
    ErrorStats,
    Identifiability,
    ParameterSpec,
    Perturbation,
    TrackerNoise,
    Weights,
    analyze,
    calibrate,
    cross_validate,
    perturb_model,
    random_configurations,
    simulate_measurements,
    validate,
)
from poecal.calibration.measurements import Measurements
from poecal.errors import DataError, IdentifiabilityError, ModelError, OutputError, PoecalError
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
    load_urdf,
)
from poecal.kinematics import (
    Joint,
    Marker,
    RobotModel,
    forward_kinematics,
    forward_kinematics_body,
    jacobian_body,
    jacobian_space,
    marker_positions,
)
from poecal.lie import se3, so3

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "se3",
    "so3",
    "Joint",
    "Marker",
    "RobotModel",
    "Measurements",
    "calibrate",
    "cross_validate",
    "CrossValidation",
    "validate",
    "analyze",
    "CalibrationResult",
    "ErrorStats",
    "Identifiability",
    "ParameterSpec",
    "SUBSETS",
    "Weights",
    "Perturbation",
    "TrackerNoise",
    "perturb_model",
    "random_configurations",
    "simulate_measurements",
    "forward_kinematics",
    "forward_kinematics_body",
    "jacobian_space",
    "jacobian_body",
    "marker_positions",
    "robots",
    "io",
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
    "UnitsWarning",
    "PoecalError",
    "ModelError",
    "DataError",
    "IdentifiabilityError",
    "OutputError",
]
