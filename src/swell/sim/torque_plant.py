"""A torque-level plant: the rigid-body arm on a base whose motion is prescribed (Chapter 5).

Each control tick the commanded joint torque is held (zero-order hold) and the state (q, qd) is
integrated with classical Runge-Kutta 4 over ``substeps`` substeps (default 10: 1 kHz inside a
100 Hz control tick), each stage's configuration moved by ``Robot.integrate``
(``pinocchio.integrate``, so continuous joints stay on their circle). The joint accelerations
are the forward dynamics with the base's motion prescribed (Eqs. 1.2, 5.8):

    qdd = M(q)^-1 (tau - h(q, qd, base)),   h = tau_c + tau_b + tau_g,

h from one Pinocchio RNEA on the free-flyer model at qdd = 0 (the same computation as
``swell.robots.dynamics.forward_dynamics``, inlined because the plant calls it 4 times per
substep). The base motion is given at every RK4 stage: ``BaseSamples`` holds R_world_base, the
world twist and the world acceleration at 2 * substeps + 1 instants, half a substep apart, over
the tick.

Two paths, the same numbers to the bit (``tests/test_sim_torque_plant_ticks.py``): an arm whose
configuration is its joint positions and that has no virtual joints (Sawyer, UR, Panda...)
integrates on preallocated buffers with the arithmetic between Pinocchio's calls compiled
(``swell.sim.torque_rk4``, ``swell.sim._plant_kernels``); the others take the general path of
``step`` below (``Robot.integrate``, the virtual joints' sub-block solve).

External wrench (Chapter 6, Eq. 6.1). With ``wrench`` (an ``ExternalWrench``: the wrench the arm
applies at a frame, e.g. holding a payload's weight in the world frame, or the blasting nozzle's
push along its own z axis) the environment pushes back with -w, so

    qdd = M^-1 (tau - h - J^T R w),

J^T R w from the frame's Jacobian at every RK4 stage (the base orientation of that stage rotates
a world-frame wrench into the base frame). The tests check it against Pinocchio's RNEA with the
reaction as ``fext`` (``swell.robots.dynamics.forward_dynamics``).

Massless virtual joints (Section 6.4.2, Eq. 6.23) have no dynamics: they are moved kinematically
with the acceleration the controller commanded (``virtual_acceleration``, held over the tick), and
the real joints follow qdd_R = M_R^-1 (tau_R - h_R) with h evaluated at that virtual acceleration.

The true arm (``model``, a ``swell.sim.plant_model.PlantModel``). By default the plant shares
the controller's ``Robot`` and applies the told wrench: the plant is the controller's model. A
``PlantModel`` that is not exact gives the plant its own robot (scaled link inertias, the true
payload as a rigid body) and joint friction tau_f (viscous and smoothed Coulomb), added to the
right-hand side at every RK4 stage: qdd = M^-1 (tau + tau_f - h - J^T R w).

Limits, never silent:
- torques beyond ``robot.effort_limit`` are clipped per joint before they are applied; every
  clipped tick is counted in ``torque_clips`` and the first one is logged;
- a joint that reaches a position limit is stopped there (an inelastic end stop: position
  clamped, velocity into the limit zeroed); every such event is counted in ``limit_hits``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from swell.control.base import Command
from swell.errors import InvalidArgumentError
from swell.gravity import STANDARD_GRAVITY
from swell.robots import Robot
from swell.robots.validation import check_vector
from swell.robots.wrench import ExternalWrench, wrench_joint_torque
from swell.sim._plant_kernels import NOT_FINITE
from swell.sim.actuator import ActuatorConfig, TorqueActuator
from swell.sim.base_samples import BaseSamples
from swell.sim.plant import PlantSetup, TickReport, TickSamples
from swell.sim.plant_model import JointFriction, PlantModel
from swell.sim.torque_rk4 import RK4Tick
from swell.spatial import quaternion_to_rotation

__all__ = ["BaseSamples", "TorquePlant", "TorquePlantConfig"]

logger = logging.getLogger(__name__)


def _add(q: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
    """q + dt v: ``Robot.integrate`` of a robot without continuous joints, without its checks."""
    return q + dt * v


@dataclass(frozen=True)
class TorquePlantConfig:
    """Options of the torque plant (scenario keys ``plant.substeps``; the ``[wrench]`` table).

    Attributes:
        substeps: RK4 steps per control tick (10: 1 kHz at 100 Hz control).
        gravity_world: gravity in the world frame (m/s^2).
        wrench: an external wrench the arm applies (Chapter 6), or None.
        actuator: delay, lag and noise between the torque command and the joints.
        end_stops: True: a joint that reaches a position limit is stopped there (an inelastic
            end stop). False: joints pass their limits freely, as in the thesis's simulations,
            and every tick with a joint beyond a limit is counted (``limit_hits``).
        model: how the true arm differs from the controller's (``PlantModel``; the default is
            exact: the plant shares the controller's robot, bit-identical results).
    """

    substeps: int = 10
    gravity_world: tuple[float, float, float] = tuple(STANDARD_GRAVITY)
    wrench: ExternalWrench | None = None
    actuator: ActuatorConfig = ActuatorConfig()
    end_stops: bool = True
    model: PlantModel = PlantModel()
    torque_level = True

    def __post_init__(self) -> None:
        substeps = self.substeps
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise InvalidArgumentError(
                f"substeps must be an integer >= 1, got {substeps!r}", "substeps"
            )

    def build(self, setup: PlantSetup) -> TorquePlant:
        """The plant, with the base sampled every half substep over the run's ticks; its own
        robot, payload and friction when ``model`` is not exact (``PlantModel``)."""
        robot, dt, q0 = setup.robot, setup.dt, setup.q0
        sub = int(self.substeps)
        gravity = np.asarray(self.gravity_world, dtype=float)
        wrench, friction = self.wrench, None
        if not self.model.exact:
            robot, wrench = self.model.plant_robot(robot, wrench, gravity)
            friction = self.model.friction(robot, dt / sub, q0)
        plant = TorquePlant(
            robot,
            dt,
            q0,
            substeps=sub,
            gravity_world=gravity,
            wrench=wrench,
            end_stops=self.end_stops,
            friction=friction,
        )
        plant.base, plant.t_start = setup.base, setup.t_start
        plant.prepare(0, setup.steps)
        plant.actuator = TorqueActuator(robot.nv, dt, self.actuator)
        return plant


class TorquePlant:
    """Rigid-body arm driven by joint torques, base motion prescribed, RK4 with substeps.

    Args:
        robot: the arm (its effort and position limits are enforced).
        dt: control period (s).
        q0, dq0: initial configuration (``robot.nq``) and joint velocities (``robot.nv``).
        substeps: RK4 steps per control tick (>= 1).
        gravity_world: gravity in the world frame (m/s^2).
        wrench: an ``ExternalWrench`` the arm applies (None: no contact or payload).
        end_stops: stop joints at their position limits (True) or let them pass, counting the
            ticks beyond (False); see ``TorquePlantConfig``.
        friction: joint friction (``JointFriction``) added at every RK4 stage, or None.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        q0: np.ndarray,
        dq0: np.ndarray | None = None,
        substeps: int = 10,
        gravity_world: np.ndarray = STANDARD_GRAVITY,
        wrench: ExternalWrench | None = None,
        end_stops: bool = True,
        friction: JointFriction | None = None,
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise InvalidArgumentError(f"plant dt must be > 0 s, got {dt}")
        if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer):
            raise InvalidArgumentError(f"substeps must be an integer >= 1, got {substeps!r}")
        if substeps < 1:
            raise InvalidArgumentError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.robot = robot
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.q = robot.check_q(q0, "q0").copy()
        self.dq = np.zeros(robot.nv) if dq0 is None else robot.check_v(dq0, "dq0").copy()
        self.gravity_world = check_vector(gravity_world, 3, "gravity_world")
        self.torque_clips = 0
        self.limit_hits = 0
        self._qff = np.zeros(7 + robot.nq)
        self._vff = np.zeros(6 + robot.nv)
        self._aff = np.zeros(6 + robot.nv)
        if wrench is not None and not isinstance(wrench, ExternalWrench):
            raise InvalidArgumentError(
                f"wrench must be an ExternalWrench, got {type(wrench).__name__}"
            )
        self.wrench = wrench
        self._wrench_frame = None if wrench is None else wrench.frame_id(robot)
        self.virtual = robot.virtual.copy()
        self._real = ~self.virtual
        self._virtual_acc = np.zeros(int(self.virtual.sum()))
        self._real_block = np.ix_(self._real, self._real)
        self.base_motion: BaseSamples | None = None  # the run's base, for ``apply``
        self.base_first = 0  # the tick ``base_motion`` starts at
        self.base = None  # the BaseTrajectory ``prepare`` samples, and when tick 0 starts on it
        self.t_start = 0.0
        self.actuator: TorqueActuator | None = None  # between command and joints, in ``apply``
        self.end_stops = bool(end_stops)
        if friction is not None and friction.viscous.shape != (robot.nv,):
            raise InvalidArgumentError(
                f"friction must have {robot.nv} joints, got {friction.viscous.shape}", "friction"
            )
        self.friction = friction
        # the compiled tick (swell.sim.torque_rk4) for arms without continuous or virtual joints
        self._rk4 = None
        self._has_virtual = bool(self.virtual.any())
        if robot.coordinates.trivial and not self._has_virtual:
            self._rk4 = RK4Tick(robot, self.substeps)

    torque_level = True

    def apply(self, command: Command, k: int) -> TickReport:
        """``step`` over tick ``k`` of the run's base motion (the ``Plant`` protocol), with the
        command's torque and, on an arm with massless virtual joints, the joint accelerations
        the command was computed for (``Command.joint_acceleration``)."""
        if command.joint_torque is None:
            raise InvalidArgumentError(
                "the command has no joint_torque: the torque plant needs a torque-level "
                "controller (WLN, PJTM, EJTM)",
                "command",
            )
        if self.base_motion is None:
            raise InvalidArgumentError(
                "the plant has no base motion: build it with TorquePlantConfig.build"
            )
        span = 2 * self.substeps
        f = span * (k - self.base_first)
        m = self.base_motion
        samples = BaseSamples(
            m.rotations[f : f + span + 1],
            m.twists[f : f + span + 1],
            m.accelerations[f : f + span + 1],
            m.quaternions[f : f + span + 1],
        )
        virtual_acc = None
        if self._has_virtual:
            if command.joint_acceleration is None:
                raise InvalidArgumentError(
                    f"{self.robot.name!r} has virtual joints: the command must carry the joint "
                    "accelerations it was computed for (Command.joint_acceleration)",
                    "command",
                )
            virtual_acc = np.asarray(command.joint_acceleration)[self.virtual]
        tau = command.joint_torque
        if self.actuator is not None and not self.actuator.config.ideal:  # step checks tau
            tau = self.actuator(self.robot.check_v(tau, "joint torque command"))
        return self.step(tau, samples, virtual_acc)

    def prepare(self, first: int, count: int) -> None:
        """Sample the base every half substep over ticks ``first`` .. ``first + count - 1``
        (``base_motion``), for ``apply`` and ``base_truth``: ``build`` prepares the whole run;
        a run in chunks (``LoopConfig.chunk``) prepares each chunk before it, so the samples
        never cover more than a chunk. The instants are those of a whole-run sampling."""
        if self.base is None:
            raise InvalidArgumentError(
                "the plant has no base motion: build it with TorquePlantConfig.build"
            )
        base, dt, sub = self.base, self.dt, self.substeps
        span = 2 * sub
        steps = np.arange(first * span, (first + count) * span + 1)
        fine_times = self.t_start + steps * (dt / span)
        fine = base.sample(np.clip(fine_times, base.t[0], base.t[-1]))
        self.base_motion = BaseSamples(
            fine.rotation, fine.twist_world, fine.acceleration_world, fine.quaternion
        )
        self.base_first = int(first)

    def base_truth(self, ticks: TickSamples, first: int) -> TickSamples:
        """``ticks`` with the twist and acceleration of the controlled ticks taken from this
        plant's own base samples at the start of each tick (the state its integration starts
        from)."""
        m = self.base_motion
        if m is None:
            return ticks
        span = 2 * self.substeps
        count = (m.twists.shape[0] - 1) // span
        twists, accelerations = ticks.twist_world.copy(), ticks.acceleration_world.copy()
        twists[first : first + count] = m.twists[:-1:span][:count]
        accelerations[first : first + count] = m.accelerations[:-1:span][:count]
        return replace(ticks, twist_world=twists, acceleration_world=accelerations)

    @property
    def samples_per_tick(self) -> int:
        """How many base samples ``step`` needs: 2 * substeps + 1."""
        return 2 * self.substeps + 1

    def acceleration(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        tau: np.ndarray,
        quaternion: np.ndarray,
        v_base: np.ndarray,
        a_base: np.ndarray,
    ) -> np.ndarray:
        """Forward dynamics qdd = M^-1 (tau - h) with the base state in free-flyer form."""
        self.robot.free_flyer()[0].gravity.linear = self.gravity_world
        rot = None
        if self.wrench is not None and self.wrench.expressed_in == "world":
            rot = pin.Quaternion(np.asarray(quaternion)).toRotationMatrix()
        return self._qdd(q, dq, tau, quaternion, v_base, a_base, rot)

    def _qdd(self, q, dq, tau, quaternion, v_base, a_base, R_world_base) -> np.ndarray:
        """``acceleration`` with the free-flyer gravity already set (the RK4 loop sets it once a
        tick) and, for a world-frame wrench, the base orientation as a matrix: one free-flyer
        RNEA for h, one CRBA for M and Pinocchio's Cholesky solve (a sub-block solve on the real
        joints when there are virtual ones)."""
        robot = self.robot
        ff_model, ff_data = robot.free_flyer()
        qff, vff, aff = self._qff, self._vff, self._aff
        qff[3:7] = quaternion
        qff[7:] = q
        vff[:6] = v_base
        vff[6:] = dq
        aff[:6] = a_base
        if self._virtual_acc.size:
            aff[6:][self.virtual] = self._virtual_acc
        rhs = tau - pin.rnea(ff_model, ff_data, qff, vff, aff)[6:]
        if self.wrench is not None:
            rhs -= self._wrench_torque(q, R_world_base)
        if self.friction is not None:
            rhs += self.friction.torque(dq)
        model, data = robot.model, robot.data
        mass = pin.crba(model, data, q)
        if not self._virtual_acc.size:
            pin.cholesky.decompose(model, data)
            return pin.cholesky.solve(model, data, rhs)
        real = self._real
        out = np.empty(robot.nv)
        out[self.virtual] = self._virtual_acc
        out[real] = np.linalg.solve(mass[self._real_block], rhs[real])
        return out

    def _wrench_torque(self, q: np.ndarray, R_world_base: np.ndarray | None) -> np.ndarray:
        """J^T R w with R_world_base given as a matrix (used for a world-frame wrench only)."""
        return wrench_joint_torque(
            self.robot, q, self.wrench, R_world_base, frame_id=self._wrench_frame
        )

    def clip(self, tau: np.ndarray) -> tuple[np.ndarray, bool]:
        """``tau`` within the effort limits, and whether clipping was needed (counted, logged)."""
        limit = self.robot.effort_limit
        over = np.abs(tau) > limit
        if not over.any():
            return tau, False
        self._count_clip(over)
        return np.clip(tau, -limit, limit), True

    def _count_clip(self, over: np.ndarray) -> None:
        self.torque_clips += 1
        log = logger.warning if self.torque_clips == 1 else logger.debug
        log(
            "torque plant: command beyond the effort limit on joints %s clipped (%d ticks so far)",
            np.flatnonzero(over).tolist(),
            self.torque_clips,
        )

    def _count_hit(self) -> None:
        self.limit_hits += 1
        log = logger.warning if self.limit_hits == 1 else logger.debug
        log(
            "torque plant: a joint %s its position limit (%d ticks so far)",
            "reached" if self.end_stops else "is beyond",
            self.limit_hits,
        )

    def _check_samples(self, base: BaseSamples) -> None:
        base.check(self.samples_per_tick)

    def _report(self, tau: np.ndarray, applied: np.ndarray, clipped: bool, hit: bool):
        """The compiled tick's report, its clip and limit hit counted and logged."""
        if clipped:
            self._count_clip(np.abs(tau) > self.robot.effort_limit)
        if hit:
            self._count_hit()
        return TickReport(applied, clipped, hit)

    def step(
        self,
        tau: np.ndarray,
        base: BaseSamples,
        virtual_acceleration: np.ndarray | None = None,
    ) -> TickReport:
        """Apply joint torque ``tau`` (N m) for one control period over ``base``'s motion.

        ``virtual_acceleration``: the commanded accelerations of the massless virtual joints
        (rad/s^2, held over the tick; default zero). Torques given for virtual joints are ignored.
        """
        rk4 = self._rk4  # the compiled tick (module docstring), when the arm allows it
        if rk4 is not None and virtual_acceleration is None:
            if not (type(tau) is np.ndarray and tau.dtype == np.float64):
                tau = np.asarray(tau, dtype=float)
            if tau.shape == (self.robot.nv,):  # else check_v below says what is wrong
                clipped, hit = rk4.run(self, tau, base)  # checks the samples' shapes
                if clipped != NOT_FINITE:
                    return self._report(tau, rk4.applied.copy(), bool(clipped), bool(hit))
        tau = self.robot.check_v(tau, "joint torque command")
        n_virtual = int(self.virtual.sum())
        if virtual_acceleration is not None and n_virtual == 0:
            raise InvalidArgumentError(
                f"{self.robot.name!r} has no virtual joints for virtual_acceleration"
            )
        if n_virtual:
            self._virtual_acc = (
                np.zeros(n_virtual)
                if virtual_acceleration is None
                else check_vector(virtual_acceleration, n_virtual, "virtual_acceleration")
            )
        self._check_samples(base)
        k = self.samples_per_tick
        applied, clipped = self.clip(tau)
        quats, v_b, a_b = base.free_flyer()
        if self.wrench is not None and self.wrench.expressed_in == "world":
            rots = quaternion_to_rotation(
                quats, normalize=False
            )  # the orientations the free-flyer states use
        else:
            rots = [None] * k
        self.robot.free_flyer()[0].gravity.linear = self.gravity_world
        f = self._qdd
        robot, h = self.robot, self.h
        trivial = robot.coordinates.trivial  # no continuous joint: q + c h qd, positions = q
        move = _add if trivial else robot.integrate
        half, sixth = 0.5 * h, h / 6.0
        lower, upper = robot.lower, robot.upper
        hit = False
        # RK4 on (q, qd) with the configuration moved by ``integrate`` (pinocchio.integrate):
        # each stage's q is q moved by its stage velocity, the step's q is q moved by the
        # weighted mean velocity; without continuous joints, q + c h qd as usual
        q, dq = self.q, self.dq
        for s in range(self.substeps):
            i0, i1, i2 = 2 * s, 2 * s + 1, 2 * s + 2
            a1 = f(q, dq, applied, quats[i0], v_b[i0], a_b[i0], rots[i0])
            dq2 = dq + half * a1
            a2 = f(move(q, dq, half), dq2, applied, quats[i1], v_b[i1], a_b[i1], rots[i1])
            dq3 = dq + half * a2
            a3 = f(move(q, dq2, half), dq3, applied, quats[i1], v_b[i1], a_b[i1], rots[i1])
            dq4 = dq + h * a3
            a4 = f(move(q, dq3, h), dq4, applied, quats[i2], v_b[i2], a_b[i2], rots[i2])
            q = move(q, dq + 2 * dq2 + 2 * dq3 + dq4, sixth)
            dq = dq + sixth * (a1 + 2 * a2 + 2 * a3 + a4)
            positions = q if trivial else robot.joint_positions(q)
            low, high = positions < lower, positions > upper
            if low.any() or high.any():
                hit = True
                if not self.end_stops:  # free to pass: counted, not stopped
                    continue
                q = robot.clamp(q)[0]
                dq[low & (dq < 0)] = 0.0
                dq[high & (dq > 0)] = 0.0
        q, dq = q.copy(), dq.copy()
        if hit:
            self._count_hit()
        self.q, self.dq = q, dq
        return TickReport(applied, clipped, hit)

    # ------------------------------------------------------------------ energy (for tests)
    def energy(self, q: np.ndarray | None = None, dq: np.ndarray | None = None) -> float:
        """Kinetic plus potential energy (J) on a *still, upright* base, g = ``gravity_world``."""
        q = self.q if q is None else q
        dq = self.dq if dq is None else dq
        model, data = self.robot.model, self.robot.data
        model.gravity.linear = self.gravity_world
        kinetic = pin.computeKineticEnergy(model, data, q, dq)
        potential = pin.computePotentialEnergy(model, data, q)
        return float(kinetic + potential)
