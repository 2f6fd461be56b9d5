"""Predictive joint torque minimization, PJTM (Section 5.3.2, Eqs. 5.13-5.19).

Velocity-level resolution (Eq. 5.13), W = M:

    qd = J_W^+ xd + N_W qd_r.

Acceleration level (Eq. 5.14, derived here; the printed equation is garbled). Differentiating
Eq. 5.13 along the motion, with d/dt J_W^+ written Jd_W^+ and N_W = I - J_W^+ J so that
d/dt N_W = -Jd_W^+ J - J_W^+ Jdot:

    qdd = Jd_W^+ xd + J_W^+ xdd + (d/dt N_W) qd_r + N_W qdd_r
        = J_W^+ (xdd - Jdot qd_r) + N_W qdd_r + Jd_W^+ J (qd - qd_r)       (xd = J qd).

This literal derivative gives J qdd + Jdot qd = xdd only while qd satisfies Eq. 5.13 exactly,
which the discrete update Eq. 5.16 does not keep. So PJTM here splits the derivative into the
task-space part and the null-space part and keeps each exact:

    qdd = J_W^+ (xdd - Jdot qd) + N_W qdd_r + N_W Jd_W^+ J (qd - qd_r).             (5.14)

- Task space: J J_W^+ = I and J N_W = 0, so J qdd + Jdot qd = xdd for *any* qd, qd_r (the
  tests check it).
- Null space: whenever N_W qd = N_W qd_r (Eq. 5.13 holds), d/dt (N_W qd) = d/dt (N_W qd_r): from
  N_W^2 = N_W, (d/dt N_W) e = N_W (d/dt N_W) e for e = qd - qd_r with N_W e = 0, and
  N_W (d/dt N_W) = -N_W Jd_W^+ J because N_W J_W^+ = 0. So the null-space velocity follows the
  redundant task, and this qdd then equals the literal time derivative of Eq. 5.13 (the tests check
  it against finite differences of Eq. 5.13 along the motion). The thesis's printed last term
  "N_W Jdot^+ J_W^+T (qd - qd_r)" is this N_W Jd_W^+ J (qd - qd_r) with the J garbled.

For W = M, with A = M^-1 and G = J A J^T: N_W Jd_W^+ = N_W (dA/dt J^T + A Jdot^T) G^-1 (the
N_W A J^T = 0 term drops), dA/dt = -A (dM/dt) A and dM/dt = C + C^T with Pinocchio's Coriolis
matrix C (the tests check dM/dt against finite differences). The resolution is
``swell.control.redundancy.resolve_acceleration``, which EJTM shares with a general W (Eq. 6.4).

Redundant task (Eq. 5.15) and its discrete velocity (Eq. 5.16):

    qdd_r(t) = M^-1 (Delta tau_g - tau_c - tau_b) - gamma qd,
    qd_r(t + dt) = N_W qd(t) + dt qdd_r(t),

with qd_r(0) = N_W qd(0) at the first tick after ``reset``. Delta tau_g is the gravity torque
(``gravity_torque``, App. C eq. 24) of the mean predicted change of gravity in the base frame

    Delta g = L^-1 sum_{i=1..L} (R_world_base(t+i)^T - R_world_base(t)^T) g        (Eq. 5.17)

from forecast base rotations, or, when the forecast carries ``gravity_base`` (L, 3), gravity
forecast directly in the base frame (Eqs. 5.18-5.19): Delta g = mean_i g_b(t+i) - g_b(t). The
thesis writes R_B^I(t+i) g; gravity (a world vector) enters the base frame through R^T, which is
what Eqs. 5.18-5.19 forecast directly, so both forms agree. L = 0: no gravity prediction.

Sign of Delta tau_g. App. C eq. 24 calls tau_g "the joint torques required to oppose
gravitational forces" but writes sum_i J_i^T [m_i g; 0], which with g the (downward) gravity
vector is the torque gravity exerts, the opposite sign. swell's ``gravity_torque`` is the
holding torque (Pinocchio's generalized gravity), and ``gravity_sign=+1`` (default) adds it as
Eq. 5.15 prints, reading Eq. 24 by its words; ``gravity_sign=-1`` reads Eq. 24 by its formula
(the null-space motion then follows the change of gravity, like the -tau_c - tau_b terms). Both
were simulated (RESULTS.md): neither makes the gravity prediction save torque on our models,
and -1 loses the task at long horizons sooner.

The applied torque is tau = M qdd + tau_c + tau_b + tau_g, clipped to the effort limits and
reported (see ``swell.control.wln.TorqueController``). A non-finite forecast (or forecast
rotations that are not rotations) is not used: Delta g is set to 0 for that tick, counted in
``diagnostics.forecast_rejections``, logged and given in the status (``"forecast_rejected: ..."``,
``fallback``). ``diagnostics.gravity_change`` holds the last tick's Delta g. Bad values in the
arm state, base measurement or reference give the safe command, gravity compensation
(``swell.control.wln``).
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin

from swell.control import _pjtm_kernel
from swell.control._wln_kernel import PD_OUTSIDE
from swell.control.acceleration import PDGains, TorqueTerms, desired_acceleration
from swell.control.base import (
    ArmState,
    BaseForecast,
    BaseMeasurement,
    Command,
    ForecastInput,
    Reference,
)
from swell.control.redundancy import Damping, resolve_acceleration
from swell.control.validation import InputCheck, is_finite
from swell.control.wln import TorqueController
from swell.errors import InvalidArgumentError
from swell.gravity import STANDARD_GRAVITY
from swell.robots.model import Robot
from swell.robots.validation import check_matrix, check_vector

logger = logging.getLogger(__name__)
_NO_ACC = np.empty(0)  # a reference without an acceleration (``_pd_kernel``)


def mean_gravity_change(
    R_world_base: np.ndarray,
    R_world_base_forecast: np.ndarray,
    gravity_world: np.ndarray = STANDARD_GRAVITY,
) -> np.ndarray:
    """Delta g, the mean predicted change of gravity in the base frame (Eq. 5.17), (3,) m/s^2.

    Args:
        R_world_base: current base orientation (3 x 3).
        R_world_base_forecast: forecast orientations at t+1 .. t+L, (L, 3, 3).
        gravity_world: g in the world frame.
    """
    R_now = check_matrix(R_world_base, (3, 3), "R_world_base")
    R_fc = np.asarray(R_world_base_forecast, dtype=float)
    if R_fc.ndim != 3 or R_fc.shape[1:] != (3, 3) or R_fc.shape[0] < 1:
        raise InvalidArgumentError(
            f"R_world_base_forecast must have shape (L, 3, 3) with L >= 1, got {R_fc.shape}",
            name="R_world_base_forecast",
        )
    g = check_vector(gravity_world, 3, "gravity_world")
    return _mean_gravity_change(R_now, R_fc, g)


def _mean_gravity_change(R_now: np.ndarray, R_fc: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Eq. 5.17 on checked inputs."""
    # R^T g for every lead: g_b(t+i)[j] = sum_k R[k, j] g[k]
    return np.einsum("lkj,k->j", R_fc, g) / R_fc.shape[0] - R_now.T @ g


