"""ROS 2 without a ROS installation: the runtime's arm and base over DDS, and swell's simulator
as a ROS 2 robot.

- ``config``: topics, frame ids, QoS profiles, the DDS domain (no DDS import);
- ``messages``: the ROS 2 messages as DDS types (``PoseStamped``, ``Imu``, ``JointState``,
  ``Float64MultiArray``);
- ``convert``: messages to and from the runtime's data (``BaseSample``, ``JointState``,
  ``Command``);
- ``transport``: the DDS participant, subscriptions that keep the newest sample, QoS, the ROS
  clock bridge;
- ``adapters``: ``Ros2Arm`` (an ``ArmInterface``) and ``Ros2BaseSource`` (a ``BaseSource``);
- ``rig``: a scenario's controller wired to them (``swell serve SCENARIO --ros2``);
- ``simnode``: swell's simulator publishing and obeying as a robot (``swell simnode``).

Why Cyclone DDS (``cyclonedds``, the Eclipse Cyclone DDS Python binding). ROS 2 nodes talk
through an RMW layer; all the default and tier-1 ones (Fast DDS, the default of Humble and
Jazzy; Cyclone DDS; Connext) are DDS implementations speaking the standard RTPS wire protocol,
so any DDS participant that uses ROS 2's topic names (``rt/...``), type names
(``pkg::msg::dds_::Name_``) and CDR encoding is a peer of every node on those RMWs, with no ROS
package installed. The binding is on PyPI with wheels that bundle the C library (``pip install
cyclonedds``), defines types as Python dataclasses (``IdlStruct``), and delivers samples to a
listener on its own receive thread.

Why not zenoh (``eclipse-zenoh`` for ``rmw_zenoh``). ``rmw_zenoh`` (ROS 2 Jazzy and later, not
the default RMW) maps a topic to the key expression ``<domain>/<topic>/<type>/<type hash>``,
which embeds the RIHS01 hash of the message's type description, carries sequence numbers,
timestamps and the publisher's GID in per-sample attachments, and announces every node,
publisher and subscription through liveliness tokens under ``@ros2_lv/...``; discovery goes
through a zenoh router (``rmw_zenohd``) the robot must run. A Python peer would reimplement
that graph protocol and the type hashing, to reach only the nodes that opted into rmw_zenoh; a
DDS peer reaches the default installation. (A robot on rmw_zenoh can be bridged with
``zenoh-bridge-ros2dds``.)

What was tested: two swell processes over the loopback interface (``tests/test_runtime_ros2.py``:
the simulator node and ``swell serve --ros2``), and every message's bytes against ``rosbags``'
ROS 2 CDR serializer. No ROS 2 node is available here: against a real robot it is untested.

Importing this package does not import ``cyclonedds``; the modules that need it raise
``MissingExtraError`` (``pip install 'swell[ros]'``) when it is absent.
"""

from __future__ import annotations

from swell.runtime.ros2._extra import MissingExtraError, require_cyclonedds
from swell.runtime.ros2.config import QosProfile, Ros2Config

__all__ = ["MissingExtraError", "QosProfile", "Ros2Config", "require_cyclonedds"]
