"""Recording and replay (``swell.runtime.recording``, ``swell.runtime.replay``): a recorded
run replays bit for bit, a tampered one does not, the bag is a ROS 2 bag that rosbags and
``swell motion import`` read, IMU readings are recorded, the field encoding round-trips, and
Ctrl-C on ``swell serve --record`` leaves a valid, replayable recording."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from swell.control.acceleration import AccelerationReference, BaseMotionMeasurement
from swell.control.base import ArmState, Command, StaticForecast
from swell.errors import RecordingError
from swell.runtime import FakeClock
from swell.runtime import bag_format as fmt
from swell.runtime.recording import ImuReading, Recorder
from swell.runtime.replay import read_recording, replay, scenario_metadata

SRC = Path(__file__).resolve().parents[1] / "src"
SCENARIO, METHOD, RATE, SECONDS = "ch4_unconstrained", "peec_L10", 100.0, 1.0


def _record(directory: Path, method: str = METHOD):
    from swell.runtime.sim import build_sim
    from swell.sim.scenario import load_scenario

    rig = build_sim(load_scenario(SCENARIO), FakeClock(), method=method, rate=RATE,
                    seconds=SECONDS)  # fmt: skip
    runtime = rig.runtime()
    with Recorder(directory) as recorder:
        recorder.attach(runtime, scenario_metadata(SCENARIO, method, RATE, SECONDS))
        summary = runtime.run(SECONDS)
        figures = recorder.close(summary.as_dict())
    return summary, figures


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    directory = tmp_path_factory.mktemp("rec") / "run"
    _record(directory)
    return directory


def _messages(directory: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader

    out: dict[str, list] = {}
    with AnyReader([directory]) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return out


# ---------------------------------------------------------------- replay
def test_a_recording_replays_bit_for_bit(recording):
    report = replay(recording)
    assert report.max_command_difference == 0.0
    assert report.max_controller_output_difference == 0.0
    assert report.ticks_compared == 100  # every tick's command came from the controller
    assert report.ticks_recorded == 101  # and the end-of-run hold, not compared
    assert report.steps_replayed == 101  # the priming step too
    assert report.commands_differing == 0 and report.first_difference is None


def _rewrite(source: Path, target: Path, change) -> None:
    """Copy a recording, ``change(topic, index, msg)`` applied to every message."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    store = fmt.typestore()
    counts: dict[str, int] = {}
    with Reader(source) as reader, Writer(target, version=9,
                                          storage_plugin=StoragePlugin.MCAP) as writer:  # fmt: skip
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=store)
                 for c in reader.connections}  # fmt: skip
        for conn, t, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            i = counts.get(conn.topic, 0)
            counts[conn.topic] = i + 1
            change(conn.topic, i, msg)
            writer.write(conns[conn.id], t, store.serialize_cdr(msg, conn.msgtype))
    shutil.copy(source / "swell.json", target / "swell.json")


def _nudge_input_q(topic, i, msg):
    if topic == fmt.INPUT_TOPIC and i == 40:
        fields = [d.label for d in msg.layout.dim]
        offset = 0
        for d in msg.layout.dim:  # the first value of arm.q
            if d.label.startswith("arm.q="):
                break
            offset += d.size
        assert "arm.q=array:7" in fields
        msg.data = msg.data.copy()  # deserialised arrays are read-only views
        msg.data[offset] += 1e-3


def _nudge_command(topic, i, msg):
    if topic == fmt.VELOCITY_COMMAND_TOPIC and i == 60:
        msg.data = msg.data.copy()
        msg.data[2] += 1e-9


# step 40 is tick 39 (step 0 primed the controller off the clock); command 60 is tick 60
@pytest.mark.parametrize(("change", "tick"), [(_nudge_input_q, 39), (_nudge_command, 60)])
def test_a_tampered_recording_gives_a_nonzero_difference(recording, tmp_path, change, tick):
    tampered = tmp_path / "tampered"
    _rewrite(recording, tampered, change)
    report = replay(tampered)
    assert report.max_command_difference > 0.0
    assert report.first_difference["tick"] == tick
    if change is _nudge_input_q:  # the controller saw another q: its later steps differ too
        assert report.max_controller_output_difference > 0.0
        assert report.commands_differing >= 1
    else:
        assert report.max_command_difference == pytest.approx(1e-9, rel=1e-3)
        assert report.commands_differing == 1


def test_replay_refuses_what_is_not_a_recording(tmp_path):
    with pytest.raises(RecordingError, match="no such recording"):
        replay(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match="not a swell recording"):
        replay(tmp_path / "empty")


def test_recorder_refuses_an_existing_directory(tmp_path):
    with pytest.raises(RecordingError, match="exists"):
        Recorder(tmp_path)


