"""Controllers (Chapters 4-6, Appendix C) behind one interface (``swell.control.base``).

Velocity level: ``PID``, ``PIDFeedforward`` (App. C eq. 56) and ``PEEC`` (Chapter 4), each on a
``JointResolver``. Torque level: ``WLN`` (Eq. 5.12), ``PJTM`` (Chapter 5), ``WLNExternal``
(Eq. 6.6) and ``EJTM`` (Chapter 6); the wrench they are told of is an ``ExternalWrench``
(defined in ``swell.robots.wrench``, re-exported here because these controllers take one). Every
controller keeps its telemetry in ``diagnostics``.
"""

from swell.control.acceleration import AccelerationReference, BaseMotionMeasurement, PDGains
from swell.control.base import (
    ArmState,
    BaseForecast,
    BaseMeasurement,
    Command,
    Controller,
    Diagnostics,
    Reference,
    StaticForecast,
)
from swell.control.ejtm import EJTM
from swell.control.feedback import PID, PIDFeedforward, PIDGains
from swell.control.peec import PEEC
from swell.control.pjtm import PJTM
from swell.control.redundancy import Damping, JointLimitWeighting
from swell.control.resolve import JointResolver, joint_limit_centering
from swell.control.wln import WLN
from swell.control.wln_external import WLNExternal
from swell.robots.wrench import ExternalWrench

__all__ = [
    "EJTM",
    "PEEC",
    "PID",
    "PJTM",
    "WLN",
    "AccelerationReference",
    "ArmState",
    "BaseForecast",
    "BaseMeasurement",
    "BaseMotionMeasurement",
    "Command",
    "Controller",
    "Damping",
    "Diagnostics",
    "ExternalWrench",
    "JointLimitWeighting",
    "JointResolver",
    "PDGains",
    "PIDFeedforward",
    "PIDGains",
    "Reference",
    "StaticForecast",
    "WLNExternal",
    "joint_limit_centering",
]
