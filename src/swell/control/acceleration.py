"""Acceleration-level end-effector control on a moving base (Section 5.3.3, Eq. 5.20), and the
per-tick dynamic terms every torque-level controller needs (Eq. 5.8).

Frames. The arm's Jacobian J (``Robot.jacobian``) maps joint velocities to the end-effector twist
*relative to the base*, expressed in the base frame {B}. The world-frame (inertial) end-effector
acceleration on a moving base is

    a_world = a_drift(q, qd, base) + blockdiag(R, R) J qdd,          R = R_world_base,

where the drift a_drift is everything that does not depend on qdd: the base acceleration
dv_b/dt and dw_b/dt, the tangential S(dw_b/dt) r, centripetal S(w_b) S(w_b) r and Coriolis
2 S(w_b) R J_v qd terms of Eq. 5.20 (r = p_world_ee - p_world_base), the angular coupling
S(w_b) R J_w qd (which Eq. 5.20 as printed leaves out) and R Jdot qd. Rather than expanding those
cross products by hand, a_drift is computed exactly by Pinocchio: the arm on its free-flyer root
(``Robot.free_flyer``) with the base's configuration, velocity and acceleration prescribed and
qdd = 0, and the *classical* acceleration of the end-effector frame read in the world-aligned
frame (``pin.getFrameClassicalAcceleration``, LOCAL_WORLD_ALIGNED). The tests check it against
finite differences of the world-frame end-effector velocity along the true motion.

PD law (Eq. 5.20). With the reference in the world frame (position p_d, orientation R_d, twist
[v_d; w_d], acceleration [dv_d; dw_d]) and the measured world-frame end-effector pose and twist,

    a_des = [dv_d + K_p e_p + K_v (v_d - v);  dw_d + K_o e_o + K_w (w_d - w)]      (world)

and the base-frame task acceleration handed to the redundancy resolution (App. C eq. 28,
J qdd + Jdot qd = xdd) is

    xdd = blockdiag(R, R)^T (a_des - a_drift) + Jdot qd,

so that J qdd + Jdot qd = xdd gives exactly a_world = a_des: the base compensation terms of
Eq. 5.20 are all inside a_drift. e_p = p_d - p; e_o = log(R_d R^T) (rotation vector, world frame).
Why the rotation vector rather than the quaternion vector part of App. B: eps = sin(theta/2) a has
half the small-angle stiffness, so K_o would have to be doubled to match K_p; with log(R_d R^T),
K_o = K_p = 30 gives the orientation loop the same stiffness and damping ratio
(K_w / (2 sqrt(K_o)) = 1.1) as the position loop. Table 5.1 gives K_p 30, K_v 12, K_w 12 and no K_o;
K_o = 30 is this library's choice.
"""

from __future__ import annotations

import logging
import weakref
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from swell.control import _pd_kernel, _terms_kernels
from swell.control.base import BaseMeasurement, Reference
from swell.errors import RobotModelError
from swell.gravity import STANDARD_GRAVITY
from swell.robots.dynamics import BaseState
from swell.robots.model import Robot
from swell.robots.validation import check_nonnegative_fields, check_vector

logger = logging.getLogger(__name__)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_ZERO3 = np.zeros(3)
_NO_ACC = np.empty(0)  # a reference without an acceleration (``_pd_kernel``)


@dataclass
class BaseMotionMeasurement(BaseMeasurement):
    """A ``BaseMeasurement`` with the base acceleration too (Chapter 5 assumes the current base
    state, pose, velocity and acceleration, is known).

    Attributes:
        acceleration_world: [dv/dt; dw/dt] (6,) of the base origin, world frame, or None.
    """

    acceleration_world: np.ndarray | None = None


@dataclass
class AccelerationReference(Reference):
    """A ``Reference`` with the desired end-effector acceleration [dv_d; dw_d] at t (world)."""

    acceleration_world: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass(frozen=True)
class PDGains:
    """Gains of Eq. 5.20 (Table 5.1: K_p 30, K_v 12, K_w 12; K_o 30 chosen, see module doc)."""

    kp: float = 30.0
    kv: float = 12.0
    ko: float = 30.0
    kw: float = 12.0

    def __post_init__(self) -> None:
        check_nonnegative_fields(self, "PD gain")

    @cached_property
    def stiffness(self) -> np.ndarray:
        """(K_p, K_p, K_p, K_o, K_o, K_o), read-only (built once: the gains are frozen)."""
        return _read_only(np.array((self.kp, self.kp, self.kp, self.ko, self.ko, self.ko)))

    @cached_property
    def damping(self) -> np.ndarray:
        """(K_v, K_v, K_v, K_w, K_w, K_w), read-only."""
        return _read_only(np.array((self.kv, self.kv, self.kv, self.kw, self.kw, self.kw)))

    @cached_property
    def vector(self) -> np.ndarray:
        """``stiffness`` then ``damping`` (12,), read-only: one kernel argument."""
        return _read_only(np.concatenate((self.stiffness, self.damping)))


