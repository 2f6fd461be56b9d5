"""The ROS 2 messages swell speaks, as DDS types: what a ROS 2 node puts on the wire.

A ROS 2 message ``pkg/msg/Name`` travels over DDS as the IDL struct ``pkg::msg::dds_::Name_``
(the ROS 2 ``.msg`` to IDL mapping of ``rosidl``), serialized as plain CDR (XCDR1, little
endian), the representation every DDS-based ROS 2 middleware uses. The structs below are the
``.msg`` definitions of ``ros2/common_interfaces`` (``std_msgs``, ``geometry_msgs``,
``sensor_msgs``) and ``ros2/rcl_interfaces`` (``builtin_interfaces/Time``), field for field and
in order; the type name is what DDS matches a writer and a reader on, so it must be exact.
``tests/test_runtime_ros2.py`` checks each struct's bytes against ``rosbags``' CDR serializer
(an independent implementation of the ROS 2 wire format) for the same message.

Only what swell uses is defined: ``builtin_interfaces/Time``, ``std_msgs/Header``,
``geometry_msgs/{Point, Quaternion, Pose, PoseStamped, Vector3}``, ``sensor_msgs/Imu``,
``sensor_msgs/JointState``, ``std_msgs/{MultiArrayDimension, MultiArrayLayout,
Float64MultiArray}``.
"""

# no `from __future__ import annotations`: cyclonedds reads the field types at run time

from dataclasses import dataclass, field

from swell.runtime.ros2._extra import require_cyclonedds

require_cyclonedds("swell's ROS 2 messages")

from cyclonedds.idl import IdlStruct  # noqa: E402 - after the check that names the extra
from cyclonedds.idl.types import array, float64, int32, sequence, uint32  # noqa: E402


def _zeros9() -> list[float]:
    return [0.0] * 9


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """``builtin_interfaces/Time``: seconds and nanoseconds since the epoch of the ROS clock."""

    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """``std_msgs/Header``: the stamp and the frame the data is in."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    """``geometry_msgs/Quaternion``, (x, y, z, w): the order swell (and Pinocchio) use."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    """``geometry_msgs/PoseStamped``: the pose of a frame in ``header.frame_id``."""

    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Imu(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    """``sensor_msgs/Imu``: attitude, angular velocity (rad/s) and linear acceleration (m/s^2,
    the specific force: gravity's reaction included, REP 145), in ``header.frame_id``'s axes;
    a covariance whose first element is -1 marks the quantity as not given."""

    header: Header = field(default_factory=Header)
    orientation: Quaternion = field(default_factory=Quaternion)
    orientation_covariance: array[float64, 9] = field(default_factory=_zeros9)
    angular_velocity: Vector3 = field(default_factory=Vector3)
    angular_velocity_covariance: array[float64, 9] = field(default_factory=_zeros9)
    linear_acceleration: Vector3 = field(default_factory=Vector3)
    linear_acceleration_covariance: array[float64, 9] = field(default_factory=_zeros9)


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """``sensor_msgs/JointState``: per named joint, position, velocity and effort (each array
    empty or as long as ``name``)."""

    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension] = field(default_factory=list)
    data_offset: uint32 = 0


@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    """``std_msgs/Float64MultiArray``: what ros2_control's forward command controllers take,
    one value per joint, in the controller's joint order."""

    layout: MultiArrayLayout = field(default_factory=MultiArrayLayout)
    data: sequence[float64] = field(default_factory=list)


ROS_TYPE_NAMES = {
    PoseStamped: "geometry_msgs/msg/PoseStamped",
    Imu: "sensor_msgs/msg/Imu",
    JointState: "sensor_msgs/msg/JointState",
    Float64MultiArray: "std_msgs/msg/Float64MultiArray",
}
"""The ROS 2 name of each top-level message type."""
