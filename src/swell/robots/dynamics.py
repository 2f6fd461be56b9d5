"""Moving-base dynamics of an arm (Eqs. 1.2, 1.3, 5.1-5.8, 6.1; App. C eqs. 24 and 29).

The arm's base moves with a prescribed motion (the vehicle's), so the joint torques are

    tau = M qdd + tau_c + tau_g + tau_b + J^T R w                          (Eqs. 5.8 and 6.1)

and they are independent of the vehicle's own inertia (Eq. 1.3). Pinocchio does the work: the arm
is put on a free-flyer root joint whose configuration, velocity and acceleration are those of the
base, so one RNEA call returns both the joint torques and the wrench f_b the base must supply
(the upper block of Eq. 1.2; here the wrench the vehicle exerts on the arm's mounting link, the
mounting link's own inertia included, in the base frame, [force; moment] about the base origin).

Conventions.
- Base motion (``BaseState``) is given in the world frame: R_world_base, the twist of the base
  [linear velocity of the base origin; angular velocity] and its time derivative [linear
  acceleration of the base origin; angular acceleration], all expressed in the world frame.
- Gravity is a vector in the world frame (default ``STANDARD_GRAVITY``, [0, 0, -9.80665] m/s^2,
  ``swell.gravity``).
- The external wrench is an ``ExternalWrench`` (``swell.robots.wrench``): the wrench the arm
  *applies to the environment* at a frame (e.g. the 25 N blasting reaction of Eq. 6.21, or the
  weight m_o g of a held object, Eq. 6.20), [force; moment about the frame origin], expressed in
  the world (its default), the base or the acting frame (the matrix R of Eq. 6.2). Its joint
  torque is J^T R w (App. C eq. 23, ``wrench_joint_torque``).

Splitting the bilinear terms. tau_c is the Coriolis/centripetal torque of the arm alone
(C_qq qd with the base still); tau_b is everything the base motion adds (M_qb bdd + C_qb bd,
Eq. 5.8), including the terms coupling base and joint velocity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError
from swell.gravity import STANDARD_GRAVITY
from swell.robots.model import Robot
from swell.robots.validation import check_matrix, check_vector
from swell.robots.wrench import ExternalWrench, wrench_as_fext, wrench_joint_torque

__all__ = [
    "STANDARD_GRAVITY",
    "BaseState",
    "TorqueSplit",
    "coriolis_matrix",
    "coriolis_torque",
    "forward_dynamics",
    "gravity_torque",
    "mass_matrix",
    "torque_split",
]

_ZERO3 = np.zeros(3)


@dataclass(frozen=True)
class BaseState:
    """Motion of the arm's base at one instant, expressed in the world frame.

    Attributes:
        R_world_base: orientation of the base in the world (3 x 3).
        twist_world: [v; omega] (6,): velocity of the base origin and angular velocity, world.
        acceleration_world: [dv/dt; domega/dt] (6,): linear acceleration of the base origin and
            angular acceleration, world frame.
    """

    R_world_base: np.ndarray = field(default_factory=lambda: np.eye(3))
    twist_world: np.ndarray = field(default_factory=lambda: np.zeros(6))
    acceleration_world: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def __post_init__(self) -> None:
        rot = check_matrix(self.R_world_base, (3, 3), "BaseState.R_world_base")
        if np.abs(rot.T @ rot - np.eye(3)).max() > 1e-6 or np.linalg.det(rot) < 0:
            raise InvalidArgumentError(
                "BaseState.R_world_base is not a rotation matrix", name="R_world_base"
            )
        object.__setattr__(self, "R_world_base", rot)
        object.__setattr__(
            self, "twist_world", check_vector(self.twist_world, 6, "BaseState.twist_world")
        )
        object.__setattr__(
            self,
            "acceleration_world",
            check_vector(self.acceleration_world, 6, "BaseState.acceleration_world"),
        )

    @classmethod
    def still(cls, R_world_base: np.ndarray | None = None) -> BaseState:
        """A base at rest (optionally tilted)."""
        return cls(np.eye(3) if R_world_base is None else R_world_base)

    @property
    def is_still(self) -> bool:
        return not (np.any(self.twist_world) or np.any(self.acceleration_world))

    def free_flyer_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio free-flyer velocity and acceleration (base frame, spatial convention).

        v_B = R^T v, w_B = R^T w; the free-flyer acceleration is d/dt of (v_B, w_B):
        a_B = R^T dv/dt - w_B x v_B and alpha_B = R^T dw/dt.
        """
        # rows v, w, dv/dt, dw/dt; row-vector times R is R^T times column vector
        rows = np.concatenate((self.twist_world, self.acceleration_world)).reshape(4, 3)
        rows = rows @ self.R_world_base
        rows[2] -= pin.skew(rows[1]) @ rows[0]
        return rows[:2].reshape(6), rows[2:].reshape(6)


