"""The built-in models carry the published figures; loaders give clear errors on bad input."""

from __future__ import annotations

import numpy as np
import pytest

from swell.errors import InvalidArgumentError, RobotModelError
from swell.robots import from_file, from_urdf, load
from swell.robots.loaders import LIBRARY

# Table 6.1 and the Sawyer figures file (sawyer_description), transcribed here on purpose: the
# project must not read ../shared at run time, so the test holds the reference numbers.
SAWYER_MASSES = [5.3213, 4.505, 1.745, 2.5097, 1.1136, 1.5625, 0.3292]
SAWYER_EFFORT = [80, 80, 40, 40, 9, 9, 9]
SAWYER_VELOCITY = [1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545]
SAWYER_LOWER = [-3.0503, -3.8095, -3.0426, -3.0439, -2.9761, -2.9761, -4.7124]
SAWYER_UPPER = [3.0503, 2.2736, 3.0426, 3.0439, 2.9761, 2.9761, 4.7124]
ROBOLINK_MASSES = [0.57, 0.87, 0.12, 0.27, 0.12, 0.35]
ROBOLINK_EFFORT = [10, 20, 12, 5, 12, 5]


def test_sawyer_matches_table_6_1_and_figures():
    robot = load("sawyer")
    assert robot.nv == 7
    assert robot.moving_mass == pytest.approx(17.09, abs=0.005)
    np.testing.assert_allclose(robot.link_masses(), SAWYER_MASSES)
    # Table 6.1 rounds to one decimal
    np.testing.assert_allclose(robot.link_masses(), [5.3, 4.5, 1.7, 2.5, 1.1, 1.6, 0.3], atol=0.05)
    np.testing.assert_allclose(robot.effort_limit, SAWYER_EFFORT)
    np.testing.assert_allclose(robot.velocity_limit, SAWYER_VELOCITY)
    np.testing.assert_allclose(robot.lower, SAWYER_LOWER)
    np.testing.assert_allclose(robot.upper, SAWYER_UPPER)
    assert 0.9 < robot.reach < 1.15  # "about 1 m from the shoulder"


def test_robolink_matches_table_6_3():
    robot = load("robolink")
    np.testing.assert_allclose(robot.link_masses(), ROBOLINK_MASSES)
    np.testing.assert_allclose(robot.effort_limit, ROBOLINK_EFFORT)
    assert np.all(robot.upper - robot.lower < 2 * np.pi)  # tightly limited joints


def test_robolink_blasting_has_nine_joints_three_virtual_and_massless():
    robot = load("robolink_blasting", nozzle_offset=0.15)
    assert robot.nv == 9
    assert robot.virtual.tolist() == [False] * 6 + [True] * 3
    assert np.all(np.isinf(robot.effort_limit[6:]))
    np.testing.assert_allclose(robot.link_masses()[6:], 0.0)
    q = robot.neutral()
    offset = robot.fk(q, "nozzle").actInv(robot.fk(q)).translation
    np.testing.assert_allclose(offset, [0, 0, 0.15], atol=1e-12)  # T_nozzle_ee: along nozzle z
    # the virtual joints turn the end-effector about the virtual point without moving it
    q2 = q.copy()
    q2[6:] += 0.3
    np.testing.assert_allclose(robot.fk(q2).translation, robot.fk(q).translation, atol=1e-12)


def test_ur3_loads_from_example_robot_data():
    robot = load("ur3")
    assert robot.nv == 6
    assert robot.ee_frame == "tool0"
    assert "example-robot-data" in robot.source


def test_from_urdf_round_trip_and_custom_ee():
    robot = from_urdf(LIBRARY / "sawyer.urdf", "right_l5")
    assert robot.ee_frame == "right_l5"
    assert from_file(LIBRARY / "robolink.urdf", "link6_tool").nv == 6


@pytest.mark.parametrize("name", ["", "sawyer2", "UR3"])
def test_unknown_robot_name_is_a_clear_error(name):
    with pytest.raises(RobotModelError, match="unknown robot") as err:
        load(name)
    assert err.value.robot == name


def test_missing_and_broken_urdf(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        from_urdf(tmp_path / "nope.urdf", "ee")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(RobotModelError, match="could not parse"):
        from_urdf(bad, "a")
    with pytest.raises(RobotModelError, match="unknown robot file type"):
        from_file(tmp_path / "robot.sdf", "a")


def test_unknown_frame_is_named(sawyer):
    with pytest.raises(RobotModelError, match="no frame 'gripper'") as err:
        sawyer.fk(sawyer.neutral(), frame="gripper")
    assert err.value.robot == "sawyer"
    with pytest.raises(RobotModelError, match="no frame"):
        from_urdf(LIBRARY / "sawyer.urdf", "tool")


@pytest.mark.parametrize(
    "q, message",
    [
        (np.zeros(6), r"shape \(7,\)"),
        (np.zeros((7, 1)), r"shape \(7,\)"),
        (np.array([0, 0, np.nan, 0, 0, 0, 0.0]), r"q\[2\] is nan"),
        (np.array([0, 0, 0, 0, 0, np.inf, 0.0]), r"q\[5\] is inf"),
        ("abc", "numeric"),
    ],
)
def test_bad_configurations_are_clear_errors(sawyer, q, message):
    with pytest.raises(InvalidArgumentError, match=message) as err:
        sawyer.jacobian(q)
    assert err.value.name == "q"


def test_bad_dq_is_named(sawyer):
    with pytest.raises(InvalidArgumentError, match=r"dq\[0\] is nan"):
        sawyer.jacobian_dot(sawyer.neutral(), np.r_[np.nan, np.zeros(6)])


def test_blasting_offset_must_be_valid():
    with pytest.raises(InvalidArgumentError, match="nozzle offset"):
        load("robolink_blasting", nozzle_offset=-1.0)
    with pytest.raises(RobotModelError, match="bad options"):
        load("sawyer", nozzle_offset=0.1)


def test_ur3_uses_its_datasheet_limits_not_the_ur5_figures():
    robot = load("ur3")
    np.testing.assert_allclose(robot.effort_limit, [56, 56, 28, 12, 12, 12])
    np.testing.assert_allclose(robot.velocity_limit[:3], np.pi)


MJCF_ARM = """<mujoco model="two_link">
  <compiler angle="radian"/>
  <worldbody>
    <body name="link1" pos="0 0 0.1">
      <joint name="j1" type="hinge" axis="0 0 1" range="-2 2"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1.0"/>
      <body name="link2" pos="0.3 0 0">
        <joint name="j2" type="hinge" axis="0 1 0" range="-2 2"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.02" mass="0.5"/>
        <site name="tip" pos="0.25 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_user_mjcf_with_a_site_as_end_effector(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text(MJCF_ARM)
    robot = from_file(path, "tip")
    assert robot.nv == 2 and robot.moving_mass == pytest.approx(1.5)
    np.testing.assert_allclose(robot.lower, [-2, -2])
    np.testing.assert_allclose(robot.fk(np.zeros(2)).translation, [0.55, 0.0, 0.1], atol=1e-12)
    # bending j2 by 90 deg about y swings the 0.25 m link to point down
    np.testing.assert_allclose(
        robot.fk(np.array([0.0, np.pi / 2])).translation, [0.3, 0, -0.15], atol=1e-12
    )