def _read_only(x: np.ndarray) -> np.ndarray:
    x.setflags(write=False)
    return x


def base_state_of(base: BaseMeasurement) -> tuple[BaseState, bool]:
    """The ``BaseState`` of a measurement, and whether twist and acceleration were both given.

    A missing twist or acceleration is taken as zero; the caller reports that (it is not silent).
    """
    twist = getattr(base, "twist_world", None)
    acc = getattr(base, "acceleration_world", None)
    complete = twist is not None and acc is not None
    state = BaseState(
        base.T_world_base.rotation,
        np.zeros(6) if twist is None else check_vector(twist, 6, "base.twist_world"),
        np.zeros(6) if acc is None else check_vector(acc, 6, "base.acceleration_world"),
    )
    return state, complete


class TorqueTerms:
    """Everything a torque-level controller needs at one instant (Eq. 5.8 and Eq. 5.20).

    Attributes:
        pose_motion: (40,) the end-effector's world pose, 4x4 homogeneous row by row
            (``T_world_ee_matrix``; ``T_world_ee`` the same as a ``pin.SE3``, built on first
            use), then ``motion`` (24,): its world velocity [v; w] (absolute, base motion
            included), its classical world acceleration at qdd = 0 (the drift), then the same
            two in the base-aligned frame (``ee_twist_world``, ``drift_world``, ``drift_base``
            are views of it). One buffer: one argument of the controllers' kernels.
        R_world_base: base orientation.
        jacobian, jacobian_dot: J and dJ/dt relative to the base, base frame (6 x n);
            ``jacobian_dot`` computed on first use when the terms were evaluated without it
            (``_compute_terms``' ``with_jacobian_dot``, WLN's, which does not need it).
        mass: M(q) (n x n); mass_inv: its inverse (M~^-1 of Eq. 6.23 with massless virtual
            joints, see ``mass_inverse``).
        bias: tau_c + tau_b (n,): Coriolis/centripetal and base-induced torques at qdd = 0.
        gravity: tau_g (n,) for the base's current tilt (App. C eq. 24).
        dq: the joint velocities the terms were evaluated at.
    """

    __slots__ = (
        "_pose_motion",
        "_pose_inputs",
        "R_world_base",
        "jacobian",
        "_jacobian_dot",
        "_jacobian_dot_at",
        "mass",
        "mass_inv",
        "bias",
        "gravity",
        "dq",
        "_T_world_ee",
    )

    def __init__(
        self,
        pose_motion: np.ndarray,
        R_world_base: np.ndarray,
        jacobian: np.ndarray,
        jacobian_dot: np.ndarray | None,
        mass: np.ndarray,
        mass_inv: np.ndarray,
        bias: np.ndarray,
        gravity: np.ndarray,
        dq: np.ndarray,
        jacobian_dot_at: tuple | None = None,
        pose_inputs: tuple | None = None,
    ) -> None:
        """``jacobian_dot`` None: computed on first use from ``jacobian_dot_at`` = (model,
        data, frame id, q), the model and a private data of the arm and q (``dq`` the terms').
        ``pose_inputs`` = (T_base_ee, velocity, acceleration, p_world_base): ``pose_motion``
        not filled yet, filled from them on first use (``_terms_kernels.world_pose_and_motion``;
        WLN's and PJTM's kernels fill it themselves and clear ``_pose_inputs``)."""
        self._pose_motion = pose_motion
        self._pose_inputs = pose_inputs
        self.R_world_base = R_world_base
        self.jacobian = jacobian
        self._jacobian_dot = jacobian_dot
        self._jacobian_dot_at = jacobian_dot_at
        self.mass = mass
        self.mass_inv = mass_inv
        self.bias = bias
        self.gravity = gravity
        self.dq = dq
        self._T_world_ee = None

    @property
    def pose_motion(self) -> np.ndarray:
        """(40,): T_world_ee row by row, then ``motion`` (class docstring)."""
        if self._pose_inputs is not None:
            T_base_ee, velocity, acceleration, p = self._pose_inputs
            _terms_kernels.world_pose_and_motion(
                self.R_world_base, p, T_base_ee, velocity, acceleration, self._pose_motion
            )
            self._pose_inputs = None
        return self._pose_motion

    @property
    def T_world_ee_matrix(self) -> np.ndarray:
        """World pose of the end-effector, 4x4 homogeneous (a view of ``pose_motion``)."""
        return self.pose_motion[:16].reshape(4, 4)

    @property
    def motion(self) -> np.ndarray:
        """(24,): world velocity, world drift, then both base-aligned (``pose_motion[16:]``)."""
        return self.pose_motion[16:]

    @property
    def T_world_ee(self) -> pin.SE3:
        """World pose of the end-effector."""
        if self._T_world_ee is None:
            self._T_world_ee = pin.SE3(self.T_world_ee_matrix)
        return self._T_world_ee

    @property
    def jacobian_dot(self) -> np.ndarray:
        """dJ/dt relative to the base, base frame (6 x n)."""
        if self._jacobian_dot is None:
            model, data, fid, q = self._jacobian_dot_at
            pin.computeJointJacobiansTimeVariation(model, data, q, self.dq)
            self._jacobian_dot = pin.getFrameJacobianTimeVariation(model, data, fid, _LWA)
        return self._jacobian_dot

    @property
    def ee_twist_world(self) -> np.ndarray:
        """[v; w] of the end-effector in the world (absolute, base motion included)."""
        return self.pose_motion[16:22]

    @property
    def drift_world(self) -> np.ndarray:
        """Classical world acceleration of the end-effector at qdd = 0 (6,)."""
        return self.pose_motion[22:28]

    @property
    def drift_base(self) -> np.ndarray:
        """``drift_world`` expressed in the base frame, R^T a_drift (6,)."""
        return self.pose_motion[34:40]

    def world_acceleration(self, ddq: np.ndarray) -> np.ndarray:
        """a_world = a_drift + blockdiag(R, R) J qdd: the end-effector's world acceleration."""
        rel = self.jacobian @ ddq
        R = self.R_world_base
        return self.drift_world + np.concatenate((R @ rel[:3], R @ rel[3:]))

    def task_acceleration(self, accel_world: np.ndarray) -> np.ndarray:
        """xdd (base frame) with J qdd + Jdot qd = xdd  <=>  a_world = ``accel_world``."""
        d = accel_world - self.drift_world
        R_t = self.R_world_base.T
        rel = np.concatenate((R_t @ d[:3], R_t @ d[3:]))
        return rel + self.jacobian_dot @ self.dq

    def task_error(self, accel_world: np.ndarray) -> np.ndarray:
        """xdd - Jdot qd = R^T (``accel_world`` - a_drift), the right-hand side J qdd must meet
        (what WLN, PJTM and EJTM resolve; ``task_acceleration`` minus Jdot qd, without forming
        and cancelling Jdot qd)."""
        return _rotate_pair_t(self.R_world_base, accel_world) - self.drift_base


