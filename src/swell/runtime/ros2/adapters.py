"""The runtime's arm and base over ROS 2: ``Ros2Arm`` (an ``ArmInterface``) and
``Ros2BaseSource`` (a ``BaseSource``).

Both read what ``swell.runtime.ros2.transport.Subscription`` keeps: the newest sample, its
stamp already on the runtime clock, its arrival. Decoding (``swell.runtime.ros2.convert``)
happens in ``read``, once per new sample, on the runtime's thread.

What is refused here, and what is left to the safety stage. The adapters pass the data through
as faithfully as they can, so the safety stage (``swell.runtime.safety``) judges it and stops the
arm: joint names, counts and shapes, non-finite values and stamps that go backwards reach it
unchanged. Refused here, with a warning on ``swell.runtime.ros2.adapters`` (the first of each
kind; later ones at debug level) and a count in ``report()``, are only messages that cannot be
turned into runtime data at all: a quaternion that is not a rotation, a pose in another frame
than the configured world frame, an IMU message in another frame or without its rates, an IMU
sample the estimator cannot take. ``read`` then returns the last good data (same stamp:
neither new nor refused for the safety stage), so refusals that persist end in its stale-data
stop.

Base from pose and IMU. With a pose topic only, a sample is the newest pose (twist and
acceleration not known: controllers that need them raise, and the safety stage stops the arm);
every pose received is decoded, and the last ``HISTORY`` are kept for ``since``: a forecaster
that must see every sample (``swell.runtime.ros2.rig.CatchUpForecaster``) gets the ones that
arrived between two ticks, or late for one.
With an IMU topic too, every IMU sample and pose fix is fed in arrival order to the base state
estimator (``swell.estimate.ImuFusion``, IMU at the base origin with the base frame's axes) and
a sample is its estimate at the newest IMU sample: pose, twist and acceleration.
"""

from __future__ import annotations

import collections
import dataclasses
import logging

import numpy as np

from swell.control.acceleration import BaseMotionMeasurement
from swell.control.base import Command
from swell.errors import InvalidArgumentError, NotReadyError
from swell.runtime.interfaces import BaseSample, JointState
from swell.runtime.ros2 import messages as msg
from swell.runtime.ros2.config import Ros2Config
from swell.runtime.ros2.convert import (
    UndecodableMessage,
    base_sample_from_pose,
    command_message,
    imu_sample_from_imu,
    joint_state_from_message,
)
from swell.runtime.ros2.transport import DdsNode, Received, Subscription

logger = logging.getLogger(__name__)

IMU_QUEUE = 4096
"""IMU samples kept between two reads (4 s at 1 kHz): the runtime drains them every tick."""
HISTORY = 64
"""Decoded base samples kept for ``Ros2BaseSource.since`` (and pose samples queued between two
reads)."""


class _Refusals:
    """Counts refusals by kind; logs the first of each kind as a warning."""

    def __init__(self, who: str) -> None:
        self.who = who
        self.counts: dict[str, int] = {}

    def __call__(self, kind: str, topic: str, why: str) -> None:
        n = self.counts.get(kind, 0) + 1
        self.counts[kind] = n
        log = logger.warning if n == 1 else logger.debug
        log("%s: refused a message on %s (%s, %d so far): %s", self.who, topic, kind, n, why)


class _ReadCounts:
    """Reads, and repeats: reads that found the same sample (number) as the read before (at
    one read per tick: the ticks whose data came late, or not at all); from ``start`` on."""

    reads = 0
    repeats = 0
    _last_read: int | None = None

    def start(self, t0: float) -> None:
        """The run starts (the runtime calls this): the read counts start from zero."""
        self.reads, self.repeats, self._last_read = 0, 0, None

    def _count(self, number: int | None) -> None:
        self.reads += 1
        if self._last_read is not None and number == self._last_read:
            self.repeats += 1
        self._last_read = number


