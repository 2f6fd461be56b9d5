"""IMU synthesis and the IMU -> attitude + band-limited position round trip."""

from __future__ import annotations

import numpy as np
import pytest

from swell.motion import (
    BaseTrajectory,
    ImuNoise,
    ImuSeries,
    attitude_error_deg,
    band_limited_integration,
    generate,
    imu_to_trajectory,
    read,
    synthesize_imu,
    write_imu_csv,
)


@pytest.fixture(scope="module")
def truth() -> BaseTrajectory:
    return generate("antarctic_auv", duration=60.0, rate=50.0, seed=1)


def _heave_rms_cm(est: BaseTrajectory, truth: BaseTrajectory) -> float:
    zt = truth.position[:, 2] - truth.position[:, 2].mean()
    return float(100 * np.sqrt(np.mean((est.position[:, 2] - zt) ** 2)))


def test_level_platform_at_rest_reads_gravity_up() -> None:
    t = np.linspace(0, 1, 11)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (11, 1))
    rest = BaseTrajectory(t, np.zeros((11, 3)), q, np.zeros((11, 6)), np.zeros((11, 6)))
    imu = synthesize_imu(rest, rate=None)
    np.testing.assert_allclose(imu.specific_force, np.tile([0, 0, 9.80665], (11, 1)))
    np.testing.assert_allclose(imu.angular_velocity, 0.0)


def test_synthesized_gyro_is_body_rate(truth: BaseTrajectory) -> None:
    imu = synthesize_imu(truth, rate=50.0)
    np.testing.assert_allclose(imu.angular_velocity, truth.twist_body[:, 3:], atol=1e-12)
    assert imu.rate == pytest.approx(50.0)


@pytest.mark.parametrize("filt", ["mahony", "madgwick"])
def test_noise_free_round_trip_within_1deg_and_1cm(truth: BaseTrajectory, filt: str) -> None:
    imu = synthesize_imu(truth, rate=50.0)
    est = imu_to_trajectory(imu, filter=filt, initial_yaw=float(truth.euler[0, 2]))
    err = attitude_error_deg(est, truth)
    assert err["angle"] < 1.0, err
    assert _heave_rms_cm(est, truth) < 1.0
    assert est.metadata["derivatives"]["estimated"] is True
    assert est.metadata["policies"][-1]["highpass_hz"] == pytest.approx(0.22, abs=0.05)


def test_noisy_round_trip_tilt_and_heave(truth: BaseTrajectory) -> None:
    imu = synthesize_imu(truth, rate=50.0, noise=ImuNoise.consumer_mems(), seed=2)
    est = imu_to_trajectory(imu, initial_yaw=float(truth.euler[0, 2]))
    err = attitude_error_deg(est, truth)
    # tilt is observable through gravity; yaw drifts with the gyro z bias (no heading sensor)
    assert err["roll"] < 1.5 and err["pitch"] < 1.5, err
    assert _heave_rms_cm(est, truth) < 1.0
    bias = np.degrees(est.metadata["attitude"]["gyro_bias_estimate"][:2])
    np.testing.assert_allclose(bias, [0.3, -0.2], atol=0.1)  # Mahony integral term finds it


def test_band_limited_integration_removes_bias_and_recovers_sine() -> None:
    rate, f0, amp = 50.0, 0.8, 0.05
    t = np.arange(0, 60, 1 / rate)
    w = 2 * np.pi * f0
    acc = -amp * w**2 * np.sin(w * t) + 0.07  # constant accelerometer bias
    _, vel, pos = band_limited_integration(acc, rate, highpass_hz=0.2)
    np.testing.assert_allclose(pos, amp * np.sin(w * t), atol=0.05 * amp)
    np.testing.assert_allclose(vel, amp * w * np.cos(w * t), atol=0.05 * amp * w)


def test_imu_csv_round_trip_and_units(truth: BaseTrajectory, tmp_path) -> None:
    imu = synthesize_imu(truth.slice(0, 20), rate=50.0)
    path = write_imu_csv(imu, tmp_path / "imu.csv")
    back = read(path, "imu-csv")
    assert isinstance(back, ImuSeries)
    np.testing.assert_allclose(back.specific_force, imu.specific_force, rtol=1e-8)
    # the same data in deg/s and g, declared as such, gives the same series
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    raw[:, 1:4] = np.degrees(raw[:, 1:4])
    raw[:, 4:] /= 9.80665
    alt = tmp_path / "imu_deg_g.csv"
    np.savetxt(
        alt,
        raw,
        delimiter=",",
        header="t,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z",
        comments="",
    )
    conv = read(alt, "imu-csv", gyro_unit="deg/s", accel_unit="g")
    np.testing.assert_allclose(conv.angular_velocity, imu.angular_velocity, atol=1e-8)
    assert conv.metadata["conversions"]["gyro"] == "deg/s -> rad/s"


def test_imu_series_save_load(truth: BaseTrajectory, tmp_path) -> None:
    imu = synthesize_imu(truth.slice(0, 5), rate=50.0)
    back = ImuSeries.load(imu.save(tmp_path / "imu.npz"))
    np.testing.assert_array_equal(back.angular_velocity, imu.angular_velocity)
    assert set(back.channels()) == {"wx", "wy", "wz", "fx", "fy", "fz"}


def test_non_uniform_imu_is_refused() -> None:
    t = np.cumsum(np.r_[0, np.full(99, 0.02)])
    t[50:] += 0.05
    imu = ImuSeries(t, np.zeros((100, 3)), np.tile([0, 0, 9.8], (100, 1)))
    with pytest.raises(ValueError, match="not uniform"):
        imu_to_trajectory(imu)
