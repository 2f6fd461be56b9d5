"""The runtime's forecaster input (``swell.runtime.forecasting``): fed on its own grid of stamps
whatever the ticks do (gaps from overruns filled by interpolation, samples closer than a
period held back, dropouts capped), and the simulated rig through ticks that overrun."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from swell.control.acceleration import BaseMotionMeasurement
from swell.runtime import BaseSample, FakeClock, OnlineForecaster

P = 0.01


class RecordingForecaster:
    """Keeps what it is fed; forecasts the last position held."""

    def __init__(self):
        self.positions, self.quaternions = [], []

    def update(self, position, quaternion):
        self.positions.append(np.array(position, float))
        self.quaternions.append(np.array(quaternion, float))

    def forecast(self, steps):
        p = np.tile(self.positions[-1], (steps, 1))
        return SimpleNamespace(positions=p, rotations=np.tile(np.eye(3), (steps, 1, 1)))


def _sample(stamp, x, yaw=0.0):
    R = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
    return BaseSample(stamp, BaseMotionMeasurement(pin.SE3(R, np.array([x, 0.0, 0.0])), None))


def test_samples_on_the_grid_are_fed_as_they_are():
    rec = RecordingForecaster()
    fc = OnlineForecaster(rec, P)
    for k in range(5):
        fc.observe(_sample(1.0 + k * P, 0.1 * k))
        fc.observe(_sample(1.0 + k * P, 0.1 * k))  # read twice: fed once
    assert fc.fed == 5 and fc.interpolated == 0
    np.testing.assert_array_equal(np.array(rec.positions)[:, 0], 0.1 * np.arange(5))


def test_the_grid_does_not_drift_from_the_stamps_over_a_long_run():
    """Stamps t0 + k period on a clock reading 2e4 s, 20 000 of them: each is its grid point's
    own sample (the grid is s_0 + m period, not a sum of periods)."""
    rec = RecordingForecaster()
    period, t0 = 0.002, 19863.544891004
    fc = OnlineForecaster(rec, period)
    for k in range(20_000):
        fc.observe(_sample(t0 + k * period, 0.0))
    assert fc.fed == 20_000 and fc.interpolated == 0


def test_a_gap_from_skipped_ticks_is_filled_by_interpolation():
    rec = RecordingForecaster()
    fc = OnlineForecaster(rec, P)
    fc.observe(_sample(0.0, 0.0, 0.0))
    fc.observe(_sample(4 * P, 0.4, 0.8))  # ticks 1-3 skipped
    assert fc.fed == 5 and fc.interpolated == 3
    np.testing.assert_allclose(np.array(rec.positions)[:, 0], [0.0, 0.1, 0.2, 0.3, 0.4])
    yaws = [pin.rpy.matrixToRpy(pin.Quaternion(q[3], *q[:3]).toRotationMatrix())[2]
            for q in rec.quaternions]  # fmt: skip
    np.testing.assert_allclose(yaws, [0.0, 0.2, 0.4, 0.6, 0.8], atol=1e-12)  # slerp
    assert fc.last_stamp == pytest.approx(4 * P)


def test_jittered_stamps_feed_a_uniform_grid():
    rec = RecordingForecaster()
    fc = OnlineForecaster(rec, P)
    stamps = [0.0, 0.4 * P, 1.3 * P, 1.9 * P, 3.05 * P]  # x = stamp / P: a ramp
    for s in stamps:
        fc.observe(_sample(s, s / P))
    # grid points 0, P, 2P, 3P: the ramp's values there, from the samples either side
    np.testing.assert_allclose(np.array(rec.positions)[:, 0], [0.0, 1.0, 2.0, 3.0], atol=1e-9)
    assert fc.fed == 4
    # the forecast's leads count from the newest grid point fed: 3P, now 5P -> d = 2
    out = fc.forecast(_sample(3.05 * P, 3.05), 5 * P, 3)
    assert out.positions.shape == (3, 3)


def test_a_dropout_fills_only_max_fill_points_and_is_counted():
    rec = RecordingForecaster()
    fc = OnlineForecaster(rec, P, max_fill=10)
    fc.observe(_sample(0.0, 0.0))
    fc.observe(_sample(100 * P, 100.0))
    assert fc.gaps == 1 and fc.fed == 11
    np.testing.assert_allclose(np.array(rec.positions)[1:, 0], np.arange(91, 101), atol=1e-9)


class _Overrunning:
    """The rig's controller, spending ``cost`` s of fake clock at the ticks in ``slow``."""

    def __init__(self, controller, clock, slow, cost):
        self.inner, self.clock, self.slow, self.cost = controller, clock, slow, cost
        self.dt, self.horizon = controller.dt, controller.horizon
        self.diagnostics = controller.diagnostics
        self.calls = 0

    def reset(self):
        self.calls = 0
        self.inner.reset()

    def step(self, *args):
        command = self.inner.step(*args)
        if self.calls in self.slow:
            self.clock.advance(self.cost)
        self.calls += 1
        return command


def _overrun_run(max_fill):
    from swell.runtime.sim import build_sim
    from swell.sim.scenario import load_scenario

    scenario = load_scenario("ch4_unconstrained").with_duration(1.0)
    clock = FakeClock()
    rig = build_sim(scenario, clock, method="peec_L10", seconds=1.0)
    rig.forecaster.max_fill = max_fill
    slow = {10, 30, 31, 50}
    rig.controller = _Overrunning(rig.controller, clock, slow, 2.5 * scenario.dt)
    return rig, rig.runtime().run(1.0)


def test_the_simulated_rig_through_overruns_feeds_every_grid_point():
    rig, summary = _overrun_run(max_fill=50)
    fc, dt = rig.forecaster, rig.scenario.dt
    assert summary.stats["overruns"] == 4 and summary.stats["skipped"] > 4
    # every grid point from the first sample to the newest has been fed exactly once
    first = rig.world.stamp(-rig.base.latency_steps)
    assert fc.fed == round((fc.last_stamp - first) / dt) + 1
    assert fc.interpolated == summary.stats["skipped"]
    # against feeding only the newest sample (max_fill = 1: the gaps left in the forecaster's
    # input; measured 1.58 mm against 0.29 mm, the run without overruns 0.13 mm)
    unfilled, _ = _overrun_run(max_fill=1)
    assert unfilled.forecaster.interpolated == 0
    assert rig.world.mean_error() < 0.5 * unfilled.world.mean_error()
