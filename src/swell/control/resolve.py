"""From an end-effector twist to joint velocities within limits: the last stage every
velocity-level controller shares (Eq. 4.3 with the limit handling of Section 4.3.1 and Eq. 4.32).

Near a singularity J_W^+ is the damped least-squares inverse W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1
with the variable damping lambda^2 = lambda_max^2 (1 - (w / w_0)^2) below the manipulability
threshold w_0 (``swell.control.redundancy``; on by default, ``Damping()``). The joint speeds
are then scaled into the limits as always: the damping keeps the scaled command pointing where
the end-effector can go instead of along the singular direction. ``Resolution.lambda_squared``
says whether a tick was damped, and the controllers count those ticks in
``Diagnostics.damped_steps``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swell.control.redundancy import (
    Damping,
    JointLimitWeighting,
    damped_pseudoinverse,
    joint_limit_gradient,
    joint_velocity_bounds,
    null_space_projector,
    scale_into_capacity,
    scale_to_limits,
)
from swell.errors import InvalidArgumentError
from swell.robots.model import Robot
from swell.robots.validation import check_period

NullSpaceTask = Callable[[np.ndarray], np.ndarray]


@dataclass
class Resolution:
    """Joint velocities and what it took to get them: the limit scaling, and lambda^2 of the
    damped least squares (0: not damped)."""

    joint_velocity: np.ndarray
    scale: float
    null_space_scale: float
    lambda_squared: float = 0.0

    @property
    def saturated(self) -> bool:
        return self.scale < 1.0 - 1e-9

    @property
    def damped(self) -> bool:
        """Was J_W^+ damped (near a singularity) on this tick?"""
        return self.lambda_squared > 0.0


class JointResolver:
    """qd = J_W^+ xd + N_W qd_r, kept within the joint speed and position limits.

    Args:
        robot: the arm (limits come from it unless overridden).
        dt: control period (s), used to keep q within its position limits over one step.
        velocity_limit: joint speed limits (rad/s), default the robot's.
        weighting: Chan & Dubey joint-limit weighting (App. C eq. 69), or None for W = I.
        damping: damped least squares near singularities (default ``Damping()``: lambda^2 =
            0.05^2 (1 - (w / 1e-3)^2) below manipulability w = 1e-3); ``NO_DAMPING`` for the
            plain pseudoinverse.
        null_space_task: function q -> qd_r for a secondary task (None: no secondary task).
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        velocity_limit: np.ndarray | None = None,
        weighting: JointLimitWeighting | None = None,
        damping: Damping | None = None,
        null_space_task: NullSpaceTask | None = None,
    ) -> None:
        self.robot = robot
        self.dt = check_period(dt)
        limit = robot.velocity_limit if velocity_limit is None else velocity_limit
        limit = np.asarray(limit, dtype=float)
        if limit.shape != (robot.nv,) or np.any(limit <= 0) or not np.all(np.isfinite(limit)):
            raise InvalidArgumentError(
                f"velocity_limit must be {robot.nv} positive finite values, got {limit.tolist()}",
                name="velocity_limit",
            )
        self.velocity_limit = limit
        self.weighting = weighting
        self.damping = Damping() if damping is None else damping
        self.null_space_task = null_space_task

    def reset(self) -> None:
        if self.weighting is not None:
            self.weighting.reset()

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocity bounds for this step (speed limits, tightened near position limits)."""
        robot = self.robot
        lo, hi = joint_velocity_bounds(
            robot.joint_positions(q), robot.lower, robot.upper, self.velocity_limit, self.dt
        )
        # the box always contains 0: a joint at or past a limit may stop or move back, not on
        return np.minimum(lo, 0.0), np.maximum(hi, 0.0)

    def lambda_squared(self, jacobian: np.ndarray) -> float:
        """lambda^2 of the damped least squares for this Jacobian (0 far from a singularity)."""
        return self.damping.lambda_squared_of(jacobian)

    def pseudoinverse(
        self, q: np.ndarray, jacobian: np.ndarray, lam2: float | None = None
    ) -> np.ndarray:
        """J_W^+ for this configuration, weighted as configured and damped with ``lam2`` =
        lambda^2 (default: ``lambda_squared(jacobian)``)."""
        weighting = self.weighting
        weight_inv = (
            None if weighting is None else 1.0 / weighting.weights(self.robot.joint_positions(q))
        )
        lam2 = self.lambda_squared(jacobian) if lam2 is None else lam2
        return damped_pseudoinverse(jacobian, lam2, weight_inv)

    def resolve(
        self,
        q: np.ndarray,
        jacobian: np.ndarray,
        ee_twist: np.ndarray,
        pinv: np.ndarray | None = None,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> Resolution:
        """Joint velocities for ``ee_twist`` (base frame): J_W^+ xd (damped near a singularity)
        scaled into the limits keeping its direction, then the null-space task scaled into the
        remaining capacity (Eq. 4.32). A given ``pinv`` is used as is (its lambda^2 is still
        reported from ``jacobian``).
        """
        lam2 = self.lambda_squared(jacobian)
        pinv = self.pseudoinverse(q, jacobian, lam2) if pinv is None else pinv
        lo, hi = self.bounds(q) if bounds is None else bounds
        primary, scale = scale_to_limits(pinv @ ee_twist, lo, hi)
        null_scale = 0.0
        if self.null_space_task is not None:
            secondary = null_space_projector(jacobian, pinv) @ self.null_space_task(q)
            primary, null_scale = scale_into_capacity(primary, secondary, lo, hi)
        return Resolution(primary, scale, null_scale, lam2)


class VelocityLimits:
    """The limits of a velocity-level controller that resolves through ``self.resolver`` (a
    ``JointResolver``) for ``self.robot``: what the ``Controller`` protocol asks for."""

    resolver: JointResolver
    robot: Robot

    @property
    def velocity_limit(self) -> np.ndarray:
        """The joint speed limits the commands respect (rad/s): the resolver's."""
        return self.resolver.velocity_limit

    @property
    def effort_limit(self) -> np.ndarray:
        """The robot's joint torque limits (N m); a velocity command does not use them."""
        return self.robot.effort_limit


def joint_limit_centering(robot: Robot, gain: float = 1.0) -> NullSpaceTask:
    """A secondary task that pushes joints away from their limits: qd_r = -gain grad H(q)
    (Chan & Dubey cost, App. C eq. 68), clipped to the joint speed limits."""

    def task(q: np.ndarray) -> np.ndarray:
        grad = joint_limit_gradient(robot.joint_positions(q), robot.lower, robot.upper)
        return np.clip(-gain * grad, -robot.velocity_limit, robot.velocity_limit)

    return task
