"""Recording a run: every input and output of the runtime, timestamped, in a ROS 2 bag (MCAP
storage), written without slowing the loop (``swell serve --record DIR``).

What is recorded, and how, is ``swell.runtime.bag_format``. How: ``Recorder.attach(runtime)``
puts a recording decorator around the runtime's base source, arm interface, reference source
and controller (``runtime.py`` is not changed). Each decorator passes every call through and
keeps a copy of what passed:

- base source: each new base sample from the run's start (a read returning the sample read
  before is not new; the runtime's priming read, off the clock before the run, is only in the
  priming step's inputs: a source may restamp its data when the run starts, the simulator
  does, and the topic would then hold a sample from another time line), and
  each IMU reading if the source offers them: a source with ``add_imu_listener(callback)``
  calls ``callback(reading)`` from any thread for every reading, where ``reading`` has
  ``stamp`` (runtime clock, s), ``angular_velocity`` (rad/s) and ``linear_acceleration``
  (specific force, m/s^2) in the base frame, and ``orientation`` (x, y, z, w) or None
  (``ImuReading`` is one);
- arm interface: each new joint state (from the run's start, likewise); each command, after
  the arm has been sent it (so the recording adds nothing to the input-to-command latency),
  with its status;
- controller: each ``step``'s inputs (after the safety stage accepted them: what the
  controller saw) and output, and each ``reset``. The runtime's priming step (off the clock,
  before the run) is recorded too, so replay repeats the controller's life call for call.
- reference source: the run time tau it was last asked for (it goes with the step).

Not slowing the loop. On the loop's thread a decorator only copies arrays (``snapshot``) and
appends to a queue (``RecordingStats.hot_path`` measures it every tick, with the controller's
own cost beside it). Encoding (CDR, rosbags' typestore) and writing happen in the loop's idle
time, on the loop's own thread: the runtime's clock is decorated too (``RecordingClock``), and
its ``sleep_until(deadline)`` first writes queued messages while the deadline is more than a
quarter period away (``IDLE_MARGIN``; it starts no message later), then sleeps as before. A
late tick thus shows as jitter, honestly measured, and nothing competes with the loop for the
interpreter. Why not a writer thread: it was tried, and measured (500 Hz, loaded 2-core
machine): a thread holding the interpreter's lock while the loop wakes, or preempted by the OS
while holding it, stalled the loop; the controller and arm parts' p99 rose from under 0.5 ms to
3-4 ms, even with a writer that worked only after the tick's command and a 0.1 ms switch
interval. A loop with no idle time leaves the queue growing: past ``BACKLOG_LIMIT`` items
messages are written whatever the loop is doing (memory stays bounded, the loop pays), and
``RecordingStats.backlog_max`` says so.

Ending. ``close`` (or leaving the ``with`` block, also on an exception) writes what is queued
and closes the bag (the MCAP footer and ``metadata.yaml``). Ctrl-C during a run stops it at a
tick boundary (the runtime's handler), so the bag is closed after it; a second Ctrl-C during
``close`` still closes the bag, leaving out what was not yet written.

``DIR/swell.json`` holds what replay needs (the clock map, the arm, the metadata given: for
``swell serve``, the scenario's TOML text, method, rate and duration) and, after ``close``, the
recording's figures and the run's summary.
"""

from __future__ import annotations

import collections
import datetime
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swell.errors import InvalidArgumentError, RecordingError
from swell.runtime import bag_format as fmt
from swell.runtime.stats import LogHistogram

logger = logging.getLogger(__name__)

FORMAT = "swell-recording"
VERSION = 1
METADATA_FILE = "swell.json"
IDLE_MARGIN = 0.25
"""No message is started less than this fraction of the period before a deadline."""
BACKLOG_LIMIT = 20_000
"""Queued items beyond which messages are written whatever the loop is doing."""


@dataclass(frozen=True)
class ImuReading:
    """One IMU reading as a base source offers it to ``add_imu_listener`` callbacks.

    Attributes:
        stamp: measurement time (runtime clock, s).
        angular_velocity: (3,) rad/s, base frame.
        linear_acceleration: (3,) specific force, m/s^2, base frame.
        orientation: (x, y, z, w) of the base in the world, or None.
    """

    stamp: float
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray
    orientation: np.ndarray | None = None


