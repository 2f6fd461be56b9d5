"""Weighted least norm (WLN) joint torque minimization with null-space damping (Section 5.3.1,
Eqs. 5.8-5.12), the baseline of Chapter 5.

With tau = M qdd + tau_c + tau_b (Eq. 5.8), minimising 1/2 tau^T M^-1 tau (Eq. 5.9) subject to the
end-effector task J qdd + Jdot qd = xdd (Eq. 5.10) gives, by Lagrange multipliers (Nedungadi &
Kazerounian 1989),

    qdd = J_W^+ (xdd - Jdot qd) - N_W M^-1 (tau_c + tau_b)                        (Eq. 5.11)

with J_W^+ = W^-1 J^T (J W^-1 J^T)^-1, N_W = I - J_W^+ J and W = M. Null-space damping (Kang &
Freeman 1992) adds -N_W gamma qd:

    qdd = J_W^+ (xdd - Jdot qd) - N_W (M^-1 (tau_c + tau_b) + gamma qd)           (Eq. 5.12)

which is the minimiser of 1/2 tau'^T M^-1 tau' with tau' = tau + gamma M qd (the tests check both
against a direct KKT solve). The applied torque is the computed-torque form of Eq. 5.8 plus the
gravity torque for the base's current tilt, tau = M qdd + tau_c + tau_b + tau_g; gravity is
excluded from the minimisation, as in the thesis.

xdd comes from the PD law with base compensation (Eq. 5.20, ``swell.control.acceleration``).

Limits. Torques beyond ``robot.effort_limit`` are clipped per joint; the command then says
``saturated`` with status ``"torque_clipped"`` and the controller counts it in ``torque_clips``.
Near a singular configuration (manipulability below ``damping.threshold``) J_W^+ is the damped
least-squares inverse (``swell.control.redundancy``); the task is then tracked approximately and
the status says ``"damped"``. A base measurement without twist or acceleration is treated as a
base at rest in those terms, counted in ``incomplete_base_states`` and reported in the status.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.linalg import lapack

from swell.control.acceleration import (
    PDGains,
    TorqueTerms,
    _compute_terms,
    _workspace,
    desired_acceleration,
)
from swell.control.acceleration import base_state_of as _base_state_of
from swell.control.base import ArmState, BaseForecast, BaseMeasurement, Command, Reference
from swell.control.redundancy import (
    NO_DAMPING,
    Damping,
    null_space_projector,
    weighted_pseudoinverse,
)
from swell.robots import Robot
from swell.robots.dynamics import STANDARD_GRAVITY
from swell.robots.validation import check_vector

logger = logging.getLogger(__name__)
_I3 = np.eye(3)


def _is_rotation(R: np.ndarray) -> bool:
    """Cheap form of ``BaseState``'s rotation check (orthonormal to 1e-6, det > 0; NaN fails)."""
    if R.shape != (3, 3):
        return False
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return bool(np.abs(R.T @ R - _I3).max() <= 1e-6) and det > 0


def manipulability(jacobian: np.ndarray) -> float:
    """sqrt(det(J J^T)) (0 when J J^T is singular), from a Cholesky factor of J J^T."""
    gram = jacobian @ jacobian.T
    factor, info = lapack.dpotrf(gram)
    if info == 0:
        return float(np.prod(factor.diagonal()))
    return float(np.sqrt(max(np.linalg.det(gram), 0.0)))


