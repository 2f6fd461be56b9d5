"""The other end of a ROS 2 run: swell's simulator as a ROS 2 robot (``swell simnode``).

A ``SimNode`` publishes what a robot on a moving base publishes, from the simulated world of
``swell.runtime.sim`` (``build_sim``: the scenario's plant, base motion, base sensing and start,
as the offline loop builds them): the measured base pose (``geometry_msgs/PoseStamped``), the
joint states (``sensor_msgs/JointState``, joint velocities and, at torque level, the applied
torques as efforts) and optionally an ideal IMU at the base origin (``sensor_msgs/Imu``); and it
applies the commands it receives (``std_msgs/Float64MultiArray`` on the forward velocity or
effort controller's topic), as a ros2_control forward command controller does: the newest
command is held until the next.

Timeline, on the simulation's grid against the wall clock (period dt = 1 / rate):

1. *discovery*: wait until a subscriber matches the pose and joint-state writers and a
   publisher matches the command reader (a controller is up), so no sample is lost;
2. *warm-up*: the scenario's ``warmup`` (n_w ticks, one per dt): the base moves, the arm stands
   at its start, the measured base pose is published each tick (what the offline loop feeds its
   forecaster before control starts);
3. *tick 0*: the state at the start of control is published, and the world waits for the first
   command (a controller that started after its own warm-up);
4. *control*: tick k (k >= 1) at r + (k - ``lead``) dt, r the first command's arrival: the plant
   is stepped from k - 1 to k with the newest command received (``SimWorld.sync``), and the
   state at k is published, stamped with tick k's time.

Why a lead. The controller started its clock on tick 0's data and answered it c0 later (at r),
so its tick k is near r - c0 + k dt. The world's tick k then comes lead dt - c0 before the
controller's: its state arrives in time for the controller's tick k, whose command arrives
before the world's tick k + 1 if the controller answers within (1 - lead) dt. Then the loop
is the offline loop, tick for tick (each step driven by the command computed from the state at
its start), whatever phase the two processes would otherwise have. The lead (default 0.4)
balances the two margins, about lead dt - c0 for a state and (1 - lead) dt for a command,
while keeping the data's age at the controller's tick, about lead dt - c0, under half a
period, so an online forecaster that rounds the age to whole periods
(``swell.runtime.forecasting``) sees age 0, as offline. A state published late (a descheduled
process) is read a tick late, and a command that arrives late leaves the plant running one more
step on the held command (``ticks_held``), as a real arm would: then the run departs from the
offline one.

Only scenarios that sense the base by pose (``[sensor] kind = "pose"``, no scripted faults) are
served: the warm-up republishes the sensor's measurements, which only the pose sensor can give
again. Torque commands reach the plant as torques alone (``joint_acceleration`` is not in a
``Float64MultiArray``): the plants of the Chapter 6 virtual-joint scenarios need it.
"""

from __future__ import annotations

import logging
import math

from swell.errors import InvalidArgumentError, ScenarioError
from swell.runtime.clock import Clock
from swell.runtime.interfaces import JointState
from swell.runtime.ros2 import messages as msg
from swell.runtime.ros2.config import Ros2Config
from swell.runtime.ros2.convert import (
    UndecodableMessage,
    command_from_message,
    imu_from_measurement,
    message_from_joint_state,
    pose_from_base,
    seconds_to_time,
)
from swell.runtime.ros2.transport import DdsNode
from swell.runtime.sim import SimRig
from swell.sim.scenario import Scenario
from swell.sim.sensor import BaseSensor

logger = logging.getLogger(__name__)

MIN_IMU_WARMUP = 10
"""Warm-up ticks the simulator node needs before tick 0 when it publishes an IMU: the other
end's estimator (``swell.estimate.ImuFusion``) gives its first estimate a few samples in, and
the node then waits at tick 0 for a command computed from one."""


