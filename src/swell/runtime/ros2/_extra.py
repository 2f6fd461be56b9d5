"""The optional dependency of ``swell.runtime.ros2``: the Cyclone DDS Python binding.

``require_cyclonedds`` imports it or raises ``MissingExtraError`` naming the extra that installs
it, so ``import swell`` never needs it and a feature that does says what to install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from swell.errors import SwellError

EXTRA = "ros"
INSTALL = f"pip install 'swell[{EXTRA}]'"


class MissingExtraError(SwellError, ImportError):
    """A feature needs an optional package that is not installed.

    Attributes:
        package: the missing package's import name.
        extra: the swell extra that installs it.
    """

    def __init__(self, message: str, package: str, extra: str) -> None:
        super().__init__(message)
        self.package = package
        self.extra = extra


def require_cyclonedds(feature: str = "ROS 2 I/O") -> ModuleType:
    """The ``cyclonedds`` module, or ``MissingExtraError`` saying ``feature`` needs it."""
    try:
        return importlib.import_module("cyclonedds")
    except ImportError as exc:
        raise MissingExtraError(
            f"{feature} needs the Cyclone DDS Python binding (cyclonedds), which is not "
            f"installed: {INSTALL}",
            "cyclonedds",
            EXTRA,
        ) from exc
