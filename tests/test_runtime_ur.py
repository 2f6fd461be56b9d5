"""The UR interface (``swell.runtime.ur``) against fakes of ur_rtde's two interfaces: what it
reads and how it stamps it, what it sends and in which order (speedJ, the watchdog, speedStop
once per stop), the robot's own stops, a refused command, and a scenario's controller closing
the loop on a fake UR through ``build_ur``. No robot is at hand: nothing here talks to one."""

from __future__ import annotations

import math
import sys

import numpy as np
import pinocchio as pin
import pytest

from swell.control.acceleration import BaseMotionMeasurement
from swell.control.base import Command
from swell.errors import ScenarioError
from swell.robots import load
from swell.runtime import BaseSample, FakeClock, SafetyConfig
from swell.runtime.ur import UrArm, UrError, build_ur

CYCLE = 0.002  # s, an e-Series RTDE cycle
ROBOT_EPOCH = 5000.0  # s, the robot clock's reading when the host clock reads 0


class FakeUr:
    """Both RTDE interfaces of one UR: joint positions integrate the last speedJ every cycle
    (the commanded speed reached at once); the robot's clock is the host's plus
    ``ROBOT_EPOCH``, its data reaching the host ``delay`` s after each cycle."""

    def __init__(self, clock, q0, delay=3e-4):
        self.clock, self.delay = clock, delay
        self.q = np.array(q0, float)
        self.qd = np.zeros_like(self.q)
        self.cycle = self._cycle_now()
        self.calls: list[tuple] = []
        self.accept_speedj = True
        self.protective = self.emergency = False
        self.running = True

    def _cycle_now(self):
        return math.floor((self.clock.now() - self.delay) / CYCLE + 1e-9)

    def _sync(self):
        now = self._cycle_now()
        while self.cycle < now:
            self.q += self.qd * CYCLE
            self.cycle += 1

    # RTDEReceiveInterface
    def getTimestamp(self):
        self._sync()
        return ROBOT_EPOCH + self.cycle * CYCLE

    def getActualQ(self):
        self._sync()
        return list(self.q)

    def getActualQd(self):
        self._sync()
        return list(self.qd)

    def isProtectiveStopped(self):
        return self.protective

    def isEmergencyStopped(self):
        return self.emergency

    # RTDEControlInterface
    def speedJ(self, qd, acceleration, time):
        self.calls.append(("speedJ", list(qd), acceleration, time))
        if self.accept_speedj:
            self._sync()
            self.qd = np.array(qd, float)
        return self.accept_speedj

    def speedStop(self, a):
        self.calls.append(("speedStop", a))
        self._sync()
        self.qd[:] = 0.0
        return True

    def setWatchdog(self, min_frequency):
        self.calls.append(("setWatchdog", min_frequency))
        return True

    def kickWatchdog(self):
        self.calls.append(("kickWatchdog",))
        return True

    def isProgramRunning(self):
        return self.running

    def stopScript(self):
        self.calls.append(("stopScript",))

    def disconnect(self):
        self.calls.append(("disconnect",))


@pytest.fixture(scope="module")
def ur3():
    return load("ur3")


def _arm(ur3, clock, **options):
    fake = FakeUr(clock, ur3.neutral())
    return UrArm(fake, fake, tuple(ur3.joint_names), 0.008, clock, **options), fake


def _names(calls):
    return [c[0] for c in calls]


# ---------------------------------------------------------------- state and stamps
def test_read_gives_radians_in_arrays_stamped_on_the_runtime_clock(ur3):
    clock = FakeClock(start=10.0)
    arm, fake = _arm(ur3, clock)
    fake.q = np.array([0.1, -1.2, 1.5, -0.3, 1.57, 0.0])
    msg = arm.read()
    assert isinstance(msg.q, np.ndarray) and msg.q.dtype == float
    np.testing.assert_array_equal(msg.q, fake.q)
    assert msg.names == tuple(ur3.joint_names) and msg.arrival == 10.0
    # the cycle was produced at host time cycle * CYCLE; a first read cannot know how long the
    # sample waited: its stamp is late by at most a cycle plus the delay (later reads refine)
    assert 0 <= msg.stamp - fake.cycle * CYCLE <= CYCLE + fake.delay + 1e-9
    assert arm.read() is msg  # the same cycle: the same message (the watchdog sees it age)
    clock.advance(CYCLE)
    later = arm.read()
    assert later is not msg and later.stamp == pytest.approx(msg.stamp + CYCLE)


