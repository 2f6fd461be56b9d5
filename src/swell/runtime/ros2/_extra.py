"""The optional dependency of ``swell.runtime.ros2``: the Cyclone DDS Python binding.

``require_cyclonedds`` imports it or raises :class:`swell._extras.MissingExtraError` naming the
extra that installs it (``ros``), so ``import swell`` never needs it and a feature that does says
what to install.
"""

from __future__ import annotations

from types import ModuleType

from swell._extras import MissingExtraError, require

__all__ = ["MissingExtraError", "require_cyclonedds"]


def require_cyclonedds(feature: str = "ROS 2 I/O") -> ModuleType:
    """The ``cyclonedds`` module, or ``MissingExtraError`` saying ``feature`` needs it."""
    return require("cyclonedds", extra="ros", feature=feature)
