"""Optional dependencies: which extra provides which package, and the error when one is missing.

swell's core (robots, motion, forecasting with ARMA and Fourier models, control, the closed loop,
reports, the CLI) installs with ``pip install swell``. Packages that only one feature uses are
optional extras (``pyproject.toml``, ``[project.optional-dependencies]``)::

    extra     package        feature
    sweep     distributed    swell sweep on worker processes or a Dask cluster
    gp        scikit-learn   the Gaussian-process forecaster (gp:matern, gp:rq, gp:prq)
    ros       rosbags        reading ROS 1 / ROS 2 bags, recording and replay (swell serve --record)
    ros       cyclonedds     ROS 2 I/O without a ROS installation (swell serve --ros2, simnode)
    view      rerun-sdk      the 3-D view of a run (swell view, swell run --view)
    ur        ur-rtde        UR arms over RTDE (swell.runtime.ur)
    imu       ahrs           attitude from IMU logs (ImuSeries.to_trajectory, imu-csv logs)
    analysis  statsmodels    ACF, PACF and stationarity tests (swell.forecast.analysis)

Each feature calls :func:`require` where it first needs its package, never at module import, so
``import swell`` and ``swell --version`` work without any extra; a missing one raises
:class:`MissingExtraError`, which names the extra to install.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from swell.errors import SwellError

__all__ = ["MissingExtraError", "require"]


class MissingExtraError(SwellError, ImportError):
    """A feature needs a package of an optional extra that is not installed.

    Also an ``ImportError``, so code that guards an optional import the standard way still
    catches it.

    Attributes:
        module: the module that could not be imported (``"distributed"``).
        extra: the extra that provides it (``"sweep"``).
        feature: what needed it, in the user's words (``"swell sweep"``).
    """

    def __init__(self, module: str, extra: str, feature: str) -> None:
        super().__init__(
            f"{feature} needs the optional package {module!r}, which is not installed: "
            f"pip install 'swell[{extra}]'",
            name=module,
        )
        self.module = module
        self.extra = extra
        self.feature = feature


def require(module: str, *, extra: str, feature: str) -> ModuleType:
    """Import and return ``module``; :class:`MissingExtraError` naming ``extra`` if it is absent.

    Only the absence of ``module`` itself (or of a package it needs) becomes the extra's error;
    a module that is installed but fails while importing raises its own error unchanged.
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise MissingExtraError(module, extra, feature) from exc
