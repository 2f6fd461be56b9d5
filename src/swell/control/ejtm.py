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
against central finite differences of c. ``EJTM.step`` computes the PD law (Eq. 5.20), J^T R w
and the gradient inside its one compiled call (``_ejtm_kernel.ejtm_step``) from J_i alone (the
Lie-bracket form of dJ_i/dq_j, ``swell.control._ejtm_wrench``), J_i being the tick's
end-effector Jacobian for a world or base wrench at the end-effector.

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
lifting"), which is why it is not the default. Beyond the thesis, ``null_space_anchor="blend"``
uses (1 - b) N_W qd + b qd_r(t - dt) with b = ``anchor_blend`` in [0, 1]: b = 0 is the observed
anchor and b = 1 the printed one, exactly (the tests check both); in between, the null-space
velocity is pulled back onto qd_r by a fraction (1 - b) of its error per tick instead of all of
it, and the local terms accumulate with a geometric forgetting factor b per tick. Measured (full
runs): on ch6_moving_base b = 0.25 / 0.5 / 0.75 / 0.9 gave 68.36 / 68.20 / 67.88 / 67.15 N m mean
sum |tau| against 68.47 observed (printed: joint-limit hits, diverged), best-tuned WLN 61.41; on
ch6_heavy_lifting 96.86 / 96.71 / 96.31 against 96.94 (WLN tuned 100.61); none hit a limit.

Joint-limit weighting and the torque chatter it caused (``limit_direction``, ``limit_ramp``).
Eq. 6.18 switches |dH/dq_i| into W_ii when joint i moves toward its limit, and reading "moves
toward" from the measured qd made EJTM's torque chatter on ch6_heavy_lifting: from t = 2.05 s
joint 1 alternated sign tick to tick (about +-0.35 N m, a second difference of 2 N m RMS against
WLN's 2e-4). The mechanism: with the observed anchor the arm's velocity after one tick is the
velocity-level resolution of Eq. 6.3 with this tick's W, qd(t + dt) ~ J_W^+ J qd + N_W qd_r,
so W (through the active set) decides the next qd and the next qd decides the next active set.
A joint whose resolved velocity is positive with W = M and negative with W = M + D (joint 4 at
q_4 = 1.32 rad, |dH/dq_4| = 0.43, far from its limit: Chan & Dubey's gradient is non-zero
everywhere but mid-range) flips the set every tick, a period-2 cycle; each flip moves the
null-space velocity by up to 3e-3 rad/s, i.e. M dqd/dt ~ 0.7 N m. It is not the damping, dA/dt
(zeroing it: 2.01 N m), the backward difference as such (the printed anchor still chatters, 0.32
N m) or the hysteresis one could add (a 0.01 rad/s dead band: 1.5 N m); joint limits off or
beta = 0 remove it (the latter only by moving the state off the switching joint). This swell
reads Eq. 6.18 in two ways that keep its intent (penalise motion toward a limit, free motion away
from it) without the loop:

- ``limit_direction="planned"`` (default): "toward" is read from the velocity Eq. 6.3 plans
  without the weighting, J_0^+ (J qd) + N_0 qd_r,0 with W_0 = M (Eq. 6.24's W~ with no penalty
  for virtual joints) and qd_r,0 = -alpha W_0^-1 grad c. It depends on q, the task velocity J qd
  (which the weighting does not change: J N_W = 0) and the gradient, not on the null-space
  velocity the weighting itself produced, so the feedback is gone. ``"measured"``: the measured
  qd, as printed.
- ``limit_ramp`` = v_r > 0 (default 0.5 rad/s): the weight rises continuously with the speed
  toward the limit, D_ii = s(v_i / v_r) f(|dH/dq_i|), s the smoothstep 3x^2 - 2x^3 clipped to
  [0, 1] and v_i = sign(dH/dq_i) times the direction velocity of joint i; f(u) = u beyond
  u = 0.05 /rad and u y^2 (3 - 2y), y = u / 0.05, below (so that D and its rate are continuous
  where a joint crosses mid-range, where |dH/dq_i| has a kink). A switch changes W by a step,
  and a step of W steps the null-space velocity within one tick (the observed anchor), i.e. a
  torque impulse; the torque's second difference scales as |dH/dq_i| (dv_i/dt)^2 dt^2 / v_r^2,
  so v_r must be wide against how fast the planned speed changes. dD/dt for Eq. 6.4 holds the
  activation s over the tick (the active set held fixed, as before).

Torque roughness (``torque_roughness_Nm``, RMS of |tau_k - 2 tau_(k-1) + tau_(k-2)|, N m):

    ch6_heavy_lifting, first 8 s (WLN 2.1e-4): measured, switch 2.01 | planned, switch 0.78 |
      measured, v_r 0.05: 2.46 | planned, v_r 0.05: 1.9e-4 | measured / planned, v_r 0.5:
      2.0e-4 / 1.9e-4; whole 30 s (WLN 2.3e-4): measured, switch 1.98 | planned, switch 0.42 |
      planned, v_r 0.5: 2.5e-4
    ch6_moving_base, first 6 s (WLN gamma 0.2: 0.029): measured, switch 13.0 | planned, v_r
      0.05 / 0.2 / 0.5 / 1.0: 1.01 / 0.21 / 0.049 / 0.019 | measured, v_r 0.5: 0.041

(the moving base drives the planned joint speeds through zero at some 4 rad/s^2, so a narrow
ramp is crossed in a tick or two). So 0.5 rad/s; the planned direction is kept as the default
because it has no feedback loop (it stays smooth with a narrow ramp, where the measured one
chatters) and spent slightly less torque on the moving base (71.98 against 72.50 N m, first 6 s).
No joint reached a limit in any of these runs. ``limit_ramp=0`` with
``limit_direction="measured"`` is the previous behaviour, bit for bit (the tests check the
ramped weight against its numpy form, and that a switch does not follow the ramp).

Bound on the printed switch (``limit_ramp=0``): a flip of joint i changes A by
A' - A = -A' (|dH/dq_i| e_i e_i^T) A, hence the next velocity by
d = (J_W'^+ - J_W^+) J qd + (N_W' qd_r' - N_W qd_r) (both O(|dH/dq_i| |A'| |A|)) and the torque
by about M d / dt, every tick while the set keeps flipping. On the whole ch6_heavy_lifting run
the switch gave velocity steps up to 0.15 rad/s per tick (joint 3) and torque jumps up to 6.36
N m per tick (joint 1, at 7.92 s); the default's largest per-tick jump is 0.06 N m (a velocity
step of 2.4e-3 rad/s, the task's own acceleration), with 96.94 N m mean sum |tau| against the
switch's 97.13 and no joint-limit hit. The tests check the default keeps the torque's roughness
within twice WLN's on that scenario.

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