# ---------------------------------------------------------------- the bag
def test_the_bag_holds_every_input_and_output_with_timestamps(recording):
    meta = json.loads((recording / "swell.json").read_text())
    assert (recording / "metadata.yaml").is_file()
    assert meta["recording"]["messages"]["pose"] == 100
    assert meta["run"]["ticks"] == 100 and meta["controller"]["method"] == METHOD
    msgs = _messages(recording)
    poses, joints = msgs[fmt.POSE_TOPIC], msgs[fmt.JOINT_TOPIC]
    commands, statuses = msgs[fmt.VELOCITY_COMMAND_TOPIC], msgs[fmt.STATUS_TOPIC]
    assert len(poses) == len(joints) == 100 and len(commands) == len(statuses) == 101
    # joint states one period apart (the simulated arm's stamps), names in the arm's order
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in joints])
    np.testing.assert_array_equal(np.diff(stamps), 10_000_000)
    assert len(joints[0][1].name) == 7 and joints[0][1].effort.size == 0
    # bag times strictly increase across topics: the bag's order is the order of the calls
    times = sorted(t for topic in msgs.values() for t, _ in topic)
    assert len(set(times)) == len(times)
    assert statuses[-1][1].message.startswith("stop: run ended")
    assert statuses[-1][1].level == 2 and fmt.status_values(statuses[-1][1])["step"] == "-1"
    # the pose topic is the controller's base input (to the quaternion's rounding)
    rec = read_recording(recording)
    T = rec.steps[1]["base"].T_world_base  # step 1: the first tick (step 0 primed)
    p = poses[0][1].pose
    np.testing.assert_allclose([p.position.x, p.position.y, p.position.z], T.translation,
                               rtol=0, atol=0)  # fmt: skip
    q = pin.Quaternion(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)
    np.testing.assert_allclose(q.matrix(), T.rotation, atol=1e-12)


def test_swell_motion_import_reads_the_recorded_base_pose(recording):
    from swell.motion.io.rosbag import read_rosbag

    traj = read_rosbag(recording)
    assert traj.metadata["topic"] == fmt.POSE_TOPIC
    assert len(traj.t) == 100
    np.testing.assert_allclose(np.diff(traj.t), 1 / RATE, rtol=0, atol=1e-9)
    rec = read_recording(recording)
    first = rec.steps[1]["base"].T_world_base.translation
    np.testing.assert_array_equal(traj.position[0], first)


class _ImuBase:
    """A base source offering IMU readings to listeners, two per read."""

    def __init__(self, clock):
        self.clock, self.listeners, self.n = clock, [], 0

    def add_imu_listener(self, callback):
        self.listeners.append(callback)

    def read(self):
        from swell.runtime.interfaces import BaseSample

        for _ in range(2):
            self.n += 1
            reading = ImuReading(self.clock.now() + 1e-4 * self.n, np.array([0.1, 0.0, self.n]),
                                 np.array([0.0, 0.0, 9.81]))  # fmt: skip
            for callback in self.listeners:
                callback(reading)
        T = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.01 * self.n]))
        return BaseSample(self.clock.now(), BaseMotionMeasurement(T, np.zeros(6)))


class _Arm:
    def __init__(self, robot, clock):
        self.robot, self.clock = robot, clock
        self.joint_names, self.torque_level = tuple(robot.joint_names), False

    def read(self):
        from swell.runtime.interfaces import JointState

        zero = np.zeros(self.robot.nv)
        return JointState(self.clock.now(), self.joint_names, self.robot.neutral(), zero)

    def send(self, command):
        pass


class _Hold:
    horizon, dt = 0, 0.01

    def __init__(self, robot):
        from swell.control.base import Diagnostics

        self.diagnostics, self.nv = Diagnostics(), robot.nv

    def reset(self):
        pass

    def step(self, arm, base, forecast, reference):
        return Command(joint_velocity=np.zeros(self.nv))


class _Reference:
    def reference(self, tau, horizon, period):
        from swell.control.base import Reference

        return Reference(np.zeros((horizon + 1, 3)), np.tile(np.eye(3), (horizon + 1, 1, 1)))


def test_imu_readings_offered_by_the_base_source_are_recorded(tmp_path):
    from swell.robots import load
    from swell.runtime import Runtime, SafetyStage

    robot, clock = load("sawyer"), FakeClock()
    runtime = Runtime(_Hold(robot), _Arm(robot, clock), _ImuBase(clock), _Reference(),
                      SafetyStage(robot, 0.01, False), clock=clock)  # fmt: skip
    with Recorder(tmp_path / "imu") as recorder:
        recorder.attach(runtime, {"kind": "test"})
        runtime.run(0.1)
    imu = _messages(tmp_path / "imu")[fmt.IMU_TOPIC]
    assert len(imu) == 22  # 2 per read: the priming read and 10 ticks
    z = [m.angular_velocity.z for _, m in imu]
    assert z == list(range(1, 23))
    assert all(m.orientation_covariance[0] == -1 for _, m in imu)  # no orientation given
    with pytest.raises(RecordingError, match="does not say how to rebuild"):
        replay(tmp_path / "imu")


