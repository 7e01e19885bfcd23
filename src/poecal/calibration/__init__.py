"""Calibration: parameter blocks, identification Jacobian, solvers, identifiability.

Modules, in the order data flows through them: ``measurements`` (the data), ``parameters``
and ``spec`` (what is estimated), ``residuals`` (errors and their Jacobian), ``svd``
(the rank-revealing factorization), ``solvers``, ``analysis`` (identifiability),
``results`` (what a calibration returns, and its JSON form, keys in ``schema``),
``settings`` (how to fit, typed once), ``calibrate`` (the API verbs, in stages;
``assess`` and ``baseline`` its last stage), ``selection`` (which non-geometric terms, by
cross-validation); beside them ``registration``, ``simulate`` and ``nongeometric``
(the compliance and transmission-error blocks); ``planning/`` (which configurations
to measure: constraints, candidates, design, exchange).
"""

from poecal.calibration.fit.calibrate import calibrate, cross_validate, refit_base, validate
from poecal.calibration.fit.results import (
    CalibrationResult,
    CrossValidation,
    DataErrors,
    ErrorStats,
)
from poecal.calibration.identifiability.analysis import Identifiability, analyze, expected_rank
from poecal.calibration.identification.nongeometric import (
    TERMS,
    Compliance,
    Harmonics,
    with_gravity,
    with_payload,
    with_unit_load,
)
from poecal.calibration.identification.parameters import (
    BaseFrame,
    Block,
    JointAxes,
    JointOffsets,
    Markers,
    RawScrews,
    ToolFrame,
)
from poecal.calibration.identification.registration import kabsch, register_base
from poecal.calibration.identification.residuals import (
    MeasurementErrors,
    Sigmas,
    identification_jacobian,
    measurement_errors,
    pose_error_twist,
    residuals,
)
from poecal.calibration.identification.settings import FitSettings
from poecal.calibration.identification.solvers import LOSSES, METHODS
from poecal.calibration.identification.spec import SUBSETS, ParameterSpec
from poecal.calibration.measurements import Measurements
from poecal.calibration.planning import (
    CRITERIA,
    Plan,
    Tracker,
    plan_configurations,
    planned_measurements,
)
from poecal.calibration.selection import CANDIDATES, Candidate, Selection, select_terms
from poecal.calibration.simulate import (
    Perturbation,
    Simulation,
    TrackerNoise,
    perturb_model,
    random_configurations,
    simulate_calibration,
    simulate_measurements,
)

__all__ = [
    "calibrate", "validate", "refit_base", "cross_validate", "analyze", "expected_rank",
    "FitSettings",
    "CalibrationResult", "CrossValidation", "DataErrors", "ErrorStats", "Identifiability",
    "Measurements", "MeasurementErrors", "measurement_errors",
    "Block", "JointOffsets", "JointAxes", "RawScrews", "ToolFrame", "BaseFrame", "Markers",
    "ParameterSpec", "SUBSETS", "LOSSES", "METHODS", "Sigmas",
    "identification_jacobian", "pose_error_twist", "residuals",
    "kabsch", "register_base",
    "Perturbation", "TrackerNoise", "perturb_model", "random_configurations",
    "simulate_measurements", "simulate_calibration", "Simulation",
    "Compliance", "Harmonics", "TERMS", "with_payload", "with_gravity", "with_unit_load",
    "select_terms", "Selection", "Candidate", "CANDIDATES",
    "plan_configurations", "Plan", "Tracker", "CRITERIA", "planned_measurements",
]