class _Torn(FakeUr):
    """A cycle ends between the first timestamp and the arrays."""

    def __init__(self, *args):
        super().__init__(*args)
        self.stamps = [ROBOT_EPOCH + 1.0, ROBOT_EPOCH + 1.002, ROBOT_EPOCH + 1.002,
                       ROBOT_EPOCH + 1.002]  # fmt: skip
        self.reads = 0

    def getTimestamp(self):
        self.reads += 1
        return self.stamps[min(self.reads - 1, 3)]


def test_a_read_torn_by_a_new_cycle_is_repeated(ur3):
    clock = FakeClock(start=1.0)
    fake = _Torn(clock, ur3.neutral())
    arm = UrArm(fake, fake, tuple(ur3.joint_names), 0.008, clock)
    msg = arm.read()
    assert fake.reads == 4  # before/after differ once, then agree
    assert msg.stamp == pytest.approx(ROBOT_EPOCH + 1.002 + arm.offset)


@pytest.mark.parametrize("ppm", [-50.0, 0.0, 50.0])
def test_the_clock_offset_follows_the_fastest_arrivals_and_the_drift(ur3, ppm):
    """1000 s of 500 Hz samples, delays 0.2-3 ms, the robot's clock off by ppm: every converted
    stamp is within 1 ms of the host time the sample describes (after the first second)."""
    rng = np.random.default_rng(1)
    arm, _ = _arm(ur3, FakeClock())
    host = np.arange(0.0, 1000.0, CYCLE)
    robot = ROBOT_EPOCH + host * (1.0 + ppm * 1e-6)
    delay = 2e-4 + rng.exponential(5e-4, host.size).clip(0, 3e-3)
    rows = zip(robot, host, delay, strict=True)
    errors = np.array([arm.to_runtime(r, h + d) - h for r, h, d in rows])
    assert np.abs(errors[500:]).max() < 1e-3
    assert np.median(np.abs(errors[500:])) < 4e-4


# ---------------------------------------------------------------- commands
def test_send_is_speedj_in_rad_per_s_with_the_period_and_a_watchdog_kick(ur3):
    arm, fake = _arm(ur3, FakeClock(), acceleration=3.0)
    arm.start(0.0)
    v = np.array([0.1, -0.2, 0.3, 0.0, 0.05, -0.05])
    arm.send(Command(joint_velocity=v))
    assert fake.calls[0] == ("setWatchdog", 10.0)
    name, qd, acc, time = fake.calls[1]
    assert name == "speedJ" and qd == pytest.approx(v.tolist()) and (acc, time) == (3.0, 0.008)
    assert all(type(x) is float for x in qd)  # plain floats for the C++ binding
    assert fake.calls[2] == ("kickWatchdog",)


def test_the_controlled_stop_is_one_speedstop_until_motion_resumes(ur3):
    arm, fake = _arm(ur3, FakeClock(), deceleration=2.5, watchdog_hz=None)
    hold = Command(joint_velocity=np.zeros(6), fallback=True, status="stop: test")
    move = Command(joint_velocity=np.full(6, 0.1))
    for command in (move, hold, hold, hold, move, hold):
        arm.send(command)
    assert _names(fake.calls) == ["speedJ", "speedStop", "speedJ", "speedStop"]
    assert fake.calls[1] == ("speedStop", 2.5)


def test_a_refused_speedj_raises_and_the_runtime_stops_the_arm(ur3):
    from runtime_fakes import FakeBase, FakeController, FixedReference
    from swell.runtime import Runtime, SafetyStage

    clock = FakeClock()
    arm, fake = _arm(ur3, clock)
    controller = FakeController(ur3, clock, velocity=np.full(6, 0.05))
    controller.dt = 0.008
    stage = SafetyStage(ur3, 0.008, False)
    runtime = Runtime(controller, arm, FakeBase(clock), FixedReference(), stage, clock=clock)
    fake.accept_speedj = False
    with pytest.raises(UrError, match="refused speedJ"):
        runtime.run(0.1)
    assert fake.calls[-2:] == [("speedStop", 4.0), ("kickWatchdog",)]  # the final hold


