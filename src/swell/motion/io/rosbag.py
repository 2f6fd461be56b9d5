"""Reader for ROS 1 and ROS 2 bags (via ``rosbags``): ``sensor_msgs/Imu`` and
``geometry_msgs/PoseStamped`` topics."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Literal

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError
from swell.motion.imu import ImuSeries
from swell.motion.io._common import clean_samples, fill_gaps
from swell.motion.io.plausibility import (
    Limits,
    check_magnitude,
    check_quaternions,
    check_rates,
    check_sampling,
    resolve_limits,
)
from swell.motion.trajectory import BaseTrajectory
from swell.motion.validation import DuplicatePolicy, GapPolicy

__all__ = ["IMU_MSG", "POSE_MSG", "read_rosbag"]

IMU_MSG = "sensor_msgs/msg/Imu"
POSE_MSG = "geometry_msgs/msg/PoseStamped"


def read_rosbag(
    path: str | Path,
    topic: str | None = None,
    *,
    stamp: Literal["header", "bag"] = "header",
    duplicates: DuplicatePolicy = "error",
    gaps: GapPolicy = "error",
    max_gap: float | None = None,
    rate: float | None = None,
    limits: Limits | Mapping[str, float] | None = None,
) -> ImuSeries | BaseTrajectory:
    """Read a ``sensor_msgs/Imu`` (-> :class:`ImuSeries`) or ``geometry_msgs/PoseStamped``
    (-> :class:`BaseTrajectory`) topic from a ROS 1 ``.bag`` or ROS 2 bag directory.

    ``topic=None`` picks the only Imu/PoseStamped topic and raises, listing them, if there are
    several or none. Times come from the message headers (``stamp="header"``) or the bag record
    times (``"bag"``), in seconds from the first message. An Imu whose
    ``orientation_covariance[0] == -1`` has no orientation (ROS convention).

    A path that is not a ROS bag, or a bag that cannot be read, raises
    :class:`~swell.errors.MotionDataError` naming it (and the message number where one message
    is corrupt). The samples are checked like the other readers' (rate and span, |position|,
    unit quaternions, gyro rates, |specific force|; ``limits`` overrides the limits of
    :mod:`~swell.motion.io.plausibility`).
    """
    from swell._extras import require

    require("rosbags", extra="ros", feature="reading ROS bags")
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag1 import ReaderError as Bag1ReaderError
    from rosbags.rosbag2 import ReaderError as Bag2ReaderError
    from rosbags.serde import SerdeError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if stamp not in ("header", "bag"):
        raise InvalidArgumentError(f"stamp must be 'header' or 'bag', got {stamp!r}", name="stamp")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or directory")
    lim = resolve_limits(limits)
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except (AnyReaderError, Bag1ReaderError, Bag2ReaderError, SerdeError) as exc:
        raise MotionDataError(
            f"{path}: not a readable ROS 1 bag or ROS 2 bag directory ({exc}); is this a log "
            "in another format?",
            source=str(path),
        ) from None
    except Exception as exc:  # noqa: BLE001
        # rosbags' openers raise whatever a corrupted index, header or metadata.yaml provokes
        # (UnicodeDecodeError, KeyError, struct.error, yaml errors...): each becomes a
        # MotionDataError naming the file.
        raise MotionDataError(
            f"{path}: a corrupted ROS bag ({type(exc).__name__}: {exc})", source=str(path)
        ) from None
    try:
        topic, msgtype, times, values, has_orientation = _read_topic(reader, path, topic, stamp)
    finally:
        reader.close()
    if len(times) < 2:
        raise MotionDataError(
            f"{path}: topic {topic!r} has {len(times)} message(s); need >= 2",
            source=f"{path}:{topic}",
        )
    t_raw = np.asarray(times, dtype=np.int64)  # ns since the epoch
    vals = np.asarray(values, dtype=float)
    rows = np.arange(1, t_raw.size + 1)  # message numbers
    # from the first message in integer nanoseconds: epoch seconds as float64 keep only ~0.2 us
    t = (t_raw - t_raw[0]).astype(float) * 1e-9
    policies: list[dict] = []
    source = f"{path}:{topic}"
    names = (
        ["wx", "wy", "wz", "fx", "fy", "fz", "qx", "qy", "qz", "qw"]
        if msgtype == IMU_MSG
        else ["x", "y", "z", "qx", "qy", "qz", "qw"]
    )
    if stamp == "header" and np.all(t_raw == t_raw[0]):
        raise MotionDataError(
            f"{source}: every message has the same header stamp ({t_raw[0] * 1e-9:.6g} s): the "
            "messages are not stamped; pass stamp='bag' to use the bag's record times.",
            source=source,
        )
    t, vals, rows = clean_samples(t, vals, names, rows, source, policies, "error", duplicates)
    check_sampling(t, lim, source, rows)
    meta_base = {
        "source": source,
        "format": "rosbag",
        "topic": topic,
        "msgtype": msgtype,
        "stamp": stamp,
        "t0_epoch_s": int(t_raw[0]) * 1e-9,
        "note": "locations in errors are message numbers on the topic",
    }
    if msgtype == IMU_MSG:
        check_rates(vals[:, 0:3], names[0:3], "rad/s", lim, source, t, rows)
        check_magnitude(
            vals[:, 3:6], names[3:6], "max_specific_force_m_s2", lim, source, t, rows, "m/s^2"
        )
        if all(has_orientation):
            check_quaternions(vals[:, 6:10], names[6:10], lim, source, t, rows)
    else:
        check_magnitude(vals[:, :3], names[:3], "max_abs_position_m", lim, source, t, rows)
        check_quaternions(vals[:, 3:7], names[3:7], lim, source, t, rows)
    t, vals = fill_gaps(t, vals, max_gap, gaps, rows, source, policies)
    if msgtype == IMU_MSG:
        orient = vals[:, 6:10] if all(has_orientation) else None
        return ImuSeries(
            t=t,
            angular_velocity=vals[:, :3],
            specific_force=vals[:, 3:6],
            orientation=orient,
            metadata={
                **meta_base,
                "policies": policies,
                "orientation": "from messages"
                if orient is not None
                else "absent (orientation_covariance[0] == -1)",
            },
        )
    traj = BaseTrajectory.from_poses(
        t, vals[:, :3], vals[:, 3:7], metadata={**meta_base, "policies": policies}
    )
    return traj.resample(rate) if rate is not None else traj


def _read_topic(
    reader: object, path: Path, topic: str | None, stamp: str
) -> tuple[str, str, list[int], list[list[float]], list[bool]]:
    """The chosen topic's name, message type, times (ns since the epoch), values and
    per-message orientation flag (Imu) from an open ``AnyReader``."""
    usable = [c for c in reader.connections if c.msgtype in (IMU_MSG, POSE_MSG)]
    if topic is None:
        topics = sorted({c.topic for c in usable})
        if len(topics) != 1:
            listing = sorted({(c.topic, c.msgtype) for c in reader.connections})
            raise MotionDataError(
                f"{path}: {'several' if topics else 'no'} Imu/PoseStamped topics; pass "
                f"topic=... (topics in the bag: {listing})",
                source=str(path),
            )
        topic = topics[0]
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        listing = sorted({c.topic for c in reader.connections})
        raise MotionDataError(
            f"{path}: topic {topic!r} not in the bag; topics: {listing}", source=str(path)
        )
    msgtype = conns[0].msgtype
    if msgtype not in (IMU_MSG, POSE_MSG):
        raise MotionDataError(
            f"{path}: topic {topic!r} has type {msgtype}; supported: {IMU_MSG}, {POSE_MSG}",
            source=f"{path}:{topic}",
        )
    times: list[float] = []
    values: list[list[float]] = []
    has_orientation: list[bool] = []
    number = 0
    messages = reader.messages(connections=conns)
    while True:
        number += 1
        try:
            item = next(messages, None)
            if item is None:
                break
            conn, bag_time, raw = item
            msg = reader.deserialize(raw, conn.msgtype)
            st = msg.header.stamp
            times.append(st.sec * 1_000_000_000 + st.nanosec if stamp == "header" else bag_time)
            if msgtype == IMU_MSG:
                o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
                has_orientation.append(float(msg.orientation_covariance[0]) != -1.0)
                values.append([w.x, w.y, w.z, a.x, a.y, a.z, o.x, o.y, o.z, o.w])
            else:
                p, o = msg.pose.position, msg.pose.orientation
                values.append([p.x, p.y, p.z, o.x, o.y, o.z, o.w])
        except Exception as exc:  # noqa: BLE001
            # rosbags' readers and deserializers raise whatever a corrupted chunk or message
            # provokes (struct.error, IndexError, UnicodeDecodeError, their own errors...):
            # each becomes a MotionDataError naming the file, the topic and the message number.
            raise MotionDataError(
                f"{path}: topic {topic!r}, message {number}: cannot be read "
                f"({type(exc).__name__}: {exc}); the bag is corrupted here",
                source=f"{path}:{topic}",
                row=number,
            ) from None
    return topic, msgtype, times, values, has_orientation
