"""Reader for ROS 1 and ROS 2 bags (via ``rosbags``): ``sensor_msgs/Imu`` and
``geometry_msgs/PoseStamped`` topics."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError
from swell.motion.imu import ImuSeries
from swell.motion.io._common import clean_samples, fill_gaps
from swell.motion.trajectory import BaseTrajectory
from swell.motion.validation import DuplicatePolicy, GapPolicy, check_rate_units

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
) -> ImuSeries | BaseTrajectory:
    """Read a ``sensor_msgs/Imu`` (-> :class:`ImuSeries`) or ``geometry_msgs/PoseStamped``
    (-> :class:`BaseTrajectory`) topic from a ROS 1 ``.bag`` or ROS 2 bag directory.

    ``topic=None`` picks the only Imu/PoseStamped topic and raises, listing them, if there are
    several or none. Times come from the message headers (``stamp="header"``) or the bag record
    times (``"bag"``), in seconds from the first message. An Imu whose
    ``orientation_covariance[0] == -1`` has no orientation (ROS convention).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if stamp not in ("header", "bag"):
        raise InvalidArgumentError(f"stamp must be 'header' or 'bag', got {stamp!r}", name="stamp")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or directory")
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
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
        times, values, has_orientation = [], [], []
        for conn, bag_time, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            st = msg.header.stamp
            times.append(st.sec + st.nanosec * 1e-9 if stamp == "header" else bag_time * 1e-9)
            if msgtype == IMU_MSG:
                o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
                has_orientation.append(float(msg.orientation_covariance[0]) != -1.0)
                values.append([w.x, w.y, w.z, a.x, a.y, a.z, o.x, o.y, o.z, o.w])
            else:
                p, o = msg.pose.position, msg.pose.orientation
                values.append([p.x, p.y, p.z, o.x, o.y, o.z, o.w])
    if len(times) < 2:
        raise MotionDataError(
            f"{path}: topic {topic!r} has {len(times)} message(s); need >= 2",
            source=f"{path}:{topic}",
        )
    t_raw = np.asarray(times, dtype=float)
    vals = np.asarray(values, dtype=float)
    rows = np.arange(1, t_raw.size + 1)  # message numbers
    t = t_raw - t_raw[0]
    policies: list[dict] = []
    source = f"{path}:{topic}"
    names = (
        ["wx", "wy", "wz", "fx", "fy", "fz", "qx", "qy", "qz", "qw"]
        if msgtype == IMU_MSG
        else ["x", "y", "z", "qx", "qy", "qz", "qw"]
    )
    t, vals, rows = clean_samples(t, vals, names, rows, source, policies, "error", duplicates)
    meta_base = {
        "source": source,
        "format": "rosbag",
        "topic": topic,
        "msgtype": msgtype,
        "stamp": stamp,
        "t0_epoch_s": float(t_raw[0]),
        "note": "locations in errors are message numbers on the topic",
    }
    if msgtype == IMU_MSG:
        check_rate_units(vals[:, 0:3].ravel(), "rad/s", "angular_velocity")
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
