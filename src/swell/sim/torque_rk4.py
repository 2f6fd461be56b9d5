"""One tick of the torque plant's RK4 on preallocated buffers (``TorquePlant.step``'s path for
arms whose configuration is their joint positions and that have no virtual joints).

The same integration as ``TorquePlant``'s general path (its module docstring; Eqs. 1.2, 5.8),
computed the same way to the bit: per evaluation one free-flyer RNEA for h (tau_c + tau_b +
tau_g), one CRBA for M and Pinocchio's Cholesky solve of M qdd = tau - h (less the external
wrench's J^T R w and plus the friction, when the plant has them). Everything between those
calls (the torque's clip, the base samples in free-flyer form, the RK4 stages, the end stops)
is two compiled kernels (``swell.sim._plant_kernels``) writing each evaluation's Pinocchio
inputs into rows of preallocated arrays; nothing is allocated per evaluation but what Pinocchio
returns.

The plant's free-flyer RNEA runs on a private copy of the robot's free-flyer model and its own
data (the gravity of the plant set on it each tick), so neither the controller's calls nor the
plant's see each other's state there; the CRBA and Cholesky factorisation use the robot's
model and data, as the general path does.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError
from swell.sim._plant_kernels import NOT_FINITE, begin_tick, rk4_stage, sample_of_evaluation
from swell.spatial import quaternion_to_rotation

if TYPE_CHECKING:
    from swell.robots import Robot
    from swell.sim.torque_plant import BaseSamples, TorquePlant


class RK4Tick:
    """Buffers and Pinocchio handles of one plant's RK4 tick (``swell.sim._plant_kernels``
    describes the buffers).

    Args:
        robot: the plant's arm (nq == nv, no virtual joints).
        substeps: RK4 steps per tick.
    """

    def __init__(self, robot: Robot, substeps: int) -> None:
        n, evaluations = robot.nv, 4 * substeps
        ff_model, _ = robot.free_flyer()
        self.ff_model = ff_model.copy()
        self.ff_data = self.ff_model.createData()
        self.state = np.zeros((6, n))
        self.state[2], self.state[3] = robot.lower, robot.upper
        self.state[4] = robot.effort_limit
        self.stages = np.zeros((7, n))
        self.qff = np.zeros((evaluations, 7 + n))
        self.vff = np.zeros((evaluations, 6 + n))
        self.aff = np.zeros((evaluations, 6 + n))
        self.applied = self.state[5]
        # per evaluation: its Pinocchio inputs (views), the joint q and qd, its base sample
        self.rows = [
            (e, self.qff[e], self.vff[e], self.aff[e], self.qff[e, 7:], self.vff[e, 6:])
            for e in range(evaluations)
        ]
        self.sample = sample_of_evaluation(evaluations).tolist()
        self.samples_per_tick = 2 * substeps + 1

    def run(self, plant: TorquePlant, tau: np.ndarray, base: BaseSamples) -> tuple[int, int]:
        """Integrate ``plant`` over one tick with torque ``tau`` (float64, nv) on ``base``'s
        samples: ``plant.q``, ``plant.dq`` become the new state (new arrays); returns
        (clipped, hit), or (``NOT_FINITE``, 0) if ``tau`` has a NaN or inf (nothing done).
        ``InvalidArgumentError`` if a sample array has the wrong shape."""
        k = self.samples_per_tick
        rotations = np.asarray(base.rotations, dtype=float)
        twists = np.asarray(base.twists, dtype=float)
        accelerations = np.asarray(base.accelerations, dtype=float)
        if rotations.shape != (k, 3, 3) or twists.shape != (k, 6) or accelerations.shape != (k, 6):
            base.check(k)  # the kernels read without bounds checks: say what is wrong
        quats = base.quaternions
        if quats is None:  # as BaseSamples.free_flyer converts them
            quats = np.array([pin.Quaternion(r).normalized().coeffs() for r in rotations])
        else:
            quats = np.asarray(quats, dtype=float)
            if quats.shape != (k, 4):
                base.check(k)
        q0, dq0 = np.asarray(plant.q, dtype=float), np.asarray(plant.dq, dtype=float)
        if q0.shape != tau.shape or dq0.shape != tau.shape:
            raise InvalidArgumentError(
                f"the plant's state q, dq must have shape {tau.shape}, got {q0.shape}, {dq0.shape}"
            )
        state, stages, qff, vff = self.state, self.stages, self.qff, self.vff
        clipped = begin_tick(
            tau,
            q0,
            dq0,
            rotations,
            twists,
            accelerations,
            quats,
            state,
            qff,
            vff,
            self.aff,
        )
        if clipped == NOT_FINITE:
            return NOT_FINITE, 0
        wrench, friction = plant.wrench, plant.friction
        rots = None
        if wrench is not None and wrench.expressed_in == "world":
            rots = quaternion_to_rotation(quats, normalize=False)
        extra = wrench is not None or friction is not None
        ff_model, ff_data = self.ff_model, self.ff_data
        ff_model.gravity.linear = plant.gravity_world
        model, data = plant.robot.model, plant.robot.data
        rnea, crba = pin.rnea, pin.crba
        decompose, solve = pin.cholesky.decompose, pin.cholesky.solve
        applied, h, end_stops = self.applied, plant.h, plant.end_stops
        hit = 0
        for e, q_ff, v_ff, a_ff, q, dq in self.rows:
            rhs = applied - rnea(ff_model, ff_data, q_ff, v_ff, a_ff)[6:]
            if extra:
                if wrench is not None:
                    rhs -= plant._wrench_torque(q, None if rots is None else rots[self.sample[e]])
                if friction is not None:
                    rhs += friction.torque(dq)
            crba(model, data, q)
            decompose(model, data)
            hit |= rk4_stage(e, solve(model, data, rhs), h, end_stops, state, stages, qff, vff)
        plant.q, plant.dq = state[0].copy(), state[1].copy()
        return clipped, hit
