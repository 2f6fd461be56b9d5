"""Controllers (Chapters 4-6, Appendix C) behind one interface (``swell.control.base``)."""

from swell.control.base import (
    ArmState,
    BaseForecast,
    BaseMeasurement,
    Command,
    Controller,
    Reference,
    StaticForecast,
)
from swell.control.feedback import PID, PIDFeedforward, PIDGains
from swell.control.peec import PEEC, closed_form, horizon_errors, horizon_matrices
from swell.control.redundancy import (
    Damping,
    JointLimitWeighting,
    null_space_projector,
    scale_to_limits,
    weighted_pseudoinverse,
)
from swell.control.resolve import JointResolver, joint_limit_centering

__all__ = [
    "PEEC",
    "PID",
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
