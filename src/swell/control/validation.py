"""Per-tick input checks shared by every controller, and the safe command they fall back to.

Every ``step`` hands its inputs to one ``InputGuard`` first. Two kinds of fault are told apart:

- *Caller mistakes that are certain* (a wrong shape, a wrong type, a missing forecast): the guard
  raises ``InvalidArgumentError`` naming the argument (``arm.q``, ``base.twist_world``,
  ``reference.rotations``...). Such a call can never be right, so it must not be hidden.
- *Bad values* (a NaN or inf anywhere, a magnitude no arm or vehicle can have, a joint position
  beyond its limits, a rotation matrix that is not one): a sensor glitch or a broken upstream
  stage, which a control loop must survive. The guard returns a short fault description
  (``InputCheck.fault``); the controller then answers with its *safe command* instead of
  computing one, says so in the command (``status = "hold: <fault>"``, ``fallback = True``) and
  counts the tick in ``Diagnostics.invalid_inputs`` and ``Diagnostics.safe_commands``.

What is checked (each tick, only the rows a controller uses):

- arm state: q and dq of length n; q finite and within [lower - tol, upper + tol] with
  tol = ``JOINT_LIMIT_TOLERANCE`` (encoder noise, a joint resting on its end stop); dq finite
  and |dq_i| <= ``MAX_RATE``;
- base measurement: ``T_world_base`` a ``pin.SE3`` with a finite translation within
  ``MAX_POSITION`` of the origin and a proper rotation (R^T R = I to ``ROTATION_TOLERANCE``,
  det R > 0); ``twist_world`` and ``acceleration_world``, where given, 6-vectors with every
  |value| <= ``MAX_RATE``;
- reference: positions (>= L + 1, 3) and rotations (>= L + 1, 3, 3), the first L + 1 rows
  finite, within ``MAX_POSITION``, proper rotations; ``twist_world`` and, where given,
  ``acceleration_world`` 6-vectors within ``MAX_RATE``;
- forecast (``forecast_fault``): the controllers check its shape (raising) and hand its first L
  rows here; a bad forecast is not answered with the safe command but *rejected* (PEEC holds
  the measured pose over the horizon, PJTM and EJTM drop the gravity prediction), as before.

Why bounds on finite values. A base 1e300 m from the world origin, or a joint turning at
1e300 rad/s, is finite but no measurement: downstream it overflows to inf and NaN (the PEEC
errors, the Coriolis torques). ``MAX_POSITION`` (1e8 m, beyond any Earth-fixed frame: a ship's
UTM coordinates are below 1e7 m) and ``MAX_RATE`` (1e6 in SI units: m/s, rad/s, m/s^2,
rad/s^2) sit far above anything real, so they never change a result on valid input, and far
below where float64 arithmetic on them breaks.

The safe command (``safe_velocity_command``; at torque level each controller's ``_safe``):

- velocity level: hold, zero joint velocity. Zero lies inside every joint speed box the
  resolvers build (``JointResolver.bounds`` keeps 0 in it even at a position limit).
- torque level: gravity compensation, the torque that holds the arm still (qd = 0, qdd = 0)
  against gravity and the base motion as last measured, tau = tau_g(q, R) + tau_b(q, 0, base)
  (Eq. 5.8 at qd = qdd = 0), plus the external wrench's J^T R w for the Chapter 6 controllers
  (Eq. 6.1), clipped to the effort limit. It is evaluated at the last valid joint position
  (this tick's if valid; the measured q clipped into the limits if it is finite but none was
  valid yet; zero torque if no finite q was ever seen) and at the last valid base measurement
  (upright and still if none yet). ``joint_acceleration`` is zero (the virtual joints of
  Section 6.4.2 are held) and ``joint_velocity`` the predicted dq (zero if dq is invalid).

The checks run compiled (numba) on the arrays as given; a valid tick pays a few microseconds.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from swell.control._validation_kernels import (  # noqa: F401 (re-exported: PEEC's kernel)
    _IN_ACC,
    _IN_BASE,
    _IN_DQ,
    _IN_Q,
    _IN_REF,
    _IN_REF_ACC,
    _IN_REF_TWIST,
    _IN_TWIST,
    _NONFINITE,
    _NONFINITE_R,
    _NOT_ROTATION,
    _OK,
    _RANGE,
    JOINT_LIMIT_TOLERANCE,
    MAX_POSITION,
    MAX_RATE,
    ROTATION_TOLERANCE,
    _bounded_fault,
    _guard_tick,
    _poses_fault,
    _rotations_fault,
    _tick_fault,
)
from swell.control.base import ArmState, BaseMeasurement, Command, Diagnostics, Reference
from swell.errors import InvalidArgumentError
from swell.robots.model import Robot

logger = logging.getLogger(__name__)

HOLD = "hold"
"""Prefix of the status of a safe command: ``"hold: <what was wrong>"``."""

_NONE = np.empty(0)
_NONE.setflags(write=False)
_F64 = np.dtype(np.float64)

_POSE_WORDS = {
    _NONFINITE: "non-finite position",
    _RANGE: f"position beyond {MAX_POSITION:g} m",
    _NONFINITE_R: "non-finite rotation",
    _NOT_ROTATION: "rotation that is not a rotation matrix",
}


def _is_float_array(value: object, ndim: int) -> bool:
    return type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == ndim


def _float_array(value: object, name: str) -> np.ndarray:
    """``value`` as a float64 array (itself when it is one); ``InvalidArgumentError`` if it is
    not numeric."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{name} must be numeric, got {value!r}", name=name) from exc


