"""What the ROS 2 interfaces are configured with: topics, frame ids, QoS, the DDS domain.

Pure Python (no DDS import), so the CLI can check its options before the DDS binding loads.

QoS. A profile is a reliability and a history depth (keep-last); durability is volatile, as in
ROS 2's default and sensor-data profiles. DDS matches a reader with a writer only if the reader
asks no more than the writer offers: a *best-effort* reader matches every writer, a *reliable*
reader only reliable writers. Hence the defaults: subscriptions best effort (they match any
publisher, and the runtime only wants the newest sample), the command publisher reliable (it
matches any subscriber; ros2_control's forward command controllers subscribe reliably, with the
system-default QoS). Profiles are written ``RELIABILITY[:DEPTH]``, e.g. ``best_effort:5``,
``reliable:10``.

Topic names follow the ROS 2 rules for fully qualified names (``/a/b_c``: tokens of letters,
digits and underscores, not starting with a digit); a relative name is taken in the root
namespace. Substitutions (``~``, ``{node}``) and namespaces are not supported.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from swell.errors import InvalidArgumentError

VELOCITY_COMMAND_TOPIC = "/forward_velocity_controller/commands"
EFFORT_COMMAND_TOPIC = "/forward_effort_controller/commands"
RELIABILITIES = ("reliable", "best_effort")
MAX_DOMAIN_ID = 232  # the largest id the DDS default port mapping allows (RTPS 9.6.1.1)

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass(frozen=True)
class QosProfile:
    """A subscription's or publication's QoS (module docstring).

    Attributes:
        reliability: ``"reliable"`` or ``"best_effort"``.
        depth: the keep-last history depth (>= 1).
    """

    reliability: str = "best_effort"
    depth: int = 5

    def __post_init__(self) -> None:
        if self.reliability not in RELIABILITIES:
            raise InvalidArgumentError(
                f"QoS reliability must be one of {', '.join(RELIABILITIES)}, got "
                f"{self.reliability!r}",
                "reliability",
            )
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 1:
            raise InvalidArgumentError(
                f"QoS history depth must be an integer >= 1, got {self.depth!r}", "depth"
            )

    @classmethod
    def parse(cls, text: str, option: str = "--qos") -> QosProfile:
        """``RELIABILITY[:DEPTH]`` (``reliable:10``, ``best_effort``; a hyphen for the
        underscore is accepted) as a profile; the depth defaults to 5 (best effort) or 10
        (reliable), the depths of ROS 2's sensor-data and default profiles."""
        name, _, depth = text.strip().partition(":")
        name = name.strip().lower().replace("-", "_")
        if name not in RELIABILITIES:
            raise InvalidArgumentError(
                f"{option}: {text!r} is not RELIABILITY[:DEPTH] with RELIABILITY one of "
                f"{', '.join(RELIABILITIES)}",
                option,
            )
        if not depth:
            return cls(name, 10 if name == "reliable" else 5)
        try:
            value = int(depth)
        except ValueError:
            value = 0  # refused below
        if value < 1:
            raise InvalidArgumentError(
                f"{option}: the depth in {text!r} is not an integer >= 1", option
            )
        return cls(name, value)

    def __str__(self) -> str:
        return f"{self.reliability}:{self.depth}"


def topic_name(name: str, what: str = "topic") -> str:
    """``name`` as a fully qualified ROS 2 topic name (module docstring), or
    ``InvalidArgumentError`` saying which rule it breaks."""
    text = name.strip()
    full = text if text.startswith("/") else "/" + text
    tokens = full[1:].split("/")
    for token in tokens:
        if not _TOKEN.match(token):
            raise InvalidArgumentError(
                f"{what} {name!r} is not a ROS 2 topic name: each part between slashes must be "
                f"letters, digits and underscores, not starting with a digit (got {token!r})",
                what,
            )
    return full


def dds_topic(name: str) -> str:
    """The DDS topic of ROS 2 topic ``name``: ``rt`` + the fully qualified name
    (``/joint_states`` -> ``rt/joint_states``), the mapping every DDS-based ROS 2 middleware
    uses for topics."""
    return "rt" + topic_name(name)


@dataclass(frozen=True)
class Ros2Config:
    """The ROS 2 side of a run.

    Attributes:
        domain: the DDS domain id (``ROS_DOMAIN_ID``), 0..232.
        base_topic: ``geometry_msgs/PoseStamped``, the pose of the base in ``world_frame``
            (None: no pose stream).
        imu_topic: ``sensor_msgs/Imu`` of an IMU at the base origin, axes of ``base_frame``
            (None: no IMU).
        joint_topic: ``sensor_msgs/JointState`` of the arm.
        command_topic: ``std_msgs/Float64MultiArray`` to a ros2_control forward command
            controller (None: the velocity or the effort controller's default topic).
        world_frame: the frame id base poses are given in (received poses in another frame
            are refused; "" accepts any).
        base_frame: the frame id of the IMU (the base frame); "" accepts any.
        qos: the subscriptions' profile.
        command_qos: the command publisher's profile.
    """

    domain: int = 0
    base_topic: str | None = "/base_pose"
    imu_topic: str | None = None
    joint_topic: str = "/joint_states"
    command_topic: str | None = None
    world_frame: str = "world"
    base_frame: str = "base_link"
    qos: QosProfile = field(default_factory=QosProfile)
    command_qos: QosProfile = field(default_factory=lambda: QosProfile("reliable", 10))

    def __post_init__(self) -> None:
        domain = self.domain
        if (
            isinstance(domain, bool)
            or not isinstance(domain, int)
            or not (0 <= domain <= MAX_DOMAIN_ID)
        ):
            raise InvalidArgumentError(
                f"the DDS domain id must be an integer in 0..{MAX_DOMAIN_ID}, got {domain!r}",
                "domain",
            )
        for name in ("base_topic", "imu_topic", "joint_topic", "command_topic"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, topic_name(value, name.replace("_", " ")))
        if self.base_topic is None:
            raise InvalidArgumentError(
                "an IMU alone gives no base position: give the pose topic too (the two are "
                "fused by the base state estimator)",
                "base_topic",
            )

    def commands(self, torque_level: bool) -> str:
        """The command topic: the one given, else the forward effort (torque level) or velocity
        controller's."""
        if self.command_topic is not None:
            return self.command_topic
        return EFFORT_COMMAND_TOPIC if torque_level else VELOCITY_COMMAND_TOPIC