def _rotate_pair_t(R: np.ndarray, pair: np.ndarray) -> np.ndarray:
    """blockdiag(R, R)^T pair for a 6-vector ``pair`` (one matrix product)."""
    return (pair.reshape(2, 3) @ R).reshape(6)


def _ee_frame_in_free_flyer(robot: Robot) -> int:
    ff_model, _ = robot.free_flyer()
    name = robot.ee_frame
    if not ff_model.existFrame(name):  # appendModel keeps the arm's frame names
        raise RobotModelError(
            f"free-flyer model of {robot.name!r} has no frame {name!r}", robot=robot.name
        )
    return int(ff_model.getFrameId(name))


class _Workspace:
    """Per-robot buffers and indices of the per-tick terms (built once, reused every tick)."""

    def __init__(self, robot: Robot) -> None:
        # a private copy of the free-flyer model, gravity off for good (the RNEA of
        # _compute_terms wants tau_c + tau_b alone), with its own data: the plant's calls on the
        # robot's shared free-flyer model neither see nor change it
        ff_model, _ = robot.free_flyer()
        self.ff_model = ff_model.copy()
        self.ff_model.gravity.linear = np.zeros(3)
        self.ff_data = self.ff_model.createData()
        self.fid = _ee_frame_in_free_flyer(robot)
        nq, nv = robot.nq, robot.nv
        # [q_ff, v_ff, a_ff, R^T g] in one buffer (``_terms_kernels.fill_free_flyer``), the
        # base at the origin with identity orientation (see _compute_terms), qdd = 0
        self.ff = np.zeros(7 + nq + 2 * (6 + nv) + 3)
        v0, a0 = 7 + nq, 13 + nq + nv
        self.q_ff, self.v_ff = self.ff[:v0], self.ff[v0:a0]
        self.a_ff, self.gravity_base = self.ff[a0 : a0 + 6 + nv], self.ff[a0 + 6 + nv :]
        self.q_ff[6] = 1.0
        # the fixed-base model's gravity, a view of the model's own vector (the input guard
        # writes R^T g there; the model is kept alive with it)
        self.model = robot.model
        self.model_gravity = robot.model.gravity.linear
        self.jacobian_dot_data = robot.model.createData()  # ``TorqueTerms.jacobian_dot``
        self.has_virtual = bool(np.any(robot.virtual))