def test_the_robots_own_stops_are_a_stop_input(ur3):
    arm, fake = _arm(ur3, FakeClock())
    assert arm.poll() is None
    fake.protective = True
    assert arm.poll() == "the UR is protective-stopped"
    fake.protective, fake.running = False, False
    assert arm.poll() == "the UR control script is not running"


def test_close_stops_the_script_and_disconnects(ur3):
    arm, fake = _arm(ur3, FakeClock())
    arm.close()
    assert _names(fake.calls) == ["speedStop", "stopScript", "disconnect", "disconnect"]


def test_connect_without_ur_rtde_says_how_to_install(ur3, monkeypatch):
    monkeypatch.setitem(sys.modules, "rtde_control", None)
    with pytest.raises(UrError, match=r"swell\[ur\]"):
        UrArm.connect("192.0.2.1", tuple(ur3.joint_names), 0.008)


# ---------------------------------------------------------------- build_ur
class LevelBase:
    """A base at rest at the world origin, measured at every read."""

    def __init__(self, clock):
        self.clock = clock

    def read(self):
        m = BaseMotionMeasurement(pin.SE3.Identity(), np.zeros(6), np.zeros(6))
        return BaseSample(self.clock.now(), m)


@pytest.fixture(scope="module")
def moving_base():
    from swell.sim.scenario import load_scenario

    return load_scenario("ch4_moving_base").with_duration(2.0)


def test_build_ur_runs_the_scenarios_controller_and_closes_the_loop(ur3, moving_base):
    clock = FakeClock(start=100.0)
    fake = FakeUr(clock, ur3.home)
    rig = build_ur(moving_base, "ur.local", LevelBase(clock), method="peec_L5", clock=clock,
                   rtde=(fake, fake))  # fmt: skip
    T_ref = rig.reference.reference(0.0, 0, rig.scenario.dt)
    start = np.linalg.norm(ur3.fk(fake.q).translation - T_ref.positions[0])
    runtime = rig.runtime(SafetyConfig(stale_base=0.05, stale_arm=0.05))
    summary = runtime.run(2.0)
    assert summary.ended == "completed" and summary.safety["stopped"] is None
    warm = runtime.warmup_ticks
    assert warm == math.ceil(moving_base.warmup / moving_base.dt)
    names = _names(fake.calls)
    assert names[0] == "setWatchdog" and names[1] == "speedStop"  # held through the warm-up
    assert names.count("speedJ") == summary.stats["ticks"] - warm
    assert names[-2:] == ["speedStop", "kickWatchdog"]  # the end of the run
    end = np.linalg.norm(ur3.fk(fake.q).translation - T_ref.positions[0])
    assert end < 0.2 * start  # the arm went to the reference


def test_build_ur_takes_more_stop_inputs_and_the_robots_stop_stops_it(ur3, moving_base):
    from swell.runtime import StopFlag

    clock = FakeClock()
    fake = FakeUr(clock, ur3.home)
    rig = build_ur(moving_base, "h", LevelBase(clock), method="pid", clock=clock,
                   rtde=(fake, fake))  # fmt: skip
    flag = StopFlag()
    runtime = rig.runtime(stop_inputs=[flag])
    assert runtime.stop_inputs == (rig.arm, flag) and runtime.warmup_ticks == 0  # no forecaster
    fake.protective = True
    summary = runtime.run(0.1)
    assert summary.safety["stopped"] == "stop_request: the UR is protective-stopped"
    assert "speedJ" not in _names(fake.calls)


def test_build_ur_refuses_what_a_ur_cannot_run(ur3, moving_base):
    from dataclasses import replace

    from swell.sim.scenario import load_scenario

    clock = FakeClock()
    fake = FakeUr(clock, ur3.home)
    with pytest.raises(ScenarioError, match="needs a UR model"):
        build_ur(load_scenario("ch4_unconstrained"), "h", LevelBase(clock), rtde=(fake, fake))
    perfect = replace(moving_base, forecast_model="perfect")
    with pytest.raises(ScenarioError, match="forecasts the base perfectly"):
        build_ur(perfect, "h", LevelBase(clock), method="peec_L5", rtde=(fake, fake))