def _vector(value: object, length: int, name: str) -> np.ndarray:
    """A float64 vector of ``length`` (values unchecked); a wrong shape or type raises."""
    if _is_float_array(value, 1) and value.shape[0] == length:
        return value  # the hot path
    arr = _float_array(value, name)
    if arr.shape != (length,):
        raise InvalidArgumentError(
            f"{name} must have shape ({length},), got shape {arr.shape}", name=name
        )
    return arr


def _stack(value: object, rows: int, tail: tuple[int, ...], name: str) -> np.ndarray:
    """A float64 array of shape (k, *tail) with k >= ``rows`` (values unchecked)."""
    if _is_float_array(value, 1 + len(tail)) and value.shape[1:] == tail:
        if value.shape[0] >= rows:
            return value  # the hot path
    arr = _float_array(value, name)
    if arr.ndim != 1 + len(tail) or arr.shape[1:] != tail or arr.shape[0] < rows:
        raise InvalidArgumentError(
            f"{name} must have shape (k, {', '.join(map(str, tail))}) with k >= {rows}, got "
            f"shape {arr.shape}",
            name=name,
        )
    return arr


def within_rate(x: np.ndarray) -> bool:
    """Every value of the vector ``x`` finite and within ``MAX_RATE``."""
    return _bounded_fault(x, MAX_RATE)[0] == _OK


def rotations_fault(rotations: np.ndarray, count: int) -> int:
    """Index of the first of ``rotations[:count]`` (shape checked) that is not a finite proper
    rotation, -1 if none."""
    return _rotations_fault(rotations, count, ROTATION_TOLERANCE)


def forecast_fault(positions: np.ndarray, rotations: np.ndarray, count: int) -> str | None:
    """What is wrong with the first ``count`` forecast poses (shapes already checked), or None:
    non-finite, beyond ``MAX_POSITION``, or a rotation that is not one."""
    kind, i = _poses_fault(positions, rotations, count, MAX_POSITION, ROTATION_TOLERANCE)
    return None if kind == _OK else f"forecast pose {i}: {_POSE_WORDS[kind]}"


