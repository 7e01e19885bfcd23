"""Robot model and kinematics: the POE chain (eq 10-12)."""

from poecal.kinematics.accelerated import NumbaChain
from poecal.kinematics.fk import (
    forward_kinematics,
    forward_kinematics_body,
    joint_exponentials,
    link_poses,
    marker_positions,
)
from poecal.kinematics.ik import IKResult, compensate, inverse_kinematics
from poecal.kinematics.jacobian import jacobian_body, jacobian_space, space_jacobian_and_pose
from poecal.kinematics.joint_errors import JointErrors, Load
from poecal.kinematics.joints import gravity_torques
from poecal.kinematics.model import Joint, Marker, RobotModel
from poecal.kinematics.single import CompiledChain, compiled_chain

__all__ = [
    "Joint",
    "Marker",
    "RobotModel",
    "JointErrors",
    "Load",
    "gravity_torques",
    "forward_kinematics",
    "forward_kinematics_body",
    "joint_exponentials",
    "link_poses",
    "marker_positions",
    "jacobian_space",
    "jacobian_body",
    "space_jacobian_and_pose",
    "IKResult",
    "inverse_kinematics",
    "compensate",
    "CompiledChain",
    "compiled_chain",
    "NumbaChain",
]