class Ros2Arm(_ReadCounts):
    """The arm over ROS 2: ``sensor_msgs/JointState`` in, ``std_msgs/Float64MultiArray`` out
    (module docstring).

    Args:
        states: the joint-state subscription.
        writer: the command writer (``write(Float64MultiArray)``).
        joint_names: the model's joints, in command order.
        torque_level: True to send torques (a forward effort controller), False velocities.
    """

    def __init__(self, states: Subscription, writer, joint_names, torque_level: bool) -> None:
        self.states = states
        self.writer = writer
        self.joint_names = tuple(joint_names)
        self.torque_level = bool(torque_level)
        self.sent = 0
        self._seen = 0  # the number of the newest sample decoded
        self._state: JointState | None = None

    @classmethod
    def connect(cls, node: DdsNode, config: Ros2Config, joint_names, torque_level: bool,
                timeout: float = 30.0, peers: tuple = ()) -> Ros2Arm:  # fmt: skip
        """Subscribe to ``config.joint_topic``; wait until it (and the ``peers`` readers) have
        matched a publisher (``NoDataError`` after ``timeout`` s); then publish on
        ``config.commands(torque_level)``. Commands thus start only once the robot is seen,
        and a peer that waits for the command subscription to match (the simulator node) knows
        its data will be received."""
        states, reader = node.subscribe(config.joint_topic, msg.JointState, config.qos)
        readers = (reader, *peers)
        node.wait_for(
            lambda: all(r.get_matched_publications() for r in readers), timeout,
            f"no publisher matched {config.joint_topic} and {config.base_topic} (QoS "
            f"{config.qos})",
        )  # fmt: skip
        writer = node.publisher(
            config.commands(torque_level), msg.Float64MultiArray, config.command_qos
        )
        return cls(states, writer, joint_names, torque_level)

    def read(self) -> JointState | None:
        newest = self.states.newest
        self._count(None if newest is None else newest.number)
        if newest is not None and newest.number != self._seen:
            self._seen = newest.number
            self._state = joint_state_from_message(
                newest.message, self.joint_names, newest.stamp, newest.arrival
            )
        return self._state

    def send(self, command: Command) -> None:
        self.writer.write(command_message(command, self.torque_level))
        self.sent += 1

    def report(self) -> dict:
        """Counts: samples received and undecodable, commands sent, reads and repeats (reads
        with no new sample: at one read per tick, the ticks the data came late or not at all).
        Nothing is refused here: every joint state goes on to the safety stage."""
        return {"received": self.states.received, "undecodable": self.states.undecodable,
                "sent": self.sent, "reads": self.reads, "repeats": self.repeats}  # fmt: skip


