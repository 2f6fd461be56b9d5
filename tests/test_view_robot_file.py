"""``robot.json`` rebuilds a robot read from a file with locked joints (the 3-D view's robot)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from swell.errors import RobotModelError
from swell.report.view_run import robot_description, robot_from_description
from swell.robots import from_urdf
from swell.robots.custom import RobotFile
from swell.robots.loaders import example_robot_data_path

PANDA = example_robot_data_path("panda_description/urdf/panda.urdf")
FINGERS = {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.01}
HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _through_json(robot):
    return robot_from_description(json.loads(json.dumps(robot_description(robot))))


def _tcp(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.ee_frame_id].homogeneous


@pytest.mark.parametrize(
    "make",
    [
        lambda: from_urdf(PANDA, "panda_hand_tcp", "panda", locked_joints=FINGERS),
        lambda: RobotFile(PANDA, "urdf", "panda_hand_tcp", "panda", FINGERS).load(),
        lambda: RobotFile(PANDA, "urdf", "panda_hand_tcp", "panda", FINGERS).load().copy(),
    ],
    ids=["from_urdf", "robot_table", "copy"],
)
def test_a_robot_with_locked_joints_is_rebuilt_with_the_same_joints_and_kinematics(make):
    robot = make()
    assert robot.locked_joints == FINGERS
    again = _through_json(robot)
    assert again.joint_names == robot.joint_names and again.nq == 7
    assert again.locked_joints == FINGERS
    np.testing.assert_allclose(_tcp(again, HOME), _tcp(robot, HOME), atol=1e-15)


def test_a_missing_model_file_is_named(tmp_path):
    doc = robot_description(from_urdf(PANDA, "panda_hand_tcp", "panda", locked_joints=FINGERS))
    doc["model_file"] = str(tmp_path / "gone.urdf")
    doc["source"] = doc["model_file"] + " (locked: ...)"
    with pytest.raises(RobotModelError, match="gone.urdf"):
        robot_from_description(doc)