# ---------------------------------------------------------------- the field encoding
def test_the_field_encoding_round_trips_every_class_to_the_bit():
    rng = np.random.default_rng(0)
    T = pin.SE3.Random()
    fields = [
        ("step", 7), ("tau", 0.125), ("priming", True), ("none", None),
        ("arm", ArmState(rng.normal(size=7), rng.normal(size=7))),
        ("base", BaseMotionMeasurement(T, rng.normal(size=6), None)),
        ("forecast", StaticForecast(rng.normal(size=(4, 3)), rng.normal(size=(4, 3, 3)))),
        ("reference", AccelerationReference(rng.normal(size=(5, 3)), rng.normal(size=(5, 3, 3)),
                                            rng.normal(size=6), rng.normal(size=6))),
        ("command", Command(joint_velocity=rng.normal(size=7), status="clipped: a=b",
                            saturated=True, scale=0.5)),
    ]  # fmt: skip
    msg = fmt.array_message(*fmt.encode([(n, fmt.snapshot(v)) for n, v in fields]))
    store = fmt.typestore()
    back = store.deserialize_cdr(store.serialize_cdr(msg, fmt.ARRAY_MSG), fmt.ARRAY_MSG)
    out = fmt.decode(fmt.array_dims(back), back.data)
    assert (out["step"], out["tau"], out["priming"], out["none"]) == (7, 0.125, True, None)
    np.testing.assert_array_equal(out["arm"].q, fields[4][1].q)
    assert isinstance(out["base"], BaseMotionMeasurement) and out["base"].acceleration_world is None
    np.testing.assert_array_equal(out["base"].T_world_base.homogeneous, T.homogeneous)
    np.testing.assert_array_equal(out["forecast"].rotations, fields[6][1].rotations)
    assert out["forecast"].variance is None
    assert isinstance(out["reference"], AccelerationReference)
    np.testing.assert_array_equal(out["reference"].acceleration_world,
                                  fields[7][1].acceleration_world)  # fmt: skip
    c = out["command"]
    assert (c.status, c.saturated, c.scale, c.joint_torque) == ("clipped: a=b", True, 0.5, None)


def test_the_field_encoding_refuses_what_it_cannot_carry():
    with pytest.raises(RecordingError, match="cannot record 'x'"):
        fmt.encode([("x", fmt.snapshot(object()))])
    with pytest.raises(RecordingError, match="not NAME=KIND"):
        fmt.decode([("nonsense", 1)], np.zeros(1))
    with pytest.raises(RecordingError, match="covers 1 values, the data has 2"):
        fmt.decode([("a=float", 1)], np.zeros(2))
    with pytest.raises(RecordingError, match="not one of"):
        fmt.decode([("a=obj:Evil", 0)], np.zeros(0))


# ---------------------------------------------------------------- the CLI, Ctrl-C
def _swell(*args, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-c", "from swell.cli import main; main()", *args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kwargs)  # fmt: skip


def test_ctrl_c_on_serve_saves_a_recording_that_replays_bit_for_bit(tmp_path):
    """On the wall clock (ticks may overrun on a loaded machine: replay reproduces what the
    controller was given, so it is exact all the same)."""
    directory = tmp_path / "run"
    serve = _swell("serve", SCENARIO, "--sim", "--seconds", "30", "--rate", "100",
                   "--record", str(directory))  # fmt: skip
    deadline = time.monotonic() + 120
    while not (directory / "swell.json").exists():  # the bag is open: the run is starting
        assert serve.poll() is None and time.monotonic() < deadline, serve.stderr.read()
        time.sleep(0.1)
    time.sleep(3.0)
    serve.send_signal(signal.SIGINT)
    out, err = serve.communicate(timeout=120)
    assert serve.returncode == 130, err
    assert "recorded:" in out and "stopped: SIGINT" in out
    meta = json.loads((directory / "swell.json").read_text())
    assert meta["run"]["ended"] == "stopped: SIGINT"
    report_path = tmp_path / "replay.json"
    rep = _swell("replay", str(directory), "--json", str(report_path))
    out, err = rep.communicate(timeout=300)
    assert rep.returncode == 0, out + err
    report = json.loads(report_path.read_text())
    assert report["max_command_difference"] == 0.0
    assert 50 <= report["ticks_compared"] <= meta["run"]["ticks"]  # ~3 s at 100 Hz
