"""Joint torque minimization with large external forces (Chapter 6): the WLN baseline with the
external wrench (Section 6.3.1, Eqs. 6.5-6.6), External Joint Torque Minimization, EJTM
(Section 6.3.2, Eqs. 6.7-6.16), joint-limit weighting (Section 6.3.3, Eqs. 6.17-6.18), massless
virtual joints (Section 6.4.2, Eqs. 6.23-6.24) and EJTM combined with PJTM on a moving base
(Section 6.5, Eq. 6.25).

External wrench. ``ExternalWrench`` is the wrench w the arm *applies* at a frame {i}
([force; moment about the frame origin]), expressed in ``"world"`` (a payload's weight,
w = [-m_o g; 0], Eq. 6.20 with g the world gravity vector), ``"base"`` or ``"local"`` (frame {i}
itself: the 25 N nozzle force of Eq. 6.21 along z of {6}). Its joint torque is J_i^T R w
(Eqs. 6.1, 6.2, 6.22) with J_i the base-frame (LOCAL_WORLD_ALIGNED) Jacobian of {i} and R the
rotation of w into the base frame: blockdiag(R_base_world) for a world wrench, I for a base
wrench, blockdiag(R_base_i) for a local one. The applied torque is

    tau = M qdd + tau_c + tau_b + tau_g + J^T R w.                                      (6.1)

The payload's own inertia (Eq. 6.19) is left out, as the thesis allows for slow motion (Eq. 6.20);
the plant applies the same static wrench, so model and plant agree.

WLN with external forces (Eqs. 6.5, 6.6). Minimising 1/2 tau'^T M^-1 tau' subject to
J qdd + Jdot qd = xdd, with tau' = M qdd + tau_c + tau_b + J^T R w + gamma M qd (gravity excluded
as in Nedungadi & Kazerounian), gives by Lagrange multipliers

    qdd = J_M^+ (xdd - Jdot qd) - N_M (M^-1 (tau_c + tau_b + J^T R w) + gamma qd).

The printed Eqs. 6.5-6.6 have "+ N_M M^-1 (...)" and "N_M (M^-1 (...) - gamma qd)": the sign of the
torque term is flipped against Eq. 5.11/5.12 and against the Lagrange solution; the tests check the
form above against a direct KKT solve.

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

Weighting (Eqs. 6.17, 6.18, 6.23, 6.24). W = M + D, D = diag(|dH/dq_i|) on the joints moving toward
a limit (Chan & Dubey's H, ``swell.control.redundancy.joint_limit_gradient``), else 0. With
massless virtual joints M is singular; Eq. 6.24 prints W~^-1 = (W^-1 + M~^-1)^-1, which is the
weight W~ itself (an inverse of a positive definite sum): its inverse is

    W~^-1 = W_JL^-1 + M~^-1,    W_JL = diag(1 + |dH/dq_i| toward a limit, else 1),     (6.24)

with M~^-1 = blockdiag(M_R^-1, 0) (Eq. 6.23). W~^-1 is positive definite, so the virtual joints
take part in the null-space motion (with M~^-1 alone they never move: the WLN baseline on the
9-DOF blasting model is then the exact 6-DOF solution).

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
terms integrate into a null-space velocity that nothing brakes; on ch6_heavy_lifting that drives
joint 3 into its limit at about 10.6 s and the run diverges (see /tmp/ch6/NOTES.md of the
change), which is why it is not the default.

Acceleration resolution (Eq. 6.4, re-derived as for PJTM's Eq. 5.14 with a general W):

    qdd = J_W^+ (xdd - Jdot qd) + N_W qdd_r + N_W Jd_W^+ J (qd - qd_r),
    N_W Jd_W^+ = N_W (dA/dt J^T + A Jdot^T) (J A J^T)^-1,   A = W^-1,

which is the minimiser of 1/2 (qdd - a)^T W (qdd - a) subject to J qdd + Jdot qd = xdd with
a = qdd_r + Jd_W^+ J (qd - qd_r) (the tests check it against a KKT solve), so J qdd + Jdot qd = xdd
exactly for any state. dA/dt = -A (dM/dt + dD/dt) A (dM/dt = C + C^T; dD/dt_ii =
sign(dH/dq_i) d2H/dq_i^2 qd_i on the active joints, the active set held fixed over the tick); with
virtual joints dA/dt = -W_JL^-1 dW_JL/dt W_JL^-1 + blockdiag(-M_R^-1 dM_R/dt M_R^-1, 0).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from swell.control.acceleration import PDGains, TorqueTerms, desired_acceleration
from swell.control.base import ArmState, BaseForecast, BaseMeasurement, Command, Reference
from swell.control.pjtm import PJTM, mass_matrix_derivative
from swell.control.redundancy import (
    Damping,
    joint_limit_gradient,
)
from swell.control.wln import WLN
from swell.robots import Robot
from swell.robots.dynamics import STANDARD_GRAVITY
from swell.robots.validation import check_vector

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    njit = None

logger = logging.getLogger(__name__)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_WORLD = pin.ReferenceFrame.WORLD
EXPRESSED_IN = ("world", "base", "local")


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class ExternalWrench:
    """A wrench the arm applies at a frame (Eqs. 6.1, 6.2, 6.20-6.22).

    Attributes:
        wrench: [force (N); moment (N m) about the frame origin] (6,), the wrench the arm exerts
            on the environment (the environment pushes back with -wrench).
        frame: the frame it acts at (None: the robot's end-effector frame).
        expressed_in: ``"world"``, ``"base"`` or ``"local"`` (the acting frame itself).
    """

    wrench: np.ndarray
    frame: str | None = None
    expressed_in: str = "world"

    def __post_init__(self) -> None:
        w = np.asarray(self.wrench, dtype=float)
        if w.shape != (6,):
            raise ValueError(f"wrench must be 6 numbers [force; moment], got shape {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ValueError(f"wrench must be finite, got {w}")
        object.__setattr__(self, "wrench", w)
        if self.expressed_in not in EXPRESSED_IN:
            raise ValueError(
                f"wrench expressed_in must be one of {EXPRESSED_IN}, got {self.expressed_in!r}"
            )

    @classmethod
    def payload(
        cls, mass: float, gravity_world: np.ndarray = STANDARD_GRAVITY, frame: str | None = None
    ) -> ExternalWrench:
        """Holding a payload of ``mass`` kg at ``frame``: w = [-m g; 0] in the world (Eq. 6.20)."""
        if not (np.isfinite(mass) and mass >= 0):
            raise ValueError(f"payload mass must be finite and >= 0 kg, got {mass!r}")
        g = check_vector(gravity_world, 3, "gravity_world")
        return cls(np.concatenate((-mass * g, np.zeros(3))), frame, "world")

    def frame_id(self, robot: Robot) -> int:
        return robot.ee_frame_id if self.frame is None else robot.frame_id(self.frame)

    def rotation_to_base(self, robot: Robot, fid: int, R_world_base: np.ndarray) -> np.ndarray:
        """The 3 x 3 block of R (Eq. 6.2): rotates the wrench into the base frame (needs the
        frame placements of ``robot.data`` up to date for a local wrench)."""
        if self.expressed_in == "world":
            return np.asarray(R_world_base, dtype=float).T
        if self.expressed_in == "base":
            return np.eye(3)
        return robot.data.oMf[fid].rotation


def frame_jacobian(robot: Robot, q: np.ndarray, fid: int) -> np.ndarray:
    """Base-frame (LOCAL_WORLD_ALIGNED) Jacobian of frame ``fid``; updates ``robot.data.oMf``."""
    jac = pin.computeFrameJacobian(robot.model, robot.data, q, fid, _LWA)
    pin.updateFramePlacement(robot.model, robot.data, fid)
    return jac


def external_wrench_torque(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    R_world_base: np.ndarray | None = None,
) -> np.ndarray:
    """J^T R w, the joint torque that applies ``wrench`` (Eqs. 6.1, 6.2, 6.22), (n,) N m."""
    q = robot.check_q(q)
    R_wb = np.eye(3) if R_world_base is None else R_world_base
    fid = wrench.frame_id(robot)
    jac = frame_jacobian(robot, q, fid)
    rot = wrench.rotation_to_base(robot, fid, R_wb)
    w = wrench.wrench
    return jac.T @ np.concatenate((rot @ w[:3], rot @ w[3:]))


def torque_weighting(effort_limit: np.ndarray) -> np.ndarray:
    """Diagonal of G (Eq. 6.8): tau_max,i^-2; 0 for joints without a finite limit."""
    limit = np.asarray(effort_limit, dtype=float)
    return np.where(np.isfinite(limit), 1.0 / np.where(np.isfinite(limit), limit, 1.0) ** 2, 0.0)


def _unit_in_base(robot, q, wrench, R_world_base):
    fid = wrench.frame_id(robot)
    jac = frame_jacobian(robot, q, fid)
    rot = wrench.rotation_to_base(robot, fid, R_world_base)
    w = wrench.wrench
    norm = float(np.linalg.norm(w))
    if norm == 0:
        return fid, jac, np.zeros(6)
    return fid, jac, np.concatenate((rot @ w[:3], rot @ w[3:])) / norm


def ejtm_cost(
    robot: Robot,
    q: np.ndarray,
    wrench: ExternalWrench,
    weight: np.ndarray,
    R_world_base: np.ndarray | None = None,
) -> float:
    """c(q) = 1/2 tau_hat^T G tau_hat, tau_hat = J^T R w_hat (Eq. 6.7); ``weight`` = diag(G)."""
    q = robot.check_q(q)
    R_wb = np.eye(3) if R_world_base is None else R_world_base
    _, jac, w_hat = _unit_in_base(robot, q, wrench, R_wb)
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
    R_wb = np.eye(3) if R_world_base is None else R_world_base
    fid, jac, w_hat = _unit_in_base(robot, q, wrench, R_wb)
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
    """(J^T R w, c(q), grad c(q)) of ``external_wrench_torque``, ``ejtm_cost`` and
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
    rot = wrench.rotation_to_base(robot, fid, R_world_base)
    p = data.oMf[fid].translation
    w = wrench.wrench
    w_b = np.concatenate((rot @ w[:3], rot @ w[3:]))
    ext = jac.T @ w_b
    norm = float(np.linalg.norm(w))
    if norm == 0:
        return ext, 0.0, np.zeros(robot.nv)
    w_hat = w_b / norm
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


_CURVATURE_STEP = 1e-6


def _curvature_derivative(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """d2H/dq_i^2 of the (separable) Chan & Dubey cost, by a central difference."""
    h = _CURVATURE_STEP
    return (
        joint_limit_gradient(q + h, lower, upper) - joint_limit_gradient(q - h, lower, upper)
    ) / (2 * h)


def _limit_penalty_python(q, dq, lower, upper, h, penalty, rate):
    """``EJTM.limit_penalty`` joint by joint, the arithmetic of ``joint_limit_gradient`` (at q - h,
    q, q + h) and ``_curvature_derivative`` in the same order (compiled with numba: the numpy
    form is some 25 calls on 7-vectors)."""
    for i in range(q.size):
        low, up = lower[i], upper[i]
        span = up - low
        if not np.isfinite(span):
            penalty[i] = 0.0
            rate[i] = 0.0
            continue
        grads = np.empty(3)
        for k in range(3):
            qi = q[i] + (-h, 0.0, h)[k]
            to_upper = max(up - qi, 1e-9)
            to_lower = max(qi - low, 1e-9)
            grads[k] = span**2 * (2 * qi - up - low) / (4 * to_upper**2 * to_lower**2)
        r = np.sign(grads[1]) * ((grads[2] - grads[0]) / (2 * h)) * dq[i]
        if r > 0:
            penalty[i] = abs(grads[1])
            rate[i] = r
        else:
            penalty[i] = 0.0
            rate[i] = 0.0


_limit_penalty_kernel = (
    None if njit is None else njit(cache=True, nogil=True)(_limit_penalty_python)
)


def ejtm_weight_inverse(
    mass: np.ndarray,
    mass_inv: np.ndarray,
    limit_penalty: np.ndarray,
    virtual: np.ndarray,
) -> np.ndarray:
    """A = W^-1 of Eqs. 6.17-6.18 (W = M + diag(penalty)) or of Eq. 6.24 with virtual joints
    (W~^-1 = diag(1 + penalty)^-1 + M~^-1). ``limit_penalty`` is |dH/dq_i| on joints moving
    toward a limit, else 0."""
    if np.any(virtual):
        return np.diag(1.0 / (1.0 + limit_penalty)) + mass_inv
    if not np.any(limit_penalty):
        return mass_inv
    weight = mass + np.diag(limit_penalty)
    factor, info = lapack.dpotrf(weight)  # W is positive definite: invert by its Cholesky factor
    if info:
        return np.linalg.inv(weight)
    return lapack.dpotrs(factor, np.eye(weight.shape[0]))[0]


def resolve_acceleration(
    jacobian: np.ndarray,
    jacobian_dot: np.ndarray,
    weight_inv: np.ndarray,
    weight_inv_dot: np.ndarray,
    xdd: np.ndarray,
    dq: np.ndarray,
    dq_r: np.ndarray,
    ddq_r: np.ndarray,
    lam2: float = 0.0,
) -> np.ndarray:
    """qdd of Eq. 6.4 for a general weight A = W^-1 and its time derivative (module docstring):

        qdd = J_W^+ (xdd - Jdot qd) + N_W qdd_r + N_W (dA/dt J^T + A Jdot^T) G^-1 J (qd - qd_r),

    G = J A J^T (+ lambda^2 I near a singularity).
    """
    jac, a = jacobian, weight_inv
    aj = a @ jac.T
    gram = jac @ aj
    if lam2:
        gram = gram + lam2 * np.eye(gram.shape[0])
    pinv = np.linalg.solve(gram.T, aj.T).T
    null = np.eye(a.shape[0]) - pinv @ jac
    y = np.linalg.solve(gram, jac @ (dq - dq_r))
    curvature = null @ (weight_inv_dot @ (jac.T @ y) + a @ (jacobian_dot.T @ y))
    return pinv @ (xdd - jacobian_dot @ dq) + null @ ddq_r + curvature


def _check_coefficient(value: float, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"EJTM {name} must be a number, got {value!r}") from exc
    if not (np.isfinite(out) and out >= 0):
        raise ValueError(f"EJTM {name} must be finite and >= 0, got {value!r}")
    return out


def _check_wrench(robot: Robot, wrench: ExternalWrench) -> ExternalWrench:
    if not isinstance(wrench, ExternalWrench):
        raise ValueError(f"wrench must be an ExternalWrench, got {type(wrench).__name__}")
    fid = wrench.frame_id(robot)  # ValueError naming the frame if unknown
    if robot.virtual.any():
        jac = frame_jacobian(robot, robot.home, fid)
        if np.any(jac[:, robot.virtual]):
            raise ValueError(
                f"wrench frame {robot.model.frames[fid].name!r} moves with the virtual joints: "
                "a wrench must act on a real link (e.g. the nozzle frame, Eq. 6.22)"
            )
    return wrench


class WLNExternal(WLN):
    """WLN with the external wrench (Eq. 6.6, sign corrected: see the module docstring).

    Args:
        robot, dt, gamma, gains, damping, effort_limit, gravity_world: as ``WLN``.
        wrench: the wrench the arm applies (``ExternalWrench``).
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        wrench: ExternalWrench,
        gamma: float = 0.2,
        gains: PDGains | None = None,
        damping: Damping | None = None,
        effort_limit: np.ndarray | None = None,
        gravity_world: np.ndarray = STANDARD_GRAVITY,
    ) -> None:
        super().__init__(robot, dt, gamma, gains, damping, effort_limit, gravity_world)
        self.wrench = _check_wrench(robot, wrench)
        self.last_external: np.ndarray | None = None

    def step(
        self,
        arm: ArmState,
        base: BaseMeasurement,
        forecast: BaseForecast | None,
        reference: Reference,
    ) -> Command:
        """One tick: PD (Eq. 5.20), Eq. 6.6, tau of Eq. 6.1; ``forecast`` is ignored."""
        terms, notes = self._terms(arm, base)
        ext = external_wrench_torque(self.robot, arm.q, self.wrench, terms.R_world_base)
        self.last_external = ext
        task = terms.task_error(desired_acceleration(terms, reference, self.gains))
        jac, mass_inv = terms.jacobian, terms.mass_inv
        res, lam2 = self._resolution(jac, mass_inv)
        # J_M^+ u - N_M n0 = J_M^+ (u + J n0) - n0 (see WLN.step)
        n0 = mass_inv @ (terms.bias + ext) + self.gamma * terms.dq
        ddq = res.pinv(task + jac @ n0) - n0
        return self._command(terms, ddq, notes, lam2, ext)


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
        self.wrench = _check_wrench(robot, wrench)
        self.alpha = _check_coefficient(alpha, "alpha")
        self.beta = _check_coefficient(beta, "beta")
        self.joint_limits = bool(joint_limits)
        if null_space_anchor not in ("observed", "printed"):
            raise ValueError(
                f"null_space_anchor must be 'observed' or 'printed', got {null_space_anchor!r}"
            )
        self.anchor_observed = null_space_anchor == "observed"
        self.torque_weight = torque_weighting(self.effort_limit)
        self.last_external: np.ndarray | None = None
        self.last_cost = float("nan")
        self._dq_r_previous: np.ndarray | None = None

    def reset(self) -> None:
        super().reset()
        self._dq_r_previous = None
        self.last_external = None
        self.last_cost = float("nan")

    def limit_penalty(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(|dH/dq_i| on the joints moving toward a limit, else 0; its time derivative).

        "Moving toward a limit" (Delta |dH/dq_i| > 0, Eq. 6.18) is read from the sign of
        d|dH/dq_i|/dt = sign(dH/dq_i) d2H/dq_i^2 qd_i, so the weight needs no memory of the last
        tick and is exact at the first one."""
        robot = self.robot
        n = robot.nv
        if not self.joint_limits:
            return np.zeros(n), np.zeros(n)
        if _limit_penalty_kernel is not None:
            penalty, rate = np.empty(n), np.empty(n)
            _limit_penalty_kernel(q, dq, robot.lower, robot.upper, _CURVATURE_STEP, penalty, rate)
            return penalty, rate
        grad = joint_limit_gradient(q, robot.lower, robot.upper)
        rate = np.sign(grad) * _curvature_derivative(q, robot.lower, robot.upper) * dq
        active = rate > 0
        return np.where(active, np.abs(grad), 0.0), np.where(active, rate, 0.0)

    def weights(self, terms: TorqueTerms, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A = W^-1 (Eqs. 6.17-6.18, 6.24) and dA/dt (module docstring)."""
        robot = self.robot
        dq = terms.dq
        penalty, penalty_rate = self.limit_penalty(q, dq)
        mass_dot = mass_matrix_derivative(robot, q, dq)
        virtual = robot.virtual
        a = ejtm_weight_inverse(terms.mass, terms.mass_inv, penalty, virtual)
        if virtual.any():
            m_inv = terms.mass_inv
            a_dot = -m_inv @ mass_dot @ m_inv  # zero on the virtual block, as M~^-1 is
            a_dot = a_dot + np.diag(-penalty_rate / (1.0 + penalty) ** 2)
        else:
            a_dot = -a @ (mass_dot + np.diag(penalty_rate)) @ a
        return a, a_dot

    def step(
        self,
        arm: ArmState,
        base: BaseMeasurement,
        forecast: BaseForecast | None,
        reference: Reference,
    ) -> Command:
        """One tick: PD (Eq. 5.20), W (6.17-6.18 / 6.24), grad c (6.9-6.10), qd_r (6.11),
        qdd_r (6.15-6.16 / 6.25), qdd (6.4), tau (6.1)."""
        delta_g, terms, notes = self._predicted_terms(arm, base, forecast)
        robot = self.robot
        q = np.asarray(arm.q, dtype=float)
        dq = terms.dq
        jac = terms.jacobian
        ext, cost, grad = _wrench_terms(
            robot, q, self.wrench, self.torque_weight, terms.R_world_base
        )
        self.last_external = ext
        self.last_cost = cost
        task = terms.task_error(desired_acceleration(terms, reference, self.gains))

        a, a_dot = self.weights(terms, q)
        res, lam2 = self._resolution(jac, a)

        dq_r = -self.alpha * (a @ grad)  # Eq. 6.11 (alpha >= 0, sign explicit)
        delta_tau_g = self._delta_tau_g(q, delta_g)
        local = terms.mass_inv @ (delta_tau_g - terms.bias - ext)
        previous = (
            res.null(dq)
            if self.anchor_observed or self._dq_r_previous is None
            else (self._dq_r_previous)
        )
        ddq_r = (dq_r - previous) / self.dt + self.beta * local - self.gamma * dq  # 6.16 / 6.25
        self._dq_r_previous = dq_r
        # Eq. 6.4 (resolve_acceleration): with s = qdd_r + (dA/dt J^T + A Jdot^T) y,
        # y = G^-1 J (qd - qd_r): J_W^+ task + N_W s = s + J_W^+ (task - J s)
        y = res.solve(jac @ (dq - dq_r))
        s = ddq_r + a_dot @ (jac.T @ y) + a @ (terms.jacobian_dot.T @ y)
        ddq = s + res.pinv(task - jac @ s)
        return self._command(terms, ddq, notes, lam2, ext)

    def _delta_tau_g(self, q: np.ndarray, delta_g: np.ndarray) -> np.ndarray:
        return self._gravity_torque(q, delta_g)
