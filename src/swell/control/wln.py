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

Energy-modulated null-space damping (beyond the thesis; Section 5.5.2's suggestion, off by
default). Section 5.5.2 found the damping gamma "a necessity for stability" on a moving base and
suggests modulating it with the arm's kinetic energy, so that the arm is free to minimise torque
at low energy but brakes itself when energy builds up. With ``damping_energy`` = T_ref > 0 (J)
every torque controller here (WLN, PJTM, EJTM) damps with

    gamma_eff = min(gamma (1 + T / T_ref), max(gamma, GAMMA_EFF_MAX_STEP / dt)),
    T = 1/2 qd^T M qd,

T the arm's kinetic energy relative to its base (joint velocities qd, this tick's M). Why this
form: the plain gamma stays the floor (the thesis needed it for stability, Section 6.6.1), and
above T_ref the damping grows in proportion to the energy, braking exactly when energy
accumulates (a damping force gamma T / T_ref qd, cubic in the joint speed); gamma T/(T + T_ref)
would only ever remove damping. The cap keeps the within-tick braking gamma_eff dt <= 0.5, so
the discrete damping never reverses a velocity (it never lowers a gamma given above it).
T_ref = 0 (the default) is the plain gamma, bit for bit; ``effective_gamma`` gives gamma_eff.
Measured on EJTM (full 30 s runs, gamma 0.2, T_ref 0.01 / 0.1 / 1 J; the arm's T averages 0.19 J
on ch6_moving_base, 0.013 J on ch6_heavy_lifting): mean sum |tau| moved by less than 0.01%, as
EJTM's observed anchor re-sets the null-space velocity every tick, so -gamma qd acts within one
tick only; with the blend anchor (b = 0.75, 0.9) it changed by < 0.6%, and it did not save the
printed anchor on the moving base (joint-limit hits either way).

Limits and telemetry. Torques beyond ``effort_limit`` (default ``robot.effort_limit``) are clipped
per joint; the command then says ``saturated`` with status ``"torque_clipped"`` and the controller
counts it in ``diagnostics.torque_clips``. Near a singular configuration (manipulability below
``damping.threshold``) J_W^+ is the damped least-squares inverse (``swell.control.redundancy``);
the task is then tracked approximately, the status says ``"damped"`` and
``diagnostics.damped_steps`` counts it. A base measurement without twist or acceleration is
treated as a base at rest in those terms, counted in ``diagnostics.incomplete_base_states`` and
reported in the status. ``diagnostics.joint_acceleration`` and ``diagnostics.torque_demand`` hold
the last tick's qdd and unclipped torque.

