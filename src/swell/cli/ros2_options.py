"""The ROS 2 options ``swell serve --ros2`` and ``swell simnode`` share, and the
``Ros2Config`` they make (``swell.runtime.ros2.config``)."""

from __future__ import annotations

import os

import typer

from swell.errors import InvalidArgumentError


def domain_option():
    return typer.Option(
        None, "--domain", help="DDS domain id (ROS_DOMAIN_ID); default: $ROS_DOMAIN_ID or 0"
    )


def base_topic_option():
    return typer.Option(
        "/base_pose", "--base-topic", help="geometry_msgs/PoseStamped of the base in the world"
    )


def imu_topic_option(help_text: str):
    return typer.Option(None, "--imu-topic", help=help_text)


def joint_topic_option():
    return typer.Option("/joint_states", "--joint-topic", help="sensor_msgs/JointState")


def command_topic_option():
    return typer.Option(
        None,
        "--command-topic",
        help="std_msgs/Float64MultiArray commands; default: "
        "/forward_velocity_controller/commands (velocity) or "
        "/forward_effort_controller/commands (torque)",
    )


def world_frame_option():
    return typer.Option(
        "world", "--world-frame", help="frame id of base poses ('' accepts any when reading)"
    )


def base_frame_option():
    return typer.Option(
        "base_link", "--base-frame", help="frame id of the IMU ('' accepts any when reading)"
    )


def qos_option():
    return typer.Option(
        "best_effort:5", "--qos", help="subscriptions' QoS, RELIABILITY[:DEPTH] "
        "(reliable | best_effort)"
    )  # fmt: skip


def command_qos_option():
    return typer.Option("reliable:10", "--command-qos", help="publishers' QoS, RELIABILITY[:DEPTH]")


def ros2_config(domain, base_topic, imu_topic, joint_topic, command_topic, world_frame,
                base_frame, qos, command_qos):  # fmt: skip
    """The ``Ros2Config`` of the options (``InvalidArgumentError`` naming a bad one)."""
    from swell.runtime.ros2.config import QosProfile, Ros2Config

    if domain is None:
        text = os.environ.get("ROS_DOMAIN_ID", "").strip() or "0"
        try:
            domain = int(text)
        except ValueError:
            raise InvalidArgumentError(
                f"ROS_DOMAIN_ID={text!r} is not an integer domain id", "ROS_DOMAIN_ID"
            ) from None
    return Ros2Config(
        domain=domain,
        base_topic=base_topic,
        imu_topic=imu_topic,
        joint_topic=joint_topic,
        command_topic=command_topic,
        world_frame=world_frame,
        base_frame=base_frame,
        qos=QosProfile.parse(qos, "--qos"),
        command_qos=QosProfile.parse(command_qos, "--command-qos"),
    )
