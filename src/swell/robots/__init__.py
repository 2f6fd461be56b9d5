"""Robot models on Pinocchio: kinematics (``Robot``) and moving-base dynamics (``dynamics``)."""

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
from swell.robots.loaders import BUILTIN, from_file, from_mjcf, from_urdf, load
from swell.robots.model import Robot

__all__ = [
    "BUILTIN",
    "BaseState",
    "Robot",
    "TorqueSplit",
    "coriolis_matrix",
    "coriolis_torque",
    "forward_dynamics",
    "from_file",
    "from_mjcf",
    "from_urdf",
    "gravity_torque",
    "load",
    "mass_matrix",
    "torque_split",
]
