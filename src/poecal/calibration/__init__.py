"""Calibration: parameter blocks, identification Jacobian, solvers, identifiability."""

from poecal.calibration.calibrate import (
    CalibrationResult,
    CrossValidation,
    ErrorStats,
    Identifiability,
    analyze,
    calibrate,
    cross_validate,
    expected_rank,
    predicted_position_std,
    validate,
)
from poecal.calibration.measurements import Measurements
from poecal.calibration.parameters import (
    BaseFrame,
    Block,
    JointAxes,
    JointOffsets,
    Markers,
    RawScrews,
    ToolFrame,
)
from poecal.calibration.registration import kabsch, register_base
from poecal.calibration.residuals import (
    Weights,
    identification_jacobian,
    measurement_errors,
    pose_error_twist,
    residuals,
)
from poecal.calibration.simulate import (
    Perturbation,
    TrackerNoise,
    perturb_model,
    random_configurations,
    simulate_measurements,
)
from poecal.calibration.spec import SUBSETS, ParameterSpec

__all__ = [
    "CalibrationResult", "CrossValidation", "cross_validate", "ErrorStats", "Identifiability",
    "analyze", "calibrate",
    "expected_rank", "predicted_position_std", "validate", "Measurements", "BaseFrame",
    "Block", "JointAxes", "JointOffsets", "Markers", "RawScrews", "ToolFrame", "kabsch",
    "register_base", "Weights", "identification_jacobian", "measurement_errors",
    "pose_error_twist", "residuals", "Perturbation", "TrackerNoise", "perturb_model",
    "random_configurations", "simulate_measurements", "SUBSETS", "ParameterSpec",
]
