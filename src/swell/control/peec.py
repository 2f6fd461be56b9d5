"""Predictive end-effector control, PEEC (Chapter 4, Eqs. 4.1-4.33).

Given forecast base poses T_world_base(t+i), i = 1..L, and the world-frame reference
T_world_desired(t+i), the desired poses in the predicted base frame are (Eqs. 4.1-4.2, 4.6)

    T_base_desired(t+i) = T_world_base(t+i)^-1 T_world_desired(t+i),

and the errors from the current end-effector pose (base frame) are e(t+i) = [p_d(t+i) - p(t);
eps_e(t+i)] (Eqs. 4.11, 4.13-4.16). PEEC picks the end-effector twists u = [xd(t) .. xd(t+L-1)]
minimising (Eqs. 4.18-4.27)

    ||e - A u||_G^2 + ||u0 - B u||_Q^2,

with A = dt * (block lower-triangular ones), B the block first-difference matrix and
u0 = [J(q) qd; 0 ..] the current end-effector twist. Only xd(t) is applied (MPC), so only it is
constrained, by the joint speed limits through J_W^+ (Eqs. 4.28-4.29).

Exploiting the structure. With diagonal G and Q (a weight per step and per Cartesian DOF, which
covers G = I, Q = q I of Table 4.1), the 6L-variable problem splits into six L-variable problems,
one per DOF, whose Hessians H_d = dt^2 T^T G_d T + D^T Q_d D are constant. Precomputing the first
row r_d of H_d^-1 gives, per tick and with no factorisation:

- the unconstrained first action (Eq. 4.33) xd*_d = sum_i K[i, d] e_d(t+i) + k0_d xd_prev_d,
  with K[:, d] = dt G_d T r_d and k0_d = r_d[0] Q_d[0];
- the constrained problem (Eq. 4.28) reduced exactly to the six variables of xd(t): minimising
  over the unconstrained later actions leaves 1/2 (x - xd*)^T S (x - xd*) with
  S = diag(1 / r_d[0]) (a Schur complement), subject to qd_min <= J_W^+ x <= qd_max.
  That 6-variable QP goes to qpsolvers (daqp by default). The tests check it against the full
  6L-variable QP of Eqs. 4.28-4.29.

If the QP fails, the scaled unconstrained solution is used, counted in
``diagnostics.qp_failures`` and logged (``diagnostics.qp_solves`` counts the QPs solved). A
null-space secondary task is scaled into the remaining joint speed capacity (Eq. 4.32).

Bad input. Every tick checks q, dq, the measured base pose (and twist, where given) and the
reference over t..t+L (``swell.control.validation``): a bad value there gives the safe command,
zero joint velocity with status ``"hold: <what>"`` and ``fallback`` (counted in
``diagnostics.invalid_inputs`` and ``diagnostics.safe_commands``), and so does a joint velocity
that came out non-finite anyway (``"hold: non-finite result"``). A forecast that is non-finite,
implausibly far, not made of rotations, or farther than ``max_forecast_deviation`` from the
measured pose is rejected: the measured pose is held over the horizon, the status starts
``"forecast_rejected: ..."`` and ``fallback`` is True.

The per-tick arithmetic (errors over the horizon, forecast checks, first action, and the
resolution when no weighting is set and no damping engages) runs compiled (``_peec_kernels``); the
numpy and Pinocchio forms (``horizon_errors``, ``PEEC.first_action_unconstrained``) are what the
tests check the kernels against. Ticks damped near a singularity count in ``damped_steps``.
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin
import qpsolvers
from qpsolvers.exceptions import QPError

from swell.control import _peec_kernels
from swell.control._peec_fast import NO_BOUND, PeecFastPath, solve_daqp
from swell.control.base import (
    ArmState,
    BaseForecast,
    BaseMeasurement,
    Command,
    Diagnostics,
    ForecastInput,
    Reference,
    StaticForecast,
)
from swell.control.horizon_gains import HorizonGains, _weights, closed_form, horizon_matrices
from swell.control.horizon_weighting import VarianceWeighting
from swell.control.redundancy import null_space_projector, scale_into_capacity, scale_to_limits
from swell.control.resolve import JointResolver, VelocityLimits
from swell.control.validation import (
    InputGuard,
    check_forecast_shape,
    forecast_fault,
    is_finite,
    record_safe_command,
    safe_velocity_command,
)
from swell.errors import InvalidArgumentError
from swell.robots.model import Robot
from swell.spatial import quaternion_error_vector

logger = logging.getLogger(__name__)
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
__all__ = ["PEEC", "HorizonGains", "closed_form", "horizon_errors", "horizon_matrices"]


def _within(dq: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    return bool((dq <= hi).all() and (dq >= lo).all())


ORIENTATION_ERRORS = ("rotation_vector", "quaternion")


def horizon_errors(
    T_base_ee: pin.SE3,
    forecast: BaseForecast,
    reference: Reference,
    horizon: int,
    orientation_error: str = "rotation_vector",
) -> np.ndarray:
    """Errors e(t+i), i = 1..L, as an (L, 6) array in the base frame (Eqs. 4.1-4.2, 4.11-4.16).

    Position: p_base_desired(t+i) - p_base_ee(t). Orientation, from R_e = R_d(t+i) R(t)^T:
    ``"quaternion"`` is the thesis's literal choice, the vector part eps_e of
    Q_d(t+i) * conj(Q(t)) (Eqs. 4.13-4.15); ``"rotation_vector"`` (default) is log(R_e).

    Why the default departs from the thesis: Eq. 4.15 sets eps_e(t+i) = dt sum w, but
    eps_e = sin(theta/2) a ~ (theta/2) a while dt sum w integrates to theta a, so the literal form
    asks for half the rotation and the orientation lags a moving target. log(R_e) = theta a makes
    Eq. 4.15 consistent; the two agree on the direction of correction.
    """
    R_wb = forecast.rotations[:horizon]
    p_wb = forecast.positions[:horizon]
    R_bw = np.swapaxes(R_wb, 1, 2)
    p_d = np.einsum("lij,lj->li", R_bw, reference.positions[1 : horizon + 1] - p_wb)
    R_d = R_bw @ reference.rotations[1 : horizon + 1]
    out = np.empty((horizon, 6))
    out[:, :3] = p_d - T_base_ee.translation
    if orientation_error == "rotation_vector":
        R_e = R_d @ T_base_ee.rotation.T
        for i in range(horizon):  # Pinocchio's log per step beats the vectorised numpy form
            out[i, 3:] = pin.log3(R_e[i])
    else:
        out[:, 3:] = quaternion_error_vector(R_d, T_base_ee.rotation)
    return out


class PEEC(VelocityLimits):
    """Predictive end-effector control (Chapter 4).

    Args:
        robot: the arm.
        resolver: joint-velocity resolution (weights, damping, limits, null-space task); its
            ``dt`` is the control period, which is also the forecast step.
        horizon: L, forecast and control horizon in control steps (>= 1).
        G: error weight (Eq. 4.20): scalar, 6 per-DOF values or 6L diagonal values.
        Q: smoothing weight (Eq. 4.24), same forms. Table 4.1: G = I, Q = 1e-3 (1e-1 constrained).
        constrained: if True, solve the QP with the joint speed limits on the first action
            (Eqs. 4.28-4.29); if False use the closed form (Eq. 4.33) and scale the joint velocities
            into the limits keeping their direction (Section 4.3.1).
        solver: qpsolvers solver name (default "daqp").
        orientation_error: ``"rotation_vector"`` (default) or ``"quaternion"`` (the thesis's
            literal Eq. 4.15); see ``horizon_errors``.
        max_forecast_deviation: (m, rad) how far a forecast base pose may stray from the measured
            one before the forecast is rejected as broken. A rejected (or non-finite) forecast is
            replaced by the measured pose held over the horizon, counted in
            ``diagnostics.forecast_rejections`` and logged: a forecaster fault then degrades PEEC
            to feedback on the measurement instead of sending the arm after a wild target.
        variance_weighting: if given, weigh the horizon by the forecast's variance each tick
            (``swell.control.horizon_weighting``, beyond the thesis): G_i proportional to
            1 / (sigma_i^2 + sigma_0^2), normalised over the horizon. Forecasts without a
            variance (a perfect forecast, a rejected one) keep G; ticks weighted are counted in
            ``diagnostics.variance_weighted``.
    """

    def __init__(
        self,
        robot: Robot,
        resolver: JointResolver,
        horizon: int = 10,
        G: float | np.ndarray = 1.0,
        Q: float | np.ndarray = 1e-3,
        constrained: bool = True,
        solver: str = "daqp",
        orientation_error: str = "rotation_vector",
        max_forecast_deviation: tuple[float, float] = (1.0, 1.0),
        variance_weighting: VarianceWeighting | None = None,
    ) -> None:
        if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
            raise InvalidArgumentError(
                f"PEEC horizon must be an integer >= 1 step, got {horizon!r}", name="horizon"
            )
        self.robot = robot
        self.resolver = resolver
        self.dt = resolver.dt
        self.horizon = int(horizon)
        self.G = _weights(G, self.horizon, "G")
        self.Q = _weights(Q, self.horizon, "Q")
        if np.any(self.G <= 0):
            raise InvalidArgumentError("G must be positive definite: every weight > 0", name="G")
        if np.any(self.Q < 0):
            raise InvalidArgumentError(
                "Q must be positive semi-definite: every weight >= 0", name="Q"
            )
        self.constrained = bool(constrained)
        if solver not in qpsolvers.available_solvers:
            raise InvalidArgumentError(
                f"QP solver {solver!r} is not available; installed: {qpsolvers.available_solvers}",
                name="solver",
            )
        self.solver = solver
        if orientation_error not in ORIENTATION_ERRORS:
            raise InvalidArgumentError(
                f"orientation_error must be one of {ORIENTATION_ERRORS}, got {orientation_error!r}",
                name="orientation_error",
            )
        self.orientation_error = orientation_error
        self.gains = HorizonGains.build(self.horizon, self.dt, self.G, self.Q)
        self._P = np.diag(self.gains.S)
        self.max_forecast_deviation = (
            float(max_forecast_deviation[0]),
            float(max_forecast_deviation[1]),
        )
        self.variance_weighting = variance_weighting
        self.diagnostics = Diagnostics()
        self._guard = InputGuard(robot)
        self._fast = PeecFastPath(self)

    def reset(self) -> None:
        self.resolver.reset()
        self.diagnostics.reset()
        self._guard.reset()
        self._fast = PeecFastPath(self)  # reads the settings afresh

    def prime(
        self, arm: ArmState, base: BaseMeasurement, forecast: ForecastInput, reference: Reference
    ) -> None:
        """Run one tick through each code path, the fast one and the general one, on these
        inputs, then ``reset``: every compiled kernel either calls is compiled (or loaded from
        numba's disk cache) now, off a real-time loop's clock. Without it, the first tick the
        fast path hands over (a rejected forecast, a bad input, damping near a singularity)
        compiles the general path's kernels when it happens: ``swell serve --sim`` with a cold
        cache stalled 10-15 s on such a tick. The commands are discarded."""
        self.step(arm, base, forecast, reference)
        self._step_general(arm, base, forecast, reference)
        self.reset()

    def _forecast_plausible(self, max_deviation: float, min_trace: float) -> bool:
        """Is a forecast within ``max_forecast_deviation`` of the measured pose? ``max_deviation``
        is its largest position deviation (m), ``min_trace`` the smallest trace of
        R_meas^T R_i: an angle within ``max_angle`` means trace >= 1 + 2 cos(max_angle).
        Comparisons with NaN are False, so a non-finite forecast is implausible too."""
        max_dp, max_angle = self.max_forecast_deviation
        return max_deviation <= max_dp and min_trace >= 1.0 + 2.0 * np.cos(max_angle)

    def _held_measurement(self, p_world_base: np.ndarray, R_world_base: np.ndarray, why: str):
        """The replacement for a rejected forecast: the measured pose held over the horizon."""
        diagnostics = self.diagnostics
        diagnostics.forecast_rejections += 1
        log = logger.warning if diagnostics.forecast_rejections == 1 else logger.debug
        log(
            "PEEC rejected a base forecast (%s; the limit is %.2f m / %.2f rad from the measured "
            "pose; %d so far): holding the measured pose over the horizon",
            why,
            *self.max_forecast_deviation,
            diagnostics.forecast_rejections,
        )
        L = self.horizon
        return StaticForecast(
            np.repeat(p_world_base[None], L, axis=0), np.repeat(R_world_base[None], L, axis=0)
        )

    def gains_for(self, forecast: BaseForecast, reference: Reference) -> HorizonGains:
        """This tick's gains: the fixed ones, or with ``variance_weighting`` those of the
        forecast's per-lead variance (``swell.control.horizon_weighting``)."""
        weighting = self.variance_weighting
        variance = getattr(forecast, "variance", None)
        if weighting is None or variance is None:
            return self.gains
        L = self.horizon
        G = weighting.weights(
            self.G, variance[:L], forecast.positions[:L], reference.positions[1 : L + 1]
        )
        if G is None:
            return self.gains
        self.diagnostics.variance_weighted += 1
        K, k0, S = np.empty((L, 6)), np.empty(6), np.empty(6)
        _peec_kernels.weighted_gains(G, self.Q, self.dt, K, k0, S)
        return HorizonGains(K, k0, S)

    def _errors_and_first_action(
        self,
        T_base_ee: pin.SE3,
        twist_now: np.ndarray,
        forecast: BaseForecast,
        p_world_base: np.ndarray,
        R_world_base: np.ndarray,
        reference: Reference,
    ) -> tuple[np.ndarray, np.ndarray, HorizonGains, str | None]:
        """Checked forecast -> errors over the horizon -> unconstrained first action, compiled
        (``_peec_kernels.horizon_step``), the gains used and why the forecast was rejected (None
        if it was not): a forecast that is not finite, not made of rotations, or not near the
        measured base pose is replaced by the measured pose held over the horizon (with the
        fixed gains: the held pose has no variance)."""
        L = self.horizon
        fc_pos = np.ascontiguousarray(forecast.positions[:L], dtype=float)
        fc_rot = np.ascontiguousarray(forecast.rotations[:L], dtype=float)
        rejected = forecast_fault(fc_pos, fc_rot, L)
        gains = self.gains if rejected is not None else self.gains_for(forecast, reference)
        args = (
            reference.positions[1 : L + 1],
            reference.rotations[1 : L + 1],
            T_base_ee.translation,
            T_base_ee.rotation,
            p_world_base,
            R_world_base,
            gains.K,
            gains.k0,
            twist_now,
            self.orientation_error == "rotation_vector",
        )
        if rejected is None:
            errors, target, deviation, trace = _peec_kernels.horizon_step(fc_pos, fc_rot, *args)
            if self._forecast_plausible(deviation, trace):
                return errors, target, gains, None
            rejected = "too far from the measured base pose"
            if gains is not self.gains:
                self.diagnostics.variance_weighted -= 1
                gains = self.gains
                args = (*args[:6], gains.K, gains.k0, *args[8:])
        held = self._held_measurement(p_world_base, R_world_base, rejected)
        errors, target, _, _ = _peec_kernels.horizon_step(held.positions, held.rotations, *args)
        return errors, target, gains, rejected

    # ---------------------------------------------------------------- the pieces
    def first_action_unconstrained(
        self, errors: np.ndarray, ee_twist_now: np.ndarray
    ) -> np.ndarray:
        """xd*(t) of the closed form (Eq. 4.33) from the (L, 6) errors and u0's twist."""
        return np.einsum("ld,ld->d", self.gains.K, errors) + self.gains.k0 * ee_twist_now

    def solve_constrained(
        self,
        target: np.ndarray,
        pinv: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        gains: HorizonGains | None = None,
    ) -> np.ndarray | None:
        """The reduced QP (Eqs. 4.28-4.29): min 1/2 (x - x*)^T S (x - x*) s.t. lo <= J_W^+ x <= hi,
        with S from ``gains`` (default: the fixed gains).

        Returns None if the solver fails.
        """
        self.diagnostics.qp_solves += 1
        S = self.gains.S if gains is None else gains.S
        P = self._P if gains is None or gains is self.gains else np.diag(S)
        if self.solver == "daqp":  # the same problem, without qpsolvers' conversions
            n = pinv.shape[0]
            A, upper = np.vstack((pinv, -pinv)), np.concatenate((hi, -lo))
            sense = np.zeros(2 * n, dtype=np.intc)
            return solve_daqp(P, -S * target, A, upper, np.full(2 * n, NO_BOUND), sense)
        try:
            return qpsolvers.solve_qp(
                P,
                -S * target,
                np.vstack((pinv, -pinv)),
                np.concatenate((hi, -lo)),
                solver=self.solver,
            )
        except (QPError, ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError) as exc:
            # qpsolvers' own errors, and what backends raise (C extensions: RuntimeError) on a
            # problem they cannot solve: counted as a QP failure by the caller, logged here
            logger.debug("QP solver %s raised %s", self.solver, exc)
            return None

    # ---------------------------------------------------------------- the step
    def step(
        self, arm: ArmState, base: BaseMeasurement, forecast: ForecastInput, reference: Reference
    ) -> Command:
        """One control tick: errors over the horizon, first action, joint velocities (the
        safe command on bad input, see the module docstring). The default configuration runs
        its fast path (``swell.control._peec_fast``), every other tick the general one."""
        command = self._fast.step(arm, base, forecast, reference)
        return self._step_general(arm, base, forecast, reference) if command is None else command

    def _step_general(
        self, arm: ArmState, base: BaseMeasurement, forecast: ForecastInput, reference: Reference
    ) -> Command:
        """``step`` for every configuration and input, in numpy, Pinocchio and the kernels of
        ``_peec_kernels`` one piece at a time: what the fast path is checked against."""
        self._check_inputs(forecast, reference)
        checked = self._guard.check(arm, base, reference, self.horizon + 1)
        check_forecast_shape(forecast, self.horizon, "PEEC")
        if checked.fault is not None:
            return self._safe(checked.fault)
        robot = self.robot
        q, dq = checked.q, checked.dq
        # one call: the ee's chain, its placement and Jacobian (what the fast path calls)
        jac = pin.computeFrameJacobian(robot.model, robot.data, q, robot.ee_frame_id, _LWA)
        T_base_ee = robot.data.oMf[robot.ee_frame_id].copy()
        _, target, gains, rejected = self._errors_and_first_action(
            T_base_ee,
            jac @ dq,
            forecast,
            checked.p,
            checked.R,
            checked.reference,
        )
        resolver = self.resolver
        lam2 = resolver.lambda_squared(jac)  # > 0: damped least squares near a singularity
        if lam2:
            self.diagnostics.damped_steps += 1
        if resolver.weighting is None and not lam2:
            positions = robot.joint_positions(q)  # q itself without continuous joints
            pinv, lo, hi, joint_velocity, inside = _peec_kernels.resolve_first_action(
                jac, target, positions, robot.lower, robot.upper, resolver.velocity_limit, self.dt
            )
        else:
            pinv = resolver.pseudoinverse(q, jac, lam2)
            lo, hi = resolver.bounds(q)
            joint_velocity = pinv @ target
            inside = _within(joint_velocity, lo, hi)

        fallback = rejected is not None
        qp_failed = False
        notes = [] if rejected is None else [f"forecast_rejected: {rejected}"]
        ee_twist = target
        scale = 1.0
        if not inside:
            # the reduced objective is (x - x*)^T S (x - x*): if x* satisfies the limits it is
            # the QP's solution, so the solver only runs when a constraint is active
            if self.constrained:
                solution = self.solve_constrained(target, pinv, lo, hi, gains)
                if solution is None or not np.all(np.isfinite(solution)):
                    self.diagnostics.qp_failures += 1
                    failures = self.diagnostics.qp_failures
                    fallback = qp_failed = True
                    notes.append("qp_failed: using the scaled unconstrained solution")
                    log = logger.warning if failures == 1 else logger.debug
                    log(
                        "PEEC QP failed (%d so far); using the scaled unconstrained solution",
                        failures,
                    )
                else:
                    ee_twist = solution
                    joint_velocity = pinv @ ee_twist
            # a QP solution is within the box up to solver tolerance; scaling catches the rest
            # and is the limit handling of the unconstrained variant (Section 4.3.1)
            joint_velocity, scale = scale_to_limits(joint_velocity, lo, hi)
        saturated = scale < 1.0 - 1e-6
        if saturated and not qp_failed:
            notes.append("scaled")
        elif lam2 and not notes:
            notes.append("damped")
        if self.resolver.null_space_task is not None:
            secondary = null_space_projector(jac, pinv) @ self.resolver.null_space_task(q)
            joint_velocity, _ = scale_into_capacity(joint_velocity, secondary, lo, hi)
        if not (is_finite(joint_velocity) and is_finite(ee_twist)):
            return self._safe("non-finite result", invalid_input=False)
        return Command(
            joint_velocity=joint_velocity,
            ee_twist_base=ee_twist,
            saturated=saturated,
            scale=scale,
            fallback=fallback,
            status="; ".join(notes) if notes else "ok",
        )

    def _safe(self, fault: str, invalid_input: bool = True) -> Command:
        """The safe command (hold), counted and logged (``swell.control.validation``)."""
        status = record_safe_command(self.diagnostics, "PEEC", fault, invalid_input)
        return safe_velocity_command(self.robot.nv, status)

    def _check_inputs(self, forecast: BaseForecast | None, reference: Reference) -> None:
        if forecast is None:
            raise InvalidArgumentError(
                "PEEC needs a base forecast over its horizon; got None", name="forecast"
            )
        n = len(forecast.positions)
        if n < self.horizon or len(forecast.rotations) < self.horizon:
            raise InvalidArgumentError(
                f"base forecast covers {n} steps but the PEEC horizon is {self.horizon}",
                name="forecast",
            )
        if reference.horizon < self.horizon:
            raise InvalidArgumentError(
                f"reference covers {reference.horizon} steps ahead but the PEEC horizon is "
                f"{self.horizon}: give L + 1 poses (t, t+1, ..., t+L)",
                name="reference",
            )
