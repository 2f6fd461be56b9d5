"""DDS for the ROS 2 interfaces: one participant, subscriptions that keep the newest sample,
publishers, QoS profiles, and the bridge between the ROS clock and the runtime's.

Subscriptions. A listener on Cyclone DDS's receive thread takes every sample as it arrives,
stamps its arrival on the runtime clock, converts its header stamp to the runtime clock (once:
``TimeBase``) and keeps it as the newest (one tuple assignment, atomic under the GIL), or, for a
stream the runtime consumes whole (the IMU), appends it to a bounded queue. Nothing else runs on
the receive thread: decoding into numpy happens when the runtime reads. A sample the binding
cannot deserialize is logged (``swell.runtime.ros2.transport``) and dropped. Samples the DDS
layer marks invalid (a writer went away: no data) are skipped.

Wire details a ROS 2 node expects: topic ``rt`` + the ROS name, type ``pkg::msg::dds_::Name_``
(``swell.runtime.ros2.messages``), plain CDR (the writers ask for XCDR1), volatile durability,
keep-last history.

What is not done: the ``ros_discovery_info`` topic (rmw's node graph), so ``ros2 node list``
does not show swell, while ``ros2 topic list`` / ``echo`` / ``info`` see its topics (they read
the DDS discovery data); no type hash in the endpoints' user data (ROS 2 Iron and later only
show it in ``ros2 topic info -v``; matching is by topic and type name).
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from swell.errors import SwellError
from swell.runtime.clock import Clock
from swell.runtime.ros2._extra import require_cyclonedds
from swell.runtime.ros2.config import QosProfile, dds_topic

require_cyclonedds("ROS 2 I/O")

from cyclonedds.core import Listener  # noqa: E402 - after the check that names the extra
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.internal import InvalidSample  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.qos import Policy, Qos  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

logger = logging.getLogger(__name__)

MAX_BLOCKING = duration(milliseconds=10)
"""How long a reliable writer may block when a reader's buffer is full (keep-last writers
rarely do); a control loop cannot wait longer."""


class NoDataError(SwellError, TimeoutError):
    """Nothing arrived (or no peer appeared) on the DDS domain within a timeout."""


def dds_qos(profile: QosProfile) -> Qos:
    """The DDS QoS of ``profile`` (volatile, keep-last, XCDR1)."""
    reliability = (
        Policy.Reliability.Reliable(max_blocking_time=MAX_BLOCKING)
        if profile.reliability == "reliable"
        else Policy.Reliability.BestEffort
    )
    return Qos(
        reliability,
        Policy.History.KeepLast(profile.depth),
        Policy.Durability.Volatile,
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


class TimeBase:
    """Stamps between the ROS clock (system time since the Unix epoch) and ``clock``.

    A stamp t_ros received at runtime time n is t_ros - (wall(n) - n): the offset is read at
    each conversion (a few microseconds of spread; it follows the system clock's slewing), in
    integer nanoseconds so an epoch stamp keeps its precision."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock

    def to_runtime(self, sec: int, nanosec: int) -> tuple[float, float]:
        """(the stamp on the runtime clock, now on the runtime clock)."""
        now = self.clock.now()
        ahead_ns = sec * 1_000_000_000 + nanosec - time.time_ns()
        return now + 1e-9 * ahead_ns, now

    def to_ros(self, t: float) -> float:
        """Runtime time ``t`` as seconds on the ROS clock (for publishing stamps)."""
        return time.time_ns() * 1e-9 + (t - self.clock.now())


@dataclass(frozen=True)
class Received:
    """A sample as it arrived: the message, its header stamp on the runtime clock, the
    arrival (runtime clock), and its count on its topic (1, 2, ...)."""

    message: object
    stamp: float
    arrival: float
    number: int


class Subscription:
    """The newest sample of one topic, and optionally every sample in a bounded queue."""

    def __init__(self, topic: str, time_base: TimeBase, queue: int = 0) -> None:
        self.topic = topic
        self.time_base = time_base
        self.newest: Received | None = None
        self.queue: collections.deque[Received] | None = (
            collections.deque(maxlen=queue) if queue else None
        )
        self.received = 0
        self.undecodable = 0
        self._logged = False

    def on_data_available(self, reader: DataReader) -> None:
        """The listener (module docstring): cheap, never raises."""
        try:
            samples = reader.take(64)
        except Exception as exc:  # noqa: BLE001 - a malformed sample must not kill the receive
            # thread; logged with type and message, counted
            self.undecodable += 1
            if not self._logged:
                self._logged = True
                logger.warning("undecodable message on %s: %s: %s", self.topic,
                               type(exc).__name__, exc)  # fmt: skip
            return
        for sample in samples:
            if isinstance(sample, InvalidSample):
                continue
            header = getattr(sample, "header", None)
            if header is None:  # Float64MultiArray has no header: stamped at arrival
                now = self.time_base.clock.now()
                stamp = now
            else:
                stamp, now = self.time_base.to_runtime(header.stamp.sec, header.stamp.nanosec)
            self.received += 1
            received = Received(sample, stamp, now, self.received)
            self.newest = received
            if self.queue is not None:
                self.queue.append(received)

    def drain(self) -> list[Received]:
        """Every queued sample, oldest first, removing them."""
        out = []
        queue = self.queue
        while queue:
            out.append(queue.popleft())
        return out


class DdsNode:
    """One DDS participant in ``domain`` with the subscriptions and publishers of a swell
    process. ``close`` (or ``with``) deletes them."""

    def __init__(self, domain: int, clock: Clock) -> None:
        self.participant = DomainParticipant(domain)
        self.domain = domain
        self.time_base = TimeBase(clock)
        self._entities: list[object] = []
        self._lock = threading.Lock()

    def subscribe(
        self, ros_topic: str, message_type: type, qos: QosProfile, queue: int = 0
    ) -> tuple[Subscription, DataReader]:
        """A ``Subscription`` to ``ros_topic`` (``queue`` > 0: also keep that many samples)."""
        topic = Topic(self.participant, dds_topic(ros_topic), message_type)
        subscription = Subscription(ros_topic, self.time_base, queue)
        listener = Listener(on_data_available=subscription.on_data_available)
        reader = DataReader(self.participant, topic, qos=dds_qos(qos), listener=listener)
        with self._lock:
            self._entities += [topic, reader, listener]
        return subscription, reader

    def publisher(self, ros_topic: str, message_type: type, qos: QosProfile) -> DataWriter:
        """A writer of ``message_type`` on ``ros_topic``."""
        topic = Topic(self.participant, dds_topic(ros_topic), message_type)
        writer = DataWriter(self.participant, topic, qos=dds_qos(qos))
        with self._lock:
            self._entities += [topic, writer]
        return writer

    def wait_for(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        """Poll ``condition`` every millisecond until true, or raise ``NoDataError`` saying
        ``what`` did not happen within ``timeout`` s."""
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                raise NoDataError(f"{what} within {timeout:g} s (DDS domain {self.domain})")
            time.sleep(1e-3)

    def close(self) -> None:
        """Delete the participant and everything in it."""
        with self._lock:
            self._entities.clear()
        self.participant = None

    def __enter__(self) -> DdsNode:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
