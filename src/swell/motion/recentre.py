"""Recentring a logged base trajectory: re-expressing it in a world frame of the user's choice.

A log holds ``T_log_base(t)``, the base pose in whatever frame its recorder used: a
motion-capture room whose origin is a corner of the tank, a local tangent plane at the first GPS
fix. A scenario's task is written in a world frame whose origin is where the base rests (the
sea-state generator's motion is about the origin), so a log recorded 3.4 m from its own origin
puts the task 3.4 m from the arm. Recentring picks a frame {O} by its pose ``T_log_O`` and gives

    T_O_base(t) = T_log_O^-1 T_log_base(t),
    p_O(t) = R_log_O^T (p_log(t) - p_log_O),    R_O_base(t) = R_log_O^T R_log_base(t),

and, since {O} is fixed in the log's frame, every world-expressed twist and acceleration
(linear and angular parts alike) is rotated by ``R_log_O^T``: ``v_O = R_log_O^T v_log``.

The mean pose (``"mean"``) is the frame at the mean position with the mean heading:

- position: the arithmetic mean of the positions, the point nearest all of them in the least
  squares sense;
- heading: the yaw (ZYX, about world z) of the chordal L2 mean of the attitudes,
  ``R_mean = argmin_R sum_i ||R - R_i||_F^2``, the projection onto SO(3) of the mean of the
  rotation matrices (Hartley, Trumpf, Dai and Li, "Rotation averaging", IJCV 2013), which is
  what ``scipy.spatial.transform.Rotation.mean`` computes. Unlike a mean of yaw angles it does
  not care where the angles wrap (a heading near +/-180 deg averages to 180 deg, not 0).

The mean pose keeps the log's roll and pitch: the world frame's z is up (gravity is
``(0, 0, -g)`` in it, ``swell.motion.trajectory``), so a base's tilt against gravity is motion
the arm feels, not an offset to remove. A given origin (``Origin``) may tilt: that re-levels a
log whose frame was not level (its ``rpy`` is the log frame's attitude error).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from swell.errors import InvalidArgumentError
from swell.motion.trajectory import BaseTrajectory
from swell.spatial import quaternion_to_rpy, rpy_to_quaternion

__all__ = ["RECENTRE_CHOICES", "Origin", "mean_pose", "recentre"]

RECENTRE_CHOICES = ("mean", "none", "origin")
"""``recentre`` values of a scenario's ``[base]``: the mean pose, the log's own frame, or
``base.origin``."""


@dataclass(frozen=True)
class Origin:
    """A frame {O} given in the log's frame: ``position`` (m) and ``rpy`` (roll, pitch, yaw,
    rad, ZYX) of ``T_log_O``."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("position", "rpy"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise InvalidArgumentError(
                    f"Origin.{name} must be 3 finite numbers, got {getattr(self, name)!r}", name
                )
            object.__setattr__(self, name, tuple(float(v) for v in value))

    @classmethod
    def from_se3(cls, T_log_O: pin.SE3) -> Origin:
        """The origin of the pose ``T_log_O``."""
        quat = Rotation.from_matrix(T_log_O.rotation).as_quat()
        return cls(tuple(T_log_O.translation), tuple(quaternion_to_rpy(quat[None])[0]))

    def se3(self) -> pin.SE3:
        """``T_log_O``."""
        quat = rpy_to_quaternion(np.asarray(self.rpy)[None])[0]
        return pin.SE3(Rotation.from_quat(quat).as_matrix(), np.asarray(self.position))


def mean_pose(trajectory: BaseTrajectory) -> Origin:
    """The log's mean pose: mean position and the heading of the chordal L2 mean attitude, level
    (roll = pitch = 0; see the module docstring)."""
    mean_rotation = Rotation.from_quat(trajectory.quaternion).mean()
    heading = float(quaternion_to_rpy(mean_rotation.as_quat()[None])[0, 2])
    return Origin(tuple(trajectory.position.mean(axis=0)), (0.0, 0.0, heading))


def recentre(
    trajectory: BaseTrajectory, origin: Origin | Literal["mean", "none"] = "mean"
) -> BaseTrajectory:
    """``trajectory`` re-expressed in the frame ``origin`` (``"mean"``: :func:`mean_pose`;
    ``"none"``: returned as it is). The policy is appended to ``metadata["policies"]`` with the
    origin used; ``measured_dofs`` gains the axes a tilted origin mixes measured ones into."""
    if isinstance(origin, str):
        if origin == "none":
            return trajectory
        if origin != "mean":
            raise InvalidArgumentError(
                f"recentre must be 'mean', 'none' or an Origin, got {origin!r}", "recentre"
            )
        frame, how = mean_pose(trajectory), "mean pose (mean position, chordal-mean heading)"
    elif isinstance(origin, Origin):
        frame, how = origin, "given origin"
    else:
        raise InvalidArgumentError(
            f"recentre must be 'mean', 'none' or an Origin, got {type(origin).__name__}",
            "recentre",
        )
    T_log_O = frame.se3()
    Rt = T_log_O.rotation.T
    position = (trajectory.position - T_log_O.translation) @ Rt.T
    rotation = Rotation.from_matrix(Rt) * Rotation.from_quat(trajectory.quaternion)

    def rotated(six: np.ndarray) -> np.ndarray:
        return np.column_stack([six[:, :3] @ Rt.T, six[:, 3:] @ Rt.T])

    meta = dict(trajectory.metadata)
    meta["policies"] = [
        *meta.get("policies", []),
        {
            "policy": "recentred",
            "on": how,
            "origin_position_m": list(frame.position),
            "origin_rpy_rad": list(frame.rpy),
        },
    ]
    meta["measured_dofs"] = _measured_after(meta.get("measured_dofs", []), Rt, frame)
    return BaseTrajectory(
        trajectory.t,
        position,
        rotation.as_quat(),
        rotated(trajectory.twist_world),
        rotated(trajectory.acceleration_world),
        meta,
    )


def _measured_after(measured: list[str], Rt: np.ndarray, frame: Origin) -> list[str]:
    """The DOFs that carry data after rotating by ``Rt``: a position axis is measured if any
    measured axis feeds it; a tilted origin mixes every rotation DOF (a level one shifts only
    the yaw, leaving roll and pitch as they were)."""
    axes = ("x", "y", "z")
    fed = np.abs(Rt) > 1e-12
    out = [
        a for i, a in enumerate(axes) if any(fed[i, j] for j, b in enumerate(axes) if b in measured)
    ]
    angles = [d for d in ("roll", "pitch", "yaw") if d in measured]
    if angles and (frame.rpy[0] != 0.0 or frame.rpy[1] != 0.0):
        angles = ["roll", "pitch", "yaw"]
    return out + angles
