"""Virtual end-effector plus a massless virtual ball joint (Section 6.4.2, Fig. 6.8).

For blasting, the task is a point on the surface at a fixed stand-off from the nozzle, with some
freedom in the approach angle. Appending a virtual offset along the nozzle axis and a virtual 3-DOF
ball joint there turns a 6-DOF arm into a 9-DOF redundant one. The ball joint is modelled as three
massless revolute joints about z, y and x of the virtual point (a spherical joint would need
quaternion coordinates, nq != nv). Being massless, they make the inertia matrix rank-deficient;
the dynamics handle that as in Eq. 6.23.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError
from swell.robots.model import Robot

BALL_JOINT_NAMES = ("virtual_ball_z", "virtual_ball_y", "virtual_ball_x")


def add_virtual_ball_joint(
    robot: Robot,
    offset: float = 0.1,
    limit: float = np.pi / 3,
    velocity_limit: float = 2.0,
    name: str | None = None,
) -> Robot:
    """A copy of ``robot`` with a virtual end-effector and a massless ball joint appended.

    Args:
        robot: the real arm; its end-effector frame is the nozzle outlet {6} (Fig. 6.9a).
        offset: stand-off distance (m) from {6} along its z axis to the virtual end-effector.
        limit: range of each ball-joint angle, +/- ``limit`` (rad); how far the approach angle may
            lean from the nozzle axis.
        velocity_limit: speed limit of each virtual joint (rad/s).
        name: name of the new robot.

    The new end-effector frame is ``virtual_ee``; the nozzle outlet stays available as the frame
    ``nozzle`` (the frame the blasting wrench acts in, Eq. 6.21-6.22).
    """
    if not np.isfinite(offset) or offset < 0:
        raise InvalidArgumentError(
            f"nozzle offset must be a finite distance >= 0 m, got {offset}", name="offset"
        )
    model = robot.model.copy()
    ee = model.frames[robot.ee_frame_id]
    parent_joint = ee.parentJoint
    placement = ee.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, offset]))
    model.addFrame(pin.Frame("nozzle", parent_joint, ee.placement, pin.FrameType.OP_FRAME))
    axes = (pin.JointModelRZ(), pin.JointModelRY(), pin.JointModelRX())
    for joint_model, joint_name in zip(axes, BALL_JOINT_NAMES, strict=True):
        jid = model.addJoint(
            parent_joint,
            joint_model,
            placement,
            joint_name,
            np.array([np.inf]),
            np.array([velocity_limit]),
            np.array([-limit]),
            np.array([limit]),
        )
        model.appendBodyToJoint(jid, pin.Inertia.Zero(), pin.SE3.Identity())
        model.addFrame(pin.Frame(joint_name + "_body", jid, pin.SE3.Identity(), pin.FrameType.BODY))
        parent_joint = jid
        placement = pin.SE3.Identity()
    model.addFrame(
        pin.Frame("virtual_ee", parent_joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
    )
    virtual = [n for n, v in zip(robot.joint_names, robot.virtual, strict=True) if v]
    return Robot(
        model,
        "virtual_ee",
        name or f"{robot.name}_blasting",
        virtual_joints=[*virtual, *BALL_JOINT_NAMES],
        source=f"{robot.source} + virtual ball joint at {offset} m",
        home=np.concatenate([robot.home, np.zeros(3)]),
    )
