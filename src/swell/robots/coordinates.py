"""Joint coordinates: Pinocchio's configuration q (``nq`` numbers) and the joint positions
(``nv`` numbers, one per joint: an angle or a length).

A revolute or prismatic joint has one configuration number, its angle (rad) or length (m), and
one velocity. A *continuous* joint (URDF ``type="continuous"``, Pinocchio's
``JointModelRevoluteUnbounded*``) has no position limit, and Pinocchio stores it on the unit
circle: two configuration numbers (cos theta, sin theta) for its one velocity, so a model with
continuous joints has nq > nv. Swell keeps Pinocchio's q wherever a configuration is stored or
integrated (plants, controllers, inverse kinematics: ``Robot.integrate`` is
``pinocchio.integrate``), and uses the joint positions wherever a joint is compared with its
limits or shown to a person (limits, logs, figures, the scenario's ``home`` and
``initial.q``):

    theta_j = atan2(q[i + 1], q[i])   for a continuous joint j stored at q[i], q[i + 1],
    theta_j = q[i]                    otherwise.

A continuous joint's position is an angle in (-pi, pi]; its limits are -inf and +inf, which every
joint-limit function of swell reads as "no limit" (``swell.control.redundancy``).

``JointCoordinates`` holds only index arrays, so it pickles with a run's log.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from swell.errors import RobotModelError


def is_continuous(joint: pin.JointModel) -> bool:
    """Whether ``joint`` is a continuous (unbounded revolute) joint: nq = 2, nv = 1."""
    return joint.nq == 2 and joint.nv == 1


@dataclass(frozen=True)
class JointCoordinates:
    """Where each joint's position lives in q.

    Attributes:
        index: (nv,) the index in q of joint j's first configuration number.
        continuous: (nv,) True for continuous joints (cos at ``index``, sin at ``index + 1``).
        nq: length of q.
    """

    index: np.ndarray
    continuous: np.ndarray
    nq: int

    @classmethod
    def of(cls, model: pin.Model, label: str = "") -> JointCoordinates:
        """The coordinates of ``model``; ``RobotModelError`` for a joint that is not revolute,
        prismatic or continuous (spherical, planar, free-flyer...)."""
        index, continuous = [], []
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if joint.nv == 1 and joint.nq in (1, 2):
                index.append(joint.idx_q)
                continuous.append(joint.nq == 2)
                continue
            raise RobotModelError(
                f"robot {label or model.name!r}: joint {model.names[j]!r} is a "
                f"{joint.shortname()} (nq={joint.nq}, nv={joint.nv}); swell supports revolute, "
                "prismatic and continuous joints (lock it with locked_joints, or split it)",
                robot=label or model.name,
            )
        idx, cont = np.array(index, dtype=np.intp), np.array(continuous, dtype=bool)
        idx.setflags(write=False)
        cont.setflags(write=False)
        return cls(idx, cont, int(model.nq))

    @property
    def nv(self) -> int:
        return int(self.index.size)

    @property
    def trivial(self) -> bool:
        """True when q is the joint positions (no continuous joint: nq == nv)."""
        return self.nq == self.nv

    def positions(self, q: np.ndarray) -> np.ndarray:
        """The joint positions (nv,) of a configuration ``q`` (nq,) (module docstring); ``q``
        itself when nq == nv. Works on a stack of configurations (..., nq) too."""
        if self.trivial:
            return q
        q = np.asarray(q, dtype=float)
        out = q[..., self.index].copy()
        i = self.index[self.continuous]
        out[..., self.continuous] = np.arctan2(q[..., i + 1], q[..., i])
        return out

    def configuration(self, positions: np.ndarray) -> np.ndarray:
        """The configuration q (nq,) of joint ``positions`` (nv,): a continuous joint's angle
        becomes (cos theta, sin theta). A new array."""
        positions = np.asarray(positions, dtype=float)
        if self.trivial:
            return positions.copy()
        q = np.empty(positions.shape[:-1] + (self.nq,))
        q[..., self.index] = positions
        i = self.index[self.continuous]
        theta = positions[..., self.continuous]
        q[..., i] = np.cos(theta)
        q[..., i + 1] = np.sin(theta)
        return q
