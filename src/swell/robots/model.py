"""The ``Robot``: kinematics of a serial arm on Pinocchio, with explicit frame names.

Frames. ``base`` {B} is the arm's mounting frame (Pinocchio's universe of the fixed-base model);
``ee`` {E} is the end-effector frame chosen when the robot is loaded. Every pose is ``T_base_X``
(the pose of frame X in the base frame) and every twist is [linear; angular] with the linear part
the velocity of the frame's origin, both expressed in the base frame (Pinocchio's
``LOCAL_WORLD_ALIGNED`` for a fixed-base model).

Joints. ``nv`` counts every joint, virtual ones included (the massless ball joint of the blasting
arm, Section 6.4.2). Revolute, prismatic and continuous joints are supported; a continuous joint
is stored by Pinocchio as (cos, sin), so q has ``nq`` >= ``nv`` numbers. Configurations ``q`` are
always Pinocchio's (length ``nq``; ``check_q``), velocities, accelerations and torques have
``nv`` entries (``check_v``), and configurations move by ``integrate`` / ``difference``
(``pinocchio.integrate`` / ``pinocchio.difference``), never by ``q + dq dt``. Limits, logs and
people see joint positions, one per joint (``joint_positions``, ``configuration``; see
``swell.robots.coordinates``): ``lower`` and ``upper`` are per joint, -inf and +inf for a
continuous joint. Spherical, planar or free joints give a clear error (lock them).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from swell.errors import RobotModelError
from swell.robots.coordinates import JointCoordinates
from swell.robots.validation import check_vector

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def manipulability(jacobian: np.ndarray) -> float:
    """Yoshikawa's manipulability sqrt(det(J J^T)) of a Jacobian (0 when J J^T is singular).

    From the Cholesky factor L of J J^T (det = prod(L_ii)^2, so the measure is prod(L_ii)); a
    J J^T that is not positive definite falls back to the determinant, clipped at 0. The one
    helper for the measure: ``Robot.manipulability``, the damping of
    ``swell.control.redundancy`` and the torque controllers all use it.
    """
    gram = jacobian @ jacobian.T
    factor, info = lapack.dpotrf(gram)
    if info == 0:
        return float(np.prod(factor.diagonal()))
    return float(np.sqrt(max(np.linalg.det(gram), 0.0)))


class Robot:
    """A serial manipulator: Pinocchio model plus the names and limits controllers rely on.

    Attributes:
        name: model name (``"sawyer"``, ``"ur3"``, ...).
        model: the fixed-base ``pinocchio.Model`` (its universe is the base frame {B}).
        data: a ``pinocchio.Data`` for ``model``, reused by every call (not thread safe: give
            each thread its own ``Robot.copy()``).
        ee_frame: name of the end-effector frame.
        nv: number of joints (virtual ones included); velocities and torques have ``nv``
            entries.
        nq: length of a configuration q (``nv`` plus one per continuous joint).
        joint_names: names of the joints in configuration order.
        continuous: boolean mask (``nv``) of the continuous joints (no position limit).
        coordinates: where each joint's position lives in q (``JointCoordinates``).
        lower, upper: joint position limits (rad or m), arrays of length ``nv``; -inf and
            +inf for continuous joints.
        velocity_limit: joint speed limits (rad/s or m/s), length ``nv``.
        effort_limit: joint torque limits (N m or N), length ``nv``; ``inf`` for virtual joints.
        virtual: boolean mask of virtual (massless, unactuated-in-reality) joints.
        home: a well-conditioned default configuration q (the vendor's "neutral" pose where
            known, else the middle of the joint ranges); inverse kinematics starts from it.
        visual_model: the visual ``pinocchio.GeometryModel`` (mesh paths in each geometry
            object's ``meshPath``) of a robot loaded from a file, built on first use; None if
            the robot has no visual description (``visual_loader``).
    """

    def __init__(
        self,
        model: pin.Model,
        ee_frame: str,
        name: str | None = None,
        virtual_joints: Sequence[str] = (),
        source: str = "",
        home: np.ndarray | None = None,
        visual_loader: Callable[[pin.Model], pin.GeometryModel] | None = None,
    ) -> None:
        label = name or model.name
        if model.nv == 0:
            raise RobotModelError(f"robot {label!r} has no joints", robot=label)
        self.coordinates = JointCoordinates.of(model, label)
        self.model = model
        self.data = model.createData()
        self.name = name or model.name
        self.source = source
        # set by the file loaders (``from_urdf``, ``from_mjcf``, a scenario's ``[robot]`` table):
        # the model file and the joints locked in it, so that a run's robot can be rebuilt
        self.model_file = ""
        self.locked_joints: dict[str, float] = {}
        self.nv = int(model.nv)
        self.nq = int(model.nq)
        self.joint_names: list[str] = list(model.names)[1:]
        self.continuous = self.coordinates.continuous
        unknown = [j for j in virtual_joints if j not in self.joint_names]
        if unknown:
            raise RobotModelError(
                f"virtual joints {unknown} are not joints of {self.name!r}", robot=self.name
            )
        self.virtual = np.array([j in virtual_joints for j in self.joint_names], dtype=bool)
        index = self.coordinates.index
        self.lower = np.where(self.continuous, -np.inf, model.lowerPositionLimit[index])
        self.upper = np.where(self.continuous, np.inf, model.upperPositionLimit[index])
        self.velocity_limit = np.array(model.velocityLimit, dtype=float)
        self.effort_limit = np.array(model.effortLimit, dtype=float)
        self.effort_limit[self.virtual] = np.inf
        self.ee_frame = ee_frame
        self.ee_frame_id = self.frame_id(ee_frame)
        self.home = self.neutral() if home is None else self.check_q(home, "home")
        if not self.within_limits(self.home):
            raise RobotModelError(
                f"home configuration of {self.name!r} is outside its joint limits",
                robot=self.name,
            )
        self._free_flyer: tuple[pin.Model, pin.Data] | None = None
        self._reach: float | None = None
        self.visual_loader = visual_loader
        self._visual_model: pin.GeometryModel | None = None

    @property
    def visual_model(self) -> pin.GeometryModel | None:
        """The visual geometry (meshes, with their file paths) for this robot's model, built on
        first use by ``visual_loader``; None without one (a robot built in code)."""
        if self._visual_model is None and self.visual_loader is not None:
            self._visual_model = self.visual_loader(self.model)
        return self._visual_model

    # ------------------------------------------------------------------ frames and checks
    @property
    def frame_names(self) -> list[str]:
        """Names of every frame of the model (links, joints, operational frames)."""
        return [f.name for f in self.model.frames]

    def frame_id(self, frame: str) -> int:
        """Index of a named frame; ``RobotModelError`` naming the frame if it does not exist."""
        if not self.model.existFrame(frame):
            raise RobotModelError(
                f"robot {self.name!r} has no frame {frame!r}; frames: {self.frame_names}",
                robot=self.name,
            )
        return int(self.model.getFrameId(frame))

    def check_q(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """A configuration ``q`` as a float64 array (a copy) of length ``nq``;
        ``InvalidArgumentError`` on a bad length or value."""
        return check_vector(q, self.nq, name, self.name)

    def check_v(self, v: np.ndarray, name: str = "dq") -> np.ndarray:
        """A tangent vector (joint velocity, acceleration or torque) as a float64 array (a copy)
        of length ``nv``; ``InvalidArgumentError`` on a bad length or value."""
        return check_vector(v, self.nv, name, self.name)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """The position of each joint (``nv``; rad or m) at configuration ``q`` (``nq``): q
        itself without continuous joints, else their angles atan2(sin, cos) in (-pi, pi]
        (``swell.robots.coordinates``). What limits are compared with."""
        return self.coordinates.positions(q)

    def configuration(self, positions: np.ndarray) -> np.ndarray:
        """The configuration q (``nq``) with these joint positions (``nv``), checked; the
        inverse of ``joint_positions``."""
        positions = check_vector(positions, self.nv, "joint positions", self.name)
        return self.coordinates.configuration(positions)

    def integrate(self, q: np.ndarray, v: np.ndarray, dt: float = 1.0) -> np.ndarray:
        """The configuration reached from ``q`` moving with joint velocity ``v`` for ``dt``
        seconds: ``pinocchio.integrate(model, q, v dt)`` (q + v dt without continuous
        joints). A new array."""
        if self.nq == self.nv:
            return q + dt * v
        return pin.integrate(self.model, q, dt * v)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """The joint displacement (``nv``) from ``q0`` to ``q1``:
        ``pinocchio.difference`` (q1 - q0 without continuous joints), so that
        ``integrate(q0, difference(q0, q1)) == q1``."""
        if self.nq == self.nv:
            return q1 - q0
        return pin.difference(self.model, q0, q1)

    def clamp(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q within the position limits, mask (nv) of the joints that were outside)``:
        each bounded joint's position clipped to its range, continuous joints as they are."""
        positions = self.joint_positions(q)
        clipped = np.clip(positions, self.lower, self.upper)
        outside = clipped != positions
        if not outside.any():
            return q, outside
        if self.nq == self.nv:
            return clipped, outside
        out = np.array(q, dtype=float)
        out[self.coordinates.index[outside]] = clipped[outside]
        return out, outside

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> bool:
        """True if configuration ``q`` lies within the position limits (widened by ``tol``)."""
        positions = self.joint_positions(self.check_q(q))
        return bool(np.all(positions >= self.lower - tol) and np.all(positions <= self.upper + tol))

    def neutral(self) -> np.ndarray:
        """Middle of the joint ranges, 0 for joints without limits (continuous ones; an MJCF
        hinge without a range): a well-defined default configuration q."""
        bounded = np.isfinite(self.lower) & np.isfinite(self.upper)
        middle = np.zeros(self.nv)
        middle[bounded] = 0.5 * (self.lower[bounded] + self.upper[bounded])
        return self.coordinates.configuration(middle)

    def random_configuration(self, rng: np.random.Generator, margin: float = 0.05) -> np.ndarray:
        """A configuration q uniformly inside the limits, ``margin`` (fraction) from each end
        (joints without limits, such as continuous ones: in [-pi, pi])."""
        bounded = np.isfinite(self.lower) & np.isfinite(self.upper)
        lower = np.where(bounded, self.lower, -np.pi)
        upper = np.where(bounded, self.upper, np.pi)
        span = upper - lower
        positions = lower + span * (margin + (1 - 2 * margin) * rng.random(self.nv))
        return self.coordinates.configuration(positions)

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: np.ndarray, frame: str | None = None) -> pin.SE3:
        """Forward kinematics: ``T_base_frame`` (default: the end-effector, ``T_base_ee``).

        Eq. 1.4 / App. C eq. 25, x = f(q).
        """
        q = self.check_q(q)
        fid = self.ee_frame_id if frame is None else self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].copy()

    def jacobian(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Geometric Jacobian J(q), 6 x nv (Eqs. 1.5-1.6, App. C eq. 27).

        Maps joint velocities to the twist [v; omega] of ``frame`` (default: end-effector), with v
        the velocity of the frame's origin, both expressed in the base frame.
        """
        q = self.check_q(q)
        fid = self.ee_frame_id if frame is None else self.frame_id(frame)
        return pin.computeFrameJacobian(self.model, self.data, q, fid, _LWA)

    def pose_and_jacobian(
        self, q: np.ndarray, frame: str | None = None
    ) -> tuple[pin.SE3, np.ndarray]:
        """``(T_base_frame, J)`` from one kinematic pass (what a velocity controller needs)."""
        fid = self.ee_frame_id if frame is None else self.frame_id(frame)
        return self.pose_and_jacobian_checked(self.check_q(q), fid)

    def pose_and_jacobian_checked(self, q: np.ndarray, fid: int) -> tuple[pin.SE3, np.ndarray]:
        """``pose_and_jacobian`` for a ``q`` already validated by ``check_q`` and a frame index:
        the controllers' hot path, which checks its inputs once."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return self.data.oMf[fid].copy(), pin.getFrameJacobian(self.model, self.data, fid, _LWA)

    def jacobian_dot(self, q: np.ndarray, dq: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Time derivative dJ/dt (q, dq), 6 x nv, in the same frame convention as ``jacobian``.

        Used in App. C eq. 28: xdd = J qdd + Jdot qd.
        """
        q = self.check_q(q)
        dq = self.check_v(dq, "dq")
        fid = self.ee_frame_id if frame is None else self.frame_id(frame)
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, dq)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobianTimeVariation(self.model, self.data, fid, _LWA)

    def jacobian_and_dot(
        self, q: np.ndarray, dq: np.ndarray, frame: str | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(J, Jdot)`` from one kinematic pass (what a controller step needs)."""
        q = self.check_q(q)
        dq = self.check_v(dq, "dq")
        fid = self.ee_frame_id if frame is None else self.frame_id(frame)
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, dq)
        pin.updateFramePlacements(self.model, self.data)
        jac = pin.getFrameJacobian(self.model, self.data, fid, _LWA)
        jac_dot = pin.getFrameJacobianTimeVariation(self.model, self.data, fid, _LWA)
        return jac, jac_dot

    def kinematics(
        self, q: np.ndarray, dq: np.ndarray, frame: str | None = None
    ) -> tuple[pin.SE3, np.ndarray, np.ndarray]:
        """``(T_base_frame, J, Jdot)`` from one kinematic pass: what a controller step needs."""
        jac, jac_dot = self.jacobian_and_dot(q, dq, frame)
        fid = self.ee_frame_id if frame is None else self.frame_id(frame)
        return self.data.oMf[fid].copy(), jac, jac_dot

    def jacobian_derivative(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Partial derivatives of the Jacobian with respect to each joint, needed by Eq. 6.10.

        Layout: array ``D`` of shape (nv, 6, nv) with ``D[k] = dJ/dq_k`` (6 x nv). Computed
        exactly from the time variation: Jdot(q, dq) = sum_k dJ/dq_k dq_k is linear in dq, so
        dJ/dq_k = Jdot(q, e_k) for the k-th unit vector e_k.
        """
        q = self.check_q(q)
        fid = self.ee_frame_id if frame is None else self.frame_id(frame)
        out = np.empty((self.nv, 6, self.nv))
        unit = np.zeros(self.nv)
        for k in range(self.nv):
            unit[k] = 1.0
            pin.computeJointJacobiansTimeVariation(self.model, self.data, q, unit)
            pin.updateFramePlacements(self.model, self.data)
            out[k] = pin.getFrameJacobianTimeVariation(self.model, self.data, fid, _LWA)
            unit[k] = 0.0
        return out

    def manipulability(self, q: np.ndarray, frame: str | None = None) -> float:
        """Yoshikawa manipulability sqrt(det(J J^T)) of the end-effector (or ``frame``)."""
        return manipulability(self.jacobian(q, frame))

    # ------------------------------------------------------------------ figures
    @property
    def moving_mass(self) -> float:
        """Total mass of the links moved by the joints (the mounting link excluded), kg."""
        return float(sum(self.model.inertias[j].mass for j in range(1, self.model.njoints)))

    def link_masses(self) -> np.ndarray:
        """Mass carried by each joint's body (kg), in joint order (Table 6.1 / 6.3)."""
        return np.array([self.model.inertias[j].mass for j in range(1, self.model.njoints)])

    @property
    def reach(self) -> float:
        """Reach from the shoulder (m): the largest distance from the origin of the second joint
        (the first one for a 1-joint arm) to the end-effector, over 4096 seeded random
        configurations within the limits plus the neutral one. Computed once and cached.
        """
        if self._reach is None:
            rng = np.random.default_rng(0)
            shoulder = min(2, self.model.njoints - 1)
            best = 0.0
            for k in range(4097):
                q = self.neutral() if k == 0 else self.random_configuration(rng, margin=0.0)
                pin.framesForwardKinematics(self.model, self.data, q)
                p_ee = self.data.oMf[self.ee_frame_id].translation
                p_sh = self.data.oMi[shoulder].translation
                best = max(best, float(np.linalg.norm(p_ee - p_sh)))
            self._reach = best
        return self._reach

    # ------------------------------------------------------------------ moving-base model
    def free_flyer(self) -> tuple[pin.Model, pin.Data]:
        """The same arm on a free-flyer root joint (for moving-base dynamics, Eq. 1.2).

        Configuration [p_world_base (3), quaternion xyzw (4), q]; velocity [base twist in the base
        frame (6), dq]. Built once, on first use.
        """
        if self._free_flyer is None:
            root = pin.Model()
            root.name = self.name
            jid = root.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
            root.addFrame(pin.Frame("base", jid, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
            fid = root.getFrameId("base")
            ff_model = pin.appendModel(root, self.model, fid, pin.SE3.Identity())
            ff_model.gravity = self.model.gravity
            self._free_flyer = (ff_model, ff_model.createData())
        return self._free_flyer

    def copy(self) -> Robot:
        """An independent copy (own Pinocchio data), e.g. for another thread."""
        names = [n for n, v in zip(self.joint_names, self.virtual, strict=True) if v]
        robot = Robot(self.model.copy(), self.ee_frame, self.name, names, self.source, self.home,
                      self.visual_loader)  # fmt: skip
        robot.model_file, robot.locked_joints = self.model_file, dict(self.locked_joints)
        return robot

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, ee_frame={self.ee_frame!r})"