from swell.control import _ejtm_kernel
from swell.control._ejtm_wrench import (  # re-exported: the wrench terms of Eqs. 6.7-6.10
    ejtm_cost,
    ejtm_gradient,
    one_dof_joints,
    torque_weighting,
    wrench_rotation,
)
from swell.control._ejtm_wrench import wrench_terms_pinocchio as _wrench_terms
from swell.control._torque_kernels import OVER_LIMIT
from swell.control._wln_kernel import PD_OUTSIDE
from swell.control.acceleration import _NO_ACC, PDGains, TorqueTerms, desired_acceleration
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

__all__ = [
    "DEFAULT_LIMIT_RAMP",
    "EJTM",
    "LIMIT_DIRECTIONS",
    "NULL_SPACE_ANCHORS",
    "ejtm_cost",
    "ejtm_gradient",
    "torque_weighting",
]
LIMIT_DIRECTIONS = ("planned", "measured")
NULL_SPACE_ANCHORS = ("observed", "printed", "blend")
DEFAULT_LIMIT_RAMP = 0.5  # rad/s: speed toward a limit at which the full weight applies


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
        null_space_anchor: ``"observed"`` (default), ``"printed"`` or ``"blend"``: which
            qd_r(t - dt) the backward difference of Eq. 6.15 uses (module docstring).
        gravity_sign: sign of PJTM's Delta tau_g (``swell.control.pjtm``), +1 or -1.
        limit_direction: ``"planned"`` (default) or ``"measured"``: the velocity whose direction
            decides which joints move toward a limit (Eq. 6.18; module docstring).
        limit_ramp: speed toward a limit (rad/s) over which a joint's weight rises continuously
            from 0 to the full |dH/dq_i| (module docstring), >= 0; 0: the on/off switch of Eq.
            6.18 as printed.
        anchor_blend: b in [0, 1] of ``null_space_anchor="blend"`` (beyond the thesis).
        damping_energy: T_ref (J) of the energy-modulated damping (``swell.control.wln``;
            beyond the thesis, Section 5.5.2), >= 0; 0: plain gamma.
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
        limit_direction: str = "planned",
        limit_ramp: float = DEFAULT_LIMIT_RAMP,
        anchor_blend: float = 0.5,
        damping_energy: float = 0.0,
    ) -> None:
        super().__init__(
            robot,
            dt,
            horizon,
            gamma,
            gains,
            damping,
            effort_limit,
            gravity_world,
            gravity_sign,
            damping_energy,
        )
        self.wrench = check_wrench(robot, wrench)
        self.alpha = check_nonnegative(alpha, "EJTM alpha")
        self.beta = check_nonnegative(beta, "EJTM beta")
        self.joint_limits = bool(joint_limits)
        if null_space_anchor not in NULL_SPACE_ANCHORS:
            raise InvalidArgumentError(
                f"null_space_anchor must be one of {NULL_SPACE_ANCHORS}, got {null_space_anchor!r}",
                name="null_space_anchor",
            )
        blend = check_nonnegative(anchor_blend, "anchor_blend")
        if blend > 1.0:
            raise InvalidArgumentError(
                f"anchor_blend must be in [0, 1], got {anchor_blend!r}", name="anchor_blend"
            )
        self.null_space_anchor = null_space_anchor
        # b of the anchor (1 - b) N_W qd + b qd_r(t - dt): observed b = 0, printed b = 1
        self.anchor_weight = {"observed": 0.0, "printed": 1.0, "blend": blend}[null_space_anchor]
        if limit_direction not in LIMIT_DIRECTIONS:
            raise InvalidArgumentError(
                f"limit_direction must be one of {LIMIT_DIRECTIONS}, got {limit_direction!r}",
                name="limit_direction",
            )
        self.limit_direction = limit_direction
        self.limit_ramp = check_nonnegative(limit_ramp, "EJTM limit_ramp")
        self.torque_weight = torque_weighting(self.effort_limit)
        self._has_virtual = bool(np.any(robot.virtual))
        fid = self.wrench.frame_id(robot)
        self._wrench_frame = fid
        self._local_wrench = self.wrench.expressed_in == "local"
        # a world or base wrench at the end-effector: the shared terms' Jacobian is its J_i
        self._shares_jacobian = fid == robot.ee_frame_id and not self._local_wrench
        self._compiled = one_dof_joints(robot)  # the kernel's wrench terms need it
        self._no_gravity_change = np.zeros(robot.nv)  # Delta tau_g with L = 0
        self._positions_are_q = robot.coordinates.trivial  # no continuous joint
        self._dq_r_previous: np.ndarray | None = None
        self.last_limit_penalty = np.zeros(robot.nv)  # D_ii of the last tick (Eqs. 6.17-6.18)
        self._pack()

    def _pack(self) -> None:
        """The constants of the compiled step in two arrays (``_ejtm_kernel.pack_limits``,
        ``pack_settings``), built at construction and on ``reset``: settings changed on a live
        controller take effect at its next ``reset``."""
        robot, damping = self.robot, self.damping
        self._limits = _ejtm_kernel.pack_limits(
            self.torque_weight, robot.lower, robot.upper, self.effort_limit
        )
        self._settings = _ejtm_kernel.pack_settings(
            self.wrench.wrench, self._local_wrench, self._has_virtual, self.joint_limits,
            self.limit_direction == "planned", self.limit_ramp, self.alpha, self.beta,
            self.anchor_weight, damping.threshold, damping.max_damping, self.dt,
        )  # fmt: skip

    def reset(self) -> None:
        super().reset()
        self._dq_r_previous = None
        self._pack()

    def limit_penalty(
        self, q: np.ndarray, dq: np.ndarray, direction: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(|dH/dq_i| on the joints moving toward a limit, else 0; its time derivative), Eqs.
        6.17-6.18 (``swell.control.joint_limits.limit_penalty``); "toward" is read from
        ``direction`` (default ``dq``); zeros with ``joint_limits`` off."""
        robot = self.robot
        if not self.joint_limits:
            return np.zeros(robot.nv), np.zeros(robot.nv)
        positions = robot.joint_positions(q)
        return limit_penalty(positions, dq, robot.lower, robot.upper, direction, self.limit_ramp)

    def weights(
        self, terms: TorqueTerms, q: np.ndarray, penalty: np.ndarray, penalty_rate: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """A = W^-1 (Eqs. 6.17-6.18, 6.24) and dA/dt (``swell.control.joint_limits``) for the
        joint-limit ``penalty`` of this tick and its rate."""
        robot = self.robot
        mass_dot = mass_matrix_derivative(robot, q, terms.dq)
        a = weight_inverse(terms.mass, terms.mass_inv, penalty, robot.virtual)
        a_dot = weight_inverse_rate(
            a, terms.mass_inv, mass_dot, penalty, penalty_rate, robot.virtual
        )
        return a, a_dot

    def _weighted_resolution(self, terms: TorqueTerms, q: np.ndarray, grad: np.ndarray):
        """(A, dA/dt, J_W^+ and N_W, lambda^2) of this tick: the joint-limit active set (Eq.
        6.18) read from the direction chosen by ``limit_direction`` (module docstring)."""
        robot = self.robot
        dq = terms.dq
        zero = np.zeros(robot.nv)
        a0 = weight_inverse(terms.mass, terms.mass_inv, zero, robot.virtual)
        res0, lam2 = self._resolution(terms.jacobian, a0)
        direction = None
        if self.joint_limits and self.limit_direction == "planned":
            # Eq. 6.3 without the joint-limit term: J_0^+ (J qd) + N_0 qd_r,0
            direction = res0.pinv(terms.jacobian @ dq) - self.alpha * res0.null(a0 @ grad)
        penalty, penalty_rate = self.limit_penalty(q, dq, direction)
        self.last_limit_penalty = penalty
        a, a_dot = self.weights(terms, q, penalty, penalty_rate)
        res = res0 if not np.any(penalty) else self._resolution(terms.jacobian, a)[0]
        return a, a_dot, res, lam2

    def _anchor(self, res, dq: np.ndarray) -> np.ndarray:
        """The qd_r(t - dt) of Eq. 6.15: (1 - b) N_W qd + b qd_r(t - dt) with b = 0 (observed),
        1 (printed) or ``anchor_blend`` (module docstring); N_W qd at the first tick."""
        b, previous = self.anchor_weight, self._dq_r_previous
        if b == 0.0 or previous is None:
            return res.null(dq)
        if b == 1.0:
            return previous
        return (1.0 - b) * res.null(dq) + b * previous

    def step(
        self, arm: ArmState, base: BaseMeasurement, forecast: ForecastInput, reference: Reference
    ) -> Command:
        """One tick: PD (Eq. 5.20), W (6.17-6.18 / 6.24), grad c (6.9-6.10), qd_r (6.11),
        qdd_r (6.15-6.16 / 6.25), qdd (6.4), tau (6.1). Bad input: the safe command, gravity
        compensation holding the wrench too (``swell.control.wln``)."""
        checked = self._check(arm, base, reference)
        forecast_values = self._forecast_values(forecast)  # its shape, checked on every tick
        if checked.fault is not None:
            return self._safe(checked, checked.fault)
        fast = self._compiled and type(self.damping) is Damping
        delta_g, terms, notes = self._predicted_terms(checked, forecast_values, not fast)
        if not fast:
            return self._step_numpy(checked, terms, delta_g, notes)
        # the pose, the PD law, the wrench terms, Eqs. 6.3-6.4, 6.11, 6.15-6.18, 6.25 and the
        # torque in one compiled call, from the shared terms' Jacobian (a world or base wrench
        # at the end-effector) or the acting frame's own, and Pinocchio's Coriolis matrix
        # (dM/dt = C + C^T)
        robot, fid = self.robot, self._wrench_frame
        q, dq = checked.q, terms.dq
        R = terms.R_world_base
        wrench_jac = terms.jacobian if self._shares_jacobian else frame_jacobian(robot, q, fid)
        first = self._dq_r_previous is None
        reference = checked.reference
        acc_d = getattr(reference, "acceleration_world", None)
        coriolis = pin.computeCoriolisMatrix(robot.model, robot.data, q, dq)
        delta_tau_g = self._gravity_torque(q, delta_g) if self.horizon else self._no_gravity_change
        positions = q if self._positions_are_q else robot.joint_positions(q)
        rotation = wrench_rotation(robot, self.wrench, fid, R)
        gamma = self.effective_gamma(terms)
        previous = dq if first else self._dq_r_previous
        out = np.empty((5, robot.nv))  # qdd, tau, dq + dt qdd, qd_r, D
        lam2, flags = _ejtm_kernel.ejtm_step(
            *terms._pose_inputs,  # made into terms.pose_motion first
            terms._pose_motion,
            reference.positions,
            reference.rotations,
            reference.twist_world,
            _NO_ACC if acc_d is None else acc_d,
            self.gains.vector,
            R,
            terms.jacobian,
            terms.jacobian_dot,
            terms.mass_inv,
            terms.mass,
            coriolis,
            terms.bias,
            terms.gravity,
            delta_tau_g,
            wrench_jac,
            rotation,
            dq,
            positions,
            previous,
            first,
            gamma,
            self._limits,
            self._settings,
            out,
        )
        terms._pose_inputs = None  # pose_motion filled by the kernel
        if flags & PD_OUTSIDE:  # an orientation error beyond the kernel's log3: numpy's PD law
            lam2, flags = _ejtm_kernel.ejtm_tick(
                desired_acceleration(terms, reference, self.gains), R, terms.drift_base,
                terms.jacobian, terms.jacobian_dot, terms.mass_inv, terms.mass, coriolis,
                terms.bias, terms.gravity, delta_tau_g, wrench_jac, self.wrench.wrench, rotation,
                self.torque_weight, self._local_wrench, dq, positions, robot.lower, robot.upper,
                self._has_virtual, self.joint_limits, self.limit_direction == "planned",
                self.limit_ramp, self.alpha, self.beta, gamma, self.anchor_weight, previous,
                first, self.damping.threshold, self.damping.max_damping, self.dt,
                self.effort_limit, out,
            )  # fmt: skip
        ddq, tau, predicted, self._dq_r_previous, self.last_limit_penalty = out
        if not (flags or notes or lam2 > 0):  # the common tick (``_finish``'s first case)
            diagnostics = self.diagnostics
            diagnostics.joint_acceleration = ddq
            diagnostics.torque_demand = tau
            return Command(predicted, tau, ddq, None, False, 1.0, False, "ok")
        over = np.abs(tau) > self.effort_limit if flags & OVER_LIMIT else None
        return self._finish(checked, ddq, notes, lam2, tau, predicted, over, flags)

    def _step_numpy(self, checked, terms: TorqueTerms, delta_g: np.ndarray, notes: list[str]):
        """``step`` after the terms from the numpy pieces: for a ``Damping`` subclass (its own
        lambda^2), or an arm with a joint of more than one degree of freedom (the wrench terms
        then from Pinocchio's kinematics derivatives, ``wrench_terms_pinocchio``)."""
        q, dq = checked.q, terms.dq
        ext, _, grad = _wrench_terms(
            self.robot, q, self.wrench, self.torque_weight, terms.R_world_base
        )
        task = terms.task_error(desired_acceleration(terms, checked.reference, self.gains))
        a, a_dot, res, lam2 = self._weighted_resolution(terms, q, grad)

        dq_r = -self.alpha * (a @ grad)  # Eq. 6.11 (alpha >= 0, sign explicit)
        local = terms.mass_inv @ (self._gravity_torque(q, delta_g) - terms.bias - ext)
        previous = self._anchor(res, dq)
        gamma = self.effective_gamma(terms)
        ddq_r = (dq_r - previous) / self.dt + self.beta * local - gamma * dq  # 6.16 / 6.25
        self._dq_r_previous = dq_r
        ddq = resolve_acceleration(  # Eq. 6.4
            res, task, terms.jacobian_dot, a, dq, dq_r, ddq_r, weight_inv_dot=a_dot
        )
        return self._command(checked, terms, ddq, notes, lam2, ext)

    def _hold_external(self, q: np.ndarray, R_world_base: np.ndarray) -> np.ndarray:
        """J^T R w at ``q``: the safe command holds the wrench too (Eq. 6.1)."""
        return wrench_joint_torque(self.robot, q, self.wrench, R_world_base)
