"""File formats: poecal YAML/JSON models, DH tables, URDF, measurement CSV; atomic output.

One module per format; :mod:`poecal.io._schema` holds what the formats share.
Imports point down only (io -> data/kinematics/lie), never up: nothing of
:mod:`poecal.calibration`, which sits above.  Choosing
the format of a file (``builtin:NAME``, ``.urdf``, ``poecal: 1``, ``dh: 1``) is
:mod:`poecal.models`' job, above this package and :mod:`poecal.robots`.
"""

from poecal.io import atomic
from poecal.io._schema import read_document, write_document
from poecal.io._warnings import (
    ExportWarning,
    TargetWarning,
    UnitsWarning,
    warn_joint_errors_dropped,
)
from poecal.io.atomic import atomic_write_bytes, atomic_write_text, check_output_path
from poecal.io.camera_file import dump_camera, load_camera
from poecal.io.cartesian_csv import ANGLES, cartesian_csv, load_cartesian_targets
from poecal.io.cell import cell_from_dict, load_cell
from poecal.io.csv_measure import ViaRowsWarning
from poecal.io.csv_table import NUMBER, csv_text, is_number
from poecal.io.csv_values import JointLimitWarning
from poecal.io.detection import Detection, detect_target, pixel_rows
from poecal.io.dh import (
    DHRow,
    DHTable,
    dh_forward_kinematics,
    dh_link_transform,
    dh_to_model,
    dump_dh,
    load_dh,
    table_from_dict,
)
from poecal.io.dh_export import blown_up_joints, model_to_dh, table_deviation
from poecal.io.image_joints import ImageJoints, load_image_joints
from poecal.io.image_points_csv import write_image_points
from poecal.io.measurements_csv import (
    dump_measurements,
    dump_poses,
    load_joints,
    load_measurements,
    poses_csv,
)
from poecal.io.model_file import (
    dump_model,
    is_dh_document,
    load_model,
    model_from_dict,
    model_to_dict,
)
from poecal.io.packages import parse_package_dirs
from poecal.io.programs import (
    CONFIGURATION,
    EXTENSIONS,
    LANGUAGES,
    Program,
    ProgramTarget,
    companion_of,
    is_program,
    language_of,
    load_program,
    program_texts,
)
from poecal.io.rosbag import STILL_RAD, BagJoin, DroppedReadingsWarning, bag_files, join_bag
from poecal.io.source import Source, printable, read_bytes
from poecal.io.srdf import srdf_disabled_pairs
from poecal.io.target_file import load_target, target_from_dict
from poecal.io.targets_csv import Targets, compensation_csv, dump_compensation, load_targets
from poecal.io.tracker_join import TrackerJoin, join_tracker
from poecal.io.urdf import load_urdf, model_to_urdf_string, urdf_links
from poecal.io.urdf_collision import model_collision_geometry, urdf_collision_geometry
from poecal.io.urdf_tree import mesh_files
from poecal.io.urdf_writer import dropin_problem, dump_urdf

__all__ = [
    "ANGLES",
    "cartesian_csv",
    "load_cartesian_targets",
    "CONFIGURATION",
    "EXTENSIONS",
    "LANGUAGES",
    "Program",
    "ProgramTarget",
    "companion_of",
    "is_program",
    "language_of",
    "load_program",
    "program_texts",
    "read_document",
    "write_document",
    "UnitsWarning",
    "TargetWarning",
    "JointLimitWarning",
    "ViaRowsWarning",
    "ExportWarning",
    "warn_joint_errors_dropped",
    "Source",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_path",
    "DHRow",
    "DHTable",
    "dh_forward_kinematics",
    "dh_link_transform",
    "dh_to_model",
    "model_to_dh",
    "table_deviation",
    "blown_up_joints",
    "load_dh",
    "dump_dh",
    "table_from_dict",
    "load_model",
    "dump_model",
    "model_from_dict",
    "model_to_dict",
    "is_dh_document",
    "load_urdf",
    "dump_urdf",
    "dropin_problem",
    "model_to_urdf_string",
    "urdf_links",
    "load_measurements",
    "dump_measurements",
    "load_joints",
    "dump_poses",
    "poses_csv",
    "Targets",
    "load_targets",
    "compensation_csv",
    "dump_compensation",
    "TrackerJoin",
    "join_tracker",
    # a ROS bag's joint states and readings joined by header stamp (issue 23; the ros extra)
    "BagJoin",
    "join_bag",
    "bag_files",
    "STILL_RAD",
    "DroppedReadingsWarning",
    # the cell and the robot's collision geometry (issue 20; the cell extra for meshes)
    "load_cell",
    "cell_from_dict",
    "urdf_collision_geometry",
    "model_collision_geometry",
    "parse_package_dirs",
    "srdf_disabled_pairs",
    # a camera's intrinsics: ROS camera_info YAML, OpenCV FileStorage (issue 21)
    "load_camera",
    "dump_camera",
    # the calibration target and the pixels of its points in images (issue 21; detection
    # needs the camera extra, OpenCV)
    "load_target",
    "target_from_dict",
    "write_image_points",
    "detect_target",
    "Detection",
    "load_image_joints",
    "ImageJoints",
    "pixel_rows",
    # what the command line shares with the file formats: how a name is shown, how a
    # file is read, the number grammar, CSV text, the files a URDF names; atomic output
    "atomic",
    "printable",
    "read_bytes",
    "NUMBER",
    "is_number",
    "csv_text",
    "mesh_files",
]