def check_forecast_shape(forecast: object, horizon: int, who: str) -> tuple[np.ndarray, np.ndarray]:
    """(positions, rotations) of a forecast covering ``horizon`` steps, as float64 arrays; a
    missing forecast or a wrong shape raises ``InvalidArgumentError``."""
    if forecast is None:
        raise InvalidArgumentError(
            f"{who} needs a base forecast over its horizon of {horizon}; got None",
            name="forecast",
        )
    try:
        positions, rotations = forecast.positions, forecast.rotations
    except AttributeError as exc:
        raise InvalidArgumentError(
            f"{who}'s forecast must have positions (L, 3) and rotations (L, 3, 3); got "
            f"{type(forecast).__name__}",
            name="forecast",
        ) from exc
    return (
        _stack(positions, horizon, (3,), "forecast.positions"),
        _stack(rotations, horizon, (3, 3), "forecast.rotations"),
    )


@dataclass(slots=True)
class InputCheck:
    """One tick's inputs after ``InputGuard.check``.

    Attributes:
        q, dq: the joint state as float64 copies (shapes checked; values valid unless
            ``fault``).
        R, p: base rotation and translation (world).
        twist, acceleration: the base twist and acceleration, or None when not given.
        reference: the reference, its arrays float64 (the same object when they already were).
        fault: None when every value is valid; else what was wrong (the status names it).
    """

    q: np.ndarray
    dq: np.ndarray
    R: np.ndarray
    p: np.ndarray
    twist: np.ndarray | None
    acceleration: np.ndarray | None
    reference: Reference
    fault: str | None


