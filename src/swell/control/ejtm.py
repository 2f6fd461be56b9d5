"""External Joint Torque Minimization, EJTM (Section 6.3.2, Eqs. 6.3-6.16), with joint-limit
weighting (Section 6.3.3), massless virtual joints (Section 6.4.2) and PJTM's predicted gravity
on a moving base (Section 6.5, Eq. 6.25).

The wrench w the arm applies and its joint torque J^T R w are ``swell.robots.wrench``
(``ExternalWrench``, ``wrench_joint_torque``); the applied torque is

    tau = M qdd + tau_c + tau_b + tau_g + J^T R w.                                      (6.1)

The WLN baseline with the wrench (Eqs. 6.5-6.6) is ``swell.control.wln_external``; the weighting W
(Eqs. 6.17-6.18, 6.23-6.24) is ``swell.control.joint_limits``.

EJTM cost and gradient (Eqs. 6.7-6.10). c(q) = 1/2 tau_hat^T G tau_hat with tau_hat = J_i^T R w_hat,
w_hat = w / |w|, G = diag(tau_max^-2) (Eq. 6.8; 0 for joints without a finite effort limit, e.g.
virtual joints). Its gradient, written out correctly (Eq. 6.10 as printed has the transposes
garbled):

    dc/dq_j = tau_hat^T G d tau_hat/dq_j,
    d tau_hat/dq_j = (dJ_i/dq_j)^T R w_hat + J_i^T (dR/dq_j) w_hat,

with dJ_i/dq_j exact from Pinocchio (``Robot.jacobian_derivative``) and, for a local wrench,
(dR/dq_j) w_hat = [S(omega_j) f_b; S(omega_j) m_b], omega_j the j-th column of the angular part
of J_i and [f_b; m_b] = R w_hat (a world or base wrench has dR/dq = 0). The tests check it
against central finite differences of c.

Redundant task (Eqs. 6.11, 6.15, 6.16, 6.25). qd_r = -alpha W^-1 grad c: the printed Eq. 6.11 is
"alpha W^-1 grad c with alpha < 0 to minimise"; here alpha >= 0 is the step size (Tables 6.2, 6.4
and 6.5 give positive values) and the sign is explicit. Its acceleration is the backward
difference of Eq. 6.15 plus the local-torque terms of Eq. 6.16 / 6.25:

    qdd_r(t) = (qd_r(t) - qd_r(t - dt)) / dt + beta M^-1 (Delta tau_g - tau_c - tau_b - J^T R w)
               - gamma qd,

Delta tau_g is PJTM's predicted-gravity torque (Eq. 5.17, horizon L > 0; L = 0: none) and tau_b
the base-induced torques; on a fixed base with L = 0 and gamma = 0 this is Eq. 6.16.

Which qd_r(t - dt)? By default (``null_space_anchor="observed"``) the backward difference uses
the null-space velocity the arm actually has, N_W qd(t), in place of qd_r(t - dt), as Eq. 5.16
does for PJTM: while the null-space task is tracked the two coincide (see ``swell.control.pjtm``),
and otherwise the difference pulls the null-space velocity back onto qd_r = -alpha W^-1 grad c
in one tick, so the joint-limit weighting of W (which scales qd_r down on a joint nearing its
limit) acts at the velocity level as Chan & Dubey's does. The local terms then act within the
tick (they shape the torque, as WLN's term does) rather than accumulating into a velocity.
``null_space_anchor="printed"`` keeps the previous tick's qd_r (first tick: N_W qd): the local
terms then integrate into a null-space velocity that nothing brakes; on ch6_heavy_lifting that
anchor ran away (RESULTS.md, Chapter 6 moving base: "the printed anchor having run away on heavy
lifting"), which is why it is not the default.

Acceleration resolution (Eq. 6.4, re-derived as for PJTM's Eq. 5.14 with a general W):

    qdd = J_W^+ (xdd - Jdot qd) + N_W qdd_r + N_W Jd_W^+ J (qd - qd_r),
    N_W Jd_W^+ = N_W (dA/dt J^T + A Jdot^T) (J A J^T)^-1,   A = W^-1,

which is the minimiser of 1/2 (qdd - a)^T W (qdd - a) subject to J qdd + Jdot qd = xdd with
a = qdd_r + Jd_W^+ J (qd - qd_r) (the tests check it against a KKT solve), so J qdd + Jdot qd = xdd
exactly for any state (``swell.control.redundancy.resolve_acceleration``, shared with PJTM).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from swell.control.acceleration import PDGains, TorqueTerms, desired_acceleration
from swell.control.base import (
    ArmState,
    BaseMeasurement,
    Command,
    ForecastInput,
    Reference,
)
from swell.control.joint_limits import limit_penalty, weight_inverse, weight_inverse_rate
from swell.control.pjtm import PJTM, mass_matrix_derivative
from swell.control.redundancy import Damping, resolve_acceleration
from swell.errors import InvalidArgumentError
from swell.gravity import STANDARD_GRAVITY
from swell.robots.model import Robot
from swell.robots.validation import check_nonnegative
from swell.robots.wrench import ExternalWrench, check_wrench, frame_jacobian, wrench_joint_torque

_WORLD = pin.ReferenceFrame.WORLD


def torque_weighting(effort_limit: np.ndarray) -> np.ndarray:
    """Diagonal of G (Eq. 6.8): tau_max,i^-2; 0 for joints without a finite limit."""
    limit = np.asarray(effort_limit, dtype=float)
    return np.where(np.isfinite(limit), 1.0 / np.where(np.isfinite(limit), limit, 1.0) ** 2, 0.0)


def _unit_in_base(robot, q, wrench, R_world_base):
    """(frame index, J_i, w_hat = R w / |w| (zero for a zero wrench)) at q."""
    fid = wrench.frame_id(robot)
    jac = frame_jacobian(robot, q, fid)
    w = wrench.in_base(robot, fid, R_world_base)
    norm = float(np.linalg.norm(wrench.wrench))
    if norm == 0:
        return fid, jac, np.zeros(6)
    return fid, jac, w / norm


def ejtm_cost(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    weight: np.ndarray,
    R_world_base: np.ndarray | None = None,
) -> float:
    """c(q) = 1/2 tau_hat^T G tau_hat, tau_hat = J^T R w_hat (Eq. 6.7); ``weight`` = diag(G)."""
    q = robot.check_q(q)
    _, jac, w_hat = _unit_in_base(robot, q, wrench, R_world_base)
    tau_hat = jac.T @ w_hat
    return 0.5 * float(tau_hat @ (weight * tau_hat))


def ejtm_gradient(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    weight: np.ndarray,
    R_world_base: np.ndarray | None = None,
) -> np.ndarray:
    """grad c(q) (Eqs. 6.9-6.10, corrected as in the module docstring), (n,)."""
    q = robot.check_q(q)
    fid, jac, w_hat = _unit_in_base(robot, q, wrench, R_world_base)
    if not np.any(w_hat):
        return np.zeros(robot.nv)
    tau_hat = jac.T @ w_hat
    g_tau = weight * tau_hat  # G tau_hat
    frame = robot.model.frames[fid].name
    d_jac = robot.jacobian_derivative(q, frame)  # (n, 6, n): d_jac[j] = dJ/dq_j
    grad = np.einsum("jrc,r,c->j", d_jac, w_hat, g_tau)  # tau_hat^T G (dJ/dq_j)^T w_hat
    if wrench.expressed_in == "local":
        # (dR/dq_j) w_hat = [omega_j x f_b; omega_j x m_b]; J (G tau_hat) dotted with it
        omega = jac[3:]  # (3, n)
        jg = jac @ g_tau  # (6,)
        f_b, m_b = w_hat[:3], w_hat[3:]
        grad += np.cross(omega.T, f_b) @ jg[:3] + np.cross(omega.T, m_b) @ jg[3:]
    return grad


def _wrench_terms(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    weight: np.ndarray,
    R_world_base: np.ndarray,
) -> tuple[np.ndarray, float, np.ndarray]:
    """(J^T R w, c(q), grad c(q)) of ``wrench_joint_torque``, ``ejtm_cost`` and
    ``ejtm_gradient`` from one frame Jacobian and one first-order kinematics-derivative pass.

    grad_j = w_hat^T (dJ/dq_j) u with u = G tau_hat is the q-derivative of w_hat . (J u), the
    frame's twist for joint velocity u. Pinocchio differentiates the spatial velocity [v_o; omega]
    (WORLD, at the origin of the base frame); the frame's linear velocity is v_o + omega x p, so

        d(J u)/dq_j = [dv_o/dq_j + d omega/dq_j x p + omega x J_v e_j;  d omega/dq_j]

    and grad = (dV/dq)^T [w_f; p x w_f + w_m] + J_v^T (w_f x omega), [w_f; w_m] = w_hat. The
    tests check it against the Jacobian derivatives and against finite differences of c.
    """
    fid = wrench.frame_id(robot)
    model, data = robot.model, robot.data
    jac = frame_jacobian(robot, q, fid)
    p = data.oMf[fid].translation
    ext = wrench_joint_torque(robot, q, wrench, R_world_base, jac, fid)
    norm = float(np.linalg.norm(wrench.wrench))
    if norm == 0:
        return ext, 0.0, np.zeros(robot.nv)
    w_hat = wrench.in_base(robot, fid, R_world_base) / norm
    tau_hat = jac.T @ w_hat
    g_tau = weight * tau_hat  # G tau_hat
    cost = 0.5 * float(tau_hat @ g_tau)
    pin.computeForwardKinematicsDerivatives(model, data, q, g_tau, np.zeros(robot.nv))
    dv_dq = pin.getFrameVelocityDerivatives(model, data, fid, _WORLD)[0]
    f_b, m_b = w_hat[:3], w_hat[3:]
    omega = jac[3:] @ g_tau
    at_origin = np.concatenate((f_b, pin.skew(p) @ f_b + m_b))
    grad = dv_dq.T @ at_origin + jac[:3].T @ (pin.skew(f_b) @ omega)
    if wrench.expressed_in == "local":
        # (dR/dq_j) w_hat = [omega_j x f_b; omega_j x m_b]; J (G tau_hat) dotted with it
        jg = jac @ g_tau  # (6,)
        grad += jac[3:].T @ (pin.skew(f_b) @ jg[:3] + pin.skew(m_b) @ jg[3:])
    return ext, cost, grad


class EJTM(PJTM):
    """External joint torque minimization (Eqs. 6.3-6.18, 6.23-6.25), optionally with PJTM's
    predicted gravity (horizon L > 0, Section 6.5).

    Args:
        robot, dt, gains, damping, effort_limit, gravity_world: as ``TorqueController``.
        wrench: the wrench the arm applies (``ExternalWrench``).
        alpha: gradient step of the redundant task (Eq. 6.11), >= 0.
        beta: weight of the local dynamic torques (Eqs. 6.16, 6.25), >= 0.
        gamma: null-space damping (Eq. 6.25), >= 0.
        horizon: L for PJTM's predicted change of gravity (Eq. 5.17); 0: plain EJTM.
        joint_limits: use the Chan & Dubey weighting of Eqs. 6.17-6.18 (Section 6.3.3).
        null_space_anchor: ``"observed"`` (default) or ``"printed"``: which qd_r(t - dt) the
            backward difference of Eq. 6.15 uses (module docstring).
        gravity_sign: sign of PJTM's Delta tau_g (``swell.control.pjtm``), +1 or -1.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        wrench: ExternalWrench,
        alpha: float = 0.8,
        beta: float = 0.1,
        gamma: float = 0.0,
        horizon: int = 0,
        gains: PDGains | None = None,
        damping: Damping | None = None,
        effort_limit: np.ndarray | None = None,
        gravity_world: np.ndarray = STANDARD_GRAVITY,
        joint_limits: bool = True,
        null_space_anchor: str = "observed",
        gravity_sign: float = 1.0,
    ) -> None:
        super().__init__(
            robot, dt, horizon, gamma, gains, damping, effort_limit, gravity_world, gravity_sign
        )
        self.wrench = check_wrench(robot, wrench)
        self.alpha = check_nonnegative(alpha, "EJTM alpha")
        self.beta = check_nonnegative(beta, "EJTM beta")
        self.joint_limits = bool(joint_limits)
        if null_space_anchor not in ("observed", "printed"):
            raise InvalidArgumentError(
                f"null_space_anchor must be 'observed' or 'printed', got {null_space_anchor!r}",
                name="null_space_anchor",
            )
        self.anchor_observed = null_space_anchor == "observed"
        self.torque_weight = torque_weighting(self.effort_limit)
        self._dq_r_previous: np.ndarray | None = None

    def reset(self) -> None:
        super().reset()
        self._dq_r_previous = None

    def limit_penalty(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(|dH/dq_i| on the joints moving toward a limit, else 0; its time derivative), Eqs.
        6.17-6.18 (``swell.control.joint_limits.limit_penalty``); zeros with ``joint_limits``
        off."""
        robot = self.robot
        if not self.joint_limits:
            return np.zeros(robot.nv), np.zeros(robot.nv)
        return limit_penalty(q, dq, robot.lower, robot.upper)

    def weights(self, terms: TorqueTerms, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A = W^-1 (Eqs. 6.17-6.18, 6.24) and dA/dt (``swell.control.joint_limits``)."""
        robot = self.robot
        penalty, penalty_rate = self.limit_penalty(q, terms.dq)
        mass_dot = mass_matrix_derivative(robot, q, terms.dq)
        a = weight_inverse(terms.mass, terms.mass_inv, penalty, robot.virtual)
        a_dot = weight_inverse_rate(
            a, terms.mass_inv, mass_dot, penalty, penalty_rate, robot.virtual
        )
        return a, a_dot

    def step(
        self, arm: ArmState, base: BaseMeasurement, forecast: ForecastInput, reference: Reference
    ) -> Command:
        """One tick: PD (Eq. 5.20), W (6.17-6.18 / 6.24), grad c (6.9-6.10), qd_r (6.11),
        qdd_r (6.15-6.16 / 6.25), qdd (6.4), tau (6.1)."""
        delta_g, terms, notes = self._predicted_terms(arm, base, forecast)
        q = np.asarray(arm.q, dtype=float)
        dq = terms.dq
        ext, _, grad = _wrench_terms(
            self.robot, q, self.wrench, self.torque_weight, terms.R_world_base
        )
        task = terms.task_error(desired_acceleration(terms, reference, self.gains))

        a, a_dot = self.weights(terms, q)
        res, lam2 = self._resolution(terms.jacobian, a)

        dq_r = -self.alpha * (a @ grad)  # Eq. 6.11 (alpha >= 0, sign explicit)
        local = terms.mass_inv @ (self._gravity_torque(q, delta_g) - terms.bias - ext)
        anchor_observed = self.anchor_observed or self._dq_r_previous is None
        previous = res.null(dq) if anchor_observed else self._dq_r_previous
        ddq_r = (dq_r - previous) / self.dt + self.beta * local - self.gamma * dq  # 6.16 / 6.25
        self._dq_r_previous = dq_r
        ddq = resolve_acceleration(  # Eq. 6.4
            res, task, terms.jacobian_dot, a, dq, dq_r, ddq_r, weight_inv_dot=a_dot
        )
        return self._command(terms, ddq, notes, lam2, ext)
