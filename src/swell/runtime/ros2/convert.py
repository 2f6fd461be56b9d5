"""Between ROS 2 messages (``swell.runtime.ros2.messages``) and the runtime's data
(``swell.runtime.interfaces``), both ways. Pure functions: no DDS, no clock.

Stamps. ``builtin_interfaces/Time`` is (sec, nanosec) on the ROS clock (the system clock, Unix
epoch); the runtime's stamps are seconds on its own clock. The adapters convert a stamp once, on
receipt (``swell.runtime.ros2.transport.TimeBase``), and the functions here take and give the
runtime-clock seconds they are handed.

Poses. ``PoseStamped`` is the pose of the base in ``header.frame_id``: ``T_world_base`` with
the quaternion (x, y, z, w), swell's and Pinocchio's order. A non-finite pose is passed through
as given (its rotation NaN), so the safety stage refuses it under ``bad_base_message``; a
quaternion that cannot be a rotation (norm 0, or off unit by more than ``QUATERNION_TOLERANCE``)
is undecodable; one within the tolerance is normalised.

Joint states. A ``JointState`` lists joints by name, in the publisher's order, and may list
more joints than the arm has (a gripper's, say). If it names every joint of the arm exactly once
and its arrays are as long as its names (velocity and effort may be empty), the arm's joints
are taken out by name, in the model's order; an empty velocity or effort array stays empty
(velocity) or becomes None (effort). Otherwise (a joint missing, a name twice, arrays of
another length) the message is passed through as received, names and arrays unchanged, so the
safety stage can say what is wrong (count, names, shapes) and refuse it.

Commands. ``Float64MultiArray.data`` holds one value per joint in the controller's joint order,
joint velocities (rad/s) for a forward velocity controller or torques (N m) for a forward effort
controller; the layout is left empty, as ros2_control's forward command controllers expect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from swell.control.acceleration import BaseMotionMeasurement
from swell.control.base import Command
from swell.errors import SwellError
from swell.gravity import STANDARD_GRAVITY
from swell.runtime.interfaces import BaseSample, JointState
from swell.runtime.ros2 import messages as msg

QUATERNION_TOLERANCE = 1e-3
"""Largest | |q| - 1 | accepted (and normalised away): float32 round-off is ~1e-7."""


class UndecodableMessage(SwellError, ValueError):
    """A message that cannot be turned into runtime data (the adapter logs and drops it).

    Attributes:
        topic: the ROS 2 topic it came on ("" if not known).
    """

    def __init__(self, message: str, topic: str = "") -> None:
        super().__init__(message)
        self.topic = topic


# ---------------------------------------------------------------- time
def time_to_seconds(stamp: msg.Time) -> float:
    """``builtin_interfaces/Time`` as seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def seconds_to_time(t: float) -> msg.Time:
    """Seconds as ``builtin_interfaces/Time`` (nanosec in [0, 1e9), rounded to the nanosecond;
    before the epoch, sec < 0)."""
    if not math.isfinite(t):
        raise UndecodableMessage(f"cannot stamp a message at t = {t}")
    ns = round(t * 1e9)
    sec, nanosec = divmod(ns, 1_000_000_000)
    if not -(2**31) <= sec < 2**31:
        raise UndecodableMessage(f"t = {t} s does not fit builtin_interfaces/Time (int32 sec)")
    return msg.Time(int(sec), int(nanosec))


# ---------------------------------------------------------------- base pose
def unit_quaternion(q: msg.Quaternion) -> np.ndarray:
    """A ``geometry_msgs/Quaternion`` as a unit (x, y, z, w) array (module docstring: NaN
    passed through, non-rotations undecodable)."""
    xyzw = np.array([q.x, q.y, q.z, q.w], dtype=float)
    if not np.isfinite(xyzw).all():
        return xyzw
    norm = float(np.linalg.norm(xyzw))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise UndecodableMessage(
            f"quaternion (x, y, z, w) = {xyzw.tolist()} has norm {norm:.6g}: not a rotation "
            f"(accepted: within {QUATERNION_TOLERANCE:g} of 1)"
        )
    return xyzw / norm


