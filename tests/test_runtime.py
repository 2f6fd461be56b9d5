"""The runtime (``swell.runtime``): deadline accounting on a fake clock, the stats'
percentiles, every safety stop and clip, bad arm messages, stopping (stop(), SIGINT), the CLI,
and the simulated rig against the offline loop."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from runtime_fakes import FakeArm, FakeBase, FakeController, P, make_runtime
from swell.control.base import Command
from swell.robots import load
from swell.runtime import (
    DeadlineGrid,
    FakeClock,
    JointState,
    LogHistogram,
    SafetyStage,
)
from swell.runtime.stats import RELATIVE_WIDTH

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(scope="module")
def robot():
    return load("sawyer")


# ---------------------------------------------------------------- deadlines
def test_deadlines_do_not_drift_over_many_ticks(robot):
    clock = FakeClock(start=123.0)
    runtime, controller, _ = make_runtime(robot, clock, FakeController(robot, clock, cost=0.3 * P))
    summary = runtime.run(2000 * P)
    starts = np.array(controller.starts)
    assert summary.stats["ticks"] == 2000 and summary.stats["overruns"] == 0
    # tick k starts at t0 + k P (t0: the clock at run(), after priming), whatever each costs
    t0 = starts[0]
    np.testing.assert_allclose(starts - t0, np.arange(2000) * P, atol=1e-9)


def test_an_overrun_is_counted_and_the_grid_kept(robot):
    clock = FakeClock()
    controller = FakeController(robot, clock, cost=0.1 * P)
    controller.costs = {5: 2.5 * P}  # tick 5 ends 2.6 periods after its deadline
    runtime, _, _ = make_runtime(robot, clock, controller, stale_base=1.0, stale_arm=1.0)
    summary = runtime.run(20 * P)
    starts = np.array(controller.starts) - controller.starts[0]
    assert summary.stats["overruns"] == 1
    assert summary.stats["skipped"] == 2  # deadlines 6 and 7 passed over; tick 8 is next
    grid = np.concatenate((np.arange(6), np.arange(8, 20))) * P
    np.testing.assert_allclose(starts, grid, atol=1e-9)
    assert summary.stats["ticks"] == 18
    assert summary.stats["overrun_causes"] == {"long_tick": 1, "late_start": 0}


def test_an_overrun_from_a_late_wake_up_is_told_apart(robot):
    clock = FakeClock(wake_delay=0.6 * P)  # the scheduler wakes the loop 0.6 periods late
    controller = FakeController(robot, clock, cost=0.5 * P)
    runtime, _, _ = make_runtime(robot, clock, controller, stale_base=1.0, stale_arm=1.0)
    stats = runtime.run(20 * P).stats
    assert stats["overruns"] > 0
    assert stats["overrun_causes"] == {"long_tick": 0, "late_start": stats["overruns"]}
    assert stats["work_us"]["max"] == pytest.approx(0.5 * P * 1e6)


@pytest.mark.parametrize(("slow", "ticks", "skipped"), [(19, 20, 0), (17, 18, 2)])
def test_grid_points_past_the_end_are_not_skipped(robot, slow, ticks, skipped):
    clock = FakeClock()
    controller = FakeController(robot, clock, cost=0.1 * P)
    controller.costs = {slow: 3.5 * P}  # overruns past the run's end (20 periods)
    runtime, _, _ = make_runtime(robot, clock, controller, stale_base=1.0, stale_arm=1.0)
    stats = runtime.run(20 * P).stats
    assert (stats["ticks"], stats["overruns"], stats["skipped"]) == (ticks, 1, skipped)
    assert stats["ticks"] + stats["skipped"] == 20  # every grid point of the run, once


def test_grid_advance_rules():
    grid = DeadlineGrid(0.002, 10.0)
    assert not grid.advance(10.002)  # finished exactly at the next deadline: on time
    assert grid.k == 1
    assert grid.advance(10.0041)  # tick 1 due by 10.004
    assert (grid.k, grid.overruns, grid.skipped) == (3, 1, 1)


def test_jitter_is_start_minus_deadline(robot):
    clock = FakeClock(wake_delay=40e-6)
    runtime, _, _ = make_runtime(robot, clock, FakeController(robot, clock, cost=0.2 * P))
    jitter = runtime.run(50 * P).stats["jitter_us"]
    # tick 0 starts on time; every later one wakes 40 us late
    assert jitter["max"] == pytest.approx(40.0)
    assert jitter["p50"] == pytest.approx(40.0, rel=RELATIVE_WIDTH)


# ---------------------------------------------------------------- stats
@pytest.mark.parametrize("seed", [0, 1])
def test_histogram_percentiles_match_numpy(seed):
    rng = np.random.default_rng(seed)
    values = rng.lognormal(mean=math.log(200e-6), sigma=1.0, size=20_000)
    values[:50] = 0.0
    h = LogHistogram()
    for v in values:
        h.add(float(v))
    for q in (50, 90, 99):
        exact = np.percentile(values, q, method="inverted_cdf")
        assert h.percentile(q) == pytest.approx(exact, rel=RELATIVE_WIDTH)
    assert h.max == values.max() and h.n == values.size
    assert h.counts.size < 3000  # bounded: does not grow with the samples


# ---------------------------------------------------------------- safety stops
def _stopped_with(summary, kind, arm, robot):
    assert summary.safety["stopped"].startswith(kind)
    assert summary.safety["counts"][kind] >= 1
    assert kind in summary.safety["first"]
    last = arm.sent[-2]  # the last tick's command (the final one is the end-of-run hold)
    assert last.fallback and last.status.startswith("stop:")
    np.testing.assert_array_equal(last.joint_velocity, np.zeros(robot.nv))


def test_stale_base_data_stops_the_arm(robot):
    clock = FakeClock()
    v = np.full(robot.nv, 0.1)
    runtime, _, arm = make_runtime(
        robot, clock, FakeController(robot, clock, velocity=v), base=FakeBase(clock, 10),
        stale_base=0.05,
    )  # fmt: skip
    summary = runtime.run(30 * P)
    _stopped_with(summary, "stale_base", arm, robot)
    # moving before: the base froze at read 10 (priming is read 0), stale 5 periods later
    moving = [c for c in arm.sent if not c.fallback]
    assert len(moving) == 14


def test_stale_arm_data_stops_the_arm(robot):
    clock = FakeClock()
    runtime, _, arm = make_runtime(
        robot, clock, arm=FakeArm(robot, clock, freeze_after=5), stale_arm=0.03
    )
    _stopped_with(runtime.run(20 * P), "stale_arm", arm, robot)


def test_a_controller_raising_stops_the_arm_and_is_recorded(robot):
    clock = FakeClock()
    runtime, _, arm = make_runtime(robot, clock, FakeController(robot, clock, fail_at=3))
    summary = runtime.run(10 * P)
    _stopped_with(summary, "controller_error", arm, robot)
    assert "ZeroDivisionError: boom" in summary.safety["first"]["controller_error"]
    assert summary.ended == "completed"  # the loop held the arm until the end


def test_a_stop_request_stops_the_arm_latched_until_reset(robot):
    clock = FakeClock()
    runtime, controller, arm = make_runtime(robot, clock)
    runtime.request_stop("operator pressed stop")
    summary = runtime.run(10 * P)
    _stopped_with(summary, "stop_request", arm, robot)
    assert controller.calls == 0  # never stepped once stopped (priming aside: reset)
    runtime.safety.reset()
    runtime.run(5 * P)
    assert controller.calls == 5


def test_torque_level_stop_holds_with_gravity_compensation(robot):
    from swell.robots.dynamics import gravity_torque

    clock = FakeClock()
    q = robot.neutral()
    controller = FakeController(robot, clock, torque=np.zeros(robot.nv), fail_at=0)
    runtime, _, arm = make_runtime(
        robot, clock, controller, FakeArm(robot, clock, torque_level=True, q=q), torque=True
    )
    runtime.run(3 * P)
    hold = arm.sent[-1].joint_torque
    expected = np.clip(gravity_torque(robot, q, np.array([0, 0, -9.80665])),
                       -robot.effort_limit, robot.effort_limit)  # fmt: skip
    np.testing.assert_allclose(hold, expected, atol=1e-9)
    assert np.abs(hold).max() > 1.0  # a real hold, not zero


# ---------------------------------------------------------------- limits
def test_speed_and_position_clips_are_applied_and_counted(robot):
    stage = SafetyStage(robot, P, False)
    q = robot.neutral().copy()
    q[2] = robot.upper[2] - 1e-3  # joint 2 just below its upper limit
    stage.accept_arm(JointState(0.0, tuple(robot.joint_names), q, np.zeros(robot.nv)))
    v = np.zeros(robot.nv)
    v[0] = 10 * robot.velocity_limit[0]  # beyond the speed limit
    v[2] = 0.5  # would carry joint 2 0.005 rad past its limit in one period
    out = stage.output(Command(joint_velocity=v))
    assert out.joint_velocity[0] == robot.velocity_limit[0]
    assert q[2] + out.joint_velocity[2] * P == pytest.approx(robot.upper[2])
    assert stage.counts["clip_speed"] == 1 and stage.counts["clip_position"] == 1
    assert out.saturated and stage.stopped is None


def test_torque_clip_and_no_torque_past_a_position_limit(robot):
    stage = SafetyStage(robot, P, True)
    q = robot.neutral().copy()
    q[1] = robot.upper[1] + 0.01  # past its limit
    stage.accept_arm(JointState(0.0, tuple(robot.joint_names), q, np.zeros(robot.nv)))
    tau = np.zeros(robot.nv)
    tau[0] = 5 * robot.effort_limit[0]
    tau[1] = robot.effort_limit[1]  # pushing further up
    out = stage.output(Command(joint_velocity=np.zeros(robot.nv), joint_torque=tau))
    hold = stage.hold("test").joint_torque
    assert out.joint_torque[0] == robot.effort_limit[0]
    assert out.joint_torque[1] == pytest.approx(min(tau[1], hold[1]))
    assert stage.counts["clip_torque"] == 1 and stage.counts["clip_position"] == 1


def test_a_nonfinite_command_stops_the_arm(robot):
    stage = SafetyStage(robot, P, False)
    v = np.zeros(robot.nv)
    v[3] = np.nan
    out = stage.output(Command(joint_velocity=v))
    assert stage.stopped.startswith("nonfinite_command") and "joint_velocity[3]" in stage.stopped
    np.testing.assert_array_equal(out.joint_velocity, np.zeros(robot.nv))


# ---------------------------------------------------------------- bad arm messages
def _wrong_names(msg):
    names = list(msg.names)
    names[4] = "elbow"
    return replace(msg, names=tuple(names))


def _short(msg):
    return replace(msg, names=msg.names[:-1], q=msg.q[:-1], dq=msg.dq[:-1])


def _nan(msg):
    q = msg.q.copy()
    q[1] = np.nan
    return replace(msg, q=q)


def _backwards(msg):
    return replace(msg, stamp=msg.stamp - 1.0)


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        (_wrong_names, "joint 4 is named 'elbow'"),
        (_short, "names 6 joints, the arm has 7"),
        (_nan, "non-finite q[1]"),
        (_backwards, "stamp goes backwards"),
    ],
)
def test_bad_arm_messages_are_refused(robot, bad, words, caplog):
    stage = SafetyStage(robot, P, False)
    names = tuple(robot.joint_names)
    good = JointState(1.0, names, robot.neutral(), np.zeros(robot.nv))
    assert stage.accept_arm(good) is good
    later = replace(good, stamp=1.01)
    with caplog.at_level("WARNING", logger="swell.runtime.safety"):
        assert stage.accept_arm(bad(later)) is good  # refused: the last good one stays
    assert stage.counts["bad_arm_message"] == 1
    assert words in caplog.text
    assert stage.stopped.startswith("bad_arm_message") and words in stage.stopped


def test_bad_arm_messages_that_persist_end_in_a_stop(robot):
    """Without the stop on a bad message, refusals that persist end in a stale-data stop."""
    clock = FakeClock()
    bad = {i: _nan for i in range(4, 100)}
    runtime, _, arm = make_runtime(
        robot, clock, arm=FakeArm(robot, clock, bad=bad), stale_arm=0.03,
        stop_on_bad_message=False,
    )  # fmt: skip
    summary = runtime.run(20 * P)
    _stopped_with(summary, "stale_arm", arm, robot)
    assert summary.safety["counts"]["bad_arm_message"] > 5


# ---------------------------------------------------------------- stopping
class _Trigger(FakeBase):
    """Calls ``action`` at the ``at``-th read."""

    def __init__(self, clock, at, action):
        super().__init__(clock)
        self.at, self.action = at, action

    def read(self):
        if self.reads == self.at:
            self.action()
        return super().read()


def test_stop_ends_the_run_at_the_next_tick_boundary(robot):
    clock = FakeClock()
    holder = {}
    base = _Trigger(clock, 6, lambda: holder["rt"].stop("test"))
    runtime, controller, arm = make_runtime(robot, clock, base=base)
    holder["rt"] = runtime
    summary = runtime.run(100 * P)
    assert summary.ended == "stopped: test"
    assert summary.stats["ticks"] == 6  # reads 1-6 (read 0 primes): the sixth tick finished
    assert arm.sent[-1].status == "stop: run ended"


def test_sigint_stops_cleanly_and_the_stats_are_written(robot, tmp_path):
    clock = FakeClock()
    base = _Trigger(clock, 4, lambda: os.kill(os.getpid(), signal.SIGINT))
    runtime, _, arm = make_runtime(robot, clock, base=base)
    before = signal.getsignal(signal.SIGINT)
    summary = runtime.run(100 * P)
    assert signal.getsignal(signal.SIGINT) is before  # the handler is restored
    assert summary.ended == "stopped: SIGINT"
    assert summary.stats["ticks"] == 4
    assert np.all(arm.sent[-1].joint_velocity == 0)
    path = tmp_path / "stats.json"
    path.write_text(json.dumps(summary.as_dict()))
    assert json.loads(path.read_text())["ended"] == "stopped: SIGINT"


# ---------------------------------------------------------------- the simulator
def test_cli_serve_sim_short_run(tmp_path):
    stats = tmp_path / "stats.json"
    env = {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}
    cli = "from swell.cli import main; main()"
    args = ["ch4_unconstrained", "--sim", "--seconds", "1", "--rate", "100", "--stats", str(stats)]
    cmd = [sys.executable, "-c", cli, "serve", *args]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    data = json.loads(stats.read_text())
    for key in ("ticks", "overruns", "skipped", "jitter_us", "latency_us", "data_age_ms", "safety"):
        assert key in data
    for key in ("jitter_us", "latency_us"):
        assert set(data[key]) >= {"p50", "p99", "max"}
    # every grid point is a tick or skipped (an overrun on a loaded machine skips some)
    assert data["ticks"] + data["skipped"] == 100
    assert data["ticks"] >= 80
    assert "ticks" in done.stdout and "jitter" in done.stdout


@pytest.fixture(scope="module")
def offline():
    """The offline loop's run of ch4_unconstrained's peec_L10 for 2 s."""
    from swell.runtime.scenario_method import choose_method
    from swell.sim.scenario import load_scenario
    from swell.sim.study import ScenarioRunner

    scenario = load_scenario("ch4_unconstrained").with_duration(2.0)
    log = ScenarioRunner(scenario).run(choose_method(scenario, "peec_L10")).log
    return scenario, log.position_error_norm


def test_runtime_on_a_fake_clock_is_the_offline_run(offline):
    """On the grid (no overrun) the simulated runtime is the offline loop, tick for tick."""
    from swell.runtime.sim import build_sim

    scenario, errors = offline
    rig = build_sim(scenario, FakeClock(), method="peec_L10", seconds=2.0)
    summary = rig.runtime().run(2.0)
    assert summary.stats["ticks"] == len(errors) == 200
    np.testing.assert_allclose(rig.world.errors[:200], errors, rtol=0, atol=1e-12)


def test_runtime_on_the_wall_clock_tracks_like_the_offline_run(offline):
    """On the wall clock the run equals the offline one unless ticks overran: skipped grid
    points leave the arm on a held command and give the forecaster a gap, so it cannot be
    exact in general. Measured on a loaded 2-core machine (500 Hz, 20 s, normal priority: 8%
    overruns): 0.48 mm against 0.07 mm; at 100 Hz a short run rarely overruns. Bound: 10x."""
    from swell.runtime.clock import MonotonicClock
    from swell.runtime.sim import build_sim

    scenario, errors = offline
    rig = build_sim(scenario, MonotonicClock(), method="peec_L10", seconds=2.0)
    summary = rig.runtime().run(2.0)
    online = rig.world.errors[: rig.world.k + 1]
    if summary.stats["skipped"] == 0:
        np.testing.assert_allclose(online[:200], errors, rtol=0, atol=1e-12)
    assert np.nanmean(online) <= 10 * errors.mean()
