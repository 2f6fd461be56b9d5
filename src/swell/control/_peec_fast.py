"""PEEC's fast path: the default configuration's tick in one Pinocchio call and one compiled
kernel that, when a limit binds, also solves the QP by DAQP's own C entry point.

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
   along the end-effector's chain, its placement (read by the kernel in place, at the address
   of ``data.oMf[ee]`` that ``_refresh`` writes into the state's header: no copy, no argument)
   and its frame Jacobian, as ``PEEC._step_general`` calls it. It
   is about 40% cheaper than ``computeJointJacobians`` + ``updateFramePlacement`` +
   ``getFrameJacobian``; its Jacobian differs from theirs in the last bit (below 1e-15), well
   inside the 1e-12 of ``tests/test_speed_equivalence.py``;
2. ``_peec_tick.peec_tick_native``: every value check, the errors over the horizon, the first
   action, the manipulability, J^+ (from the Cholesky factor of J J^T, in loops: the general
   path's numbers to about 1e-15, ``_peec_tick`` module docstring) and the joint speed box;
   if qd = J^+ x* leaves the box and PEEC is constrained, the reduced QP (the very problem
   ``PEEC.solve_constrained`` gives DAQP) solved by ``daqp_quadprog`` as ``daqp.solve`` calls
   it (``_daqp_native``), then qd = J^+ x scaled into the box. The controller's constants,
   workspaces and DAQP's structs travel in one preallocated array, ``state``; a tick without
   base twist and accelerations (the usual one) calls ``peec_tick_native_bare``, three
   arguments fewer (``_peec_tick`` module docstring).

Without the native DAQP binding (another daqp version: ``_daqp_native.REASON``), or with
``daqp.solve`` replaced at run time, the kernel is ``_peec_tick.peec_tick``, which stops at the
QP's data, and ``daqp.solve`` solves it here (``solve_daqp``), with the same numbers (J^+ x by
numpy's product there).

Per tick the Python objects allocated are the command and its arrays (which the caller
keeps), the Jacobian Pinocchio returns and the measured base pose's 4 x 4. The tests check the
fast path against the general one (``tests/test_control_peec_fast.py``) and against the steps
recorded before it existed (``tests/test_speed_equivalence.py``).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import daqp
import numpy as np
import pinocchio as pin
from numba.core.errors import TypingError

from swell.control import _daqp_native, _peec_kernels, _peec_tick
from swell.control.base import Command
from swell.control.validation import is_finite

if TYPE_CHECKING:
    from swell.control.peec import PEEC

logger = logging.getLogger("swell.control.peec")

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_QP_ERRORS = (ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError)
_NONE = np.empty(0)  # a missing twist or acceleration (writable: the kernel's signature)
_ARRAY = np.ndarray
_frame_jacobian = pin.computeFrameJacobian
_DAQP_SOLVE = daqp.solve
_tick_plain, _tick_native = _peec_tick.peec_tick, _peec_tick.peec_tick_native
_tick_native_bare = _peec_tick.peec_tick_native_bare
_TICK_DONE, _TICK_QP = _peec_tick.TICK_DONE, _peec_tick.TICK_QP
_TICK_QP_DONE, _TICK_QP_FAILED = _peec_tick.TICK_QP_DONE, _peec_tick.TICK_QP_FAILED
_TICK_QP_NONFINITE = _peec_tick.TICK_QP_NONFINITE
_ROW_TARGET, _ROW_DQ = _peec_tick.ROW_TARGET, _peec_tick.ROW_DQ
_ROW_LO, _ROW_HI, _ROW_SCALE = _peec_tick.ROW_LO, _peec_tick.ROW_HI, _peec_tick.ROW_SCALE
_SATURATED = 1.0 - 1e-6  # a scale below it marks the command saturated (as the general path)
NO_BOUND = -1e30
"""The lower bound daqp takes as none (what qpsolvers passes for one-sided constraints)."""


_CLOSED: set = set()  # the kernels closed to compilation at call time (``call_compiling``)


def call_compiling(kernel, args: tuple):
    """``kernel(*args)`` on argument types ``kernel`` has no compiled version for: compiled (or
    loaded from numba's disk cache) if every argument is a numpy array (another dtype, memory
    layout or dimension: the kernel's own checks decide), None if one is not (a list, a
    matrix: the general path converts or raises) or if the kernel cannot take them.

    Once compiled, the tick's kernels compile only here (``disable_compile``, then in
    ``_CLOSED``; ``PeecFastPath`` makes a kernel's first call through this function): an
    argument of a type numba could try to compile for (a list) then costs no compilation
    attempt per tick, and the tick needs no type check of its own."""
    if not all(type(a) is _ARRAY for a in args):
        return None
    kernel.disable_compile(False)
    try:
        return kernel(*args)
    except (TypeError, AttributeError, ValueError, TypingError):
        return None
    finally:
        if kernel.signatures:  # numba refuses to close a dispatcher with none
            kernel.disable_compile()
            _CLOSED.add(kernel)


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


def ee_placement_view(data: pin.Data, frame_id: int) -> np.ndarray | None:
    """A view of ``data.oMf[frame_id]``'s 12 doubles (R column by column, then p),
    live as Pinocchio updates the placement; None if Pinocchio does not store it that way."""
    placement = data.oMf[frame_id]
    R, p = placement.rotation, placement.translation
    if not (
        R.flags.f_contiguous
        and not R.flags.owndata
        and p.ctypes.data == R.ctypes.data + 9 * R.itemsize
        and R.dtype == p.dtype == np.float64
    ):
        return None
    view = np.lib.stride_tricks.as_strided(R, shape=(12,), strides=(R.itemsize,))
    return view


class PeecFastPath:
    """The preallocated buffers of one PEEC and its fast tick (module docstring)."""

    def __init__(self, peec: PEEC, native: bool | None = None) -> None:
        robot = peec.robot
        n, L = robot.nv, peec.horizon
        self.peec = peec
        self.n = n
        self.native = _daqp_native.AVAILABLE if native is None else native
        if self.native and not _daqp_native.AVAILABLE:
            raise RuntimeError(f"DAQP cannot be called natively: {_daqp_native.REASON}")
        at = _peec_tick.offsets.py_func(n, L)
        # the kernel's constants and workspaces, then DAQP's block (int64 words) at its end
        self.state = state = np.zeros(at[-1] + _daqp_native.block_words(2 * n))
        state[0], state[1] = n, L  # state[EE_ADDRESS]: 0 until _refresh binds the placement
        view = lambda i, *shape: state[at[i] : at[i + 1]].reshape(shape or (-1,))  # noqa: E731
        self.q_bounds = view(0, 2, n)
        self.K, self.k0, self.S = view(1, L, 6), view(2), view(3)
        self.limits, self.params = view(4, 3, n), view(5)
        self.work = view(6, _peec_tick.WORK_ROWS, max(n, 6))
        self.errors, self.scratch = view(7, L, 6), view(8, 7, 3)
        self.qp_H, self.qp_f, self.qp_A = view(9, 6, 6), view(10), view(11, 2 * n, 6)
        self.qp_b, self.qp_lower, self.qp_x, self.qp_lam = view(12), view(13), view(14), view(15)
        self.qp_lower[:] = NO_BOUND
        self.block = state[at[-1] :].view(np.int64)
        self.qp_sense = self.block[_daqp_native.SENSE :].view(np.intc)[: 2 * n]
        if self.native:
            _daqp_native.bind(
                self.block, self.qp_H, self.qp_f, self.qp_A, self.qp_b, self.qp_lower,
                self.qp_x, self.qp_lam,
            )  # fmt: skip
        self.q_bounds[:] = peec._guard.q_bounds
        # the kernel compares q with the joint limits entry by entry: a robot with continuous
        # joints (q holds their cos and sin, nq != nv) takes the general path, which compares
        # joint positions (Robot.joint_positions)
        self.enabled = robot.nq == robot.nv
        self._kernel = _tick_native if self.native else _tick_plain
        self._bare = _tick_native_bare if self.native else None  # no twist nor accelerations
        self._target = self.work[_ROW_TARGET, :6]  # views the command is copied from
        self._dq, self._scale = self.work[_ROW_DQ, :n], self.work[_ROW_SCALE, :1]
        self._data = self._gains = self._ee = self._model = self._frame = self._hot = None
        self._address = state[: _peec_tick.EE_ADDRESS + 1].view(np.int64)[_peec_tick.EE_ADDRESS :]

    def _refresh(self) -> None:
        """The limits, gains and settings the kernel reads, from the controller as it is now."""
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
        gains = peec.gains
        self.K[:], self.k0[:], self.S[:] = gains.K, gains.k0, gains.S
        self.qp_H[:] = peec._P
        self._gains = gains
        self._data, self._model, self._frame = robot.data, robot.model, robot.ee_frame_id
        self._ee = ee_placement_view(robot.data, robot.ee_frame_id) if self.enabled else None
        # the kernel reads T_base_ee at this address (0: none); self._data keeps it alive
        self._address[0] = 0 if self._ee is None else self._ee.ctypes.data
        # what ``step`` reads each tick, in one attribute (None: the general path's robot)
        self._hot = None if self._ee is None else (
            self._model, self._data, self._frame, self.state, self._bare, self._target,
            self._dq, self._scale,
        )  # fmt: skip

    def step(self, arm, base, forecast, reference) -> Command | None:
        """The command of this tick, or None for the general path (module docstring)."""
        peec = self.peec
        resolver = peec.resolver
        # the settings are plain attributes a user may assign between ticks: checked each tick
        if (
            forecast is None
            or resolver.weighting is not None
            or resolver.null_space_task is not None
            or peec.solver != "daqp"
            or (
                peec.variance_weighting is not None
                and getattr(forecast, "variance", None) is not None
            )
        ):
            return None
        if peec.robot.data is not self._data or peec.gains is not self._gains:
            self._refresh()
        hot = self._hot
        if hot is None:
            return None  # continuous joints, or Pinocchio stores the placement otherwise
        model, data, frame, state, bare, target, dq, scale_view = hot
        q = arm.q
        twist = base.twist_world
        acc = getattr(base, "acceleration_world", None)
        ref_acc = getattr(reference, "acceleration_world", None)
        try:
            jac = _frame_jacobian(model, data, q, frame, _LWA)
        except (TypeError, ValueError, RuntimeError):
            return None  # another type or shape: the general path converts or raises
        # DAQP's C entry stands for ``daqp.solve``; a ``daqp.solve`` replaced at run time (a
        # wrapper, a test double) is called instead, through the kernel without the QP
        native = daqp.solve is _DAQP_SOLVE
        try:
            if native and bare is not None and twist is None and acc is None and ref_acc is None:
                kernel = bare
                args = (
                    q, arm.dq, base.T_world_base.homogeneous, reference.positions,
                    reference.rotations, reference.twist_world, forecast.positions,
                    forecast.rotations, jac, state,
                )  # fmt: skip
            else:
                kernel = self._kernel if native else _tick_plain
                args = (
                    q, arm.dq, base.T_world_base.homogeneous, _NONE if twist is None else twist,
                    _NONE if acc is None else acc, reference.positions, reference.rotations,
                    reference.twist_world, _NONE if ref_acc is None else ref_acc,
                    forecast.positions, forecast.rotations, jac, state,
                )  # fmt: skip
        except AttributeError:
            return None  # the general path converts or raises
        if kernel in _CLOSED:
            try:
                code = kernel(*args)  # the kernel does not compile here (``call_compiling``)
            except TypeError:
                code = call_compiling(kernel, args)  # argument types not seen yet, or not arrays
            except (AttributeError, ValueError):
                return None
        else:
            code = call_compiling(kernel, args)  # its first call
        if code == _TICK_DONE:
            twist_base = target.copy()
        elif code == _TICK_QP_DONE:
            peec.diagnostics.qp_solves += 1
            twist_base = self.qp_x.copy()
        elif code is None:
            return None  # another type or shape: the general path converts or raises
        else:
            return self._not_done(code)
        scale = scale_view.item(0)
        saturated = scale < _SATURATED
        # positional: Command(joint_velocity, joint_torque, joint_acceleration, ee_twist_base,
        # saturated, scale, fallback, status)
        return Command(
            dq.copy(), None, None, twist_base, saturated, scale, False,
            "scaled" if saturated else "ok",
        )  # fmt: skip

    def _not_done(self, code: int) -> Command | None:
        """The command of a tick the kernel did not finish (its ``code``), or None."""
        peec = self.peec
        if code == _TICK_QP:
            return self._constrained()
        if code == _TICK_QP_FAILED:
            peec.diagnostics.qp_solves += 1
            return self._qp_failed(self._target.copy())
        if code == _TICK_QP_NONFINITE:
            peec.diagnostics.qp_solves += 1
            return peec._safe("non-finite result", invalid_input=False)
        return None

    def _constrained(self) -> Command:
        """The reduced QP of this tick (set up by the kernel, J^+ in ``qp_A[:n]``) by
        ``daqp.solve``, then qd = J^+ x scaled into the box, as ``PEEC._step_general`` does (the
        path without the native binding)."""
        peec, work, n = self.peec, self.work, self.n
        peec.diagnostics.qp_solves += 1
        solution = solve_daqp(
            self.qp_H, self.qp_f, self.qp_A, self.qp_b, self.qp_lower, self.qp_sense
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
        joint_velocity = work[_ROW_DQ, :n].copy()
        scale = _peec_kernels.scale_into_box(joint_velocity, work[_ROW_LO, :n], work[_ROW_HI, :n])
        if not (np.isfinite(joint_velocity).all() and np.isfinite(target).all()):
            return peec._safe("non-finite result", invalid_input=False)
        return Command(
            joint_velocity=joint_velocity,
            ee_twist_base=target,
            saturated=scale < _SATURATED,
            scale=scale,
            fallback=True,
            status="qp_failed: using the scaled unconstrained solution",
        )
