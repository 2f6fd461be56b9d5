"""Sea motion with a strapdown IMU and pose fixes, for the ImuFusion tests
(``test_estimate_imu_fusion.py``, ``test_estimate_fusion_kernels.py``): the truth, IMU samples
with white noise, a constant bias and a random-walk drift, noisy fixes off the IMU grid, and
the filter config matched to them."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from swell.estimate.imu_fusion import ImuFusionConfig
from swell.motion import ImuNoise, generate, synthesize_imu

RATE = 200.0
FIX_RATE = 20.0
POS_STD = 1e-3
ATT_STD = math.radians(0.1)
GYRO_RW = 2e-4
ACCEL_RW = 2e-3
LEVEL = np.array([0.0, 0.0, 0.0, 1.0])


def sea_run(preset: str, seed: int, duration: float, offset: float = 0.0037):
    """Truth, IMU samples with white noise, constant bias and our own random-walk drift, noisy
    fixes at 20 Hz stamped ``offset`` off the IMU grid, the matched config, the true gyro bias."""
    rng = np.random.default_rng(seed + 100)
    traj = generate(preset, duration, RATE, seed=seed)
    noise = ImuNoise.consumer_mems()
    imu = synthesize_imu(traj, None, noise, seed=seed + 1)
    dt = 1.0 / RATE
    drift_g = np.cumsum(rng.normal(0, GYRO_RW * dt**0.5, (len(imu), 3)), 0)
    gyro = imu.angular_velocity + drift_g
    accel = imu.specific_force + np.cumsum(rng.normal(0, ACCEL_RW * dt**0.5, (len(imu), 3)), 0)
    fix_truth = generate(preset, duration, FIX_RATE, seed=seed, t0=offset)
    n = fix_truth.t.size - 1
    fix_p = fix_truth.position[:n] + rng.normal(0, POS_STD, (n, 3))
    fix_q = (
        Rotation.from_rotvec(rng.normal(0, ATT_STD, (n, 3)))
        * Rotation.from_matrix(fix_truth.rotation[:n])
    ).as_quat()
    config = ImuFusionConfig.from_imu_noise(
        noise,
        gyro_bias_random_walk=GYRO_RW,
        accel_bias_random_walk=ACCEL_RW,
        fix_position_std=POS_STD,
        fix_attitude_std=ATT_STD,
    )
    gyro_bias = np.asarray(noise.gyro_bias) + drift_g  # the truth, for the bias test
    return traj, imu.t, gyro, accel, (fix_truth.t[:n], fix_p, fix_q), config, gyro_bias