def rotation_of(xyzw: np.ndarray) -> np.ndarray:
    """R (3, 3) of a unit quaternion (x, y, z, w); all NaN if it is not finite."""
    if not np.isfinite(xyzw).all():
        return np.full((3, 3), np.nan)
    x, y, z, w = xyzw
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


def quaternion_of(rotation: np.ndarray) -> msg.Quaternion:
    """A rotation matrix as a ``geometry_msgs/Quaternion`` (unit, w >= 0)."""
    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return msg.Quaternion(float(x), float(y), float(z), float(w))


def base_sample_from_pose(
    pose: msg.PoseStamped, stamp: float, arrival: float | None = None
) -> BaseSample:
    """A ``PoseStamped`` (the base in the world frame) as a ``BaseSample`` stamped ``stamp``
    (runtime clock): pose only, twist and acceleration not known."""
    p = pose.pose.position
    xyzw = unit_quaternion(pose.pose.orientation)
    T_world_base = pin.SE3(rotation_of(xyzw), np.array([p.x, p.y, p.z], dtype=float))
    return BaseSample(float(stamp), BaseMotionMeasurement(T_world_base), xyzw, arrival)


def pose_from_base(T_world_base: pin.SE3, stamp: msg.Time, frame_id: str) -> msg.PoseStamped:
    """``T_world_base`` as a ``PoseStamped`` in ``frame_id`` (the world frame's id)."""
    t = T_world_base.translation
    return msg.PoseStamped(
        msg.Header(stamp, frame_id),
        msg.Pose(msg.Point(float(t[0]), float(t[1]), float(t[2])),
                 quaternion_of(T_world_base.rotation)),
    )  # fmt: skip


# ---------------------------------------------------------------- IMU
@dataclass(frozen=True)
class ImuSample:
    """One IMU reading, base-frame axes.

    Attributes:
        stamp: measurement time (runtime clock, s).
        angular_velocity: omega_B (3,) rad/s.
        specific_force: f_B = R^T (a_world - g_world) (3,) m/s^2 (``linear_acceleration``).
        quaternion: the IMU's attitude estimate (x, y, z, w), or None when not given
            (``orientation_covariance[0] == -1``).
        arrival: when it arrived (runtime clock, s), or None.
    """

    stamp: float
    angular_velocity: np.ndarray
    specific_force: np.ndarray
    quaternion: np.ndarray | None = None
    arrival: float | None = None


def imu_sample_from_imu(imu: msg.Imu, stamp: float, arrival: float | None = None) -> ImuSample:
    """An ``Imu`` message as an ``ImuSample`` stamped ``stamp`` (runtime clock); an angular
    velocity or acceleration marked not given (covariance[0] == -1) is undecodable: the
    estimator needs both."""
    for name in ("angular_velocity", "linear_acceleration"):
        if getattr(imu, f"{name}_covariance")[0] == -1:
            raise UndecodableMessage(f"the IMU message has no {name} (covariance[0] = -1)")
    w, a, o = imu.angular_velocity, imu.linear_acceleration, imu.orientation
    quaternion = None
    if imu.orientation_covariance[0] != -1:
        quaternion = np.array([o.x, o.y, o.z, o.w], dtype=float)
    return ImuSample(
        float(stamp), np.array([w.x, w.y, w.z], dtype=float),
        np.array([a.x, a.y, a.z], dtype=float), quaternion, arrival,
    )  # fmt: skip


