"""The closed loop on short runs: PEEC against PID on a moving base, limits, bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.control import PEEC, PID, Command, Diagnostics, JointResolver, PIDFeedforward
from swell.errors import InvalidArgumentError, UnreachableError
from swell.forecast.pose import PoseForecaster
from swell.motion import generate
from swell.sim import (
    KinematicPlant,
    LoopConfig,
    SensorConfig,
    run_closed_loop,
    run_metrics,
    straight_line,
)
from swell.sim.sensor import BaseSensor

DT = 0.01
DOWN = np.diag([1.0, -1.0, -1.0])


@pytest.fixture(scope="module")
def sea():
    return generate("antarctic_auv", duration=9.0, rate=100, seed=3)


def _line(duration=5.0):
    return straight_line([0.6, -0.1, 0.3], [0.6, 0.1, 0.3], DOWN, 0.5, duration)


def _run(robot, controller, base, forecaster, duration=5.0, **cfg):
    config = LoopConfig(dt=DT, duration=duration, warmup=1.5, **cfg)
    log = run_closed_loop(robot, controller, base, _line(duration), config, forecaster)
    return log, run_metrics(log, skip=0.5)


@pytest.mark.slow
def test_perfect_forecast_without_limits_tracks_to_nearly_zero(sawyer, sea):
    no_limits = JointResolver(sawyer, DT, velocity_limit=np.full(7, 100.0))
    peec = PEEC(sawyer, no_limits, 10, 1.0, 1e-3, constrained=False)
    _, metrics = _run(sawyer, peec, sea, "perfect")
    assert metrics["position_error_mm"]["mean"] < 0.3
    assert metrics["angle_error_deg"]["mean"] < 0.05


@pytest.mark.slow
def test_peec_with_arma_forecast_beats_pid_on_a_moving_base(sawyer, sea):
    _, pid = _run(sawyer, PID(sawyer, JointResolver(sawyer, DT)), sea, None)
    _, ff = _run(
        sawyer,
        PIDFeedforward(sawyer, JointResolver(sawyer, DT)),
        sea,
        None,
        sensor=SensorConfig(latency=0.02),
    )
    peec = PEEC(sawyer, JointResolver(sawyer, DT), 10, 1.0, 1e-3)
    _, pred = _run(
        sawyer,
        peec,
        sea,
        lambda: PoseForecaster("arma:5,0", window=100),
        sensor=SensorConfig(latency=0.02),
    )
    assert pred["position_error_mm"]["mean"] < 0.4 * pid["position_error_mm"]["mean"]
    assert pred["angle_error_deg"]["mean"] < 0.4 * pid["angle_error_deg"]["mean"]
    assert pred["position_error_mm"]["mean"] < ff["position_error_mm"]["mean"]


@pytest.mark.slow
def test_constrained_peec_holds_a_10_rpm_cap(sawyer, sea):
    cap = np.full(7, 10 * 2 * np.pi / 60)
    peec = PEEC(sawyer, JointResolver(sawyer, DT, velocity_limit=cap), 10, 1.0, 0.1)
    log, metrics = _run(sawyer, peec, sea, "perfect", duration=3.0)
    ratio = np.abs(log.dq_command[: log.n]) / cap
    assert ratio.max() <= 1.0 + 1e-9
    assert metrics["joint_speed_violations"] == 0  # against the robot's own (higher) limits


class _FakeController:
    """The controller interface around a scripted ``step`` (Sawyer's limits)."""

    horizon = 0
    dt = DT

    def __init__(self, robot):
        self.velocity_limit = robot.velocity_limit
        self.effort_limit = robot.effort_limit
        self.diagnostics = Diagnostics()

    def reset(self):
        pass


def test_divergence_is_detected_and_the_run_stops(sawyer, sea):
    class Runaway(_FakeController):
        def step(self, arm, base, forecast, reference):
            return Command(joint_velocity=np.full(7, 0.5))

    log, metrics = _run(sawyer, Runaway(sawyer), sea, None, divergence_threshold=0.05)
    assert metrics["diverged"] and "exceeds the divergence threshold" in metrics["divergence"]
    assert log.n < 500


def test_unreachable_reference_is_a_clear_error(sawyer, sea):
    far = straight_line([2.5, 0, 0.3], [2.6, 0, 0.3], DOWN, 0.5, 2.0)
    with pytest.raises(UnreachableError, match="reference pose at t = 0 .* not reachable"):
        run_closed_loop(
            sawyer,
            PID(sawyer, JointResolver(sawyer, DT)),
            sea,
            far,
            LoopConfig(dt=DT, duration=2.0, warmup=0.5),
            None,
        )


def test_base_motion_too_short_is_a_clear_error(sawyer, sea):
    with pytest.raises(InvalidArgumentError, match="base motion covers"):
        _run(sawyer, PID(sawyer, JointResolver(sawyer, DT)), sea, None, duration=20.0)


def test_plant_delay_and_lag(sawyer):
    plant = KinematicPlant(sawyer, DT, sawyer.home, lag=0.05, delay_steps=2)
    cmd = np.full(7, 0.1)
    plant.step(cmd)
    plant.step(cmd)
    np.testing.assert_allclose(plant.q, sawyer.home)  # not there yet: two-step delay
    plant.step(cmd)
    alpha = 1 - np.exp(-DT / 0.05)
    np.testing.assert_allclose(plant.dq, alpha * cmd)
    np.testing.assert_allclose(plant.q, sawyer.home + DT * alpha * cmd)


def test_plant_stops_at_position_limits_and_counts_it(sawyer):
    q0 = sawyer.upper - 1e-3
    plant = KinematicPlant(sawyer, DT, q0)
    plant.step(np.full(7, 1.0))
    assert np.all(plant.q <= sawyer.upper) and plant.limit_hits == 1


def test_sensor_latency_returns_older_truth():
    n = 20
    pos = np.arange(n)[:, None] * np.ones(3)
    rot = np.tile(np.eye(3), (n, 1, 1))
    sensor = BaseSensor(pos, rot, np.zeros((n, 6)), DT, SensorConfig(latency=0.03))
    T = sensor.measure(10).T_world_base
    np.testing.assert_allclose(T.translation, pos[7])
    assert sensor.latency_steps == 3
    noisy = BaseSensor(pos, rot, np.zeros((n, 6)), DT, SensorConfig(position_noise=0.001))
    assert not np.allclose(noisy.measure(5).T_world_base.translation, pos[5])
    with pytest.raises(InvalidArgumentError, match="latency"):
        SensorConfig(latency=-0.01)
    assert isinstance(T, pin.SE3)


def test_pid_error_decays_at_rate_kp_on_a_still_base(sawyer):
    """App. C eqs. 44-45 with ki = 0: e_p(t) = e_p(0) exp(-kp t) for a fixed target."""
    from swell.control import PIDGains
    from swell.sim import FixedPose
    from swell.sim.setup import pad_still

    still = pad_still(None, 4.0, 100.0)
    q0 = sawyer.home
    T0 = sawyer.fk(q0)
    target = FixedPose(T0.translation + np.array([0.0, 0.02, 0.0]), T0.rotation)
    pid = PID(sawyer, JointResolver(sawyer, DT), PIDGains(kp=5.0, ki=0.0, ko=5.0))
    log = run_closed_loop(
        sawyer, pid, still, target, LoopConfig(dt=DT, duration=1.0, warmup=0.0), None, q0=q0
    )
    err = log.position_error_norm
    expected = 0.02 * (1 - 5.0 * DT) ** np.arange(log.n)  # the discrete-time decay
    np.testing.assert_allclose(err[:60], expected[:60], rtol=0.02, atol=2e-5)


def test_a_controller_that_fails_numerically_ends_the_run_as_diverged(sawyer, sea):
    class Singular(_FakeController):
        calls = 0

        def step(self, arm, base, forecast, reference):
            Singular.calls += 1
            if Singular.calls > 20:
                raise np.linalg.LinAlgError("Singular matrix")
            return Command(joint_velocity=np.zeros(7))

    log, metrics = _run(sawyer, Singular(sawyer), sea, None, duration=1.0)
    assert log.n == 20 and metrics["diverged"] and not metrics["valid"]
    assert "failed numerically" in metrics["divergence"] and "LinAlgError" in metrics["divergence"]