class Ros2BaseSource(_ReadCounts):
    """The base over ROS 2: ``geometry_msgs/PoseStamped``, and optionally ``sensor_msgs/Imu``
    through the base state estimator (module docstring).

    Args:
        poses: the pose subscription (with a queue when ``imu`` is given).
        world_frame: the frame id poses must be in ("" accepts any).
        imu: the IMU subscription (with a queue), or None.
        estimator: the ``ImuFusion`` to feed (required with ``imu``).
        base_frame: the frame id IMU messages must be in ("" accepts any).
    """

    def __init__(
        self,
        poses: Subscription,
        world_frame: str = "world",
        imu: Subscription | None = None,
        estimator=None,
        base_frame: str = "base_link",
    ) -> None:
        if imu is not None and (estimator is None or poses.queue is None or imu.queue is None):
            raise InvalidArgumentError(
                "a base source with an IMU needs an estimator and queued subscriptions",
                "estimator",
            )
        self.poses, self.imu, self.estimator = poses, imu, estimator
        self.world_frame, self.base_frame = world_frame, base_frame
        self.refusals = _Refusals("ros2 base")
        self.readers: tuple = ()  # the DDS readers (``connect``)
        self._seen = 0  # the newest pose decoded, or IMU samples fused
        self._sample: BaseSample | None = None
        self._recent: collections.deque[BaseSample] = collections.deque(maxlen=HISTORY)
        self._newest_arrival: float | None = None

    @classmethod
    def connect(cls, node: DdsNode, config: Ros2Config, estimator=None):
        """Subscribe to ``config.base_topic`` (and ``config.imu_topic``, fused by ``estimator``,
        default ``ImuFusion()``)."""
        if config.imu_topic is None:
            poses, reader = node.subscribe(config.base_topic, msg.PoseStamped, config.qos,
                                           HISTORY)  # fmt: skip
            source = cls(poses, config.world_frame)
            source.readers = (reader,)
            return source
        from swell.estimate import ImuFusion

        poses, reader = node.subscribe(config.base_topic, msg.PoseStamped, config.qos, IMU_QUEUE)
        imu, imu_reader = node.subscribe(config.imu_topic, msg.Imu, config.qos, IMU_QUEUE)
        estimator = ImuFusion() if estimator is None else estimator
        source = cls(poses, config.world_frame, imu, estimator, config.base_frame)
        source.readers = (reader, imu_reader)
        return source

    def read(self) -> BaseSample | None:
        if self.imu is not None:
            return self._read_fused()
        newest = self.poses.newest
        self._count(None if newest is None else newest.number)
        if newest is None or newest.number == self._seen:
            return self._sample
        self._seen = newest.number
        queued = self.poses.drain() if self.poses.queue is not None else [newest]
        for received in queued:
            sample = self._pose(received)
            if sample is not None:  # refused: the last good sample stays the newest
                self._recent.append(sample)
                self._sample = sample
        return self._sample

    def since(self, stamp: float) -> list[BaseSample]:
        """The decoded samples (of the last ``HISTORY``, up to the newest read) stamped after
        ``stamp``, in arrival order; none with the IMU (the estimator's samples are not kept)."""
        return [sample for sample in self._recent if sample.stamp > stamp]

    def _pose(self, received: Received) -> BaseSample | None:
        pose = received.message
        frame = pose.header.frame_id
        if self.world_frame and frame != self.world_frame:
            self.refusals("frame", self.poses.topic, f"pose in frame {frame!r}, expected "
                          f"{self.world_frame!r}")  # fmt: skip
            return None
        try:
            return base_sample_from_pose(pose, received.stamp, received.arrival)
        except UndecodableMessage as exc:
            self.refusals("undecodable", self.poses.topic, str(exc))
            return None

    def _read_fused(self) -> BaseSample | None:
        arrivals = self.poses.drain() + self.imu.drain()
        arrivals.sort(key=lambda r: r.arrival)
        for received in arrivals:
            if isinstance(received.message, msg.Imu):
                self._feed_imu(received)
            else:
                self._feed_fix(received)
        fused = self.estimator.counters.imu_samples
        self._count(fused)
        if fused == self._seen:
            return self._sample
        try:
            estimate = self.estimator.estimate()
        except NotReadyError:
            return None
        measurement = BaseMotionMeasurement(
            estimate.T_world_base, np.array(estimate.twist_world),
            np.array(estimate.acceleration_world),
        )  # fmt: skip
        self._sample = BaseSample(estimate.t, measurement, estimate.quaternion,
                                  self._newest_arrival)  # fmt: skip
        self._seen = fused
        return self._sample

    def _feed_imu(self, received: Received) -> None:
        imu = received.message
        frame = imu.header.frame_id
        if self.base_frame and frame != self.base_frame:
            self.refusals("frame", self.imu.topic, f"IMU in frame {frame!r}, expected "
                          f"{self.base_frame!r}")  # fmt: skip
            return
        try:
            sample = imu_sample_from_imu(imu, received.stamp, received.arrival)
            used = self.estimator.add_imu(sample.stamp, sample.angular_velocity,
                                          sample.specific_force)  # fmt: skip
        except (UndecodableMessage, InvalidArgumentError) as exc:
            self.refusals("imu", self.imu.topic, str(exc))
            return
        if not used:
            self.refusals("imu", self.imu.topic, "non-finite IMU sample")
            return
        self._newest_arrival = received.arrival

    def _feed_fix(self, received: Received) -> None:
        sample = self._pose(received)
        if sample is None:
            return
        T = sample.measurement.T_world_base
        try:
            self.estimator.add_fix(sample.stamp, T.translation, sample.attitude())
        except InvalidArgumentError as exc:
            self.refusals("fix", self.poses.topic, str(exc))

    def report(self) -> dict:
        """As ``Ros2Arm.report`` (no commands), refusals by kind, and the IMU's and estimator's
        counts."""
        out = {"received": self.poses.received, "undecodable": self.poses.undecodable,
               "refused": dict(self.refusals.counts), "reads": self.reads,
               "repeats": self.repeats}  # fmt: skip
        if self.imu is not None:
            out["imu_received"] = self.imu.received
            out["estimator"] = dataclasses.asdict(self.estimator.counters)
        return out