_WORKSPACES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _workspace(robot: Robot) -> _Workspace:
    ws = _WORKSPACES.get(robot)
    if ws is None:
        ws = _WORKSPACES[robot] = _Workspace(robot)
    return ws


def _compute_terms(*args, **kwargs) -> TorqueTerms:
    """``_terms_tuple``'s terms as a ``TorqueTerms``."""
    return TorqueTerms(*_terms_tuple(*args, **kwargs))


def _terms_tuple(
    robot: Robot,
    ws: _Workspace,
    q: np.ndarray,
    dq: np.ndarray,
    R: np.ndarray,
    twist_world: np.ndarray,
    acceleration_world: np.ndarray,
    p_world_base: np.ndarray,
    gravity_world: np.ndarray,
    inputs_filled: bool = False,
    with_jacobian_dot: bool = True,
    fill_pose: bool = True,
) -> tuple:
    """``torque_terms`` on validated inputs, as the arguments of ``TorqueTerms``: one call per
    quantity (``inputs_filled``: the
    workspace's free-flyer buffer and the model's gravity already hold this tick's inputs and
    R^T g, written by the input guard; ``with_jacobian_dot`` False: J from
    ``computeJointJacobians``, the same numbers, and dJ/dt left to ``TorqueTerms.jacobian_dot``,
    computed if asked for; ``fill_pose`` False: the world pose and motion left to the caller's
    kernel or to first use, ``TorqueTerms.pose_motion``).

    The free-flyer passes put the base at the origin of a frame aligned with the base at this
    instant (an inertial frame: the base moves through it with its true velocity and
    acceleration, Pinocchio's free-flyer velocity being in the base frame anyway) and gravity
    rotated into it, R^T g. Joint torques do not depend on which inertial frame is used, so the
    one free-flyer RNEA (gravity off) gives tau_c + tau_b, and the free-flyer kinematics give
    the end-effector's pose, twist and drift in the base frame, rotated to the world once. tau_g
    for R^T g is the fixed-base generalized gravity (the same numbers as the difference of two
    free-flyer RNEAs, gravity entering linearly). M^-1 comes from Pinocchio's Cholesky factor
    of the CRBA's M (an arm without virtual joints). The arithmetic around the calls runs in
    the compiled ``_terms_kernels`` (their numpy forms beside them); the free-flyer model is the
    workspace's private copy with gravity off.
    """
    ff_model, ff_data, fid = ws.ff_model, ws.ff_data, ws.fid
    q_ff, v_ff, a_ff, gravity_base = ws.q_ff, ws.v_ff, ws.a_ff, ws.gravity_base
    if not inputs_filled:
        # the base's twist and acceleration in free-flyer form (BaseState.free_flyer_velocity)
        # and R^T g
        _terms_kernels.free_flyer_inputs(
            twist_world, acceleration_world, R, gravity_world, q, dq, q_ff, v_ff, a_ff,
            gravity_base,
        )  # fmt: skip
    # Pinocchio's bindings return copies of data.tau, data.M, data.Minv and data.g: no .copy()
    bias = pin.rnea(ff_model, ff_data, q_ff, v_ff, a_ff)[6:]  # gravity off (_Workspace)
    pin.forwardKinematics(ff_model, ff_data, q_ff, v_ff, a_ff)
    T_base_ee = pin.updateFramePlacement(ff_model, ff_data, fid).homogeneous
    acc = pin.getFrameClassicalAcceleration(ff_model, ff_data, fid, _LWA).vector
    vel = pin.getFrameVelocity(ff_model, ff_data, fid, _LWA).vector

    model, data = robot.model, robot.data
    eid = robot.ee_frame_id
    if with_jacobian_dot:
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        jac = pin.getFrameJacobian(model, data, eid, _LWA)
        jac_dot, jac_dot_at = pin.getFrameJacobianTimeVariation(model, data, eid, _LWA), None
    else:
        pin.computeJointJacobians(model, data, q)
        jac, jac_dot = pin.getFrameJacobian(model, data, eid, _LWA), None
        jac_dot_at = (model, ws.jacobian_dot_data, eid, q)
    mass = pin.crba(model, data, q)
    if ws.has_virtual:
        mass_inv = mass_inverse(mass, robot.virtual)
    else:
        pin.cholesky.decompose(model, data)
        mass_inv = pin.cholesky.computeMinv(model, data)
    if not inputs_filled:
        model.gravity.linear = gravity_base  # R^T g: gravity in the base frame
    gravity = pin.computeGeneralizedGravity(model, data, q)
    pose_motion = np.empty(40)
    if fill_pose:
        _terms_kernels.world_pose_and_motion(R, p_world_base, T_base_ee, vel, acc, pose_motion)
        pose_inputs = None
    else:
        pose_inputs = (T_base_ee, vel, acc, p_world_base)
    return pose_motion, R, jac, jac_dot, mass, mass_inv, bias, gravity, dq, jac_dot_at, pose_inputs


