"""poecal: kinematic calibration of serial robot arms with the product-of-exponentials formula.

Implements Okamura & Park, "Kinematic Calibration and the Product of Exponentials
Formula".  Twists are ``(omega, v)``; lengths in metres, angles in radians.

This is the public API; the command line (:mod:`poecal.cli`) uses only it.  The
layers, bottom up: :mod:`poecal.lie` -> :mod:`poecal.kinematics` ->
:mod:`poecal.data` -> :mod:`poecal.io` -> :mod:`poecal.calibration` ->
:mod:`poecal.robots` -> :mod:`poecal.models` -> this package -> :mod:`poecal.report`
-> :mod:`poecal.cli` (docs/architecture.md).

Each public name is imported when first used (``poecal.calibrate``, ``from poecal
import calibrate``: PEP 562's module ``__getattr__``), so ``import poecal`` itself
imports neither numpy nor the launcher above it: ``python -m poecal`` runs
:mod:`poecal.__main__`, which hands over to the console script's launcher
(:mod:`poecal_cli`) before any heavy import, and the package knows nothing of it.
"""

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the same names, for readers and type checkers
    from poecal import io, models, robots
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
        FitSettings,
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
    from poecal.calibration.fit.calibrate import reach_m
    from poecal.calibration.fit.compliance_notes import compliance_lines
    from poecal.calibration.identification.nongeometric import GRAVITY_RANGE, MIN_LOAD_KG
    from poecal.calibration.identification.redundancy import Redundancy, require_redundancy
    from poecal.calibration.planning.camera import TargetInView
    from poecal.calibration.planning.collision import CellCollision, cell_collision
    from poecal.calibration.simulate.camera import (
        CameraSimulation,
        camera_rig,
        simulate_camera_calibration,
        simulate_image_points,
        view_configurations,
    )
    from poecal.data import Measurements
    from poecal.data.kinds.pixel import SETUPS
    from poecal.errors import (
        DataError,
        IdentifiabilityError,
        ModelError,
        OutputError,
        PoecalError,
        one_line_warnings,
    )
    from poecal.geometry.target import Target
    from poecal.io import (
        DHTable,
        UnitsWarning,
        dump_camera,
        dump_measurements,
        dump_model,
        dump_poses,
        dump_urdf,
        load_camera,
        load_dh,
        load_joints,
        load_measurements,
        load_model,
        load_target,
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
    from poecal.kinematics.camera import Camera
    from poecal.lie import se3, so3
    from poecal.models import dump_any_model, load_any_model
    from poecal.programs import ProgramCompensation, compensate_poses, compensate_program

#: Where each public name lives, by module (imported when first used).
_PUBLIC: dict[str, tuple[str, ...]] = {
    "poecal.calibration": (
        "CRITERIA", "LOSSES", "METHODS", "SUBSETS", "TERMS", "CalibrationResult",
        "CrossValidation", "DataErrors", "ErrorStats", "FitSettings", "Identifiability",
        "MeasurementErrors",
        "ParameterSpec", "Perturbation", "Plan", "Selection", "Sigmas", "Simulation", "Tracker",
        "TrackerNoise", "analyze", "calibrate", "cross_validate", "measurement_errors",
        "perturb_model", "plan_configurations", "planned_measurements", "random_configurations",
        "refit_base", "select_terms", "simulate_calibration", "simulate_measurements",
        "validate", "with_gravity", "with_payload", "with_unit_load",
    ),
    "poecal.calibration.fit.calibrate": ("reach_m",),
    "poecal.calibration.simulate.camera": (
        "CameraSimulation", "camera_rig", "simulate_camera_calibration", "simulate_image_points",
        "view_configurations",
    ),
    "poecal.data.kinds.pixel": ("SETUPS",),
    "poecal.geometry.target": ("Target",),
    "poecal.kinematics.camera": ("Camera",),
    "poecal.calibration.planning.collision": ("CellCollision", "cell_collision"),
    "poecal.calibration.planning.camera": ("TargetInView",),
    "poecal.calibration.fit.compliance_notes": ("compliance_lines",),
    "poecal.calibration.identification.nongeometric": ("GRAVITY_RANGE", "MIN_LOAD_KG"),
    "poecal.calibration.identification.redundancy": ("Redundancy", "require_redundancy"),
    "poecal.data": ("Measurements",),
    "poecal.errors": (
        "DataError", "IdentifiabilityError", "ModelError", "OutputError", "PoecalError",
        "one_line_warnings",
    ),
    "poecal.io": (
        "DHTable", "UnitsWarning", "dump_measurements", "dump_model", "dump_poses", "dump_urdf",
        "load_dh", "load_joints", "load_measurements", "load_model", "load_targets",
        "load_urdf", "load_camera", "dump_camera", "load_target",
    ),
    "poecal.kinematics": (
        "IKResult", "Joint", "JointErrors", "Load", "Marker", "RobotModel", "compensate",
        "forward_kinematics", "forward_kinematics_body", "inverse_kinematics", "jacobian_body",
        "jacobian_space", "marker_positions",
    ),
    "poecal.lie": ("se3", "so3"),
    "poecal.models": ("dump_any_model", "load_any_model"),
    "poecal.programs": ("ProgramCompensation", "compensate_poses", "compensate_program"),
}
_WHERE = {name: module for module, names in _PUBLIC.items() for name in names}
#: Subpackages reached as attributes (``poecal.io``, ``poecal.robots``, ...).
_SUBPACKAGES = ("calibration", "cli", "data", "errors", "exports", "io", "kinematics", "lie",
                "models", "programs", "report", "robots")


def __getattr__(name: str) -> object:
    """A public name (or subpackage), imported on first use and then kept."""
    if name in _WHERE:
        value = getattr(import_module(_WHERE[name]), name)
    elif name in _SUBPACKAGES:
        value = import_module(f"poecal.{name}")
    else:
        raise AttributeError(f"module 'poecal' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


#: The package version (PEP 440), as ``poecal --version`` prints it.
__version__ = "0.1.0"

__all__ = [
    "__version__",
    "ProgramCompensation",
    "compensate_program",
    "compensate_poses",
    "Camera",
    "Target",
    "SETUPS",
    "load_camera",
    "dump_camera",
    "load_target",
    "CameraSimulation",
    "camera_rig",
    "simulate_camera_calibration",
    "simulate_image_points",
    "view_configurations",
    "se3",
    "so3",
    "Joint",
    "Marker",
    "RobotModel",
    "JointErrors",
    "Load",
    "Measurements",
    "calibrate",
    "FitSettings",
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
    "CellCollision",
    "cell_collision",
    "TargetInView",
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
