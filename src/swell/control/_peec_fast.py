"""PEEC's fast path: the default configuration's tick in one Pinocchio call, one compiled kernel
and, when a limit binds, one call of DAQP.

``PEEC.step`` hands each tick here first. ``PeecFastPath.step`` returns the command, or None
when the tick needs what only the general path (``PEEC._step_general``) does, which then runs
the tick from the start, as if the fast path had not been tried: a bad input (its fault
described, the safe command counted), a rejected forecast, damping near a singularity, a
variance-weighted horizon, a joint-limit weighting or a null-space task, a solver other than
daqp, a robot with continuous joints, an input of another type or shape (the general path
raises or converts). Nothing the fast path does before returning None changes the controller's
state.

Per tick (module docstring of ``swell.control.peec`` for the math):

1. one Pinocchio call, ``computeFrameJacobian`` (LOCAL_WORLD_ALIGNED): forward kinematics
   along the end-effector's chain, its placement (read through a live reference to
   ``data.oMf[ee]``) and its frame Jacobian, as ``PEEC._step_general`` calls it (the two paths
   stay bit-identical). It is about 40% cheaper than ``computeJointJacobians`` +
   ``updateFramePlacement`` + ``getFrameJacobian``; its Jacobian differs from theirs in the
   last bit (below 1e-15), well inside the 1e-12 of ``tests/test_speed_equivalence.py``;
2. ``_peec_kernels.peec_tick``: every value check, the errors over the horizon, the first
   action, the manipulability, J^+ and the joint speed box, into preallocated buffers;
3. if qd = J^+ x* leaves the box and PEEC is constrained: the reduced QP, solved by
   ``daqp.solve`` on preallocated arrays (the very problem ``PEEC.solve_constrained`` gives
   qpsolvers, which stays the path for any other solver), then qd = J^+ x scaled into the box
   (``_peec_kernels.scale_into_box``).

Per tick the Python objects allocated are the command and its arrays (which the caller
keeps), the Jacobian Pinocchio returns and, on a QP tick, the QP's solution and J^+ x (J^+
itself stays in compiled code and ``qp_A``). The tests
check the fast path against the general one (``tests/test_control_peec_fast.py``) and
against the steps recorded before it existed
(``tests/test_speed_equivalence.py``).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import daqp
import numpy as np
import pinocchio as pin
from numba.core.errors import TypingError

from swell.control import _peec_kernels
from swell.control.base import Command
from swell.control.validation import is_finite

if TYPE_CHECKING:
    from swell.control.peec import PEEC

logger = logging.getLogger("swell.control.peec")

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_QP_ERRORS = (ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError)
_NONE = np.empty(0)  # a missing twist or acceleration (writable: the kernel's signature)
_frame_jacobian = pin.computeFrameJacobian
_peec_tick = _peec_kernels.peec_tick
_TICK_DONE, _TICK_QP = _peec_kernels.TICK_DONE, _peec_kernels.TICK_QP
_ROW_TARGET, _ROW_DQ = _peec_kernels.ROW_TARGET, _peec_kernels.ROW_DQ
_ROW_LO, _ROW_HI = _peec_kernels.ROW_LO, _peec_kernels.ROW_HI
_ROW_SCALE, _ROW_QP_F = _peec_kernels.ROW_SCALE, _peec_kernels.ROW_QP_F
_SATURATED = 1.0 - 1e-6  # a scale below it marks the command saturated (as the general path)
NO_BOUND = -1e30
"""The lower bound daqp takes as none (what qpsolvers passes for one-sided constraints)."""


def solve_daqp(
    P: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    upper: np.ndarray,
    lower: np.ndarray,
    sense: np.ndarray,
) -> np.ndarray | None:
    """min 1/2 x^T P x + f^T x s.t. A x <= upper (``lower`` all ``NO_BOUND``), by DAQP called
    directly: the problem ``qpsolvers.solve_qp(P, f, A, upper, solver="daqp")`` hands DAQP,
    without its per-call conversions. ``sense`` (zeros, int) marks every row an inequality.
    Returns x, or None if DAQP finds no solution or raises."""
    sense[:] = 0  # DAQP reads it as a warm-start active set: start cold, as qpsolvers does
    try:
        x, _, exitflag, _ = daqp.solve(P, f, A, upper, lower, sense)
    except _QP_ERRORS as exc:
        logger.debug("QP solver daqp raised %s", exc)
        return None
    return x if exitflag > 0 else None


class PeecFastPath:
    """The preallocated buffers of one PEEC and its fast tick (module docstring)."""

    def __init__(self, peec: PEEC) -> None:
        robot = peec.robot
        n = robot.nv
        self.peec = peec
        self.n = n
        width = max(n, 6)
        self.work = np.zeros((_peec_kernels.WORK_ROWS, width))
        self.errors = np.zeros((peec.horizon, 6))
        self.scratch = np.zeros((7, 3))
        self.qp_A = np.zeros((2 * n, 6))
        self.qp_b = np.zeros(2 * n)
        self.qp_lower = np.full(2 * n, NO_BOUND)
        self.qp_sense = np.zeros(2 * n, dtype=np.intc)
        self.qp_f = np.zeros(6)
        self.params = np.zeros(6)
        self.limits = np.zeros((3, n))
        self.q_bounds = peec._guard.q_bounds.copy()  # writable: one compiled form of the kernel
        # the kernel compares q with the joint limits entry by entry: a robot with continuous
        # joints (q holds their cos and sin, nq != nv) takes the general path, which compares
        # joint positions (Robot.joint_positions)
        self.enabled = peec.robot.nq == peec.robot.nv
        self._data = None
        self._T_ee = None

    def _refresh(self) -> None:
        """The limits and settings the kernel reads, from the controller as it is now."""
        peec, robot, resolver = self.peec, self.peec.robot, self.peec.resolver
        self.limits[0], self.limits[1] = robot.lower, robot.upper
        self.limits[2] = resolver.velocity_limit
        max_dp, max_angle = peec.max_forecast_deviation
        self.params[:] = (
            peec.dt,
            max_dp,
            1.0 + 2.0 * np.cos(max_angle),
            resolver.damping.threshold,
            peec.orientation_error == "rotation_vector",
            peec.constrained,
        )
        self._data = robot.data
        self._T_ee = robot.data.oMf[robot.ee_frame_id]  # a live reference into the data

    def step(self, arm, base, forecast, reference) -> Command | None:
        """The command of this tick, or None for the general path (module docstring)."""
        peec = self.peec
        resolver, robot = peec.resolver, peec.robot
        if (
            forecast is None
            or not self.enabled
            or resolver.weighting is not None
            or resolver.null_space_task is not None
            or peec.solver != "daqp"
            or (
                peec.variance_weighting is not None
                and getattr(forecast, "variance", None) is not None
            )
        ):
            return None
        data = robot.data
        if self._data is not data:
            self._refresh()
        q, dq = arm.q, arm.dq
        positions, rotations = reference.positions, reference.rotations
        fc_pos, fc_rot = forecast.positions, forecast.rotations
        if not (
            type(q) is type(dq) is type(positions) is type(rotations) is np.ndarray
            and type(fc_pos) is type(fc_rot) is np.ndarray
        ):
            return None  # the general path converts or raises
        twist = base.twist_world
        acc = getattr(base, "acceleration_world", None)
        ref_acc = getattr(reference, "acceleration_world", None)
        gains = peec.gains
        try:
            jac = _frame_jacobian(robot.model, data, q, robot.ee_frame_id, _LWA)
            code = _peec_tick(
                q,
                dq,
                self.q_bounds,
                base.T_world_base.homogeneous,
                _NONE if twist is None else twist,
                _NONE if acc is None else acc,
                positions,
                rotations,
                reference.twist_world,
                _NONE if ref_acc is None else ref_acc,
                fc_pos,
                fc_rot,
                self._T_ee.homogeneous,
                jac,
                gains.K,
                gains.k0,
                gains.S,
                self.limits,
                self.params,
                self.work,
                self.errors,
                self.scratch,
                self.qp_A,
                self.qp_b,
            )
        except (TypeError, AttributeError, ValueError, TypingError):
            return None  # another type or shape: the general path converts or raises
        if code == _TICK_DONE:
            work = self.work
            scale = float(work[_ROW_SCALE, 0])
            saturated = scale < _SATURATED
            # positional: Command(joint_velocity, joint_torque, joint_acceleration,
            # ee_twist_base, saturated, scale, fallback, status)
            return Command(
                work[_ROW_DQ, : self.n].copy(),
                None,
                None,
                work[_ROW_TARGET, :6].copy(),
                saturated,
                scale,
                False,
                "scaled" if saturated else "ok",
            )
        if code == _TICK_QP:
            return self._constrained()
        return None

    def _constrained(self) -> Command:
        """The reduced QP of this tick (set up by the kernel, J^+ in ``qp_A[:n]``), then
        qd = J^+ x scaled into the box, as ``PEEC._step_general`` does."""
        peec, work, n = self.peec, self.work, self.n
        peec.diagnostics.qp_solves += 1
        solution = solve_daqp(
            peec._P,
            work[_ROW_QP_F, :6],
            self.qp_A,
            self.qp_b,
            self.qp_lower,
            self.qp_sense,
        )
        if solution is None or not is_finite(solution):
            return self._qp_failed(work[_ROW_TARGET, :6].copy())
        joint_velocity = self.qp_A[:n] @ solution  # J^+ x, as the general path's pinv @ x
        scale = _peec_kernels.scale_into_box(joint_velocity, work[_ROW_LO, :n], work[_ROW_HI, :n])
        if not is_finite(joint_velocity):
            return peec._safe("non-finite result", invalid_input=False)
        saturated = scale < _SATURATED
        return Command(
            joint_velocity, None, None, solution, saturated, scale, False,
            "scaled" if saturated else "ok",
        )  # fmt: skip

    def _qp_failed(self, target: np.ndarray) -> Command:
        """The documented fallback when the QP fails: the unconstrained qd scaled into the box,
        counted and logged as ``PEEC.step`` does."""
        peec, work, n = self.peec, self.work, self.n
        peec.diagnostics.qp_failures += 1
        failures = peec.diagnostics.qp_failures
        log = logger.warning if failures == 1 else logger.debug
        log("PEEC QP failed (%d so far); using the scaled unconstrained solution", failures)
        joint_velocity = work[_peec_kernels.ROW_DQ, :n].copy()
        lo, hi = work[_peec_kernels.ROW_LO, :n], work[_peec_kernels.ROW_HI, :n]
        scale = _peec_kernels.scale_into_box(joint_velocity, lo, hi)
        if not (np.isfinite(joint_velocity).all() and np.isfinite(target).all()):
            return peec._safe("non-finite result", invalid_input=False)
        return Command(
            joint_velocity=joint_velocity,
            ee_twist_base=target,
            saturated=scale < 1.0 - 1e-6,
            scale=scale,
            fallback=True,
            status="qp_failed: using the scaled unconstrained solution",
        )