def torque_terms(
    robot: Robot,
    q: np.ndarray,
    dq: np.ndarray,
    base: BaseState,
    p_world_base: np.ndarray | None = None,
    gravity_world: np.ndarray = STANDARD_GRAVITY,
) -> TorqueTerms:
    """The dynamic and kinematic terms of one tick (Eqs. 5.8, 5.20), all from Pinocchio.

    One free-flyer RNEA at qdd = 0 without gravity gives tau_c + tau_b; a free-flyer
    forward-kinematics pass with the base acceleration gives the end-effector's world pose, twist
    and drift acceleration; the fixed-base model gives J and Jdot (one time-variation pass), M
    (CRBA), M^-1 (its Cholesky factor) and tau_g for the base's tilt (generalized gravity with
    R^T g). See ``_compute_terms``.
    """
    p = _ZERO3 if p_world_base is None else check_vector(p_world_base, 3, "p_world_base")
    g = check_vector(gravity_world, 3, "gravity_world")
    return _compute_terms(
        robot,
        _workspace(robot),
        q,
        dq,
        base.R_world_base,
        base.twist_world,
        base.acceleration_world,
        p,
        g,
    )


def mass_inverse(mass: np.ndarray, virtual: np.ndarray | None = None) -> np.ndarray:
    """M^-1, or for an arm with massless virtual joints (rank-deficient M) the M~^-1 of Eq. 6.23:
    blockdiag(M_R^-1, 0) with M_R the inertia matrix of the real joints (``virtual`` marks the
    virtual ones)."""
    if virtual is None or not np.any(virtual):
        return np.linalg.inv(mass)
    real = ~np.asarray(virtual, dtype=bool)
    out = np.zeros_like(mass)
    out[np.ix_(real, real)] = np.linalg.inv(mass[np.ix_(real, real)])
    return out


def desired_acceleration(terms: TorqueTerms, reference: Reference, gains: PDGains) -> np.ndarray:
    """a_des of Eq. 5.20 (world frame, 6,): ``pd_acceleration`` without the task acceleration.

    Computed by the compiled ``_pd_kernel.pd_acceleration``; an orientation error beyond 120
    degrees (where ``pin.log3`` takes the axis from the diagonal) by its numpy form."""
    acc_d = getattr(reference, "acceleration_world", None)
    args = (
        terms.T_world_ee_matrix,
        reference.positions[0],
        reference.rotations[0],
        reference.twist_world,
        _NO_ACC if acc_d is None else acc_d,
        terms.ee_twist_world,
        gains.stiffness,
        gains.damping,
    )
    a_des = np.empty(6)
    if _pd_kernel.pd_acceleration(*args, a_des):
        return a_des
    return _pd_kernel.pd_acceleration_numpy(*args)


def pd_acceleration(
    terms: TorqueTerms, reference: Reference, gains: PDGains
) -> tuple[np.ndarray, np.ndarray]:
    """The desired world acceleration a_des of Eq. 5.20 and the base-frame task acceleration xdd.

    Returns ``(a_des, xdd)``; see the module docstring for the frames. The desired acceleration of
    the reference is ``reference.acceleration_world`` when the reference carries one
    (``AccelerationReference``), else zero.
    """
    a_des = desired_acceleration(terms, reference, gains)
    return a_des, terms.task_acceleration(a_des)
