"""Base state estimation: the base pose, twist and acceleration, with covariance, from the
sensors a real installation has (an IMU at 100-1000 Hz and slower, late, noisy pose fixes).

Nothing here knows about simulation or the runtime: estimators take timestamped arrays and give
:class:`~swell.estimate.state.BaseEstimate` objects.

- :class:`ImuFusion`, :class:`ImuFusionConfig` -- IMU + pose-fix error-state Kalman filter with
  late-fix replay (:mod:`swell.estimate.imu_fusion`).
- :class:`PoseFixFilter`, :class:`PoseFilterConfig`, :func:`fit_pose_filter` -- pose fixes only
  (no IMU): a per-DOF white-noise-jerk Kalman filter and its maximum-likelihood calibration
  (:mod:`swell.estimate.pose_filter`).
"""

from swell.estimate.imu_fusion import (
    FixStatus,
    FusionCounters,
    ImuBiases,
    ImuFusion,
    ImuFusionConfig,
)
from swell.estimate.pose_filter import PoseFilterConfig, PoseFixFilter
from swell.estimate.pose_filter_fit import fit_pose_filter
from swell.estimate.state import BaseEstimate

__all__ = [
    "BaseEstimate",
    "FixStatus",
    "FusionCounters",
    "ImuBiases",
    "ImuFusion",
    "ImuFusionConfig",
    "PoseFilterConfig",
    "PoseFixFilter",
    "fit_pose_filter",
]