def check_servable(scenario: Scenario) -> None:
    """``ScenarioError`` unless ``scenario`` senses the base by pose without scripted faults
    (module docstring): cheap, before the rig is built."""
    sensor = scenario.sensor
    kind = sensor.get("kind", "pose")
    if kind != "pose" or sensor.get("faults"):
        what = f'kind = "{kind}"' + (" with scripted faults" if sensor.get("faults") else "")
        raise ScenarioError(
            f"the simulator node serves scenarios that sense the base by pose ([sensor] kind = "
            f'"pose", no faults): the warm-up re-publishes the measurements; {scenario.name!r} '
            f"has {what}",
            "sensor.kind",
        )


class SimNode:
    """A simulated rig (``build_sim``) as a ROS 2 robot (module docstring).

    Args:
        rig: the simulated rig; its clock is the node's.
        node: the DDS participant.
        config: topics, frame ids, QoS; poses are published in ``world_frame``, the IMU in
            ``base_frame``.
        imu: publish an ideal IMU on ``config.imu_topic`` too.
        lead: the fraction of a period the world's ticks precede the controller's (module
            docstring), in (0, 1).
    """

    def __init__(
        self, rig: SimRig, node: DdsNode, config: Ros2Config, imu: bool = False, lead: float = 0.4
    ) -> None:
        if not 0 < lead < 1:
            raise InvalidArgumentError(f"lead must be in (0, 1) periods, got {lead}", "lead")
        world = rig.world
        if type(world.sensing) is not BaseSensor:
            raise ScenarioError(
                f"the simulator node serves scenarios that sense the base by pose "
                f'([sensor] kind = "pose", no faults); {rig.scenario.name!r} senses it with '
                f"{type(world.sensing).__name__}",
                "sensor.kind",
            )
        if imu and config.imu_topic is None:
            raise ScenarioError("an IMU needs an IMU topic", "imu_topic")
        if imu and world.first < MIN_IMU_WARMUP:
            raise ScenarioError(
                f"with an IMU the controller's estimator needs a warm-up of at least "
                f"{MIN_IMU_WARMUP} ticks before its first estimate; {rig.scenario.name!r} "
                f"({rig.method.name}) has {world.first}: the two ends would wait on each other",
                "warmup",
            )
        self.rig, self.node, self.config = rig, node, config
        self.clock: Clock = rig.clock
        self.world = world
        self.dt = world.dt
        torque = rig.arm.torque_level
        qos = config.command_qos  # reliable writers match every subscriber
        self.pose_writer = node.publisher(config.base_topic, msg.PoseStamped, qos)
        self.joint_writer = node.publisher(config.joint_topic, msg.JointState, qos)
        self.imu_writer = node.publisher(config.imu_topic, msg.Imu, qos) if imu else None
        self.commands, self.command_reader = node.subscribe(
            config.commands(torque), msg.Float64MultiArray, config.qos
        )
        self.warmup_steps = int(world.first)
        self.lead = float(lead)
        self.published = 0
        self.commands_applied = 0
        self.commands_refused = 0
        self.first_command_wait: float | None = None
        self._seen = 0

    # ------------------------------------------------------------------ publishing
    def _stamp(self, t: float) -> msg.Time:
        return seconds_to_time(self.node.time_base.to_ros(t))

    def _publish_base(self, measurement, t: float, quaternion) -> None:
        stamp = self._stamp(t)
        pose = pose_from_base(measurement.T_world_base, stamp, self.config.world_frame)
        pose.pose.orientation = msg.Quaternion(*map(float, quaternion))  # the sensor's sign
        self.pose_writer.write(pose)
        if self.imu_writer is not None:
            self.imu_writer.write(imu_from_measurement(measurement, stamp, self.config.base_frame))

    def _publish_state(self) -> None:
        """The arm and the base at the world's current tick."""
        state = self.rig.arm.read()
        self.joint_writer.write(message_from_joint_state(state, self._stamp(state.stamp)))
        sample = self.rig.base.read()
        self._publish_base(sample.measurement, sample.stamp, sample.attitude())
        self.published += 1

    def _take_command(self) -> bool:
        """Apply the newest command if one arrived since the last; True if one did."""
        newest = self.commands.newest
        if newest is None or newest.number == self._seen:
            return False
        self._seen = newest.number
        try:
            command = command_from_message(
                newest.message, self.rig.arm.torque_level, self.world.robot.nv
            )
        except UndecodableMessage as exc:
            self.commands_refused += 1
            log = logger.warning if self.commands_refused == 1 else logger.debug
            log("simulator node: refused a command on %s: %s", self.commands.topic, exc)
            return False
        self.world.send(command)
        self.commands_applied += 1
        return True

    # ------------------------------------------------------------------ the run
    def wait_for_controller(self, timeout: float) -> None:
        """Step 1: until the writers and the command reader have matched a peer."""
        self.node.wait_for(
            lambda: (
                bool(self.pose_writer.get_matched_subscriptions())
                and bool(self.joint_writer.get_matched_subscriptions())
                and bool(self.command_reader.get_matched_publications())
            ),
            timeout,
            f"no controller subscribed to {self.config.base_topic} and "
            f"{self.config.joint_topic} and published on {self.commands.topic}",
        )

    def run(self, discovery_timeout: float = 30.0, command_timeout: float = 30.0) -> dict:
        """Steps 1-4 of the module docstring; the report (``report``)."""
        clock, dt, world = self.clock, self.dt, self.world
        self.wait_for_controller(discovery_timeout)
        n_warm = self.warmup_steps
        latency = self.rig.base.latency_steps
        start = clock.now() + dt
        for j in range(n_warm):  # step 2: the warm-up's measured base, the arm at rest
            t = start + j * dt
            clock.sleep_until(t)
            self.joint_writer.write(self._warmup_joint_state(t))
            sensing = world.sensing
            self._publish_base(sensing.measure(j), t - latency * dt, sensing.quaternion(j))
        tick0 = start + n_warm * dt
        clock.sleep_until(tick0)
        self.rig.base.start(tick0)  # step 3: tick 0, then the first command
        before = self.commands.received
        self._publish_state()
        waited_from = clock.now()
        self.node.wait_for(
            lambda: self.commands.received > before, command_timeout,
            f"no command arrived on {self.commands.topic}",
        )  # fmt: skip
        first = self.commands.newest.arrival
        self.first_command_wait = first - waited_from
        t0 = first - self.lead * dt
        self.rig.base.start(t0)  # step 4: the grid from the first command on
        self._take_command()
        for k in range(1, world.steps):  # the ticks a runtime runs in `seconds`: 0 .. steps - 1
            clock.sleep_until(t0 + k * dt)
            self._take_command()
            self._publish_state()
        return self.report()

    def _warmup_joint_state(self, t: float) -> msg.JointState:
        plant = self.world.plant
        state = JointState(t, self.rig.arm.joint_names, plant.q.copy(), plant.dq.copy())
        return message_from_joint_state(state, self._stamp(t))

    def report(self) -> dict:
        """What the run did: the tracking error (as ``swell serve --sim`` reports it), the grid
        ticks reached, the ticks the plant ran on a held command (no new command in time), the
        commands applied and refused, and the wait for the first command (s)."""
        world = self.world
        mean = world.mean_error(self.rig.scenario.skip)
        return {
            "scenario": self.rig.scenario.name,
            "method": self.rig.method.name,
            "rate_hz": 1.0 / self.dt,
            "mean_position_error_mm": 1e3 * mean if math.isfinite(mean) else None,
            "grid_ticks": world.k,
            "ticks_held": world.ticks_held,
            "published": self.published,
            "commands_applied": self.commands_applied,
            "commands_refused": self.commands_refused,
            "first_command_wait_s": self.first_command_wait,
            "warmup_ticks": self.warmup_steps,
        }