Bad input (``swell.control.validation``). A bad value in q, dq, the base pose, twist or
acceleration, or the reference at t gives the safe command instead: gravity compensation, the
torque that holds the arm still against gravity and the base motion as last measured,
tau = tau_g + tau_b at qd = qdd = 0 (Eq. 5.8; plus J^T R w with an external wrench, Eq. 6.1),
clipped to ``effort_limit``, with status ``"hold: <what>"`` and ``fallback``, counted in
``diagnostics.invalid_inputs`` and ``diagnostics.safe_commands``. A non-finite qdd still raises
``FloatingPointError`` (the simulation loop ends the run as diverged, ``swell.control.base``);
a torque or predicted velocity non-finite anyway gives the safe command
(``"hold: non-finite result"``). Torque control does not bound joint speed:
``velocity_limit`` is the robot's, and the command's ``joint_velocity`` is the prediction
dq + dt qdd, not limited.
"""

from __future__ import annotations

import logging

import numpy as np

from swell.control import _torque_kernels, _wln_kernel
from swell.control.acceleration import (
    PDGains,
    TorqueTerms,
    _compute_terms,
    _terms_tuple,
    _workspace,
    desired_acceleration,
)
from swell.control.base import (
    ArmState,
    BaseMeasurement,
    Command,
    Diagnostics,
    ForecastInput,
    Reference,
)
from swell.control.redundancy import Damping, WeightedPseudoinverse
from swell.control.validation import (
    InputCheck,
    InputGuard,
    is_finite,
    record_safe_command,
    within_rate,
)
from swell.errors import InvalidArgumentError
from swell.gravity import STANDARD_GRAVITY
from swell.robots.model import Robot
from swell.robots.validation import check_nonnegative, check_period, check_vector

logger = logging.getLogger(__name__)
_NO_EXTERNAL = np.empty(0)  # no external wrench torque (``_torque_kernels.command_terms``)
_NO_ACC = np.empty(0)  # a reference without an acceleration (``_pd_kernel``)
GAMMA_EFF_MAX_STEP = 0.5  # energy-modulated damping: gamma_eff dt at most this (module docstring)
_ZERO6 = np.zeros(6)
_ZERO6.setflags(write=False)


def wln_acceleration(
    res: WeightedPseudoinverse,
    task: np.ndarray,
    mass_inv: np.ndarray,
    torque: np.ndarray,
    dq: np.ndarray,
    gamma: float = 0.0,
) -> np.ndarray:
    """qdd of Eq. 5.12 (Eq. 5.11 for gamma = 0; Eq. 6.6 with the wrench torque in ``torque``),
    W = M:

        qdd = J_W^+ (xdd - Jdot qd) - N_W (M^-1 torque + gamma qd),

    computed as J_W^+ (u + J n0) - n0 with u = xdd - Jdot qd and n0 = M^-1 torque + gamma qd
    (J_W^+ u - N_W n0 is that, N_W = I - J_W^+ J).

    Args:
        res: this tick's J_W^+ and N_W with A = M^-1 (``WeightedPseudoinverse``).
        task: xdd - Jdot qd (m,).
        mass_inv: M^-1 (n x n).
        torque: tau_c + tau_b (Eq. 5.12), plus J^T R w with an external wrench (Eq. 6.6), (n,).
        dq: joint velocities (n,).
        gamma: null-space damping (>= 0).
    """
    n0 = mass_inv @ torque + gamma * dq
    return res.pinv(task + res.jac @ n0) - n0


class TorqueController:
    """What WLN, PJTM and EJTM share: argument checks, the per-tick terms, effort limits,
    telemetry (``diagnostics``).

    Args:
        robot: the arm.
        dt: control period (s).
        gamma: null-space damping (Eqs. 5.12, 5.15), >= 0.
        gains: PD gains of Eq. 5.20.
        damping: damped least squares near singularities (default: the library's Damping()).
        effort_limit: joint torque limits (N m), default ``robot.effort_limit``.
        gravity_world: gravity in the world frame (m/s^2); the controller keeps a copy.
        damping_energy: T_ref (J) of the energy-modulated damping (module docstring), >= 0;
            0: plain gamma.
    """

    horizon: int = 0
    needs_jacobian_dot = True  # the terms' dJ/dt each tick (WLN: no, computed if asked for)

    def __init__(
        self,
        robot: Robot,
        dt: float,
        gamma: float = 0.5,
        gains: PDGains | None = None,
        damping: Damping | None = None,
        effort_limit: np.ndarray | None = None,
        gravity_world: np.ndarray = STANDARD_GRAVITY,
        damping_energy: float = 0.0,
    ) -> None:
        self.robot = robot
        self.dt = check_period(dt)
        self.gamma = check_nonnegative(gamma, "null-space damping gamma")
        self.damping_energy = check_nonnegative(damping_energy, "damping_energy")
        self.gains = gains or PDGains()
        self.damping = Damping() if damping is None else damping
        limit = robot.effort_limit if effort_limit is None else effort_limit
        limit = np.asarray(limit, dtype=float)
        if limit.shape != (robot.nv,) or np.any(limit <= 0) or np.any(np.isnan(limit)):
            raise InvalidArgumentError(
                f"effort_limit must be {robot.nv} positive values (inf allowed), got {limit}",
                name="effort_limit",
            )
        self.effort_limit = limit
        self.diagnostics = Diagnostics()
        self._last_raw: tuple | None = None  # the last terms as ``TorqueTerms``' arguments
        self.last_terms = None
        self._ws = _workspace(robot)
        # the guard writes the terms' free-flyer inputs once a tick's inputs are valid
        self._guard = InputGuard(robot, True, (self._ws.ff, np.zeros(3), self._ws.model_gravity))
        self.gravity_world = gravity_world

    @property
    def last_terms(self) -> TorqueTerms | None:
        """The last tick's dynamic terms (built on first use when the step kept them as a
        tuple, ``_terms``' ``as_tuple``)."""
        if self._last_terms is None and self._last_raw is not None:
            self._last_terms = TorqueTerms(*self._last_raw[:10])  # the pose filled
        return self._last_terms

    @last_terms.setter
    def last_terms(self, terms: TorqueTerms | None) -> None:
        self._last_terms, self._last_raw = terms, None

    @property
    def gravity_world(self) -> np.ndarray:
        """Gravity in the world frame (m/s^2), the controller's copy."""
        return self._guard.gravity_world

    @gravity_world.setter
    def gravity_world(self, value: np.ndarray) -> None:
        self._guard.gravity_world = check_vector(value, 3, "gravity_world")

    @property
    def velocity_limit(self) -> np.ndarray:
        """The robot's joint speed limits (rad/s); torque control does not enforce them."""
        return self.robot.velocity_limit

    def reset(self) -> None:
        self.diagnostics.reset()
        self.last_terms = None
        self._guard.reset()

    def effective_gamma(self, terms: TorqueTerms) -> float:
        """The null-space damping of this tick: gamma, or with ``damping_energy`` = T_ref > 0
        min(gamma (1 + T / T_ref), max(gamma, 0.5 / dt)), T = 1/2 qd^T M qd (module
        docstring; beyond the thesis, Section 5.5.2)."""
        if not self.damping_energy or not self.gamma:
            return self.gamma
        dq = terms.dq
        energy = 0.5 * float(dq @ (terms.mass @ dq))
        cap = max(self.gamma, GAMMA_EFF_MAX_STEP / self.dt)
        return min(self.gamma * (1.0 + energy / self.damping_energy), cap)

    # ------------------------------------------------------------------ shared pieces
    def _check(self, arm: ArmState, base: BaseMeasurement, reference: Reference) -> InputCheck:
        """This tick's inputs checked (``swell.control.validation``): shapes raise, bad values
        give ``fault`` (the reference at t is all a torque controller uses)."""
        return self._guard.check(arm, base, reference, 1)

    def _terms(self, checked: InputCheck, fill_pose: bool = True, as_tuple: bool = False):
        """The tick's dynamic terms (``acceleration.torque_terms``) on checked inputs, and the
        status notes so far: a missing base twist or acceleration is taken as zero, counted and
        noted. ``fill_pose`` False: the world pose and motion left to the caller's kernel
        (``TorqueTerms.pose_motion``); ``as_tuple``: the terms as ``TorqueTerms``' arguments
        (``last_terms`` builds it if asked for; the caller's kernel fills the pose)."""
        twist, acc = checked.twist, checked.acceleration
        notes = []
        if twist is None or acc is None:
            twist = _ZERO6 if twist is None else twist
            acc = _ZERO6 if acc is None else acc
            diagnostics = self.diagnostics
            diagnostics.incomplete_base_states += 1
            log = logger.warning if diagnostics.incomplete_base_states == 1 else logger.debug
            log(
                "%s: the base measurement has no twist or acceleration; they are taken as "
                "zero (%d ticks so far)",
                type(self).__name__,
                diagnostics.incomplete_base_states,
            )
            notes.append("base_state_incomplete")
        raw = _terms_tuple(
            self.robot,
            self._ws,
            checked.q,
            checked.dq,
            checked.R,
            twist,
            acc,
            checked.p,
            self.gravity_world,
            True,  # the free-flyer inputs, written by the guard (``InputGuard``)
            self.needs_jacobian_dot,
            fill_pose,
        )
        if as_tuple:
            self._last_terms, self._last_raw = None, raw
            return raw, notes
        terms = self._last_terms = TorqueTerms(*raw)
        self._last_raw = None
        return terms, notes

    def _hold_external(self, q: np.ndarray, R_world_base: np.ndarray) -> np.ndarray | None:
        """The external wrench's joint torque J^T R w the safe command holds against (None: no
        wrench; the Chapter 6 controllers override it)."""
        return None

    def _safe(self, checked: InputCheck, fault: str, invalid_input: bool = True) -> Command:
        """The torque-level safe command, gravity compensation (module docstring;
        ``swell.control.validation``): tau = tau_g + tau_b (+ J^T R w) at qd = qdd = 0, at the
        last valid joint position and base measurement, clipped to the effort limits."""
        status = record_safe_command(self.diagnostics, type(self).__name__, fault, invalid_input)
        robot = self.robot
        nv = robot.nv
        q, (R, p, twist, acc) = self._guard.hold_state(checked)
        tau = np.zeros(nv)
        if q is not None:
            terms = _compute_terms(
                robot,
                self._ws,
                q,
                np.zeros(nv),
                R,
                _ZERO6 if twist is None else twist,
                _ZERO6 if acc is None else acc,
                p,
                self.gravity_world,
            )
            tau = terms.bias + terms.gravity
            external = self._hold_external(q, R)
            if external is not None:
                tau = tau + external
            if not is_finite(tau):
                tau = np.zeros(nv)
        diagnostics = self.diagnostics
        diagnostics.torque_demand = tau
        diagnostics.joint_acceleration = np.zeros(nv)
        over = np.abs(tau) > self.effort_limit
        saturated = bool(over.any())
        if saturated:
            diagnostics.torque_clips += 1
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
        # the predicted joint velocity: about dq while the arm is held (zero if dq is bad)
        predicted = checked.dq.copy() if within_rate(checked.dq) else np.zeros(nv)
        return Command(
            joint_velocity=predicted,
            joint_torque=tau,
            joint_acceleration=np.zeros(nv),
            saturated=saturated,
            fallback=True,
            status=status,
        )

    def _resolution(
        self, jacobian: np.ndarray, weight_inv: np.ndarray
    ) -> tuple[WeightedPseudoinverse, float]:
        """J_W^+ and N_W of this tick, damped near singularities, and lambda^2."""
        lam2 = self.damping.lambda_squared_of(jacobian)
        return WeightedPseudoinverse(jacobian, weight_inv, lam2), lam2

    def _command(
        self,
        checked: InputCheck,
        terms: TorqueTerms,
        ddq: np.ndarray,
        notes: list[str],
        lam2: float,
        external: np.ndarray | None = None,
    ) -> Command:
        """tau = M qdd + tau_c + tau_b + tau_g (+ J^T R w, Eq. 6.1, when ``external`` is given),
        clipped to the effort limits (and reported). A non-finite qdd raises
        ``FloatingPointError``; a torque or predicted velocity non-finite anyway gives the safe
        command (module docstring)."""
        result = _torque_kernels.command_terms(
            terms.mass,
            ddq,
            terms.bias,
            terms.gravity,
            _NO_EXTERNAL if external is None else external,
            terms.dq,
            self.dt,
            self.effort_limit,
        )
        return self._finish(checked, ddq, notes, lam2, *result)

    def _finish(
        self,
        checked: InputCheck,
        ddq: np.ndarray,
        notes: list[str],
        lam2: float,
        tau: np.ndarray,
        joint_velocity: np.ndarray,
        over: np.ndarray | None,
        flags: int,
    ) -> Command:
        """``_command`` after its kernel (``_torque_kernels.command_terms``' results; ``over``
        None: the joints beyond the limits found here, when ``flags`` says there are some)."""
        if not (flags or notes or lam2 > 0):  # the common tick: nothing to report
            diagnostics = self.diagnostics
            diagnostics.joint_acceleration = ddq
            diagnostics.torque_demand = tau
            return Command(joint_velocity, tau, ddq, None, False, 1.0, False, "ok")
        if flags & _torque_kernels.QDD_NONFINITE:
            raise FloatingPointError(
                f"{type(self).__name__} produced a non-finite joint acceleration {ddq}"
            )
        diagnostics = self.diagnostics
        diagnostics.joint_acceleration = ddq
        diagnostics.torque_demand = tau
        saturated = bool(flags & _torque_kernels.OVER_LIMIT)
        if saturated:
            if over is None:
                over = np.abs(tau) > self.effort_limit
            diagnostics.torque_clips += 1
            log = logger.warning if diagnostics.torque_clips == 1 else logger.debug
            log(
                "%s: torque beyond the effort limit on joints %s, clipped (%d ticks so far)",
                type(self).__name__,
                np.flatnonzero(over).tolist(),
                diagnostics.torque_clips,
            )
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
            notes.insert(0, f"torque_clipped: joints {np.flatnonzero(over).tolist()}")
        if flags & _torque_kernels.RESULT_NONFINITE:
            return self._safe(checked, "non-finite result", invalid_input=False)
        if lam2 > 0:
            diagnostics.damped_steps += 1
            notes.append(f"damped: near-singular, damped least squares lambda^2 = {lam2:.2e}")
        if not notes:  # the common tick
            return Command(joint_velocity, tau, ddq, None, False, 1.0, False, "ok")
        fallback = lam2 > 0 or any(
            note == "base_state_incomplete" or note.startswith("forecast_rejected")
            for note in notes
        )
        return Command(joint_velocity, tau, ddq, None, saturated, 1.0, fallback, "; ".join(notes))


class WLN(TorqueController):
    """Weighted least norm torque minimization with null-space damping (Eq. 5.12)."""

    needs_jacobian_dot = False  # Eq. 5.12 takes xdd - Jdot qd = R^T (a_des - a_drift)

    def step(
        self, arm: ArmState, base: BaseMeasurement, forecast: ForecastInput, reference: Reference
    ) -> Command:
        """One tick: PD task acceleration (Eq. 5.20), Eq. 5.12, computed torque; ``forecast`` is
        ignored (WLN is not predictive). Bad input: the safe command (module docstring)."""
        checked = self._guard.check(arm, base, reference, 1)  # ``_check``
        if checked.fault is not None:
            return self._safe(checked, checked.fault)
        damping = self.damping
        exact_damping = type(damping) is Damping
        if exact_damping:
            # the PD law, the task, the damping, J_W^+, Eq. 5.12 and the torque in one call
            raw, notes = self._terms(checked, False, True)
            pose_motion, R, jac, _, mass, mass_inv, bias, gravity, dq, _, pose_inputs = raw
            gamma = self.effective_gamma(self.last_terms) if self.damping_energy else self.gamma
            reference = checked.reference
            acc_d = getattr(reference, "acceleration_world", None)
            out = np.empty((3, self.robot.nv))
            lam2, flags = _wln_kernel.wln_step(
                *pose_inputs,  # made into pose_motion first
                pose_motion,
                reference.positions,
                reference.rotations,
                reference.twist_world,
                _NO_ACC if acc_d is None else acc_d,
                self.gains.vector,
                R,
                jac,
                mass_inv,
                mass,
                bias,
                gravity,
                dq,
                gamma,
                damping.threshold,
                damping.max_damping,
                self.dt,
                self.effort_limit,
                out,
            )
            if not (flags or notes or lam2 > 0):  # the common tick (``_finish``'s first case)
                ddq, tau, predicted = out
                diagnostics = self.diagnostics
                diagnostics.joint_acceleration = ddq
                diagnostics.torque_demand = tau
                return Command(predicted, tau, ddq, None, False, 1.0, False, "ok")
            terms = self.last_terms
            if not flags & _wln_kernel.PD_OUTSIDE:
                ddq, tau, predicted = out
                return self._finish(checked, ddq, notes, lam2, tau, predicted, None, flags)
        else:
            terms, notes = self._terms(checked)
            gamma = self.effective_gamma(terms) if self.damping_energy else self.gamma
        # an orientation error beyond the PD kernel's log3: the numpy PD law
        accel_world = desired_acceleration(terms, checked.reference, self.gains)
        if exact_damping:
            ddq, lam2, *result = _wln_kernel.wln_tick(
                accel_world, terms.R_world_base, terms.drift_base, terms.jacobian,
                terms.mass_inv, terms.mass, terms.bias, terms.gravity, terms.dq, gamma,
                damping.threshold, damping.max_damping, self.dt, self.effort_limit,
            )  # fmt: skip
            return self._finish(checked, ddq, notes, lam2, *result)
        # a Damping subclass (its own lambda^2)
        task = terms.task_error(accel_world)
        res, lam2 = self._resolution(terms.jacobian, terms.mass_inv)
        ddq = wln_acceleration(res, task, terms.mass_inv, terms.bias, terms.dq, gamma)
        return self._command(checked, terms, ddq, notes, lam2)
