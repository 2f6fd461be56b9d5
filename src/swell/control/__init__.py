"""Controllers (Chapters 4-6, Appendix C) behind one interface (``swell.control.base``)."""

from swell.control.acceleration import (
    AccelerationReference,
    BaseMotionMeasurement,
    PDGains,
    pd_acceleration,
    torque_terms,
)
from swell.control.base import (
    ArmState,
    BaseForecast,
    BaseMeasurement,
    Command,
    Controller,
    Reference,
    StaticForecast,
)
from swell.control.ejtm import EJTM, ExternalWrench, WLNExternal
from swell.control.feedback import PID, PIDFeedforward, PIDGains
from swell.control.peec import PEEC, closed_form, horizon_errors, horizon_matrices
from swell.control.pjtm import PJTM, mean_gravity_change, mean_gravity_change_base
from swell.control.redundancy import (
    Damping,
    JointLimitWeighting,
    null_space_projector,
    scale_to_limits,
    weighted_pseudoinverse,
)
from swell.control.resolve import JointResolver, joint_limit_centering
from swell.control.wln import WLN, TorqueController

__all__ = [
    "EJTM",
    "ExternalWrench",
    "WLNExternal",
    "PEEC",
    "PID",
    "PJTM",
    "WLN",
    "AccelerationReference",
    "BaseMotionMeasurement",
    "PDGains",
    "TorqueController",
    "mean_gravity_change",
    "mean_gravity_change_base",
    "pd_acceleration",
    "torque_terms",
    "ArmState",
    "BaseForecast",
    "BaseMeasurement",
    "Command",
    "Controller",
    "Damping",
    "JointLimitWeighting",
    "JointResolver",
    "PIDFeedforward",
    "PIDGains",
    "Reference",
    "StaticForecast",
    "closed_form",
    "horizon_errors",
    "horizon_matrices",
    "joint_limit_centering",
    "null_space_projector",
    "scale_to_limits",
    "weighted_pseudoinverse",
]
