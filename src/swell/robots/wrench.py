"""The external wrench: what the arm applies at a frame, and the joint torque that applies it
(Eqs. 6.1, 6.2, 6.20-6.22; App. C eq. 23).

``ExternalWrench`` is the wrench w the arm *applies* to the environment at a frame {i},
[force (N); moment (N m) about the frame origin]; the environment pushes back with -w. It is
expressed in one of three frames, which fixes the rotation R of Eq. 6.2 into the base frame {B}:

- ``"world"`` (the default, and the scenarios' default): R = blockdiag(R_base_world, R_base_world),
  so it needs the base orientation. A payload's weight, w = [-m_o g; 0] with g the world gravity
  vector (Eq. 6.20), is a world wrench.
- ``"base"``: R = I.
- ``"local"``: the acting frame {i} itself, R = blockdiag(R_base_i, R_base_i): the 25 N nozzle force
  of Eq. 6.21 along z of the outlet {6} (Eq. 6.22).

Its joint torque is

    tau_w = J_i^T R w                                                     (Eqs. 6.1, 6.2, 6.22)

with J_i the base-frame (LOCAL_WORLD_ALIGNED) geometric Jacobian of {i}, and the arm's torque is
tau = M qdd + tau_c + tau_b + tau_g + J^T R w (Eq. 6.1). ``wrench_joint_torque`` is the one
implementation: the controllers (WLN with the wrench, EJTM), the torque plant and
``swell.robots.dynamics.torque_split`` all use it. ``wrench_as_fext`` gives the reaction -w as
Pinocchio external forces for an RNEA, the independent route the tests compare it with.

The payload's own inertia (Eq. 6.19) is left out, as the thesis allows for slow motion
(Eq. 6.20); the plant applies the same static wrench, so model and plant agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError, RobotModelError
from swell.gravity import STANDARD_GRAVITY
from swell.robots.model import Robot
from swell.robots.validation import check_vector

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
EXPRESSED_IN = ("world", "base", "local")
DEFAULT_EXPRESSED_IN = "world"


@dataclass(frozen=True)
class ExternalWrench:
    """A wrench the arm applies at a frame (Eqs. 6.1, 6.2, 6.20-6.22).

    Attributes:
        wrench: [force (N); moment (N m) about the frame origin] (6,), the wrench the arm exerts
            on the environment (the environment pushes back with -wrench); kept as a read-only
            copy.
        frame: the frame it acts at (None: the robot's end-effector frame).
        expressed_in: ``"world"`` (default), ``"base"`` or ``"local"`` (the acting frame
            itself); see the module docstring.
    """

    wrench: np.ndarray
    frame: str | None = None
    expressed_in: str = DEFAULT_EXPRESSED_IN

    def __post_init__(self) -> None:
        w = np.array(self.wrench, dtype=float)
        if w.shape != (6,):
            raise InvalidArgumentError(
                f"wrench must be 6 numbers [force; moment], got shape {w.shape}", name="wrench"
            )
        if not np.all(np.isfinite(w)):
            raise InvalidArgumentError(f"wrench must be finite, got {w}", name="wrench")
        w.setflags(write=False)
        object.__setattr__(self, "wrench", w)
        if self.expressed_in not in EXPRESSED_IN:
            raise InvalidArgumentError(
                f"wrench expressed_in must be one of {EXPRESSED_IN}, got {self.expressed_in!r}",
                name="expressed_in",
            )

    @classmethod
    def payload(
        cls, mass: float, gravity_world: np.ndarray = STANDARD_GRAVITY, frame: str | None = None
    ) -> ExternalWrench:
        """Holding a payload of ``mass`` kg at ``frame``: w = [-m g; 0] in the world (Eq. 6.20)."""
        if not (np.isfinite(mass) and mass >= 0):
            raise InvalidArgumentError(
                f"payload mass must be finite and >= 0 kg, got {mass!r}", name="mass"
            )
        g = check_vector(gravity_world, 3, "gravity_world")
        return cls(np.concatenate((-mass * g, np.zeros(3))), frame, "world")

    def frame_id(self, robot: Robot) -> int:
        """Index of the acting frame in ``robot`` (``RobotModelError`` if it has no such frame)."""
        return robot.ee_frame_id if self.frame is None else robot.frame_id(self.frame)

    def in_base(self, robot: Robot, fid: int, R_world_base: np.ndarray | None = None) -> np.ndarray:
        """R w (Eq. 6.2): the wrench expressed in the base frame, (6,).

        ``R_world_base`` (default identity) is used by a world wrench; a local one reads the
        placement of frame ``fid`` from ``robot.data``, which must be current (``frame_jacobian``
        leaves it so). Both force and moment are rotated by one (2, 3) x (3, 3) product.
        """
        w = self.wrench
        if self.expressed_in == "base":
            return w
        if self.expressed_in == "world":
            if R_world_base is None:
                return w
            return (w.reshape(2, 3) @ R_world_base).reshape(6)  # R^T f, R^T m
        return (w.reshape(2, 3) @ robot.data.oMf[fid].rotation.T).reshape(6)  # R_base_i f, m


def frame_jacobian(robot: Robot, q: np.ndarray, fid: int) -> np.ndarray:
    """Base-frame (LOCAL_WORLD_ALIGNED) Jacobian of frame ``fid`` at a checked ``q`` (6 x nv);
    leaves the frame's placement in ``robot.data.oMf`` current."""
    jac = pin.computeFrameJacobian(robot.model, robot.data, q, fid, _LWA)
    pin.updateFramePlacement(robot.model, robot.data, fid)
    return jac


def wrench_joint_torque(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    R_world_base: np.ndarray | None = None,
    jacobian: np.ndarray | None = None,
    frame_id: int | None = None,
) -> np.ndarray:
    """J^T R w, the joint torque that applies ``wrench`` at configuration q (Eqs. 6.1, 6.2,
    6.22; App. C eq. 23), (nv,) N m.

    Args:
        robot, q: the arm and its joint positions.
        wrench: the ``ExternalWrench``.
        R_world_base: base orientation (3 x 3), used by a world wrench (default identity).
        jacobian: the acting frame's base-frame Jacobian at q if the caller already has it
            (then ``robot.data``'s placement of the frame must be current at q, as
            ``frame_jacobian`` leaves it); computed if None.
        frame_id: ``wrench.frame_id(robot)``, for a hot loop that has looked it up and checked
            q once (``robot.check_q``): with it, q is used as given. Without it, q is checked.
    """
    if frame_id is None:
        q, fid = robot.check_q(q), wrench.frame_id(robot)
    else:
        fid = frame_id
    jac = frame_jacobian(robot, q, fid) if jacobian is None else jacobian
    return jac.T @ wrench.in_base(robot, fid, R_world_base)


def check_wrench(robot: Robot, wrench: ExternalWrench) -> ExternalWrench:
    """``wrench`` if a controller of ``robot`` can use it: an ``ExternalWrench``
    (``InvalidArgumentError`` otherwise) at a frame of the robot that does not move with its
    virtual joints (``RobotModelError`` otherwise: a wrench acts on a real link, Eq. 6.22)."""
    if not isinstance(wrench, ExternalWrench):
        raise InvalidArgumentError(
            f"wrench must be an ExternalWrench, got {type(wrench).__name__}", name="wrench"
        )
    fid = wrench.frame_id(robot)  # RobotModelError naming the frame if unknown
    if robot.virtual.any():
        jac = frame_jacobian(robot, robot.home, fid)
        if np.any(jac[:, robot.virtual]):
            raise RobotModelError(
                f"wrench frame {robot.model.frames[fid].name!r} moves with the virtual joints: "
                "a wrench must act on a real link (e.g. the nozzle frame, Eq. 6.22)",
                robot=robot.name,
            )
    return wrench


def wrench_as_fext(
    robot: Robot,
    ff_model: pin.Model,
    q: np.ndarray,
    wrench: ExternalWrench,
    R_world_base: np.ndarray | None = None,
) -> list[pin.Force]:
    """The environment's reaction -w as Pinocchio external forces on ``ff_model`` (the robot on
    its free-flyer root, ``Robot.free_flyer``), each in its joint's local frame: the RNEA route to
    the torque of ``wrench_joint_torque``."""
    fid = wrench.frame_id(robot)
    pin.framesForwardKinematics(robot.model, robot.data, q)
    w_base = wrench.in_base(robot, fid, R_world_base)
    rot_frame_base = robot.data.oMf[fid].rotation.T
    force_local = pin.Force(rot_frame_base @ w_base[:3], rot_frame_base @ w_base[3:])
    frame_obj = robot.model.frames[fid]
    force_joint = frame_obj.placement.act(force_local)  # expressed in its joint frame
    fext = [pin.Force.Zero() for _ in range(ff_model.njoints)]
    fext[frame_obj.parentJoint + 1] = -force_joint  # +1: the free-flyer joint comes first
    return fext