class Resolution:
    """J_W^+ = A J^T G^-1 and N_W = I - J_W^+ J (A = W^-1, G = J A J^T + lambda^2 I) applied to
    vectors without forming either: A J^T is kept and G is Cholesky-factored once per tick (a
    G that is not positive definite falls back to LU solves, as ``weighted_pseudoinverse``)."""

    __slots__ = ("aj", "factor", "gram", "jac")

    def __init__(self, jacobian: np.ndarray, weight_inv: np.ndarray, lam2: float = 0.0) -> None:
        self.jac = jacobian
        self.aj = weight_inv @ jacobian.T
        gram = jacobian @ self.aj
        if lam2:
            gram.flat[:: gram.shape[0] + 1] += lam2
        self.gram = gram
        factor, info = lapack.dpotrf(gram)
        self.factor = factor if info == 0 else None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """G^-1 rhs."""
        if self.factor is None:
            return np.linalg.solve(self.gram, rhs)
        return lapack.dpotrs(self.factor, rhs)[0]

    def pinv(self, u: np.ndarray) -> np.ndarray:
        """J_W^+ u."""
        return self.aj @ self.solve(u)

    def null(self, v: np.ndarray) -> np.ndarray:
        """N_W v."""
        return v - self.aj @ self.solve(self.jac @ v)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(J_W^+, N_W) as matrices (for reports and tests; the step does not need them)."""
        pinv = self.aj @ self.solve(np.eye(self.gram.shape[0]))
        return pinv, np.eye(pinv.shape[0]) - pinv @ self.jac


def check_gamma(gamma: float) -> float:
    """gamma as a float; ``ValueError`` naming ``gamma`` unless finite and >= 0."""
    try:
        value = float(gamma)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"null-space damping gamma must be a number, got {gamma!r}") from exc
    if not (np.isfinite(value) and value >= 0):
        raise ValueError(f"null-space damping gamma must be finite and >= 0, got {gamma!r}")
    return value


def wln_acceleration(
    jacobian: np.ndarray,
    jacobian_dot: np.ndarray,
    mass_inv: np.ndarray,
    bias: np.ndarray,
    xdd: np.ndarray,
    dq: np.ndarray,
    gamma: float = 0.0,
    damping: Damping | None = None,
) -> np.ndarray:
    """qdd of Eq. 5.12 (Eq. 5.11 for gamma = 0), W = M.

    Args:
        jacobian, jacobian_dot: J and dJ/dt (m x n).
        mass_inv: M^-1 (n x n).
        bias: tau_c + tau_b (n,).
        xdd: task acceleration (m,), J qdd + Jdot qd = xdd.
        dq: joint velocities (n,).
        gamma: null-space damping (>= 0).
        damping: damped least squares near singularities (None: exact pseudoinverse).
    """
    pinv = weighted_pseudoinverse(jacobian, mass_inv, damping or NO_DAMPING)
    null = null_space_projector(jacobian, pinv)
    return pinv @ (xdd - jacobian_dot @ dq) - null @ (mass_inv @ bias + gamma * dq)


class TorqueController:
    """What WLN and PJTM share: argument checks, the per-tick terms, effort limits, reports.

    Args:
        robot: the arm.
        dt: control period (s).
        gamma: null-space damping (Eqs. 5.12, 5.15), >= 0.
        gains: PD gains of Eq. 5.20.
        damping: damped least squares near singularities (default: the library's Damping()).
        effort_limit: joint torque limits (N m), default ``robot.effort_limit``.
        gravity_world: gravity in the world frame (m/s^2).
    """

    horizon: int = 0

    def __init__(
        self,
        robot: Robot,
        dt: float,
        gamma: float = 0.5,
        gains: PDGains | None = None,
        damping: Damping | None = None,
        effort_limit: np.ndarray | None = None,
        gravity_world: np.ndarray = STANDARD_GRAVITY,
    ) -> None:
        if not (isinstance(dt, int | float) and np.isfinite(dt) and dt > 0):
            raise ValueError(f"control period dt must be > 0 s, got {dt!r}")
        self.robot = robot
        self.dt = float(dt)
        self.gamma = check_gamma(gamma)
        self.gains = gains or PDGains()
        self.damping = Damping() if damping is None else damping
        limit = robot.effort_limit if effort_limit is None else effort_limit
        limit = np.asarray(limit, dtype=float)
        if limit.shape != (robot.nv,) or np.any(limit <= 0) or np.any(np.isnan(limit)):
            raise ValueError(
                f"effort_limit must be {robot.nv} positive values (inf allowed), got {limit}"
            )
        self.effort_limit = limit
        self.gravity_world = check_vector(gravity_world, 3, "gravity_world")
        self.torque_clips = 0
        self.damped_steps = 0
        self.incomplete_base_states = 0
        self.last_terms: TorqueTerms | None = None
        self.last_acceleration: np.ndarray | None = None
        self.last_demand: np.ndarray | None = None  # torque asked for before clipping
        self._ws = _workspace(robot)

    def reset(self) -> None:
        self.torque_clips = 0
        self.damped_steps = 0
        self.incomplete_base_states = 0
        self.last_terms = None
        self.last_acceleration = None

    # ------------------------------------------------------------------ shared pieces
    def _terms(self, arm: ArmState, base: BaseMeasurement) -> tuple[TorqueTerms, list[str]]:
        robot = self.robot
        q = robot.check_q(arm.q, "arm.q")
        dq = robot.check_q(arm.dq, "arm.dq")
        T_world_base = base.T_world_base
        R = T_world_base.rotation
        twist = getattr(base, "twist_world", None)
        acc = getattr(base, "acceleration_world", None)
        notes = []
        if twist is not None and acc is not None and _is_rotation(R):
            twist = check_vector(twist, 6, "base.twist_world")
            acc = check_vector(acc, 6, "base.acceleration_world")
        else:  # the full checks (clear errors), and zero for a missing twist or acceleration
            state, complete = _base_state_of(base)
            R, twist, acc = state.R_world_base, state.twist_world, state.acceleration_world
            if not complete:
                self.incomplete_base_states += 1
                log = logger.warning if self.incomplete_base_states == 1 else logger.debug
                log(
                    "%s: the base measurement has no twist or acceleration; they are taken as "
                    "zero (%d ticks so far)",
                    type(self).__name__,
                    self.incomplete_base_states,
                )
                notes.append("base_state_incomplete")
        p = check_vector(T_world_base.translation, 3, "p_world_base")
        terms = _compute_terms(robot, self._ws, q, dq, R, twist, acc, p, self.gravity_world)
        self.last_terms = terms
        return terms, notes

    def _damping_lambda2(self, jacobian: np.ndarray) -> float:
        """lambda^2 of the damped least squares for this J (0 far from a singularity)."""
        if not self.damping.threshold:
            return 0.0
        return self.damping.lambda_squared(manipulability(jacobian))

    def _resolution(self, jacobian: np.ndarray, weight_inv: np.ndarray) -> tuple[Resolution, float]:
        """J_W^+ and N_W of this tick (``Resolution``), damped near singularities, and lambda^2."""
        lam2 = self._damping_lambda2(jacobian)
        return Resolution(jacobian, weight_inv, lam2), lam2

    def _pseudoinverse(self, terms: TorqueTerms) -> tuple[np.ndarray, np.ndarray, float]:
        """(J_W^+, N_W, lambda^2) with W = M, damped near singularities, as matrices."""
        jac = terms.jacobian
        lam2 = 0.0
        if self.damping.threshold:
            w = float(np.sqrt(max(np.linalg.det(jac @ jac.T), 0.0)))
            lam2 = self.damping.lambda_squared(w)
        pinv = weighted_pseudoinverse(jac, terms.mass_inv, self.damping)
        return pinv, null_space_projector(jac, pinv), lam2

    def _command(
        self,
        terms: TorqueTerms,
        ddq: np.ndarray,
        notes: list[str],
        lam2: float,
        external: np.ndarray | None = None,
    ) -> Command:
        """tau = M qdd + tau_c + tau_b + tau_g (+ J^T R w, Eq. 6.1, when ``external`` is given),
        clipped to the effort limits (and reported)."""
        if not np.isfinite(ddq).all():
            raise FloatingPointError(
                f"{type(self).__name__} produced a non-finite joint acceleration {ddq}"
            )
        self.last_acceleration = ddq
        tau = terms.mass @ ddq + terms.bias + terms.gravity
        if external is not None:
            tau = tau + external
        self.last_demand = tau
        over = np.abs(tau) > self.effort_limit
        saturated = bool(over.any())
        if saturated:
            self.torque_clips += 1
            log = logger.warning if self.torque_clips == 1 else logger.debug
            log(
                "%s: torque beyond the effort limit on joints %s, clipped (%d ticks so far)",
                type(self).__name__,
                np.flatnonzero(over).tolist(),
                self.torque_clips,
            )
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
            notes.insert(0, f"torque_clipped: joints {np.flatnonzero(over).tolist()}")
        if lam2 > 0:
            self.damped_steps += 1
            notes.append(f"damped: near-singular, damped least squares lambda^2 = {lam2:.2e}")
        return Command(
            joint_velocity=terms.dq + self.dt * ddq,
            joint_torque=tau,
            saturated=saturated,
            fallback=lam2 > 0 or "base_state_incomplete" in notes,
            status="; ".join(notes) if notes else "ok",
        )


class WLN(TorqueController):
    """Weighted least norm torque minimization with null-space damping (Eq. 5.12)."""

    def step(
        self,
        arm: ArmState,
        base: BaseMeasurement,
        forecast: BaseForecast | None,
        reference: Reference,
    ) -> Command:
        """One tick: PD task acceleration (Eq. 5.20), Eq. 5.12, computed torque; ``forecast`` is
        ignored (WLN is not predictive)."""
        terms, notes = self._terms(arm, base)
        task = terms.task_error(desired_acceleration(terms, reference, self.gains))
        jac, mass_inv = terms.jacobian, terms.mass_inv
        res, lam2 = self._resolution(jac, mass_inv)
        # J_W^+ u - N_W n0 = J_W^+ (u + J n0) - n0: u = xdd - Jdot qd, n0 = M^-1 h + gamma qd
        n0 = mass_inv @ terms.bias + self.gamma * terms.dq
        ddq = res.pinv(task + jac @ n0) - n0
        return self._command(terms, ddq, notes, lam2)
