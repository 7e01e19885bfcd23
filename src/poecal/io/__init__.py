"""File formats: poecal YAML/JSON models, DH tables, URDF, measurement CSV; atomic output.

Imports point down only (io -> calibration/kinematics/lie), never up.
"""

from poecal.io._warnings import UnitsWarning
from poecal.io.atomic import atomic_write_bytes, atomic_write_text, check_output_path
from poecal.io.dh import (
    DHRow,
    DHTable,
    dh_forward_kinematics,
    dh_link_transform,
    dh_to_model,
    dump_dh,
    load_dh,
    model_to_dh,
)
from poecal.io.measurements_csv import dump_measurements, dump_poses, load_joints, load_measurements
from poecal.io.model_file import dump_model, load_model, model_from_dict, model_to_dict
from poecal.io.urdf import dump_urdf, load_urdf, model_to_urdf_string, urdf_links

__all__ = [
    "UnitsWarning",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_path",
    "DHRow",
    "DHTable",
    "dh_forward_kinematics",
    "dh_link_transform",
    "dh_to_model",
    "model_to_dh",
    "load_dh",
    "dump_dh",
    "load_model",
    "dump_model",
    "model_from_dict",
    "model_to_dict",
    "load_urdf",
    "dump_urdf",
    "model_to_urdf_string",
    "urdf_links",
    "load_measurements",
    "dump_measurements",
    "load_joints",
    "dump_poses",
]
