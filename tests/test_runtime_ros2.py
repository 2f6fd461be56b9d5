"""ROS 2 without ROS (``swell.runtime.ros2``): the messages' bytes against rosbags' ROS 2 CDR,
conversions both ways (poses and quaternions, stamps, joint states reordered by name, commands),
and the two-process loopback (``swell simnode`` and ``swell serve --ros2``)
against the offline run of the same scenario."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ros2_support import LOOPBACK_ONLY, domain, joint_message, ros_modules
from swell.control.base import Command
from swell.errors import InvalidArgumentError, SwellError
from swell.runtime import FakeClock, SafetyStage
from swell.runtime.ros2.config import QosProfile, Ros2Config, dds_topic, topic_name

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(scope="module")
def ros():
    return ros_modules()


@pytest.fixture(scope="module")
def typestore():
    rosbags = pytest.importorskip("rosbags.typesys")
    return rosbags.get_typestore(rosbags.Stores.ROS2_HUMBLE)


# ---------------------------------------------------------------- configuration (no DDS)
def test_qos_profiles_parse_and_refuse():
    assert QosProfile.parse("reliable") == QosProfile("reliable", 10)
    assert QosProfile.parse("best-effort:1") == QosProfile("best_effort", 1)
    for bad in ("sometimes", "reliable:0", "reliable:x"):
        with pytest.raises(InvalidArgumentError, match="--qos"):
            QosProfile.parse(bad, "--qos")


def test_topic_names_follow_the_ros_rules():
    assert topic_name("joint_states") == "/joint_states"
    assert dds_topic("/forward_velocity_controller/commands") == (
        "rt/forward_velocity_controller/commands"
    )
    for bad in ("/a//b", "/9lives", "/a/", "/a-b"):
        with pytest.raises(InvalidArgumentError, match="not a ROS 2 topic name"):
            topic_name(bad)


def test_config_defaults_and_checks():
    config = Ros2Config()
    assert config.commands(False) == "/forward_velocity_controller/commands"
    assert config.commands(True) == "/forward_effort_controller/commands"
    with pytest.raises(InvalidArgumentError, match="domain"):
        Ros2Config(domain=233)
    with pytest.raises(InvalidArgumentError, match="IMU alone"):
        Ros2Config(base_topic=None, imu_topic="/imu")


def test_a_missing_binding_names_the_extra(monkeypatch):
    from swell.runtime.ros2 import _extra

    monkeypatch.setitem(sys.modules, "cyclonedds", None)  # import raises ImportError
    with pytest.raises(SwellError, match=r"pip install 'swell\[ros\]'"):
        _extra.require_cyclonedds()


def test_importing_swell_does_not_import_the_binding():
    code = "import sys, swell, swell.runtime, swell.runtime.ros2, swell.cli; " \
        "print('cyclonedds' in sys.modules)"  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize(
    "args, words",
    [
        (["serve", "ch4_unconstrained", "--ros2", "--qos", "sometimes"], "--qos: 'sometimes'"),
        (["serve", "ch4_unconstrained", "--ros2", "--base-topic", "/9x"], "not a ROS 2 topic"),
        (["serve", "ch4_unconstrained", "--ros2", "--domain", "300"], "domain id"),
        (["serve", "ch4_unconstrained", "--no-sim"], "choose --sim"),
        (["simnode", "ch4_unconstrained", "--command-qos", "reliable:0"], "integer >= 1"),
    ],
)
def test_cli_refuses_bad_ros2_options(args, words, monkeypatch):
    from typer.testing import CliRunner

    from swell.cli import app

    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert words in result.output


def test_the_simulator_node_refuses_a_scenario_it_cannot_replay(ros):
    """An estimated base (IMU and fixes) cannot be re-measured for the warm-up."""
    from swell.errors import ScenarioError
    from swell.runtime.ros2.simnode import check_servable
    from swell.sim.scenario import load_scenario

    check_servable(load_scenario("ch4_unconstrained"))
    for name, words in (("ch4_sensing", 'kind = "imu_fixes"'), ("ch4_faults", "faults")):
        with pytest.raises(ScenarioError, match=words):
            check_servable(load_scenario(name))


# ---------------------------------------------------------------- the wire format
def test_messages_are_the_bytes_ros2_puts_on_the_wire(ros, typestore):
    """Each struct's CDR equals rosbags' serialization of the same ROS 2 message, and its
    type name is the rosidl DDS name."""
    m = ros[0]
    T = typestore.types
    stamp, header = m.Time(1765000000, 123456789), None
    header = T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](1765000000, 123456789), "w")
    q = T["geometry_msgs/msg/Quaternion"](0.1, -0.2, 0.3, 0.927)
    v = T["geometry_msgs/msg/Vector3"]
    ours = {
        "geometry_msgs/msg/PoseStamped": m.PoseStamped(
            m.Header(stamp, "w"),
            m.Pose(m.Point(1.0, 2.0, 3.0), m.Quaternion(0.1, -0.2, 0.3, 0.927)),
        ),
        "sensor_msgs/msg/Imu": m.Imu(
            m.Header(stamp, "w"),
            m.Quaternion(0.1, -0.2, 0.3, 0.927),
            [0.5] * 9,
            m.Vector3(0.1, 0.2, 0.3),
            [-1.0] + [0.0] * 8,
            m.Vector3(0.0, 0.0, 9.8),
            [0.25] * 9,
        ),  # fmt: skip
        "sensor_msgs/msg/JointState": m.JointState(
            m.Header(stamp, "w"), ["j1", "joint_two"], [0.5, -1.5], [0.25, 0.0], []
        ),
        "std_msgs/msg/Float64MultiArray": m.Float64MultiArray(
            m.MultiArrayLayout([m.MultiArrayDimension("joints", 3, 3)], 0), [1.0, -2.0, 3.5]
        ),
    }
    theirs = {
        "geometry_msgs/msg/PoseStamped": T["geometry_msgs/msg/PoseStamped"](
            header, T["geometry_msgs/msg/Pose"](T["geometry_msgs/msg/Point"](1.0, 2.0, 3.0), q)
        ),
        "sensor_msgs/msg/Imu": T["sensor_msgs/msg/Imu"](
            header,
            q,
            np.full(9, 0.5),
            v(0.1, 0.2, 0.3),
            np.array([-1.0] + [0.0] * 8),
            v(0.0, 0.0, 9.8),
            np.full(9, 0.25),
        ),  # fmt: skip
        "sensor_msgs/msg/JointState": T["sensor_msgs/msg/JointState"](
            header,
            ["j1", "joint_two"],
            np.array([0.5, -1.5]),
            np.array([0.25, 0.0]),
            np.array([]),
        ),  # fmt: skip
        "std_msgs/msg/Float64MultiArray": T["std_msgs/msg/Float64MultiArray"](
            T["std_msgs/msg/MultiArrayLayout"](
                [T["std_msgs/msg/MultiArrayDimension"]("joints", 3, 3)], 0
            ),
            np.array([1.0, -2.0, 3.5]),
        ),
    }
    for name, message in ours.items():
        assert message.serialize() == bytes(typestore.serialize_cdr(theirs[name], name)), name
        assert type(message).deserialize(message.serialize()) == message
        package, _, short = name.split("/")
        assert type(message).__idl_typename__ == f"{package}::msg::dds_::{short}_"
        assert m.ROS_TYPE_NAMES[type(message)] == name


# ---------------------------------------------------------------- conversions
def test_stamps_round_trip(ros):
    c = ros[1]
    for t in (0.0, 1.5, -0.25, 1765000000.123456789, 2.9999999999):
        stamp = c.seconds_to_time(t)
        assert 0 <= stamp.nanosec < 1_000_000_000
        assert c.time_to_seconds(stamp) == pytest.approx(t, abs=1e-9 * max(1.0, abs(t)))
    assert c.seconds_to_time(2.9999999999) == ros[0].Time(3, 0)  # the carry
    with pytest.raises(c.UndecodableMessage):
        c.seconds_to_time(float("nan"))


def test_pose_round_trip_and_the_quaternion(ros):
    m, c = ros[0], ros[1]
    rng = np.random.default_rng(3)
    for _ in range(20):
        T = pin.SE3.Random()
        msg = c.pose_from_base(T, c.seconds_to_time(12.0), "world")
        assert msg.header.frame_id == "world" and msg.pose.orientation.w >= 0
        sample = c.base_sample_from_pose(msg, 4.0, arrival=4.01)
        assert (sample.stamp, sample.arrival) == (4.0, 4.01)
        got = sample.measurement.T_world_base
        np.testing.assert_allclose(got.homogeneous, T.homogeneous, atol=1e-12)
        # -q is the same rotation: kept as given (a forecaster sees the sender's sign)
        o = msg.pose.orientation
        msg.pose.orientation = m.Quaternion(-o.x, -o.y, -o.z, -o.w)
        flipped = c.base_sample_from_pose(msg, 4.0)
        np.testing.assert_allclose(flipped.measurement.T_world_base.rotation, T.rotation,
                                   atol=1e-12)  # fmt: skip
        np.testing.assert_allclose(flipped.attitude(), [-o.x, -o.y, -o.z, -o.w], atol=1e-15)
    # a float32-rounded quaternion is normalised; a non-rotation is undecodable
    q = rng.normal(size=4)
    q = (q / np.linalg.norm(q) * (1 + 5e-4)).tolist()
    sample = c.base_sample_from_pose(m.PoseStamped(pose=m.Pose(orientation=m.Quaternion(*q))), 0.0)
    assert np.linalg.norm(sample.attitude()) == pytest.approx(1.0, abs=1e-15)
    for bad in ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0)):
        with pytest.raises(c.UndecodableMessage, match="not a rotation"):
            c.base_sample_from_pose(m.PoseStamped(pose=m.Pose(orientation=m.Quaternion(*bad))), 0)


def test_a_nan_pose_reaches_the_safety_stage_which_refuses_it(ros, sawyer, caplog):
    m, c = ros[0], ros[1]
    good = c.base_sample_from_pose(c.pose_from_base(pin.SE3.Identity(), m.Time(), "w"), 1.0)
    nan = m.PoseStamped(pose=m.Pose(m.Point(0.0, float("nan"), 0.0)))
    stage = SafetyStage(sawyer, 0.01, False)
    assert stage.accept_base(good) is good
    with caplog.at_level("WARNING", logger="swell.runtime.safety"):
        assert stage.accept_base(c.base_sample_from_pose(nan, 1.01)) is good
    assert "non-finite pose" in caplog.text


def test_imu_from_a_measurement_and_back(ros):
    from swell.control.acceleration import BaseMotionMeasurement
    from swell.gravity import STANDARD_GRAVITY

    m, c = ros[0], ros[1]
    T = pin.SE3.Random()
    twist, acc = np.array([0.1, 0.2, 0.3, -0.4, 0.5, 0.6]), np.array([1.0, -2.0, 0.5, 0, 0, 0])
    imu = c.imu_from_measurement(BaseMotionMeasurement(T, twist, acc), m.Time(5, 0), "base_link")
    sample = c.imu_sample_from_imu(imu, 5.0)
    np.testing.assert_allclose(T.rotation @ sample.angular_velocity, twist[3:], atol=1e-12)
    np.testing.assert_allclose(T.rotation @ sample.specific_force + STANDARD_GRAVITY, acc[:3],
                               atol=1e-12)  # fmt: skip
    imu.angular_velocity_covariance[0] = -1.0
    with pytest.raises(c.UndecodableMessage, match="no angular_velocity"):
        c.imu_sample_from_imu(imu, 5.0)


def test_joint_states_are_reordered_by_name(ros, sawyer):
    m, c = ros[0], ros[1]
    names = tuple(sawyer.joint_names)
    q = np.arange(len(names)) * 0.1
    order = np.random.default_rng(0).permutation(len(names))
    shuffled = [names[i] for i in order] + ["gripper_finger"]  # a joint the arm does not have
    msg = joint_message(m, shuffled, [*q[order], 9.0], [*(-q[order]), 9.0], [*(2 * q[order]), 9])
    state = c.joint_state_from_message(msg, names, 3.0, 3.001)
    assert state.names == names and (state.stamp, state.arrival) == (3.0, 3.001)
    np.testing.assert_array_equal(state.q, q)
    np.testing.assert_array_equal(state.dq, -q)
    np.testing.assert_array_equal(state.effort, 2 * q)
    back = c.message_from_joint_state(state, m.Time(3, 0))
    assert tuple(back.name) == names and back.position == list(q) and back.effort == list(2 * q)
    assert c.joint_state_from_message(joint_message(m, names, q), names, 0.0).effort is None


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda n, q: (n[:-1], q[:-1]), "names 6 joints"),  # a joint missing
        (lambda n, q: ((*n[:-1], n[0]), q), "is named"),  # a name twice
        (lambda n, q: ((*n[:-1], "elbow"), q), "is named 'elbow'"),  # a wrong name
        (lambda n, q: (n, q[:-1]), "q has shape (6,)"),  # arrays shorter than the names
        (lambda n, q: (n, [np.nan, *q[1:]]), "non-finite q[0]"),
    ],
)
def test_bad_joint_states_pass_through_to_the_safety_stage(ros, sawyer, edit, words, caplog):
    """What cannot be reordered is passed on as received, and the safety stage says why it
    refuses it."""
    m, c = ros[0], ros[1]
    names = tuple(sawyer.joint_names)
    q = list(sawyer.neutral())
    stage = SafetyStage(sawyer, 0.01, False)
    good = c.joint_state_from_message(joint_message(m, names, q), names, 1.0)
    assert stage.accept_arm(good) is good
    bad_names, bad_q = edit(names, q)
    msg = joint_message(m, bad_names, bad_q, [0.0] * len(bad_names))
    with caplog.at_level("WARNING", logger="swell.runtime.safety"):
        assert stage.accept_arm(c.joint_state_from_message(msg, names, 1.01)) is good
    assert stage.counts["bad_arm_message"] == 1
    assert words in caplog.text


def test_commands_to_float64_multi_array_and_back(ros):
    c = ros[1]
    v, tau = np.array([0.1, -0.2, 0.3]), np.array([5.0, -6.0, 7.0])
    msg = c.command_message(Command(joint_velocity=v), torque_level=False)
    assert msg.data == v.tolist() and msg.layout.dim == []
    np.testing.assert_array_equal(c.command_from_message(msg, False, 3).joint_velocity, v)
    msg = c.command_message(Command(joint_velocity=v, joint_torque=tau), torque_level=True)
    assert msg.data == tau.tolist()
    np.testing.assert_array_equal(c.command_from_message(msg, True, 3).joint_torque, tau)
    with pytest.raises(c.UndecodableMessage, match="3 values for an arm of 7"):
        c.command_from_message(msg, True, 7)
    with pytest.raises(c.UndecodableMessage, match="no joint_torque"):
        c.command_message(Command(joint_velocity=v), torque_level=True)


# ---------------------------------------------------------------- two processes
LOOP = dict(scenario="ch4_unconstrained", method="peec_L10", rate=50.0, seconds=3.0)


def _offline(delay_steps: int) -> float:
    """The mean tracking error (mm) of the in-process simulated runtime on a fake clock, which
    is the offline loop tick for tick (``tests/test_runtime.py``), with the plant's command
    delayed ``delay_steps`` periods."""
    from dataclasses import replace

    from swell.runtime.sim import build_sim
    from swell.sim.scenario import load_scenario

    scenario = replace(load_scenario(LOOP["scenario"]), plant_delay_steps=delay_steps)
    rig = build_sim(scenario, FakeClock(), method=LOOP["method"], rate=LOOP["rate"],
                    seconds=LOOP["seconds"])  # fmt: skip
    rig.runtime().run(LOOP["seconds"])
    return 1e3 * rig.world.mean_error(rig.scenario.skip)


@pytest.mark.slow
def test_two_processes_close_the_loop_like_the_offline_run(ros, tmp_path):
    """``swell simnode`` publishes the simulated base pose and joint states and applies the
    commands; ``swell serve --ros2`` runs PEEC on them and publishes the commands, over the
    loopback interface on a domain of its own.

    Tolerance. When every state reached the controller before its tick and every command reached
    the simulator before the next (no repeated read on the controller's side, no tick on a held
    command on the simulator's), the run is the offline run tick for tick, nearly: doubles cross
    the wire exactly, yet such runs differ from the offline one (and from each other) in the
    mean error: 1.2e-6 to 2.0e-6 relative in the five runs that failed the earlier bound of 1e-6
    on 2026-12-16. Some timing the late-tick counts do not see still reaches the result, most
    likely which of the simulator's state samples (250 received for 150 ticks) the grid feed
    interpolates between. The bound is 1e-5, far below what late ticks cost (0.12-0.16 mm with
    3-4 of them, below). On this shared 2-core machine a process is sometimes descheduled for
    longer than the margins (about 0.4 period for a state, 0.6 for a command: the simulator's
    lead); each such tick is a tick of delay (the forecaster still gets every sample:
    ``CatchUpForecaster``). Bound: the departure from the offline error is at most the departure
    a one-period command delay at every tick causes (offline, delay_steps = 1). Measured here at
    50 Hz for 3 s: offline 0.0988 mm, delayed 1.49 mm; loopback 0.0988 mm with no late tick,
    0.12-0.16 mm with 3-4 (an arm that does not move: about 40 mm). With more than 10% of the
    ticks late (a heavily loaded machine) only the closed loop is checked
    (under 4 mm: 1.78 mm measured with 60 of 150 late)."""
    env = {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg",
           "CYCLONEDDS_URI": LOOPBACK_ONLY}  # fmt: skip
    cli = [sys.executable, "-c", "from swell.cli import main; main()"]
    common = [LOOP["scenario"], "--method", LOOP["method"], "--rate", str(LOOP["rate"]),
              "--seconds", str(LOOP["seconds"]), "--domain", str(domain()),
              "--timeout", "240"]  # fmt: skip
    sim_json, stats = tmp_path / "sim.json", tmp_path / "serve.json"
    sim = subprocess.Popen([*cli, "simnode", *common, "--json", str(sim_json)], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        # a descheduled process on a loaded machine must not stop the loop: the stale-data
        # stop has its own tests (tests/test_runtime_safety.py)
        serve = subprocess.run([*cli, "serve", *common, "--ros2", "--stats", str(stats),
                                "--stale-ms", "1000"],
                               env=env, capture_output=True, text=True, timeout=600)  # fmt: skip
        sim_out, sim_err = sim.communicate(timeout=300)
    finally:
        if sim.poll() is None:
            sim.kill()
    assert serve.returncode == 0, serve.stdout + serve.stderr
    assert sim.returncode == 0, sim_out + sim_err
    report, result = json.loads(sim_json.read_text()), json.loads(stats.read_text())
    ticks = int(LOOP["rate"] * LOOP["seconds"])
    assert report["grid_ticks"] == ticks - 1, report  # ticks 0 .. ticks - 1
    assert report["commands_refused"] == 0, sim_err  # its log says why it refused
    # most commands arrived in time: 116 of 150 measured with the other core kept busy (the
    # test suite's other worker); the closed loop itself is checked last
    assert report["commands_applied"] >= 0.5 * ticks, report
    assert result["safety"]["stale_arm"] == 0 and result["safety"]["bad_arm_message"] == 0
    ros2 = result["ros2"]
    late = report["ticks_held"] + ros2["arm"]["repeats"] + ros2["base"]["repeats"]
    loopback, offline, delayed = report["mean_position_error_mm"], _offline(0), _offline(1)
    print(f"loopback {loopback:.4f} mm, offline {offline:.4f} mm, delayed {delayed:.4f} mm, "
          f"late ticks {late}")  # fmt: skip
    if late == 0:
        assert loopback == pytest.approx(offline, rel=1e-5)
    if late <= 0.1 * ticks:  # the odd late tick: within a one-period delay's cost
        assert abs(loopback - offline) <= delayed - offline
    # however loaded the machine (60 of 150 ticks late measured under load: 1.78 mm), the loop
    # closed: an arm that does not move is about 40 mm off
    assert loopback < 4.0
