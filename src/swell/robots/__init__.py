"""Robot models on Pinocchio: kinematics (``Robot``; configurations and joint positions of
continuous joints in ``coordinates``), moving-base dynamics (``dynamics``), the external wrench
the arm applies (``wrench``), modified copies of a robot (``variants``: scaled link inertias, an
attached payload) and robots from files (``from_urdf``, ``from_mjcf`` with locked joints;
``RobotFile``, a scenario's ``[robot]`` table); ``STANDARD_GRAVITY`` comes from
``swell.gravity``."""

from swell.gravity import STANDARD_GRAVITY
from swell.robots.custom import RobotFile
from swell.robots.dynamics import (
    BaseState,
    TorqueSplit,
    coriolis_matrix,
    coriolis_torque,
    forward_dynamics,
    gravity_torque,
    mass_matrix,
    torque_split,
)
from swell.robots.files import lock_joints
from swell.robots.ik import solve_ik
from swell.robots.loaders import BUILTIN, from_file, from_mjcf, from_urdf, load
from swell.robots.model import Robot, manipulability
from swell.robots.variants import add_payload, scale_link_inertias
from swell.robots.wrench import ExternalWrench, wrench_joint_torque

__all__ = [
    "BUILTIN",
    "STANDARD_GRAVITY",
    "BaseState",
    "ExternalWrench",
    "Robot",
    "RobotFile",
    "TorqueSplit",
    "add_payload",
    "coriolis_matrix",
    "coriolis_torque",
    "forward_dynamics",
    "from_file",
    "from_mjcf",
    "from_urdf",
    "gravity_torque",
    "load",
    "lock_joints",
    "manipulability",
    "mass_matrix",
    "scale_link_inertias",
    "solve_ik",
    "torque_split",
    "wrench_joint_torque",
]
