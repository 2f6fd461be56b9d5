"""Modified copies of a ``Robot``: the true arm a plant simulates when it differs from the model
the controller is given (``swell.sim.plant_model``).

Every function here returns a new ``Robot`` with its own ``pin.Model`` and ``pin.Data`` (and,
built on first use by ``Robot.free_flyer``, its own free-flyer model and data); the robot passed
in, its inertias and its data are never modified. Frames are kept as they are (same names, same
indices), so a frame index looked up on one robot is valid on the other.

- ``scale_link_inertias``: each link's mass and its rotational inertia about its centre of mass
  scaled by one factor, the centre of mass unchanged (a denser or lighter link of the same
  shape). With every link scaled by s, M(q), C(q, qd) and g(q) all scale by s.
- ``add_payload``: a rigid payload (a uniform sphere, or a point mass) fixed to a frame's parent
  joint, so its weight *and* inertia are in the dynamics (Eq. 6.19 in full, not the static
  wrench of Eq. 6.20).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError, RobotModelError
from swell.robots.model import Robot
from swell.robots.validation import check_vector


def with_model(robot: Robot, model: pin.Model, source: str = "") -> Robot:
    """A ``Robot`` like ``robot`` (name, end-effector, virtual joints, home) on ``model``, which
    must have the same joints and frames; ``source`` is appended to the robot's own."""
    virtual = [n for n, v in zip(robot.joint_names, robot.virtual, strict=True) if v]
    label = f"{robot.source} + {source}" if source else robot.source
    return Robot(model, robot.ee_frame, robot.name, virtual, label, robot.home, robot.visual_loader)


def link_scales(robot: Robot, scale: float | Sequence[float]) -> np.ndarray:
    """``scale`` as one factor per joint's body (length ``nv``), each finite and > 0."""
    values = np.asarray(scale, dtype=float)
    if values.ndim == 0:
        values = np.full(robot.nv, float(values))
    values = check_vector(values, robot.nv, "link_mass_scale", robot.name)
    if not np.all(values > 0):
        raise InvalidArgumentError(
            f"link_mass_scale must be > 0 for every link, got {values}", "link_mass_scale"
        )
    return values


def scale_link_inertias(robot: Robot, scale: float | Sequence[float]) -> Robot:
    """A copy of ``robot`` whose link j (the body moved by joint j) has mass s_j m_j and
    rotational inertia s_j I_j about its centre of mass, the centre of mass unchanged.

    ``scale``: one factor for every link, or one per joint (length ``nv``, configuration order).
    A factor of exactly 1 leaves that link's ``pin.Inertia`` untouched (bit for bit).
    """
    factors = link_scales(robot, scale)
    model = robot.model.copy()
    for j, s in enumerate(factors, start=1):
        if s == 1.0:
            continue
        body = model.inertias[j]
        model.inertias[j] = pin.Inertia(s * body.mass, body.lever.copy(), s * body.inertia)
    return with_model(robot, model, f"link inertias x {_describe(factors)}")


def payload_inertia(mass: float, radius: float = 0.0) -> pin.Inertia:
    """The inertia of a uniform sphere of ``mass`` kg and ``radius`` m about its centre (a point
    mass for radius 0): I = 2/5 m r^2 on each axis."""
    if not (np.isfinite(mass) and mass >= 0):
        raise InvalidArgumentError(f"payload mass must be finite and >= 0 kg, got {mass!r}", "mass")
    if not (np.isfinite(radius) and radius >= 0):
        raise InvalidArgumentError(
            f"payload radius must be finite and >= 0 m, got {radius!r}", "radius"
        )
    return pin.Inertia(float(mass), np.zeros(3), 0.4 * mass * radius**2 * np.eye(3))


def add_payload(
    robot: Robot,
    mass: float,
    com_offset: Sequence[float] = (0.0, 0.0, 0.0),
    radius: float = 0.0,
    frame: str | None = None,
) -> Robot:
    """A copy of ``robot`` carrying a rigid payload at ``frame`` (default: the end-effector).

    The payload is a uniform sphere of ``mass`` kg and ``radius`` m (radius 0: a point mass)
    whose centre lies at ``com_offset`` (m) from the frame's origin, in the frame's axes. It is
    appended to the frame's parent joint (``pin.Model.appendBodyToJoint`` with the frame's
    placement in that joint times the offset), so its weight and its inertia (Eq. 6.19) enter
    M(q), C(q, qd) and g(q). Statically (qd = 0, qdd = 0, still base) its gravity torque is
    J^T [-m g; r_world x (-m g)] (r_world = R_world_frame com_offset): the wrench of
    ``ExternalWrench.payload`` plus the moment of the offset weight.

    ``RobotModelError`` if the frame moves with a massless virtual joint (Section 6.4.2): a
    payload is carried by a real link.
    """
    offset = check_vector(com_offset, 3, "payload_com_offset", robot.name)
    fid = robot.ee_frame_id if frame is None else robot.frame_id(frame)
    body = payload_inertia(mass, radius)
    model = robot.model.copy()
    frame_obj = model.frames[fid]
    joint = int(frame_obj.parentJoint)
    if joint == 0 or robot.virtual[model.joints[joint].idx_v]:
        raise RobotModelError(
            f"frame {frame_obj.name!r} of {robot.name!r} is not on a real moving link: a payload "
            "is carried by a real link (give the wrench frame, e.g. the nozzle's)",
            robot=robot.name,
        )
    placement = frame_obj.placement * pin.SE3(np.eye(3), offset)
    model.appendBodyToJoint(joint, body, placement)
    return with_model(
        robot, model, f"payload {mass:g} kg at {frame_obj.name} + {offset.tolist()} m"
    )


def _describe(factors: np.ndarray) -> str:
    if np.all(factors == factors[0]):
        return f"{factors[0]:g}"
    return "[" + ", ".join(f"{s:g}" for s in factors) + "]"