def imu_from_measurement(
    measurement: BaseMotionMeasurement,
    stamp: msg.Time,
    frame_id: str,
    gravity_world: np.ndarray = STANDARD_GRAVITY,
) -> msg.Imu:
    """What an ideal IMU at the base origin reads for ``measurement`` (twist and acceleration
    given): omega_B = R^T omega_world, f_B = R^T (a_world - g_world) (the strapdown model of
    ``swell.motion.imu``), and the attitude; covariances zero (not known)."""
    if measurement.twist_world is None or measurement.acceleration_world is None:
        raise UndecodableMessage("an IMU message needs the base twist and acceleration")
    R = measurement.T_world_base.rotation
    w = R.T @ np.asarray(measurement.twist_world[3:], dtype=float)
    f = R.T @ (np.asarray(measurement.acceleration_world[:3], dtype=float) - gravity_world)
    return msg.Imu(
        msg.Header(stamp, frame_id), quaternion_of(R), [0.0] * 9,
        msg.Vector3(*map(float, w)), [0.0] * 9, msg.Vector3(*map(float, f)), [0.0] * 9,
    )  # fmt: skip


# ---------------------------------------------------------------- joint states
def joint_state_from_message(
    message: msg.JointState,
    joint_names: tuple[str, ...],
    stamp: float,
    arrival: float | None = None,
) -> JointState:
    """A ``sensor_msgs/JointState`` as the runtime's ``JointState`` of the arm with
    ``joint_names``, stamped ``stamp`` (runtime clock); reordered by name, or passed through
    (module docstring)."""
    names = tuple(message.name)
    q = np.array(message.position, dtype=float)
    dq = np.array(message.velocity, dtype=float)
    effort = np.array(message.effort, dtype=float)
    n = len(names)
    index = {name: i for i, name in enumerate(names)}
    reorderable = (
        len(index) == n
        and all(name in index for name in joint_names)
        and q.shape == (n,)
        and dq.shape in ((n,), (0,))
        and effort.shape in ((n,), (0,))
    )
    if not reorderable:
        return JointState(float(stamp), names, q, dq, effort if effort.size else None, arrival)
    order = np.array([index[name] for name in joint_names], dtype=int)
    return JointState(
        float(stamp), tuple(joint_names), q[order], dq[order] if dq.size else dq,
        effort[order] if effort.size else None, arrival,
    )  # fmt: skip


def message_from_joint_state(state: JointState, stamp: msg.Time) -> msg.JointState:
    """The runtime's ``JointState`` as a ``sensor_msgs/JointState`` (header frame id empty, as
    joint_state_broadcaster publishes)."""
    effort = [] if state.effort is None else [float(v) for v in state.effort]
    return msg.JointState(
        msg.Header(stamp, ""), list(state.names), [float(v) for v in state.q],
        [float(v) for v in state.dq], effort,
    )  # fmt: skip


# ---------------------------------------------------------------- commands
def command_message(command: Command, torque_level: bool) -> msg.Float64MultiArray:
    """The command's joint torques (``torque_level``) or joint velocities as the
    ``Float64MultiArray`` a forward effort or velocity controller takes."""
    values = command.joint_torque if torque_level else command.joint_velocity
    if values is None:
        kind = "joint_torque" if torque_level else "joint_velocity"
        raise UndecodableMessage(f"the command has no {kind} to send")
    return msg.Float64MultiArray(msg.MultiArrayLayout(), [float(v) for v in values])


def command_from_message(
    message: msg.Float64MultiArray, torque_level: bool, nv: int, status: str = "received"
) -> Command:
    """A ``Float64MultiArray`` of ``nv`` joint velocities (or torques) as a ``Command``; another
    length, or a non-finite value, is undecodable (the receiver keeps its last command)."""
    data = np.array(message.data, dtype=float)
    if data.shape != (nv,):
        raise UndecodableMessage(f"a command of {data.size} values for an arm of {nv} joints")
    bad = np.flatnonzero(~np.isfinite(data))
    if bad.size:
        raise UndecodableMessage(f"non-finite command value [{bad[0]}] ({data[bad[0]]})")
    if torque_level:
        return Command(joint_velocity=np.zeros(nv), joint_torque=data, status=status)
    return Command(joint_velocity=data, status=status)