@dataclass(frozen=True)
class TorqueSplit:
    """The joint torques of Eqs. 5.8 and 6.1, by part (each (nv,), N m), and the base wrench.

    ``total = inertial + coriolis + gravity + base + external``.
    """

    inertial: np.ndarray  # M qdd
    coriolis: np.ndarray  # tau_c = C_qq qd (base still)
    gravity: np.ndarray  # tau_g for the base's current tilt (App. C eq. 24)
    base: np.ndarray  # tau_b = M_qb bdd + C_qb bd (Eq. 5.8), base-induced
    external: np.ndarray  # J^T R w (Eq. 6.1)
    total: np.ndarray  # full RNEA with the prescribed base motion
    base_wrench: np.ndarray  # f_b (6,), the wrench the base supplies to the arm, base frame


def _rnea_fixed(robot: Robot, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, g: np.ndarray):
    """Fixed-base RNEA with gravity ``g`` given in the base frame.

    ``robot.model.gravity`` is scratch space: every function here sets it before use.
    """
    robot.model.gravity.linear = g
    return pin.rnea(robot.model, robot.data, q, dq, ddq).copy()


def mass_matrix(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia matrix M(q) = M_qq (Eq. 5.7, 5.8), symmetric nv x nv.

    Independent of the base motion. Positive definite over the real joints; massless virtual
    joints give zero rows and columns (Section 6.4.2).
    """
    q = robot.check_q(q)
    return pin.crba(robot.model, robot.data, q).copy()  # the binding fills both triangles


def coriolis_matrix(robot: Robot, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Coriolis matrix C(q, qd) of the arm with a still base (App. C eq. 29), nv x nv."""
    q = robot.check_q(q)
    dq = robot.check_v(dq, "dq")
    return pin.computeCoriolisMatrix(robot.model, robot.data, q, dq).copy()


def coriolis_torque(robot: Robot, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """tau_c = C(q, qd) qd, Coriolis and centripetal torques with a still base (Eq. 5.8)."""
    q = robot.check_q(q)
    dq = robot.check_v(dq, "dq")
    return _rnea_fixed(robot, q, dq, np.zeros(robot.nv), _ZERO3)


def gravity_torque(robot: Robot, q: np.ndarray, gravity_base: np.ndarray) -> np.ndarray:
    """tau_g for an arbitrary gravity vector expressed in the base frame (App. C eq. 24).

    The torque that holds the arm still against ``g`` (m/s^2, base frame): Pinocchio's
    generalized gravity, -sum_i J_{q,i}^T [m_i g; 0]. Eq. 24 of App. C describes tau_g in these
    words ("required to oppose gravitational forces") but prints the sum without the minus sign.
    Needed by the predicted-gravity term of Eq. 5.17.
    """
    q = robot.check_q(q)
    robot.model.gravity.linear = check_vector(gravity_base, 3, "gravity_base")
    return pin.computeGeneralizedGravity(robot.model, robot.data, q).copy()


def torque_split(
    robot: Robot,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    base: BaseState | None = None,
    gravity_world: np.ndarray = STANDARD_GRAVITY,
    wrench: ExternalWrench | None = None,
) -> TorqueSplit:
    """Joint torques for (q, qd, qdd) on a moving base, split by cause (Eqs. 1.2, 5.8, 6.1).

    Four Pinocchio calls: the total and f_b from one RNEA on the free-flyer model with the base
    motion prescribed (Eq. 1.2); a second one without gravity or wrench; M (CRBA) and the
    still-base Coriolis torque (fixed-base RNEA). Gravity enters linearly, so tau_g is the
    difference of the two free-flyer RNEAs less J^T R w; tau_b is the gravity-free RNEA less
    M qdd and tau_c. (The tests check tau_g against Pinocchio's generalized gravity and J^T R w
    against the RNEA with external forces.) ``wrench`` is an ``ExternalWrench`` the arm applies
    (its frame, e.g. the world, says how ``base`` rotates it). See the module docstring for frames
    and signs.
    """
    q = robot.check_q(q)
    dq = robot.check_v(dq, "dq")
    ddq = robot.check_v(ddq, "ddq")
    base = base or BaseState()
    g_world = check_vector(gravity_world, 3, "gravity_world")
    ff_model, ff_data = robot.free_flyer()
    nv = robot.nv

    v_base, a_base = base.free_flyer_velocity()
    q_ff = np.empty(7 + robot.nq)
    q_ff[:3] = 0.0
    q_ff[3:7] = pin.Quaternion(base.R_world_base).normalized().coeffs()
    q_ff[7:] = q
    v_ff = np.concatenate((v_base, dq))
    a_ff = np.concatenate((a_base, ddq))

    fext = None
    external = np.zeros(nv)
    if wrench is not None:
        external = wrench_joint_torque(robot, q, wrench, base.R_world_base)
        fext = wrench_as_fext(robot, ff_model, q, wrench, base.R_world_base)

    ff_model.gravity.linear = g_world
    if fext is None:
        full = pin.rnea(ff_model, ff_data, q_ff, v_ff, a_ff).copy()
    else:
        full = pin.rnea(ff_model, ff_data, q_ff, v_ff, a_ff, fext).copy()
    ff_model.gravity.linear = _ZERO3
    moving = pin.rnea(ff_model, ff_data, q_ff, v_ff, a_ff)[6:].copy()

    inertial = pin.crba(robot.model, robot.data, q) @ ddq
    robot.model.gravity.linear = _ZERO3
    coriolis = pin.rnea(robot.model, robot.data, q, dq, np.zeros(nv)).copy()
    # gravity enters linearly (as an extra base acceleration), so tau_g is exactly the part of
    # the full RNEA that the gravity-free RNEA lacks, less the external wrench's torque
    gravity = full[6:] - moving - external
    base_induced = moving - inertial - coriolis
    return TorqueSplit(
        inertial=inertial,
        coriolis=coriolis,
        gravity=gravity,
        base=base_induced,
        external=external,
        total=full[6:],
        base_wrench=full[:6],
    )


def forward_dynamics(
    robot: Robot,
    q: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
    base: BaseState | None = None,
    gravity_world: np.ndarray = STANDARD_GRAVITY,
    wrench: ExternalWrench | None = None,
    virtual_acceleration: np.ndarray | None = None,
) -> np.ndarray:
    """Joint accelerations from torques with the base motion prescribed: qdd = M^-1 (tau - h).

    h = tau_c + tau_g + tau_b + J^T R w is the full RNEA at qdd = 0. Massless virtual joints
    (Section 6.4.2) make M rank-deficient; as in Eq. 6.23 only the real block M_R is inverted:
    the virtual joints take ``virtual_acceleration`` (default zero; they are moved kinematically)
    and the real joints qdd_R = M_R^-1 (tau_R - h_R - M_Rv qdd_v). Torques given for virtual
    joints are ignored.
    """
    q = robot.check_q(q)
    dq = robot.check_v(dq, "dq")
    tau = robot.check_v(tau, "tau")
    zero = np.zeros(robot.nv)
    if robot.virtual.any():
        n_virtual = int(robot.virtual.sum())
        acc_v = (
            np.zeros(n_virtual)
            if virtual_acceleration is None
            else check_vector(virtual_acceleration, n_virtual, "virtual_acceleration")
        )
        zero[robot.virtual] = acc_v
    split = torque_split(robot, q, dq, zero, base, gravity_world, wrench)
    bias = split.total
    if not robot.virtual.any():
        return np.linalg.solve(mass_matrix(robot, q), tau - bias)
    real = ~robot.virtual
    mat = mass_matrix(robot, q)
    out = zero.copy()
    # bias already contains M_Rv qdd_v because qdd_v was set in the RNEA call above
    out[real] = np.linalg.solve(mat[np.ix_(real, real)], tau[real] - bias[real])
    return out