@dataclass
class RecordingStats:
    """What recording cost and wrote.

    Attributes:
        hot_path: per tick, the time the decorators spent on the loop's thread (s).
        controller: per step, the controller's own ``step`` time (s), the yardstick.
        writing: per sleep of the loop, the time spent encoding and writing in it (s).
        backlog_max: the most messages queued at once (at the end of a tick).
        messages: messages written, per topic.
        failed: messages that could not be encoded (``first_failure`` says why).
    """

    hot_path: LogHistogram
    controller: LogHistogram
    writing: LogHistogram
    backlog_max: int = 0
    messages: dict | None = None
    failed: int = 0
    first_failure: str | None = None

    def as_dict(self) -> dict:
        hot, ctrl = self.hot_path.summary(1e6), self.controller.summary(1e6)
        ratio = None
        if hot["p50"] is not None and ctrl["p50"]:
            ratio = hot["p50"] / ctrl["p50"]
        return {
            "hot_path_us": hot,
            "controller_us": ctrl,
            "writing_us": self.writing.summary(1e6),
            "hot_path_over_controller_p50": ratio,
            "backlog_max": self.backlog_max,
            "messages": dict(self.messages or {}),
            "failed": self.failed,
            "first_failure": self.first_failure,
        }


class Recorder:
    """Records a runtime's run into ``directory`` (module docstring).

    Args:
        directory: the bag's directory; it must not exist (a recording is never overwritten).
        metadata: what replay needs to rebuild the controller (``swell.runtime.replay``), stored
            in ``swell.json`` under ``controller``.
        command_topic: where the commands go (default: the ros2_control forward velocity or
            effort controller's topic).
    """

    def __init__(
        self, directory: str | Path, metadata: dict | None = None, command_topic: str | None = None
    ) -> None:
        self.directory = Path(directory)
        if self.directory.exists():
            raise RecordingError(
                f"{self.directory} exists: a recording goes into a new directory (it is never "
                "overwritten)",
                str(self.directory),
            )
        self.metadata = dict(metadata or {})
        self.command_topic = command_topic
        self.stats = RecordingStats(LogHistogram(), LogHistogram(), LogHistogram())
        self._queue: collections.deque = collections.deque()
        self._closing = False
        self._attached = False
        self._fatal: BaseException | None = None
        self._closed = False
        self._last_ns = 0  # the newest bag time written
        self._tick_cost = 0.0
        self.started = False
        self.steps = 0
        self.resets = 0
        self.tau = float("nan")
        self.pending_step = -1

    # ------------------------------------------------------------------ set-up
    def attach(self, runtime, metadata: dict | None = None) -> None:
        """Put the recording decorators around ``runtime``'s parts and open the bag (with
        ``metadata``, if given, as the controller's metadata). Call it once, before
        ``runtime.run``."""
        if self._attached:
            raise InvalidArgumentError("this recorder is already attached: use a new one")
        if metadata is not None:
            self.metadata = dict(metadata)
        self.clock = runtime.clock
        self.period = float(runtime.period)
        self.torque_level = bool(runtime.arm.torque_level)
        self.joint_names = tuple(runtime.arm.joint_names)
        if self.command_topic is None:
            self.command_topic = (
                fmt.EFFORT_COMMAND_TOPIC if self.torque_level else fmt.VELOCITY_COMMAND_TOPIC
            )
        self.clock_map = fmt.ClockMap(self.clock.now(), time.time_ns())
        has_imu = callable(getattr(runtime.base, "add_imu_listener", None))
        self._open_bag(has_imu)
        self._write_metadata(runtime, has_imu)
        from swell.runtime.recording_decorators import (
            RecordingArm,
            RecordingBase,
            RecordingClock,
            RecordingController,
            RecordingReference,
        )

        runtime.base = RecordingBase(runtime.base, self)
        runtime.arm = RecordingArm(runtime.arm, self)
        runtime.reference = RecordingReference(runtime.reference, self)
        runtime.controller = RecordingController(runtime.controller, self)
        if has_imu:
            runtime.base.inner.add_imu_listener(self.imu)
        runtime.clock = RecordingClock(runtime.clock, self)
        self._attached = True

    def _open_bag(self, has_imu: bool) -> None:
        store = fmt.typestore()  # first: a clear error if rosbags is missing
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        try:
            writer = Writer(self.directory, version=9, storage_plugin=StoragePlugin.MCAP)
            writer.open()
        except (WriterError, OSError) as exc:
            raise RecordingError(
                f"cannot create the recording {self.directory}: {exc}", str(self.directory)
            ) from None
        topics = {
            "pose": (fmt.POSE_TOPIC, fmt.POSE_MSG),
            "joints": (fmt.JOINT_TOPIC, fmt.JOINT_MSG),
            "command": (self.command_topic, fmt.ARRAY_MSG),
            "status": (fmt.STATUS_TOPIC, fmt.STATUS_MSG),
            "input": (fmt.INPUT_TOPIC, fmt.ARRAY_MSG),
            "output": (fmt.OUTPUT_TOPIC, fmt.ARRAY_MSG),
        }
        if has_imu:
            topics["imu"] = (fmt.IMU_TOPIC, fmt.IMU_MSG)
        self._connections = {
            key: writer.add_connection(topic, msgtype, typestore=store)
            for key, (topic, msgtype) in topics.items()
        }
        self.topics = {key: topic for key, (topic, _) in topics.items()}
        self._writer = writer
        self.stats.messages = dict.fromkeys(topics, 0)

    def _write_metadata(self, runtime, has_imu: bool) -> None:
        from swell import __version__

        self._meta = {
            "format": FORMAT,
            "version": VERSION,
            "swell_version": __version__,
            "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "bag": "ROS 2 bag (rosbag2 metadata version 9, MCAP storage) in this directory",
            "topics": self.topics,
            "imu": has_imu,
            "period_s": self.period,
            "rate_hz": 1.0 / self.period,
            "horizon": int(runtime.horizon),
            "torque_level": self.torque_level,
            "joint_names": list(self.joint_names),
            "clock": {"origin": self.clock_map.origin, "epoch_ns": self.clock_map.epoch_ns},
            "controller": self.metadata,
        }
        self._save_metadata()

    def _save_metadata(self) -> None:
        path = self.directory / METADATA_FILE
        path.write_text(json.dumps(self._meta, indent=2) + "\n")

    # ------------------------------------------------------------------ the hot path
    def push(self, key: str, payload: tuple) -> None:
        """Queue what becomes one or two messages (``key``: what it is), timed now (the
        runtime clock; made a bag time when written). Any thread (a deque's append is
        atomic)."""
        self._queue.append((self.clock.now(), key, payload))

    def imu(self, reading) -> None:
        """An ``add_imu_listener`` callback: record one IMU reading (any thread)."""
        if self._closing or self._fatal is not None:
            return
        orientation = getattr(reading, "orientation", None)
        self.push(
            "imu",
            (
                float(reading.stamp),
                np.array(reading.angular_velocity, dtype=float),
                np.array(reading.linear_acceleration, dtype=float),
                None if orientation is None else np.array(orientation, dtype=float),
            ),
        )

    def tick_cost(self, seconds: float) -> None:
        self._tick_cost += seconds

    def tick_ended(self) -> None:
        """The tick has sent its command: account its recording cost and the backlog."""
        self.stats.hot_path.add(self._tick_cost)
        self._tick_cost = 0.0
        n = len(self._queue)
        if n > self.stats.backlog_max:
            self.stats.backlog_max = n

    @property
    def streaming(self) -> bool:
        """Whether base samples and joint states go on their topics: from the run's start
        (module docstring) while recording."""
        return self.started and not self._closing and self._fatal is None

    @property
    def recording(self) -> bool:
        """False once closed or after writing failed (the decorators then only pass calls
        through)."""
        return not self._closing and self._fatal is None

    # ------------------------------------------------------------------ writing (idle time)
    def write_until(self, deadline: float) -> None:
        """Write queued messages while ``deadline`` (runtime clock) is more than
        ``IDLE_MARGIN`` periods away, or while the backlog is past ``BACKLOG_LIMIT``. A writing
        failure stops the recording (kept, raised by ``close``), not the run."""
        if not self.recording:
            return
        clock, queue = self.clock, self._queue
        limit = deadline - IDLE_MARGIN * self.period
        t0 = time.perf_counter()
        try:
            while queue and (clock.now() < limit or len(queue) > BACKLOG_LIMIT):
                self._write_item(*queue.popleft())
        except Exception as exc:  # noqa: BLE001 - kept and raised by close(): a full disk must
            # not stop the arm's loop; the bag is closed by close() with what was written
            self._fatal = exc
            queue.clear()
            logger.error(
                "recording: writing failed (%s: %s); recording stopped", type(exc).__name__, exc
            )
        self.stats.writing.add(time.perf_counter() - t0)

    def _write_item(self, t: float, key: str, payload: tuple) -> None:
        """Write the message(s) of one queued item at bag time ``t`` (strictly after the last
        one written: the bag's order is the queue's)."""
        ns = max(self.clock_map.ns(t), self._last_ns + 1)
        ns_stamp = self.clock_map.ns
        if key == "pose":
            stamp, H = payload
            self._write(ns, "pose", lambda: fmt.pose_message(ns_stamp(stamp), H[:3, :3], H[:3, 3]))
        elif key == "joints":
            stamp, names, q, dq, effort = payload
            self._write(
                ns, "joints", lambda: fmt.joint_message(ns_stamp(stamp), names, q, dq, effort)
            )
        elif key == "imu":
            stamp, w, a, o = payload
            self._write(ns, "imu", lambda: fmt.imu_message(ns_stamp(stamp), w, a, o))
        elif key == "sent":
            values, status = payload
            self._write(ns, "command", lambda: fmt.command_message(values, self.torque_level))
            self._write(ns + 1, "status", lambda: fmt.status_message(*status))
        elif key == "step":
            inputs, outputs = payload
            self._write(ns, "input", lambda: fmt.array_message(*fmt.encode(inputs)))
            self._write(ns + 1, "output", lambda: fmt.array_message(*fmt.encode(outputs)))
        else:  # a bug: the keys are this module's
            raise RecordingError(f"no topic for {key!r}")

    def _write(self, ns: int, topic: str, build) -> None:
        """Build, serialise and write one message at bag time ``ns``; one that cannot be
        encoded is counted and left out."""
        self._last_ns = ns
        try:
            msg = build()
        except RecordingError as exc:
            self.stats.failed += 1
            if self.stats.first_failure is None:
                self.stats.first_failure = str(exc)
                logger.error("recording: %s (the message is left out)", exc)
            return
        data = fmt.typestore().serialize_cdr(msg, msg.__msgtype__)
        self._writer.write(self._connections[topic], ns, data)
        self.stats.messages[topic] += 1

    # ------------------------------------------------------------------ ending
    def close(self, run: dict | None = None) -> dict:
        """Write what is queued, close the bag, add the recording's figures (and ``run``, the
        run's summary) to ``swell.json``; the figures (``RecordingStats.as_dict``).
        ``RecordingError`` if writing failed or messages could not be encoded (the bag holds
        the rest and is valid)."""
        if not self._attached or self._closed:
            raise InvalidArgumentError("close() on a recorder that is not recording")
        self._closed = self._closing = True  # nothing more is queued (IMU callbacks included)
        try:
            while self._queue and self._fatal is None:
                self._write_item(*self._queue.popleft())
        except Exception as exc:  # noqa: BLE001 - reported below, after the bag is closed
            self._fatal = exc
        finally:
            self._queue.clear()
            try:
                self._writer.close()
            except Exception as exc:  # noqa: BLE001 - reported below
                self._fatal = self._fatal or exc
        figures = self.stats.as_dict()
        self._meta["recording"] = figures
        if run is not None:
            self._meta["run"] = run
        self._save_metadata()
        if self._fatal is not None:
            raise RecordingError(
                f"writing the recording failed ({type(self._fatal).__name__}: {self._fatal}); "
                f"{self.directory} holds what was written before",
                str(self.directory),
            ) from self._fatal
        if self.stats.failed:
            raise RecordingError(
                f"{self.stats.failed} message(s) could not be recorded, the first: "
                f"{self.stats.first_failure}",
                str(self.directory),
            )
        return figures

    def __enter__(self) -> Recorder:
        return self

    def close_after_error(self) -> None:
        """Close after the run raised: as ``close``, a failure of the recording only logged
        (the run's error is the one to raise)."""
        if not self._attached or self._closed:
            return
        try:
            self.close()
        except RecordingError as err:
            logger.error("recording: %s", err)

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            if self._attached and not self._closed:
                self.close()
        else:
            self.close_after_error()