class InputGuard:
    """The per-tick checks of one controller (module docstring) and its last valid state.

    Args:
        robot: the arm (length n of q and dq, joint limits).
        keep_state: remember the last valid joint position and base measurement (what the
            torque-level safe command is evaluated at).
        free_flyer: (buffer, gravity_world, gravity_base): on a valid tick, write the
            free-flyer inputs of the torque terms into the buffer
            (``acceleration._Workspace.ff``) and R^T g into ``gravity_base`` (the fixed-base
            model's gravity), in the same compiled call as the checks.
    """

    def __init__(
        self,
        robot: Robot,
        keep_state: bool = False,
        free_flyer: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.robot = robot
        self.nv = robot.nv
        self.q_bounds = np.array(
            (robot.lower - JOINT_LIMIT_TOLERANCE, robot.upper + JOINT_LIMIT_TOLERANCE)
        )
        self.q_bounds.setflags(write=False)
        self.keep_state = keep_state
        self._q_shape, self._dq_shape = (robot.nq,), (robot.nv,)
        self._trivial = robot.nq == robot.nv
        # the last valid q, R, p, twist, acceleration (``_guard_tick``), and which were given
        self._last = np.empty(robot.nq + 24 if keep_state else 0)
        self._last_given: tuple[bool, bool] | None = None
        # the torque terms' free-flyer buffer and gravity, filled on a valid tick
        empty = (np.empty(0), np.zeros(3), np.zeros(3))
        buffers = empty if free_flyer is None else free_flyer
        self.free_flyer_buffer, self.gravity_world, self.gravity_base = buffers

    def reset(self) -> None:
        self._last_given = None

    @property
    def last_q(self) -> np.ndarray | None:
        """The last valid joint position (``keep_state``), None before the first."""
        if self._last_given is None:
            return None
        return self._last[: self.robot.nq].copy()

    @property
    def last_base(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The last valid (R, p, twist, acceleration) (``keep_state``; twist and acceleration
        None where not given), None before the first."""
        given = self._last_given
        if given is None:
            return None
        k = self.robot.nq
        last = self._last
        R = last[k : k + 9].reshape(3, 3).copy()
        p = last[k + 9 : k + 12].copy()
        k += 12
        twist = acc = None
        if given[0]:
            twist = last[k : k + 6].copy()
            k += 6
        if given[1]:
            acc = last[k : k + 6].copy()
        return R, p, twist, acc

    def check(self, arm: ArmState, base: BaseMeasurement, reference: Reference, rows: int):
        """Check one tick's arm state, base measurement and the first ``rows`` reference poses:
        shapes and types raise ``InvalidArgumentError``, bad values give ``fault``."""
        q, dq = arm.q, arm.dq
        # the common case inline (float64 arrays of the right shapes), else the checks that raise
        if not (type(q) is np.ndarray and q.dtype == _F64 and q.shape == self._q_shape):
            q = _vector(q, self.robot.nq, "arm.q")
        if not (type(dq) is np.ndarray and dq.dtype == _F64 and dq.shape == self._dq_shape):
            dq = _vector(dq, self.nv, "arm.dq")
        q, dq = q.copy(), dq.copy()
        T = base.T_world_base
        if not isinstance(T, pin.SE3):
            raise InvalidArgumentError(
                f"base.T_world_base must be a pinocchio.SE3, got {type(T).__name__}",
                name="base.T_world_base",
            )
        R, p = T.rotation, T.translation
        twist = getattr(base, "twist_world", None)
        if twist is not None and not (
            type(twist) is np.ndarray and twist.dtype == _F64 and twist.shape == (6,)
        ):
            twist = _vector(twist, 6, "base.twist_world")
        acc = getattr(base, "acceleration_world", None)
        if acc is not None and not (
            type(acc) is np.ndarray and acc.dtype == _F64 and acc.shape == (6,)
        ):
            acc = _vector(acc, 6, "base.acceleration_world")
        positions, rotations = reference.positions, reference.rotations
        ref_twist = reference.twist_world
        ref_acc = getattr(reference, "acceleration_world", None)
        if not (  # the common case inline (``reference``'s hot path)
            type(positions) is np.ndarray
            and type(rotations) is np.ndarray
            and type(ref_twist) is np.ndarray
            and positions.dtype == rotations.dtype == ref_twist.dtype == _F64
            and positions.ndim == 2
            and positions.shape[0] >= rows
            and positions.shape[1] == 3
            and rotations.ndim == 3
            and rotations.shape[0] >= rows
            and rotations.shape[1:] == (3, 3)
            and ref_twist.shape == (6,)
            and (ref_acc is None or (type(ref_acc) is np.ndarray and ref_acc.dtype == _F64
                                     and ref_acc.shape == (6,)))
        ):  # fmt: skip
            reference = self.reference(reference, rows)
            positions, rotations = reference.positions, reference.rotations
            ref_twist = reference.twist_world
            ref_acc = getattr(reference, "acceleration_world", None)

        code = _guard_tick(
            q if self._trivial else self.robot.joint_positions(q),  # what the limits bound
            self.q_bounds,
            dq,
            p,
            R,
            _NONE if twist is None else twist,
            _NONE if acc is None else acc,
            positions,
            rotations,
            rows,
            ref_twist,
            _NONE if ref_acc is None else ref_acc,
            q,
            self._last,
            self.free_flyer_buffer,
            self.gravity_world,
            self.gravity_base,
        )
        if code:
            fault = self._describe(code & 15, code >> 4 & 15, (code >> 8) - 1)
        else:
            fault = None
            if self.keep_state:  # copied by the kernel: a caller may reuse its buffers
                self._last_given = (twist is not None, acc is not None)
        return InputCheck(q, dq, R, p, twist, acc, reference, fault)

    @staticmethod
    def reference(reference: Reference, rows: int) -> Reference:
        """``reference`` with float64 arrays of the right shapes (itself when they already
        were), covering ``rows`` poses; ``InvalidArgumentError`` otherwise."""
        positions, rotations = reference.positions, reference.rotations
        twist, acc = reference.twist_world, getattr(reference, "acceleration_world", None)
        if (  # the hot path: float64 arrays of the right shapes
            type(positions) is np.ndarray
            and type(rotations) is np.ndarray
            and type(twist) is np.ndarray
            and (acc is None or (type(acc) is np.ndarray and acc.shape == (6,)))
            and positions.dtype == rotations.dtype == twist.dtype == np.float64
            and (acc is None or acc.dtype == np.float64)
            and positions.ndim == 2
            and positions.shape[0] >= rows
            and positions.shape[1] == 3
            and rotations.ndim == 3
            and rotations.shape[0] >= rows
            and rotations.shape[1:] == (3, 3)
            and twist.shape == (6,)
        ):
            return reference
        positions = _stack(reference.positions, rows, (3,), "reference.positions")
        rotations = _stack(reference.rotations, rows, (3, 3), "reference.rotations")
        twist = _vector(reference.twist_world, 6, "reference.twist_world")
        changes = {}
        acc = getattr(reference, "acceleration_world", None)
        if acc is not None:
            acc_checked = _vector(acc, 6, "reference.acceleration_world")
            if acc_checked is not acc:
                changes["acceleration_world"] = acc_checked
        if positions is not reference.positions:
            changes["positions"] = positions
        if rotations is not reference.rotations:
            changes["rotations"] = rotations
        if twist is not reference.twist_world:
            changes["twist_world"] = twist
        return replace(reference, **changes) if changes else reference

    def _describe(self, where: int, kind: int, i: int) -> str:
        """The words of a fault ``_tick_fault`` found (what the status names)."""
        if where == _IN_Q:  # i: the joint; j: where its position starts in q
            j = int(self.robot.coordinates.index[i])
            if kind == _NONFINITE:
                return f"non-finite joint position arm.q[{j}]"
            return (
                f"joint position arm.q[{j}] beyond its limits "
                f"[{self.robot.lower[i]:.4g}, {self.robot.upper[i]:.4g}] by more than "
                f"{JOINT_LIMIT_TOLERANCE:g}"
            )
        if where == _IN_BASE:
            if kind in (_NONFINITE, _NONFINITE_R):
                return "non-finite base pose"
            if kind == _RANGE:
                return f"implausible base position (|coordinate| > {MAX_POSITION:g} m)"
            return "base rotation is not a rotation matrix"
        if where == _IN_REF:
            return f"reference pose {i}: {_POSE_WORDS[kind]}"
        name = {
            _IN_DQ: "joint velocity arm.dq",
            _IN_TWIST: "base twist",
            _IN_ACC: "base acceleration",
            _IN_REF_TWIST: "reference twist",
            _IN_REF_ACC: "reference acceleration",
        }[where]
        what = "non-finite" if kind == _NONFINITE else f"implausible (|value| > {MAX_RATE:g})"
        return f"{what} {name}[{i}]"

    # ------------------------------------------------------------------ safe commands
    def hold_state(self, checked: InputCheck):
        """(q, (R, p, twist, acceleration)) the torque-level safe command is evaluated at
        (module docstring): the last valid ones; q clipped into the limits when finite but none
        was valid yet (None if not finite); an upright, still base when none was valid yet."""
        q = self.last_q
        if q is None and np.isfinite(checked.q).all():
            q = self.robot.clamp(checked.q)[0]
        base = self.last_base
        if base is None:
            base = (np.eye(3), np.zeros(3), None, None)
        return q, base


def is_finite(x: np.ndarray) -> bool:
    """All of ``x`` finite (the one-dot-product test, with the full test when it overflows)."""
    return math.isfinite(x @ x) or bool(np.isfinite(x).all())


def record_safe_command(
    diagnostics: Diagnostics, who: str, fault: str, invalid_input: bool = True
) -> str:
    """Count a safe command (and an invalid input unless it was a non-finite result), log it
    (a warning the first time, then debug) and return its status ``"hold: <fault>"``."""
    diagnostics.safe_commands += 1
    if invalid_input:
        diagnostics.invalid_inputs += 1
    log = logger.warning if diagnostics.safe_commands == 1 else logger.debug
    log("%s: %s; sent the safe command (%d so far)", who, fault, diagnostics.safe_commands)
    return f"{HOLD}: {fault}"


def safe_velocity_command(nv: int, status: str) -> Command:
    """The velocity-level safe command: hold (zero joint velocity), flagged as a fallback."""
    return Command(joint_velocity=np.zeros(nv), fallback=True, status=status)
