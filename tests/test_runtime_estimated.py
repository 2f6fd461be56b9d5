"""The live estimator base source (``swell.runtime.estimated_source``): what it fuses equals
``ImuFusion`` fed on time, its clock conversion, its waiting fixes, the cap on its prediction;
and ``swell serve --sim``'s rig on an ``imu_fixes`` scenario against the offline run."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from swell.estimate import ImuFusion, ImuFusionConfig
from swell.runtime import FakeClock
from swell.runtime.estimated_source import EstimatedBaseSource

GRAVITY_READING = np.array([0.0, 0.0, 9.80665])  # a level base at rest


def _imu(k, rate=100.0):
    """A base turning about z at 0.2 rad/s and accelerating 0.1 m/s^2 along x."""
    return k / rate, np.array([0.0, 0.0, 0.2]), GRAVITY_READING + np.array([0.1, 0.0, 0.0])


def _fix(t, rng):
    p = np.array([0.05 * t**2, 0.0, 0.0]) + rng.normal(0, 1e-3, 3)
    yaw = 0.2 * t
    q = np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
    return p, q


def test_the_source_fuses_late_fixes_as_the_estimator_on_time():
    """Fixes arrive 35 ms late, between IMU samples: the source's estimate is that of an
    ``ImuFusion`` fed every fix at its stamp's place in the IMU stream."""
    rng = np.random.default_rng(0)
    fixes = [(0.1 * i, *_fix(0.1 * i, rng)) for i in range(1, 20)]
    source = EstimatedBaseSource(ImuFusion(ImuFusionConfig()))
    on_time = ImuFusion(ImuFusionConfig())
    pending = list(fixes)
    late = list(fixes)
    for k in range(0, 201):
        t, w, f = _imu(k)
        while pending and pending[0][0] <= t + 1e-12:  # on time: before the next sample
            on_time.add_fix(*pending.pop(0))
        on_time.add_imu(t, w, f)
        while late and late[0][0] + 0.035 <= t + 1e-12:  # late: once it has arrived
            source.add_fix(*late.pop(0))
        source.add_imu(t, w, f)
    mine, ref = source.read_at(None), on_time.estimate()
    assert source.fusion.counters.fixes_late > 0
    np.testing.assert_allclose(mine.measurement.T_world_base.translation, ref.position, atol=1e-9)
    np.testing.assert_allclose(mine.measurement.twist_world, ref.twist_world, atol=1e-9)
    np.testing.assert_allclose(mine.quaternion, ref.quaternion, atol=1e-9)


def test_before_the_first_fix_there_is_no_sample_and_stamps_are_converted():
    source = EstimatedBaseSource(ImuFusion(ImuFusionConfig()), clock_offset=1000.0)
    for k in range(5):
        source.add_imu(*_imu(k))
    assert source.read() is None  # IMU only: the estimator has not started
    source.add_fix(0.02, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), arrival=1000.05)
    for k in range(5, 8):
        source.add_imu(*_imu(k), arrival=1000.0 + k / 100 + 0.001)
    sample = source.read()
    assert sample.stamp == pytest.approx(1000.07)  # the newest IMU sample, on the runtime clock
    assert sample.arrival == pytest.approx(1000.071)
    assert source.read() is sample  # nothing new: the same sample


def test_a_fix_ahead_of_the_imu_waits_until_the_imu_passes_it():
    source = EstimatedBaseSource(ImuFusion(ImuFusionConfig()))
    for k in range(3):
        source.add_imu(*_imu(k))
    source.add_fix(0.045, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    assert source.report()["fixes_pending"] == 1 and not source.fusion.ready
    for k in range(3, 6):
        source.add_imu(*_imu(k))
    assert source.report()["fixes_pending"] == 0 and source.fusion.ready


def test_a_prediction_does_not_make_old_data_look_new():
    clock = FakeClock(start=0.0)
    source = EstimatedBaseSource(ImuFusion(ImuFusionConfig()), clock=clock)
    source.add_fix(0.0, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    for k in range(11):
        source.add_imu(*_imu(k))
    clock.advance(0.105)
    assert source.read().stamp == pytest.approx(0.105)  # predicted to now
    clock.advance(1.0)  # the sensors fall silent
    gap = source.fusion.config.imu_gap
    assert source.read().stamp == pytest.approx(0.1 + gap)  # the watchdog sees the age


def test_a_guard_drops_a_bad_imu_sample():
    from swell.estimate.guard import StreamGuard

    source = EstimatedBaseSource(ImuFusion(ImuFusionConfig()), StreamGuard(100.0))
    assert source.add_imu(*_imu(0))
    assert not source.add_imu(0.01, np.array([np.nan, 0, 0]), GRAVITY_READING)
    assert not source.add_imu(*_imu(0))  # out of order
    assert source.report()["guards"]["imu"]["invalid"] == 1


# ---------------------------------------------------------------- serve --sim, imu_fixes
@pytest.fixture(scope="module")
def sensing_offline():
    """The offline loop's run of ch4_sensing's peec_L10 (estimator) for 2 s."""
    from swell.runtime.scenario_method import choose_method
    from swell.sim.scenario import load_scenario
    from swell.sim.study import ScenarioRunner

    scenario = load_scenario("ch4_sensing").with_duration(2.0)
    log = ScenarioRunner(scenario).run(choose_method(scenario, "peec_L10")).log
    return scenario, log.position_error_norm


def test_serve_sim_on_imu_fixes_runs_the_live_estimator_as_the_offline_run(sensing_offline):
    """On the grid, the runtime with the live estimator source is the offline loop with its
    estimated sensing: the same estimator fed the same samples (late fixes replayed: equal to
    rounding)."""
    from swell.runtime.sim import SimEstimatedBase, build_sim

    scenario, errors = sensing_offline
    with threadpool_limits(limits=1):  # as the offline run
        rig = build_sim(scenario, FakeClock(), method="peec_L10", seconds=2.0)
        summary = rig.runtime().run(2.0)
    assert isinstance(rig.base, SimEstimatedBase)
    counters = rig.base.source.report()["estimator"]
    assert counters["imu_samples"] > 900 and counters["fixes_applied"] > 90
    assert summary.stats["ticks"] == len(errors) == 200
    assert not any(summary.safety["counts"].values())
    np.testing.assert_allclose(rig.world.errors[:200], errors, rtol=0, atol=1e-9)


def test_serve_sim_on_imu_fixes_on_the_wall_clock_tracks_near_the_offline_run(sensing_offline):
    """On the wall clock (100 Hz), overruns on a loaded machine can hold commands and fill
    the forecaster's input: near the offline run, not equal. Bound: 1.5x its mean error."""
    from swell.runtime.clock import MonotonicClock
    from swell.runtime.sim import build_sim

    scenario, errors = sensing_offline
    with threadpool_limits(limits=1):
        rig = build_sim(scenario, MonotonicClock(), method="peec_L10", seconds=2.0)
        summary = rig.runtime().run(2.0)
    online = rig.world.errors[: rig.world.k + 1]
    if summary.stats["skipped"] == 0:
        np.testing.assert_allclose(online[:200], errors, rtol=0, atol=1e-9)
    assert np.nanmean(online) <= 1.5 * errors.mean()
