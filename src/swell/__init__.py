"""swell: control of robot arms on moving platforms.

Forecast the motion of the arm's base (ships, AUVs, drones, rovers) and use the forecast to hold
the end-effector steady in the world, or to let a redundant arm spend less joint torque.
Methods from J. Woolfrey, *Control of Manipulators on Moving Platforms Under Disturbance*
(UTS, 2020); equation numbers in docstrings refer to it.

The top level holds the few names most programs start from; everything else lives in its
subpackage (``swell.robots``, ``swell.motion``, ``swell.forecast``, ``swell.control``,
``swell.sim``, ``swell.report``):

    import swell
    robot = swell.load_robot("sawyer")
    scenario = swell.load_scenario("ch4_unconstrained").shortened(10.0)
    result = swell.run_scenario(scenario)
    result.methods["peec_L10"].metrics["position_error_mm"]["mean"]

Every error swell raises on purpose is a ``swell.SwellError`` (see ``swell.errors``).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from swell._kernel_cache import use_digest_keyed_cache
from swell.errors import SwellError

__version__ = "0.1.0"

use_digest_keyed_cache()  # before any submodule compiles a kernel (swell._kernel_cache)

# name -> (module, attribute), imported on first use so that ``import swell`` stays light
_LAZY = {
    "load_robot": ("swell.robots", "load"),
    "Robot": ("swell.robots", "Robot"),
    "BaseTrajectory": ("swell.motion", "BaseTrajectory"),
    "read_motion": ("swell.motion", "read"),
    "generate_motion": ("swell.motion", "generate"),
    "PoseForecaster": ("swell.forecast.pose", "PoseForecaster"),
    "load_scenario": ("swell.sim.scenario", "load_scenario"),
    "run_scenario": ("swell.sim.study", "run_scenario"),
    "run_closed_loop": ("swell.sim.loop", "run_closed_loop"),
    "LoopConfig": ("swell.sim.loop", "LoopConfig"),
}

__all__ = ["SwellError", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attribute = _LAZY[name]
        value = getattr(import_module(module), attribute)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'swell' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
