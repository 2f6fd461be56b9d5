"""ImuFusion: the IMU + pose-fix error-state Kalman filter (swell.estimate.imu_fusion).

References the filter is checked against: a dense linear Kalman filter written here from the
thesis's App. A Eqs. (1)-(6) (the linear special case) and the true synthetic sea motion with the
filter's own covariance (NEES); here too its handling of late, missing, bad and outlier inputs.
The compiled kernels against their numpy forms: ``test_estimate_fusion_kernels.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from fusion_sea import ATT_STD, FIX_RATE, LEVEL, POS_STD, RATE, sea_run
from swell.errors import InvalidArgumentError, NotReadyError
from swell.estimate.imu_fusion import FixStatus, ImuFusion, ImuFusionConfig
from swell.gravity import GRAVITY_ACCELERATION, STANDARD_GRAVITY
from swell.motion import ImuNoise


def _feed(est, t, gyro, accel, fixes, arrival, on_sample=None, flush=False):
    """IMU samples in order; fix j is handed over once the IMU clock reaches arrival[j]
    (``flush``: the fixes still due are handed over after the last sample)."""
    order = np.argsort(arrival, kind="stable")
    j = 0
    for k in range(t.size):
        while j < order.size and arrival[order[j]] < t[k]:
            i = order[j]
            est.add_fix(fixes[0][i], fixes[1][i], fixes[2][i])
            j += 1
        est.add_imu(t[k], gyro[k], accel[k])
        if on_sample is not None:
            on_sample(k)
    while flush and j < order.size:
        i = order[j]
        est.add_fix(fixes[0][i], fixes[1][i], fixes[2][i])
        j += 1


def _errors(traj, k, e):
    dp = traj.position[k] - e.position
    dth = Rotation.from_matrix(traj.rotation[k] @ e.rotation.T).as_rotvec()
    dv = traj.twist_world[k, :3] - e.twist_world[:3]
    return np.concatenate([dp, dth]), dv


# ---------------------------------------------------------------------------- references
def test_linear_case_matches_a_dense_kalman_filter_from_appendix_a():
    """No rotation and no biases modelled: the ESKF's (p, v) part is the linear KF of App. A
    Eqs. (1)-(6) with the accelerometer as a known input and white-acceleration process noise."""
    s_a = 0.02
    config = ImuFusionConfig(
        gyro_noise_density=0.0,
        accel_noise_density=s_a,
        gyro_bias_random_walk=0.0,
        accel_bias_random_walk=0.0,
        initial_velocity_std=0.5,
        initial_gyro_bias_std=0.0,
        initial_accel_bias_std=0.0,
        gate_probability=None,
    )
    rng = np.random.default_rng(4)
    n = 400
    t = np.cumsum(rng.uniform(0.004, 0.006, n))  # jittered IMU clock
    f = STANDARD_GRAVITY * -1.0 + rng.normal(0, 0.3, (n, 3))  # translating, never rotating
    est = ImuFusion(config)
    p0 = np.array([0.1, -0.2, 0.3])
    cov0 = np.diag([0.01**2] * 3 + [0.0] * 3)
    est.initialize(t[0], p0, LEVEL, cov0)
    fix_std = 0.005
    Vs = np.eye(3) * fix_std**2
    # the reference: x = [p; v]
    x = np.concatenate([p0, np.zeros(3)])
    S = np.zeros((6, 6))
    S[:3, :3] = cov0[:3, :3]
    S[3:, 3:] = np.eye(3) * 0.5**2
    C = np.hstack([np.eye(3), np.zeros((3, 3))])
    est.add_imu(t[0], np.zeros(3), f[0])
    for k in range(1, n):
        dt = t[k] - t[k - 1]
        A = np.block([[np.eye(3), dt * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
        a0, a1 = f[k - 1] + STANDARD_GRAVITY, f[k] + STANDARD_GRAVITY
        x = A @ x + np.concatenate([(a0 / 3 + a1 / 6) * dt**2, (a0 + a1) / 2 * dt])  # Eq. (1)
        Q = np.kron(np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]), np.eye(3)) * s_a**2
        S = A @ S @ A.T + Q  # Eq. (2), plus the process noise
        fix = k % 7 == 0
        if fix:
            z = rng.normal(0, 0.05, 3)
            est.add_fix(t[k], z, covariance=Vs)  # stamped at sample k: waits for it
        est.add_imu(t[k], np.zeros(3), f[k])
        if fix:
            K = S @ C.T @ np.linalg.inv(C @ S @ C.T + Vs)  # Eq. (4)
            x = x + K @ (z - C @ x)  # Eq. (5)
            S = (np.eye(6) - K @ C) @ S  # Eq. (6)
        e = est.estimate()
        np.testing.assert_allclose(e.position, x[:3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(e.twist_world[:3], x[3:], rtol=0, atol=1e-9)
        np.testing.assert_allclose(e.pose_covariance[:3, :3], S[:3, :3], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(e.twist_covariance[:3, :3], S[3:, 3:], rtol=1e-9, atol=1e-15)
        np.testing.assert_array_equal(e.rotation, np.eye(3))
    assert est.counters.fixes_applied == (n - 1) // 7


@pytest.mark.parametrize("preset", ["antarctic_auv", "spir"])
def test_errors_lie_within_the_filters_own_covariance_on_sea_motion(preset):
    """NEES over 40 s after a 5 s start, sampled every 1 s (about independent samples): the mean
    lies in the 95% band chi2.ppf([0.025, 0.975], M n) / M, and at least 90% of all samples
    (every 0.1 s) lie in the per-sample 95% interval of chi2(n). (Measured with this seed:
    pose mean 5.9 / 6, velocity 3.1 / 3; ``scripts/estimator_nees.py`` gives the figures over
    seeds.)"""
    traj, t, gyro, accel, fixes, config, gyro_bias = sea_run(preset, seed=11, duration=45.0)
    est = ImuFusion(config)
    nees_pose, nees_vel = [], []

    def check(k):
        if k % 20 or t[k] < 5.0:
            return
        e = est.estimate()
        d, dv = _errors(traj, k, e)
        nees_pose.append(d @ np.linalg.solve(e.pose_covariance, d))
        nees_vel.append(dv @ np.linalg.solve(e.twist_covariance[:3, :3], dv))

    _feed(est, t, gyro, accel, fixes, fixes[0] + 0.02, check)
    for values, n in ((np.array(nees_pose), 6), (np.array(nees_vel), 3)):
        spaced = values[::10]
        lo, hi = chi2.ppf([0.025, 0.975], spaced.size * n) / spaced.size
        assert lo <= spaced.mean() <= hi, (n, spaced.mean(), lo, hi)
        plo, phi = chi2.ppf([0.025, 0.975], n)
        assert np.mean((values >= plo) & (values <= phi)) >= 0.9
    c = est.counters
    assert c.fixes_applied == fixes[0].size and c.fixes_outliers == 0 and c.fixes_late > 0


def _final(config, t, gyro, accel, fixes, arrival, end):
    """The estimate after the samples up to ``end`` s and every fix stamped before them."""
    est = ImuFusion(config)
    n = int(np.searchsorted(t, end))
    due = fixes[0] < t[n - 1]
    _feed(est, t[:n], gyro[:n], accel[:n], tuple(a[due] for a in fixes), arrival[due], flush=True)
    e = est.estimate()
    state = [e.position, e.rotation.ravel(), e.twist_world, e.pose_covariance.ravel()]
    return np.concatenate(state + [e.twist_covariance.ravel()]), est.counters


def test_late_and_out_of_order_fixes_give_the_on_time_estimate():
    """Fixes stamped off the IMU grid, handed over on time (before the IMU sample that follows
    their stamp), 0.15 s late, or 0.3 s late in bursts of four newest first (after the first,
    which starts the filter: a fix stamped before the start is too old): the same estimate
    (and covariance) at 3, 5.5 and 8 s, to 1e-9."""
    traj, t, gyro, accel, fixes, config, gyro_bias = sea_run("spir", seed=3, duration=8.0)
    n = fixes[0].size
    burst = np.minimum((np.arange(n) // 4) * 4 + 3, n - 1)
    shuffled_arrival = fixes[0][burst] + 0.3 + 1e-4 * (4 - np.arange(n) % 4)
    shuffled_arrival[0] = fixes[0][0]  # the filter starts from the first fix received
    for end in (3.0, 5.5, 8.0):
        on_time, c0 = _final(config, t, gyro, accel, fixes, fixes[0] - 1e-6, end)
        late, c1 = _final(config, t, gyro, accel, fixes, fixes[0] + 0.15, end)
        shuffled, c2 = _final(config, t, gyro, accel, fixes, shuffled_arrival, end)
        np.testing.assert_allclose(late, on_time, rtol=0, atol=1e-9)
        np.testing.assert_allclose(shuffled, on_time, rtol=0, atol=1e-9)
        assert c0.fixes_late == 0 and c0.fixes_out_of_order == 0
        assert c1.fixes_late == c1.fixes_received - 1  # the first one starts the filter
        assert c2.fixes_out_of_order > c2.fixes_received // 2
        assert c0.fixes_applied == c1.fixes_applied == c2.fixes_applied == c0.fixes_received


def test_a_fix_older_than_the_buffer_is_rejected_and_counted():
    traj, t, gyro, accel, fixes, config, gyro_bias = sea_run("antarctic_auv", seed=1, duration=3.0)
    est = ImuFusion(config)
    _feed(est, t, gyro, accel, fixes, fixes[0])
    assert est.add_fix(t[-1] - 1.5, traj.position[0], LEVEL) is FixStatus.TOO_OLD
    assert est.counters.fixes_too_old == 1
    # inside the buffer: applied late
    assert est.add_fix(t[-1] - 0.5, traj.position[-101], traj.quaternion[-101]) is (
        FixStatus.APPLIED
    )


def test_missing_fixes_covariance_grows_error_stays_inside_and_recovers():
    traj, t, gyro, accel, fixes, config, gyro_bias = sea_run("spir", seed=5, duration=12.0)
    gap = (fixes[0] > 6.0) & (fixes[0] < 7.0)
    kept = tuple(a[~gap] for a in fixes)
    est = ImuFusion(config)
    std, z = {}, {}

    def watch(k):
        if t[k] >= 2.0 and k % 10 == 0:
            e = est.estimate()
            d, _ = _errors(traj, k, e)
            std[round(t[k], 3)] = e.pose_std
            z[round(t[k], 3)] = np.abs(d) / e.pose_std

    _feed(est, t, gyro, accel, kept, kept[0] + 0.01, watch)
    before, end_of_gap, after = std[5.95], std[6.95], std[8.0]
    assert np.all(end_of_gap[:3] > 5 * before[:3])  # position coasts on the accelerometer
    assert np.all(end_of_gap[3:] > 1.2 * before[3:])  # attitude on the gyro
    assert np.all(after < 1.5 * before)  # recovered within 1 s of the fixes returning
    gap_z = np.array([v for k, v in z.items() if 6.0 <= k <= 7.05])
    assert gap_z.max() < 4.0  # the error stays inside its covariance while coasting


def test_an_imu_outage_is_bridged_by_the_fixes_and_inside_the_covariance():
    """The IMU goes silent for 0.5 s (a dropout, or a frozen stream its guard drops) while the
    fixes keep coming: the fixes are applied on the held readings with the outage's unmeasured
    motion, the error stays inside the covariance and near the fixes' own noise, and the IMU
    picks up after it."""
    traj, t, gyro, accel, fixes, config, _ = sea_run("antarctic_auv", seed=4, duration=10.0)
    out = (t >= 6.0) & (t < 6.5)
    est = ImuFusion(config)
    z, err = [], []
    order = np.argsort(fixes[0] + 0.01, kind="stable")
    j = 0
    for k in np.flatnonzero(~out):
        while j < order.size and fixes[0][order[j]] + 0.01 < t[k]:
            i = order[j]
            est.add_fix(fixes[0][i], fixes[1][i], fixes[2][i])
            j += 1
            if 6.0 < fixes[0][i] < 6.5:  # during the outage: estimate at the fix
                e = est.estimate()
                truth = traj.sample(np.array([e.t, e.t + 1e-3])).position[0]
                d = truth - e.position
                err.append(np.linalg.norm(d))
                z.append(np.abs(d) / e.pose_std[:3])
        est.add_imu(t[k], gyro[k], accel[k])
    counts = est.counters
    # every other fix of the outage opens a node; those between wait for the next one
    assert counts.fixes_during_outage >= 4
    assert counts.fixes_outliers == 0 and counts.fixes_applied == counts.fixes_received
    assert counts.imu_gaps >= 1
    assert max(err) < 5e-3  # metres: bridged by the fixes, not coasting on a held reading
    assert np.max(z) < 4.0
    e = est.estimate()
    d, _ = _errors(traj, t.size - 1, e)
    assert np.linalg.norm(d[:3]) < 3e-3  # and back to normal after it


def test_gyro_bias_step_is_followed():
    """The z gyro bias jumps by 0.3 deg/s at t = 10 s (a temperature step). With the filter's
    gyro bias random walk at 5e-4 rad/s/sqrt(s) (2.5x the drift in the data), the estimate is
    within 25% of the step of the true bias from 2.5 s after it on (measured: within 20% after
    2.1 s), and was within 25% before it."""
    traj, t, gyro, accel, fixes, config, gyro_bias = sea_run("antarctic_auv", seed=2, duration=16.0)
    step = math.radians(0.3)
    truth = gyro_bias[:, 2] + np.where(t >= 10.0, step, 0.0)
    gyro = gyro.copy()
    gyro[t >= 10.0, 2] += step
    est = ImuFusion(dataclasses.replace(config, gyro_bias_random_walk=5e-4))
    errors = {}

    def watch(k):
        if k % 20 == 0 and t[k] >= 5.0:
            errors[t[k]] = est.biases().gyro[2] - truth[k]

    _feed(est, t, gyro, accel, fixes, fixes[0] + 0.02, watch)
    before = np.array([e for tk, e in errors.items() if tk < 10.0])
    settled = np.array([e for tk, e in errors.items() if tk >= 12.5])
    assert np.max(np.abs(before)) < 0.25 * step
    assert np.max(np.abs(settled)) < 0.25 * step
    assert np.min(np.abs([e for tk, e in errors.items() if 10.0 <= tk < 10.2])) > 0.5 * step


def test_still_base_keeps_its_pose_and_learns_the_biases():
    rng = np.random.default_rng(8)
    n = int(40 * RATE)
    t = np.arange(n) / RATE
    tilt = Rotation.from_euler("xyz", [0.02, -0.01, 0.7])
    R = tilt.as_matrix()
    b_g = np.radians([0.3, -0.2, 0.25])
    b_a = np.array([0.05, -0.04, 0.03])
    s_g, s_a = math.radians(0.01), 150e-6 * GRAVITY_ACCELERATION
    gyro = b_g + rng.normal(0, s_g * RATE**0.5, (n, 3))
    accel = R.T @ -STANDARD_GRAVITY + b_a + rng.normal(0, s_a * RATE**0.5, (n, 3))
    p = np.array([1.0, 2.0, -0.5])
    ft = np.arange(0.0, 40.0, 1 / FIX_RATE)
    fix_p = p + rng.normal(0, POS_STD, (ft.size, 3))
    fix_q = (Rotation.from_rotvec(rng.normal(0, ATT_STD, (ft.size, 3))) * tilt).as_quat()
    config = ImuFusionConfig(
        gyro_noise_density=s_g,
        accel_noise_density=s_a,
        gyro_bias_random_walk=1e-6,
        accel_bias_random_walk=1e-5,
        fix_position_std=POS_STD,
        fix_attitude_std=ATT_STD,
    )
    est = ImuFusion(config)
    _feed(est, t, gyro, accel, (ft, fix_p, fix_q), ft)
    e = est.estimate()
    assert np.linalg.norm(e.position - p) < 3 * np.linalg.norm(e.pose_std[:3])
    v_std = np.sqrt(np.diag(e.twist_covariance[:3, :3]))
    assert np.all(np.abs(e.twist_world[:3]) < 3 * v_std) and np.all(v_std < 5e-3)
    b = est.biases()
    assert np.all(np.abs(b.gyro - b_g) < 3 * b.gyro_std)
    assert np.all(np.abs(b.accel - b_a) < 3 * b.accel_std + 1e-3)
    assert np.all(np.abs(b.gyro - b_g) < math.radians(0.01))
    assert np.all(np.abs(b.accel - b_a) < 5e-3)


# ---------------------------------------------------------------------------- bad input
def _started() -> ImuFusion:
    est = ImuFusion()
    est.add_imu(0.0, np.zeros(3), -STANDARD_GRAVITY)
    assert est.add_fix(0.0, np.zeros(3), LEVEL) is FixStatus.INITIALIZED
    est.add_imu(0.01, np.zeros(3), -STANDARD_GRAVITY)
    return est


def test_estimate_before_ready_raises():
    est = ImuFusion()
    with pytest.raises(NotReadyError):
        est.estimate()
    est.add_imu(0.0, np.zeros(3), -STANDARD_GRAVITY)
    assert est.add_fix(0.0, np.zeros(3)) is FixStatus.BEFORE_READY  # no attitude
    assert not est.ready
    with pytest.raises(NotReadyError):
        est.estimate()
    assert est.add_fix(0.02, np.zeros(3), LEVEL) is FixStatus.WAITING  # after the newest sample
    assert not est.ready
    est.add_imu(0.03, np.zeros(3), -STANDARD_GRAVITY)
    assert est.ready
    assert est.estimate().t == 0.03


def test_non_finite_samples_and_fixes_are_counted_and_ignored():
    est = _started()
    reference = est.estimate()
    assert est.add_imu(0.02, [np.nan, 0, 0], -STANDARD_GRAVITY) is False
    assert est.add_imu(np.inf, np.zeros(3), -STANDARD_GRAVITY) is False
    assert est.add_fix(0.005, [0, np.nan, 0], LEVEL) is FixStatus.INVALID
    assert est.add_fix(0.005, np.zeros(3), [0, 0, 0, 0.0]) is FixStatus.INVALID
    c = est.counters
    assert (c.imu_invalid, c.fixes_invalid, c.imu_samples) == (2, 2, 2)
    np.testing.assert_array_equal(est.estimate().position, reference.position)
    assert est.time == 0.01


def test_wrong_shapes_and_out_of_order_imu_raise():
    est = _started()
    with pytest.raises(InvalidArgumentError) as err:
        est.add_imu(0.02, np.zeros(4), -STANDARD_GRAVITY)
    assert err.value.name == "angular_velocity"
    with pytest.raises(InvalidArgumentError):
        est.add_imu(0.02, np.zeros(3), np.zeros((3, 1)))
    with pytest.raises(InvalidArgumentError):
        est.add_fix(0.005, np.zeros(2))
    with pytest.raises(InvalidArgumentError):
        est.add_fix(0.005, np.zeros(3), np.zeros(5))
    with pytest.raises(InvalidArgumentError):
        est.add_fix(0.005, np.zeros(3), LEVEL, covariance=np.eye(3))
    with pytest.raises(InvalidArgumentError, match="time order"):
        est.add_imu(0.01, np.zeros(3), -STANDARD_GRAVITY)
    with pytest.raises(InvalidArgumentError, match="time order"):
        est.add_imu(0.005, np.zeros(3), -STANDARD_GRAVITY)
    with pytest.raises(InvalidArgumentError):
        est.estimate(0.001)
    with pytest.raises(InvalidArgumentError):
        ImuFusionConfig(buffer_duration=0.0)


def test_outlier_fixes_are_gated_and_counted():
    est = _started()
    for k in range(2, 50):
        est.add_imu(k * 0.01, np.zeros(3), -STANDARD_GRAVITY)
        if k % 5 == 0:
            assert est.add_fix(k * 0.01 - 0.003, np.zeros(3), LEVEL) is FixStatus.APPLIED
    before = est.estimate()
    assert est.add_fix(0.485, [0.5, 0.0, 0.0], LEVEL) is FixStatus.OUTLIER
    assert est.counters.fixes_outliers == 1
    np.testing.assert_allclose(est.estimate().position, before.position, atol=1e-12)


def test_prediction_forward_leaves_the_state_alone():
    est = _started()
    for k in range(2, 30):
        est.add_imu(k * 0.01, [0.0, 0.0, 0.1], -STANDARD_GRAVITY + [0.2, 0.0, 0.0])
    now = est.estimate()
    ahead = est.estimate(now.t + 0.1)
    assert ahead.t == pytest.approx(now.t + 0.1)
    assert np.all(np.diag(ahead.pose_covariance) > np.diag(now.pose_covariance))
    # constant acceleration and rate held: p + v h + a h^2 / 2 (a is rotating, so loosely)
    expect = now.position + now.twist_world[:3] * 0.1 + 0.5 * now.acceleration_world[:3] * 0.01
    np.testing.assert_allclose(ahead.position, expect, atol=2e-5)
    np.testing.assert_array_equal(est.estimate().position, now.position)
    assert est.estimate().t == now.t


def test_from_imu_noise_matches_the_sensor():
    noise = ImuNoise.consumer_mems()
    cfg = ImuFusionConfig.from_imu_noise(
        noise, gyro_bias_instability=1e-4, bias_correlation_time=50.0, accel_bias_random_walk=1e-3
    )
    assert cfg.gyro_noise_density == noise.gyro_noise_density
    assert cfg.accel_noise_density == noise.accel_noise_density
    assert cfg.gyro_bias_random_walk == pytest.approx(1e-4 * math.sqrt(2 / 50.0))
    assert cfg.accel_bias_random_walk == 1e-3
    with pytest.raises(InvalidArgumentError):
        ImuFusionConfig.from_imu_noise(
            noise, gyro_bias_instability=1e-4, gyro_bias_random_walk=1e-4
        )
