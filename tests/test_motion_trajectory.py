"""BaseTrajectory: construction checks, interpolation, frames, files, pose-only derivatives."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swell.errors import InvalidArgumentError
from swell.motion import BaseTrajectory, MotionDataError, generate
from swell.motion.kinematics import (
    angular_acceleration_from_rpy,
    angular_velocity_from_rpy,
    rpy_rates_from_angular_velocity,
)
from swell.spatial import rpy_to_quaternion, rpy_to_rotation


@pytest.fixture(scope="module")
def traj() -> BaseTrajectory:
    return generate("antarctic_auv", duration=20.0, rate=50.0, seed=3)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-1.2, 1.2), min_size=9, max_size=9))
def test_euler_rate_map_matches_numerical_derivative(v: list[float]) -> None:
    rpy0, rate, accel = np.array(v[:3]), np.array(v[3:6]), np.array(v[6:9])
    h = 1e-5

    def rot(s: float) -> np.ndarray:
        return rpy_to_rotation((rpy0 + rate * s + 0.5 * accel * s * s)[None])[0]

    omega_fd = pin.log3(rot(h) @ rot(-h).T) / (2 * h)
    omega = angular_velocity_from_rpy(rpy0[None], rate[None])[0]
    np.testing.assert_allclose(omega, omega_fd, atol=1e-6)
    w_plus = angular_velocity_from_rpy(
        (rpy0 + rate * h + 0.5 * accel * h * h)[None], (rate + accel * h)[None]
    )[0]
    w_minus = angular_velocity_from_rpy(
        (rpy0 - rate * h + 0.5 * accel * h * h)[None], (rate - accel * h)[None]
    )[0]
    alpha = angular_acceleration_from_rpy(rpy0[None], rate[None], accel[None])[0]
    np.testing.assert_allclose(alpha, (w_plus - w_minus) / (2 * h), atol=1e-5)
    np.testing.assert_allclose(
        rpy_rates_from_angular_velocity(rpy0[None], omega[None])[0], rate, atol=1e-9
    )


def test_arrays_are_read_only_and_shapes(traj: BaseTrajectory) -> None:
    assert traj.quaternion.shape == (len(traj), 4)
    assert traj.twist_body.shape == (len(traj), 6)
    with pytest.raises(ValueError):
        traj.position[0, 0] = 1.0
    assert traj.rate == pytest.approx(50.0)
    assert traj.duration == pytest.approx(20.0)


def test_body_frame_quantities(traj: BaseTrajectory) -> None:
    k = 123
    r = traj.rotation[k]
    np.testing.assert_allclose(traj.twist_body[k, :3], r.T @ traj.twist_world[k, :3], atol=1e-12)
    np.testing.assert_allclose(
        traj.acceleration_body[k, 3:], r.T @ traj.acceleration_world[k, 3:], atol=1e-12
    )
    np.testing.assert_allclose(traj.gravity_base[k], r.T @ np.array([0, 0, -9.80665]))
    # Pinocchio free-flyer acceleration: d/dt of the LOCAL velocity, checked numerically
    dt = 1.0 / traj.rate
    fd = (traj.freeflyer_v[k + 1] - traj.freeflyer_v[k - 1]) / (2 * dt)
    np.testing.assert_allclose(traj.freeflyer_a[k], fd, atol=0.02 * np.abs(fd).max() + 1e-3)


def test_sample_is_exact_at_knots_and_slerps_between(traj: BaseTrajectory) -> None:
    s = traj.sample(traj.t[10:13])
    np.testing.assert_allclose(s.position, traj.position[10:13], atol=1e-12)
    np.testing.assert_allclose(
        np.abs(np.sum(s.quaternion * traj.quaternion[10:13], axis=1)), 1.0, atol=1e-12
    )
    mid = 0.5 * (traj.t[20] + traj.t[21])
    pose = traj.pose(mid)
    assert isinstance(pose, pin.SE3)
    r0, r1 = traj.rotation[20], traj.rotation[21]
    expected = r0 @ pin.exp3(0.5 * pin.log3(r0.T @ r1))
    np.testing.assert_allclose(pose.rotation, expected, atol=1e-10)


def test_interpolation_accuracy_against_analytic(traj: BaseTrajectory) -> None:
    fine = generate("antarctic_auv", duration=20.0, rate=200.0, seed=3)
    times = fine.t[1:-1:7]
    s = traj.sample(times)
    ref = fine.sample(times)
    assert np.max(np.abs(s.position - ref.position)) < 2e-4  # m; motion std ~3 cm
    assert np.max(np.abs(s.twist_world - ref.twist_world)) < 0.01


def test_sample_refuses_extrapolation(traj: BaseTrajectory) -> None:
    with pytest.raises(InvalidArgumentError, match="outside the trajectory"):
        traj.sample([traj.t[-1] + 0.5])


def test_resample_and_slice(traj: BaseTrajectory) -> None:
    r = traj.resample(125.0)
    assert r.rate == pytest.approx(125.0)
    assert r.t[0] == traj.t[0] and r.t[-1] <= traj.t[-1]
    assert r.metadata["policies"][-1]["policy"] == "resampled"
    s = traj.slice(5.0, 6.0)
    assert s.t[0] >= 5.0 and s.t[-1] <= 6.0 and len(s) == 51
    with pytest.raises(ValueError, match="slice"):
        traj.slice(30.0, 31.0)


def test_save_load_round_trip(traj: BaseTrajectory, tmp_path) -> None:
    path = traj.save(tmp_path / "motion.npz")
    back = BaseTrajectory.load(path)
    for name in ("t", "position", "quaternion", "twist_world", "acceleration_world"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert back.metadata["preset"] == "antarctic_auv"
    with np.load(path) as data:
        assert json.loads(str(data["units_json"]))["position"] == "m"
        assert str(data["format"]) == "swell.BaseTrajectory"


def test_load_rejects_foreign_npz(tmp_path) -> None:
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(MotionDataError, match="not a swell.BaseTrajectory"):
        BaseTrajectory.load(tmp_path / "other.npz")


def test_from_poses_estimates_derivatives(traj: BaseTrajectory) -> None:
    est = BaseTrajectory.from_poses(traj.t, traj.position, traj.quaternion)
    assert est.metadata["derivatives"]["estimated"] is True
    inner = slice(10, -10)
    err_v = np.abs(est.twist_world[inner] - traj.twist_world[inner]).max(axis=0)
    scale_v = np.abs(traj.twist_world).max(axis=0)
    assert np.all(err_v < 0.03 * scale_v + 1e-6)
    err_a = np.abs(est.acceleration_world[inner] - traj.acceleration_world[inner]).max(axis=0)
    assert np.all(err_a < 0.15 * np.abs(traj.acceleration_world).max(axis=0) + 1e-6)
    np.testing.assert_allclose(est.position, traj.position)


def test_from_poses_smoothing_reports_change(traj: BaseTrajectory) -> None:
    rng = np.random.default_rng(0)
    noisy = traj.position + rng.normal(0, 1e-3, traj.position.shape)
    est = BaseTrajectory.from_poses(
        traj.t, noisy, traj.euler, orientation_format="rpy", derivatives="smoothing", cutoff_hz=5.0
    )
    report = est.metadata["policies"][-1]
    assert report["policy"].startswith("smoothing spline")
    assert 0 < report["rms_change"]["z"] < 3e-3
    assert np.sqrt(np.mean((est.position - traj.position) ** 2)) < 1e-3


def test_dof_series_keys_and_unwrapped_yaw() -> None:
    t = np.linspace(0, 10, 101)
    yaw = np.linspace(0, 4 * np.pi, 101)  # two full turns
    rpy = np.column_stack([np.zeros_like(t), np.zeros_like(t), yaw])
    tr = BaseTrajectory.from_poses(t, np.zeros((101, 3)), rpy_to_quaternion(rpy))
    series = tr.dof_series()
    assert list(series) == ["x", "y", "z", "roll", "pitch", "yaw"]
    np.testing.assert_allclose(series["yaw"], yaw, atol=1e-9)
    np.testing.assert_allclose(tr.twist_world[5:-5, 5], 4 * np.pi / 10, rtol=1e-6)


def test_constructor_rejects_bad_arrays() -> None:
    t = np.array([0.0, 0.1, 0.1, 0.3])
    z3, z6 = np.zeros((4, 3)), np.zeros((4, 6))
    q = np.tile([0, 0, 0, 1.0], (4, 1))
    with pytest.raises(MotionDataError, match="duplicate timestamp"):
        BaseTrajectory(t, z3, q, z6, z6)
    with pytest.raises(ValueError, match="norm"):
        BaseTrajectory(np.arange(4.0), z3, q * 2, z6, z6)
    bad = z3.copy()
    bad[2, 1] = np.nan
    with pytest.raises(MotionDataError, match=r"NaN in column 'position\[1\]' at sample 2"):
        BaseTrajectory(np.arange(4.0), bad, q, z6, z6)
