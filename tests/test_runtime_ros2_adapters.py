"""The ROS 2 adapters (``swell.runtime.ros2.adapters``, ``rig.CatchUpForecaster``) in a runtime
on a fake clock: good streams, bad messages passed through to the safety stage or refused with a
log line, each ending in a controlled stop; pose and IMU through the estimator; every sample to
the forecaster; and DDS in one process."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ros2_support import domain, joint_message, ros_modules
from swell.control.base import Command
from swell.runtime import FakeClock, SafetyConfig, SafetyStage
from swell.runtime.ros2.config import QosProfile, Ros2Config

P = 0.01  # s, the period of the scripted-stream tests


@pytest.fixture(scope="module")
def ros():
    return ros_modules()


class ScriptedStream:
    """A ``Subscription`` whose newest sample is message k = floor(now / P) of ``script``,
    stamped ``stamp(k)``: a robot publishing once per period."""

    def __init__(self, clock, topic, script, stamp=lambda k: k * P):
        self.clock, self.topic, self.script, self.stamp = clock, topic, script, stamp
        self.queue, self.received, self.undecodable = None, 0, 0

    @property
    def newest(self):
        from swell.runtime.ros2.transport import Received

        k = int(self.clock.now() / P + 1e-9)
        self.received = k + 1
        return Received(self.script(k), self.stamp(k), k * P, k + 1)


class Writer:
    def __init__(self):
        self.written = []

    def write(self, message):
        self.written.append(message)


class HoldStill:
    """A velocity controller that commands ``v`` at every tick."""

    horizon, dt = 0, P

    def __init__(self, robot, v=0.05):
        from swell.control.base import Diagnostics

        self.v = np.full(robot.nv, v)
        self.diagnostics = Diagnostics()

    def reset(self):
        pass

    def step(self, arm, base, forecast, reference):
        return Command(joint_velocity=self.v.copy())


class Still:
    def reference(self, tau, horizon, period):
        from swell.control.base import Reference

        return Reference(np.zeros((horizon + 1, 3)), np.tile(np.eye(3), (horizon + 1, 1, 1)))


def _run(ros, robot, arm_script, pose_script, arm_stamp=lambda k: k * P, seconds=0.3):
    """A runtime on a fake clock with a ``Ros2Arm`` and a ``Ros2BaseSource`` on scripted
    streams; (summary, the Float64MultiArray commands written, arm, base)."""
    from swell.runtime import Runtime

    adapters = ros[2]
    clock = FakeClock()
    writer = Writer()
    names = tuple(robot.joint_names)
    arm = adapters.Ros2Arm(ScriptedStream(clock, "/joint_states", arm_script, arm_stamp),
                           writer, names, torque_level=False)  # fmt: skip
    base = adapters.Ros2BaseSource(ScriptedStream(clock, "/base_pose", pose_script), "world")
    stage = SafetyStage(robot, P, False, SafetyConfig(0.03, 0.03))
    runtime = Runtime(HoldStill(robot), arm, base, Still(), stage, clock=clock)
    return runtime.run(seconds), writer.written, arm, base


def _scripts(ros, robot):
    m, c = ros[0], ros[1]
    names, q = list(robot.joint_names), list(robot.neutral())
    joints = lambda k: joint_message(m, names, q)  # noqa: E731
    pose = lambda k: c.pose_from_base(pin.SE3.Identity(), m.Time(), "world")  # noqa: E731
    return joints, pose


def test_good_streams_run_and_send_float64_multi_arrays(ros, sawyer):
    joints, pose = _scripts(ros, sawyer)
    summary, written, arm, base = _run(ros, sawyer, joints, pose)
    assert summary.safety["stopped"] is None and summary.stats["ticks"] == 30
    assert all(len(w.data) == sawyer.nv for w in written)
    np.testing.assert_allclose(written[-2].data, 0.05)  # the last tick's; then the final hold
    assert written[-1].data == [0.0] * sawyer.nv
    assert arm.report()["repeats"] == 0 and base.report()["repeats"] == 0


def test_stamps_that_go_backwards_are_refused_and_stop_the_arm(ros, sawyer, caplog):
    """The adapter passes the stamps on as received; the safety stage refuses the reordered
    stream, logs it, and brings the arm to a stop."""
    joints, pose = _scripts(ros, sawyer)
    stamp = lambda k: k * P if k < 10 else (20 - k) * P  # noqa: E731 - backwards from k = 10
    with caplog.at_level("WARNING"):
        summary, written, _, _ = _run(ros, sawyer, joints, pose, arm_stamp=stamp)
    assert summary.safety["counts"]["bad_arm_message"] > 5
    assert "stamp goes backwards" in caplog.text
    assert summary.safety["stopped"].startswith("bad_arm_message")
    assert all(w.data == [0.0] * sawyer.nv for w in written[-5:])


def test_wrong_joint_names_are_refused_and_stop_the_arm(ros, sawyer, caplog):
    m = ros[0]
    joints, pose = _scripts(ros, sawyer)
    names, q = list(sawyer.joint_names), list(sawyer.neutral())
    renamed = ["right_j9", *names[1:]]
    script = lambda k: joints(k) if k < 10 else joint_message(m, renamed, q)  # noqa: E731
    with caplog.at_level("WARNING"):
        summary, written, _, _ = _run(ros, sawyer, script, pose)
    assert "joint 0 is named 'right_j9'" in caplog.text
    assert summary.safety["stopped"].startswith("bad_arm_message")
    assert written[-1].data == [0.0] * sawyer.nv


def test_undecodable_poses_and_wrong_frames_are_refused_with_a_log_line(ros, sawyer, caplog):
    m = ros[0]
    joints, pose = _scripts(ros, sawyer)

    def script(k):
        msg = pose(k)
        if k >= 10:
            msg.pose.orientation = m.Quaternion(0.0, 0.0, 0.0, 0.0)
        if k == 5:
            msg.header.frame_id = "odom"
        return msg

    with caplog.at_level("WARNING", logger="swell.runtime.ros2.adapters"):
        summary, _, _, base = _run(ros, sawyer, joints, script)
    assert "pose in frame 'odom', expected 'world'" in caplog.text
    assert "not a rotation" in caplog.text
    assert base.report()["refused"]["undecodable"] > 5
    assert summary.safety["stopped"].startswith("stale_base")


def test_pose_and_imu_are_fused_by_the_estimator(ros):
    """A still base: IMU at 200 Hz reading gravity's reaction, pose fixes at 20 Hz; the
    sample is the estimator's, with pose, twist and acceleration."""
    from swell.estimate import ImuFusion
    from swell.gravity import STANDARD_GRAVITY
    from swell.runtime.ros2.transport import Received, Subscription, TimeBase

    m, c, adapters = ros[0], ros[1], ros[2]
    clock = FakeClock()
    poses = Subscription("/base_pose", TimeBase(clock), queue=100)
    imu = Subscription("/imu", TimeBase(clock), queue=100)
    base = adapters.Ros2BaseSource(poses, "world", imu, ImuFusion(), "base_link")
    T = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.05, 0.3), np.array([1.0, 2.0, 0.5]))
    f = T.rotation.T @ -STANDARD_GRAVITY
    for i in range(200):  # 1 s
        t = i * 0.005
        msg = m.Imu(m.Header(frame_id="base_link"), angular_velocity=m.Vector3(),
                    linear_acceleration=m.Vector3(*map(float, f)))  # fmt: skip
        imu.queue.append(Received(msg, t, t, i + 1))
        if i % 10 == 0:
            fix = c.pose_from_base(T, m.Time(), "world")
            poses.queue.append(Received(fix, t, t, i // 10 + 1))
        if i % 2 == 0:
            sample = base.read()  # at t = 0, 0.01, ..., 0.99
    assert sample is not None
    m_ = sample.measurement
    np.testing.assert_allclose(m_.T_world_base.translation, T.translation, atol=1e-3)
    np.testing.assert_allclose(m_.T_world_base.rotation, T.rotation, atol=1e-3)
    np.testing.assert_allclose(m_.twist_world, 0.0, atol=1e-2)
    assert m_.acceleration_world is not None and sample.stamp == pytest.approx(0.99)


# ---------------------------------------------------------------- DDS in one process
def test_dds_round_trip_in_one_process(ros, sawyer):
    """A JointState published with a ROS stamp arrives reordered, its stamp on the runtime
    clock; a command goes out as a Float64MultiArray on the velocity controller's topic."""
    from swell.runtime.clock import MonotonicClock

    m, c, adapters, transport = ros
    clock = MonotonicClock()
    config = Ros2Config(domain=domain(), joint_topic="/it/joint_states", base_topic="/it/pose")
    names = tuple(sawyer.joint_names)
    with transport.DdsNode(config.domain, clock) as node:
        robot_side = node.publisher(config.joint_topic, m.JointState, QosProfile("reliable", 10))
        commands, _ = node.subscribe(config.commands(False), m.Float64MultiArray,
                                     QosProfile("reliable", 10))  # fmt: skip
        arm = adapters.Ros2Arm.connect(node, config, names, False, timeout=20, peers=())
        node.wait_for(lambda: bool(robot_side.get_matched_subscriptions()), 20, "match")
        now = clock.now()
        stamp = c.seconds_to_time(node.time_base.to_ros(now - 0.02))  # measured 20 ms ago
        msg = joint_message(m, names[::-1], np.arange(7.0)[::-1])
        msg.header.stamp = stamp
        robot_side.write(msg)
        node.wait_for(lambda: arm.read() is not None, 10, "a joint state")
        state = arm.read()
        np.testing.assert_array_equal(state.q, np.arange(7.0))
        assert state.stamp == pytest.approx(now - 0.02, abs=2e-3)
        assert state.arrival >= now
        node.wait_for(lambda: bool(arm.writer.get_matched_subscriptions()), 20, "match")
        arm.send(Command(joint_velocity=np.full(7, 0.25)))
        node.wait_for(lambda: commands.newest is not None, 10, "a command")
        assert commands.newest.message.data == [0.25] * 7


class RecordingForecaster:
    """A pose forecaster that records what it is fed and forecasts the last position held."""

    def __init__(self):
        self.fed = []

    def update(self, position, quaternion):
        self.fed.append(float(position[0]))

    def forecast(self, steps):
        from swell.control.base import StaticForecast

        p = np.array([[self.fed[-1], 0.0, 0.0]] * steps)
        return StaticForecast(p, np.tile(np.eye(3), (steps, 1, 1)))


def test_the_forecaster_is_fed_every_sample_even_one_late_for_its_tick(ros):
    """Samples 0..3 arrive, one per tick, but sample 2 arrives after tick 2's read: the
    runtime's newest at tick 3 is sample 3, and the forecaster is fed 2 before it."""
    import copy

    from swell.runtime.ros2.rig import CatchUpForecaster
    from swell.runtime.ros2.transport import Received, Subscription, TimeBase

    m, c, adapters = ros[0], ros[1], ros[2]
    poses = Subscription("/base_pose", TimeBase(FakeClock()), queue=8)
    base = adapters.Ros2BaseSource(poses, "world")
    inner = RecordingForecaster()
    forecaster = CatchUpForecaster(inner, P, base)

    def arrive(k):
        pose = c.pose_from_base(pin.SE3(np.eye(3), np.array([float(k), 0, 0])), m.Time(), "world")
        received = Received(pose, k * P, k * P, k + 1)
        poses.newest = received
        poses.queue.append(received)

    for tick in range(4):
        if tick != 2:
            arrive(tick)
        sample = base.read()
        forecaster.forecast(sample, tick * P, 2)
        if tick == 2:
            arrive(2)  # too late for its tick
    assert inner.fed == [0.0, 1.0, 2.0, 3.0] and forecaster.caught_up == 1
    assert base.report()["repeats"] == 1  # tick 2 read sample 1 again
    twin = copy.deepcopy(forecaster)
    assert twin.base is base and twin.forecaster is not inner and twin.forecaster.fed == inner.fed


def test_qos_matching_is_why_the_defaults_are_what_they_are(ros):
    """A best-effort reader matches a reliable writer; a reliable reader does not match a
    best-effort writer (so subscriptions default to best effort, publishers to reliable)."""
    from swell.runtime.clock import MonotonicClock

    m, transport = ros[0], ros[3]
    with transport.DdsNode(domain(), MonotonicClock()) as node:
        reliable = node.publisher("/qos/a", m.JointState, QosProfile("reliable", 10))
        _, best_effort_reader = node.subscribe("/qos/a", m.JointState, QosProfile())
        node.wait_for(lambda: bool(best_effort_reader.get_matched_publications()), 10, "match")
        best_effort = node.publisher("/qos/b", m.JointState, QosProfile("best_effort", 5))
        _, reliable_reader = node.subscribe("/qos/b", m.JointState, QosProfile("reliable", 10))
        _, probe = node.subscribe("/qos/b", m.JointState, QosProfile())
        node.wait_for(lambda: bool(probe.get_matched_publications()), 10, "match")
        assert reliable.get_matched_subscriptions() and best_effort.get_matched_subscriptions()
        assert not reliable_reader.get_matched_publications()


def test_serve_without_a_robot_says_what_it_waited_for(ros):
    from typer.testing import CliRunner

    from swell.cli import app

    args = ["serve", "ch4_unconstrained", "--ros2", "--seconds", "1", "--timeout", "0.5",
            "--domain", str(domain()), "--joint-topic", "/nobody/joint_states"]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert "no publisher matched /nobody/joint_states and /base_pose" in result.output