def mean_gravity_change_base(gravity_base: np.ndarray, gravity_base_forecast: np.ndarray):
    """Delta g from gravity forecast directly in the base frame (Eqs. 5.18-5.19), (3,) m/s^2:
    mean_{i=1..L} g_b(t+i) - g_b(t), i.e. g_bar_b(t+L) - g_b(t)."""
    g_now = check_vector(gravity_base, 3, "gravity_base")
    g_fc = np.asarray(gravity_base_forecast, dtype=float)
    if g_fc.ndim != 2 or g_fc.shape[1] != 3 or g_fc.shape[0] < 1:
        raise InvalidArgumentError(
            f"gravity_base_forecast must have shape (L, 3) with L >= 1, got {g_fc.shape}",
            name="gravity_base_forecast",
        )
    return g_fc.mean(axis=0) - g_now


def mass_matrix_derivative(robot: Robot, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """dM/dt = C + C^T (Pinocchio's Coriolis matrix satisfies dM/dt - 2C skew), n x n."""
    C = pin.computeCoriolisMatrix(robot.model, robot.data, q, dq)
    return C + C.T


def _horizon(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise InvalidArgumentError(
            f"PJTM horizon L must be an integer >= 0 steps, got {value!r}", name="horizon"
        )
    return int(value)


class PJTM(TorqueController):
    """Predictive joint torque minimization (Eqs. 5.13-5.19).

    Args:
        robot, dt, gamma, gains, damping, effort_limit, gravity_world, damping_energy: as
            ``TorqueController`` (``damping_energy``: energy-modulated gamma, beyond the thesis).
        horizon: L, forecast steps used for the mean change of gravity (0: no prediction).
        gravity_sign: +1 or -1, the sign of Delta tau_g in Eq. 5.15 relative to the holding
            torque ``gravity_torque`` (see the module docstring).
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        horizon: int = 0,
        gamma: float = 0.5,
        gains: PDGains | None = None,
        damping: Damping | None = None,
        effort_limit: np.ndarray | None = None,
        gravity_world: np.ndarray = STANDARD_GRAVITY,
        gravity_sign: float = 1.0,
        damping_energy: float = 0.0,
    ) -> None:
        super().__init__(
            robot, dt, gamma, gains, damping, effort_limit, gravity_world, damping_energy
        )
        if gravity_sign not in (1, -1):
            raise InvalidArgumentError(
                f"gravity_sign must be +1 or -1, got {gravity_sign!r}", name="gravity_sign"
            )
        self.gravity_sign = float(gravity_sign)
        self.horizon = _horizon(horizon)
        self._dq_r: np.ndarray | None = None

    def reset(self) -> None:
        super().reset()
        self._dq_r = None

    def _forecast_values(self, forecast: BaseForecast | None) -> tuple[np.ndarray, bool] | None:
        """The forecast values Delta g is computed from, checked for shape: (the first L rows of
        ``gravity_base`` if the forecast has it, else of ``rotations``; whether they are
        gravity), or None for L = 0. A missing or wrongly shaped forecast raises
        ``InvalidArgumentError`` (a caller mistake, on every tick)."""
        L = self.horizon
        if L == 0:
            return None
        if forecast is None:
            raise InvalidArgumentError(
                f"PJTM with horizon L = {L} needs a base forecast; got None", name="forecast"
            )
        g_fc = getattr(forecast, "gravity_base", None)
        if g_fc is not None:
            g_fc = np.asarray(g_fc, dtype=float)
            if g_fc.ndim != 2 or g_fc.shape[0] < L or g_fc.shape[1] != 3:
                raise InvalidArgumentError(
                    f"forecast.gravity_base must have shape (L, 3) with L >= {L}, got {g_fc.shape}",
                    name="forecast.gravity_base",
                )
            return g_fc[:L], True
        rot = np.asarray(forecast.rotations, dtype=float)
        if rot.ndim != 3 or rot.shape[0] < L or rot.shape[1:] != (3, 3):
            raise InvalidArgumentError(
                f"forecast.rotations must have shape (L, 3, 3) with L >= {L}, got {rot.shape}",
                name="forecast.rotations",
            )
        return rot[:L], False

    def gravity_change(self, base: BaseMeasurement, forecast: BaseForecast | None) -> np.ndarray:
        """Delta g for this tick (Eq. 5.17, or 5.18-5.19 if the forecast has ``gravity_base``).

        ``InvalidArgumentError`` for a missing or wrongly shaped forecast; a non-finite one, or
        forecast rotations that are not rotations, give NaN (counted in
        ``diagnostics.forecast_rejections``), which :meth:`_predicted_terms` turns into no
        prediction for the tick.
        """
        return self._gravity_change(base.T_world_base.rotation, self._forecast_values(forecast))

    def _gravity_change(
        self, R_now: np.ndarray, forecast_values: tuple[np.ndarray, bool] | None
    ) -> np.ndarray:
        """``gravity_change`` from the base rotation and ``_forecast_values``."""
        if forecast_values is None:
            return np.zeros(3)
        values, is_gravity = forecast_values
        if not is_gravity:
            # the rotations checked and Eq. 5.17 in one compiled call
            g = self.gravity_world
            delta_g = np.empty(3)
            if _pjtm_kernel.gravity_change(values, len(values), g, R_now.T @ g, delta_g):
                return delta_g
        elif np.isfinite(values).all():
            return mean_gravity_change_base(R_now.T @ self.gravity_world, values)
        diagnostics = self.diagnostics
        diagnostics.forecast_rejections += 1
        log = logger.warning if diagnostics.forecast_rejections == 1 else logger.debug
        log(
            "%s: non-finite base forecast (or not rotations), no gravity prediction this "
            "tick (%d so far)",
            type(self).__name__,
            diagnostics.forecast_rejections,
        )
        return np.full(3, np.nan)

    def _predicted_terms(
        self,
        checked: InputCheck,
        forecast_values: tuple[np.ndarray, bool] | None,
        fill_pose: bool = True,
    ) -> tuple[np.ndarray, TorqueTerms, list[str]]:
        """Delta g of this tick (Eq. 5.17; zero, with a note, if the forecast was rejected),
        the tick's dynamic terms and the status notes so far, from checked inputs and the
        ``_forecast_values`` (``fill_pose``: as ``TorqueController._terms``)."""
        if forecast_values is None:  # L = 0: no prediction, nothing to check
            terms, notes = self._terms(checked, fill_pose)
            delta_g = self.diagnostics.gravity_change = np.zeros(3)
            return delta_g, terms, notes
        delta_g = self._gravity_change(checked.R, forecast_values)
        terms, notes = self._terms(checked, fill_pose)
        if not is_finite(delta_g):
            delta_g = np.zeros(3)
            notes.append("forecast_rejected: non-finite forecast, no gravity prediction")
        self.diagnostics.gravity_change = delta_g
        return delta_g, terms, notes

    def _safe(self, checked: InputCheck, fault: str, invalid_input: bool = True) -> Command:
        """``TorqueController._safe``, with no gravity prediction for the tick."""
        if self.horizon:
            self.diagnostics.gravity_change = np.zeros(3)
        return super()._safe(checked, fault, invalid_input)

    def _gravity_torque(self, q: np.ndarray, delta_g: np.ndarray) -> np.ndarray:
        """Delta tau_g = tau_g(q) for gravity ``delta_g`` in the base frame (``gravity_torque``
        on checked inputs; zero without prediction)."""
        robot = self.robot
        if not self.horizon:
            return np.zeros(robot.nv)
        self._ws.model_gravity[:] = delta_g  # the model's gravity (a view of its vector)
        tau = pin.computeGeneralizedGravity(robot.model, robot.data, q)
        return tau if self.gravity_sign == 1.0 else -tau  # tau * 1.0 is tau, bit for bit

    def step(
        self, arm: ArmState, base: BaseMeasurement, forecast: ForecastInput, reference: Reference
    ) -> Command:
        """One tick: PD task acceleration (5.20), predicted gravity (5.17), redundant task
        (5.15), acceleration resolution (5.14), discrete task velocity (5.16), computed torque.
        Bad input: the safe command (``swell.control.wln``)."""
        checked = self._guard.check(arm, base, reference, 1)  # ``_check``
        forecast_values = self._forecast_values(forecast)  # its shape, checked on every tick
        if checked.fault is not None:
            return self._safe(checked, checked.fault)
        damping = self.damping
        exact_damping = type(damping) is Damping
        delta_g, terms, notes = self._predicted_terms(checked, forecast_values, not exact_damping)
        dq = terms.dq
        q = checked.q
        delta_tau_g = self._gravity_torque(q, delta_g)
        gamma = self.effective_gamma(terms) if self.damping_energy else self.gamma
        robot = self.robot
        coriolis = pin.computeCoriolisMatrix(robot.model, robot.data, q, dq)
        first = self._dq_r is None
        if exact_damping:
            # the PD law, Eqs. 5.14-5.16 and the torque in one compiled call (``_pjtm_kernel``)
            reference = checked.reference
            acc_d = getattr(reference, "acceleration_world", None)
            out = np.empty((4, robot.nv))
            lam2, flags = _pjtm_kernel.pjtm_step(
                *terms._pose_inputs,  # made into terms.pose_motion first
                terms._pose_motion,
                reference.positions,
                reference.rotations,
                reference.twist_world,
                _NO_ACC if acc_d is None else acc_d,
                self.gains.vector,
                terms.R_world_base,
                terms.jacobian,
                terms.jacobian_dot,
                terms.mass_inv,
                terms.mass,
                coriolis,
                terms.bias,
                terms.gravity,
                delta_tau_g,
                dq,
                dq if first else self._dq_r,
                first,
                gamma,
                damping.threshold,
                damping.max_damping,
                self.dt,
                self.effort_limit,
                out,
            )
            terms._pose_inputs = None  # pose_motion filled by the kernel
            if not flags & PD_OUTSIDE:
                ddq, tau, predicted, self._dq_r = out
                if not (flags or notes or lam2 > 0):  # the common tick (``_finish``'s first)
                    diagnostics = self.diagnostics
                    diagnostics.joint_acceleration = ddq
                    diagnostics.torque_demand = tau
                    return Command(predicted, tau, ddq, None, False, 1.0, False, "ok")
                return self._finish(checked, ddq, notes, lam2, tau, predicted, None, flags)
        # an orientation error beyond the PD kernel's log3: the numpy PD law
        accel_world = desired_acceleration(terms, checked.reference, self.gains)
        mass_dot = coriolis + coriolis.T  # ``mass_matrix_derivative``
        if exact_damping:
            ddq, lam2, self._dq_r, *result = _pjtm_kernel.pjtm_tick(
                accel_world,
                terms.R_world_base,
                terms.drift_base,
                terms.jacobian,
                terms.jacobian_dot,
                terms.mass_inv,
                terms.mass,
                mass_dot,
                terms.bias,
                terms.gravity,
                delta_tau_g,
                dq,
                dq if first else self._dq_r,
                first,
                gamma,
                damping.threshold,
                damping.max_damping,
                self.dt,
                self.effort_limit,
            )
            return self._finish(checked, ddq, notes, lam2, *result)
        # a Damping subclass (its own lambda^2): the numpy pieces
        task = terms.task_error(accel_world)
        res, lam2 = self._resolution(terms.jacobian, terms.mass_inv)
        ddq_r = terms.mass_inv @ (delta_tau_g - terms.bias) - gamma * dq  # Eq. 5.15
        null_dq = res.null(dq)
        dq_r = null_dq if self._dq_r is None else self._dq_r
        ddq = resolve_acceleration(  # Eq. 5.14
            res, task, terms.jacobian_dot, terms.mass_inv, dq, dq_r, ddq_r, mass_dot=mass_dot
        )
        self._dq_r = null_dq + self.dt * ddq_r  # Eq. 5.16, for the next tick
        return self._command(checked, terms, ddq, notes, lam2)
