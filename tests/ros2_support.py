"""What the ROS 2 test files share: DDS confined to the loopback interface, a domain of its
own per run, the modules (skipped without cyclonedds), a JointState builder."""

from __future__ import annotations

import os

import pytest

LOOPBACK_ONLY = (
    "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name='lo'/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery><Peers>"
    "<Peer address='127.0.0.1'/></Peers><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>30</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>"
)


def domain() -> int:
    """A DDS domain of its own for each test run (no crosstalk with other runs here)."""
    return 100 + os.getpid() % 100


def ros_modules():
    """The ROS 2 modules (the test skipped without cyclonedds), DDS confined to the loopback:
    messages, convert, adapters, transport."""
    pytest.importorskip("cyclonedds")
    os.environ.setdefault("CYCLONEDDS_URI", LOOPBACK_ONLY)
    from swell.runtime.ros2 import adapters, convert, messages, transport

    return messages, convert, adapters, transport


def joint_message(m, names, q, dq=None, effort=()):
    """A ``sensor_msgs/JointState`` (``m``: the messages module)."""
    dq = [0.0] * len(names) if dq is None else dq
    return m.JointState(m.Header(), list(names), list(q), list(dq), list(effort))
