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
from numba import njit

from swell.control.base import ArmState, BaseMeasurement, Command, Diagnostics, Reference
from swell.errors import InvalidArgumentError
from swell.robots.model import Robot

logger = logging.getLogger(__name__)

JOINT_LIMIT_TOLERANCE = 0.05
"""rad (or m): how far beyond its limit a measured joint position is still taken as valid."""
MAX_POSITION = 1e8
"""m: largest |coordinate| of a world-frame position (base or reference) taken as valid."""
MAX_RATE = 1e6
"""SI (rad/s, m/s, m/s^2, rad/s^2): largest |value| of a velocity or acceleration taken as valid."""
ROTATION_TOLERANCE = 1e-6
"""max |R^T R - I| of a matrix taken as a rotation (as ``robots.dynamics.BaseState``)."""

HOLD = "hold"
"""Prefix of the status of a safe command: ``"hold: <what was wrong>"``."""

# fault kinds returned by the kernels
_OK, _NONFINITE, _RANGE, _NONFINITE_R, _NOT_ROTATION = 0, 1, 2, 3, 4


@njit(cache=True, nogil=True)
def _interval_fault(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[int, int]:
    """(kind, index) of the first x[i] that is non-finite (1) or outside [lo_i, hi_i] (2)."""
    for i in range(x.shape[0]):
        v = x[i]
        if not np.isfinite(v):
            return _NONFINITE, i
        if v < lo[i] or v > hi[i]:
            return _RANGE, i
    return _OK, -1


@njit(cache=True, nogil=True)
def _bounded_fault(x: np.ndarray, bound: float) -> tuple[int, int]:
    """(kind, index) of the first x[i] that is non-finite (1) or beyond |bound| (2)."""
    for i in range(x.shape[0]):
        v = x[i]
        if not np.isfinite(v):
            return _NONFINITE, i
        if abs(v) > bound:
            return _RANGE, i
    return _OK, -1


@njit(cache=True, nogil=True)
def _rotation_fault(R: np.ndarray, tol: float) -> int:
    """0 if R is a proper rotation (R^T R = I to ``tol``, det > 0), 3 non-finite, 4 not one."""
    for a in range(3):
        for b in range(3):
            if not np.isfinite(R[a, b]):
                return _NONFINITE_R
    for a in range(3):
        for b in range(a, 3):
            dot = R[0, a] * R[0, b] + R[1, a] * R[1, b] + R[2, a] * R[2, b]
            if abs(dot - (1.0 if a == b else 0.0)) > tol:
                return _NOT_ROTATION
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return _OK if det > 0.0 else _NOT_ROTATION


@njit(cache=True, nogil=True)
def _pose_fault(p: np.ndarray, R: np.ndarray, bound: float, tol: float) -> int:
    """One pose: 0 ok, 1 non-finite position, 2 position beyond ``bound``, 3/4 rotation."""
    for a in range(3):
        if not np.isfinite(p[a]):
            return _NONFINITE
        if abs(p[a]) > bound:
            return _RANGE
    return _rotation_fault(R, tol)


@njit(cache=True, nogil=True)
def _poses_fault(
    positions: np.ndarray, rotations: np.ndarray, count: int, bound: float, tol: float
) -> tuple[int, int]:
    """(kind, row) of the first bad pose among the first ``count`` rows (kinds of
    ``_pose_fault``)."""
    for i in range(count):
        kind = _pose_fault(positions[i], rotations[i], bound, tol)
        if kind != _OK:
            return kind, i
    return _OK, -1


# which input a fault of ``_tick_fault`` is in
_IN_Q, _IN_DQ, _IN_BASE, _IN_TWIST, _IN_ACC, _IN_REF, _IN_REF_TWIST, _IN_REF_ACC = range(1, 9)


@njit(cache=True, nogil=True)
def _tick_fault(
    q: np.ndarray,
    q_bounds: np.ndarray,
    dq: np.ndarray,
    p: np.ndarray,
    R: np.ndarray,
    twist: np.ndarray,
    acc: np.ndarray,
    ref_p: np.ndarray,
    ref_R: np.ndarray,
    rows: int,
    ref_twist: np.ndarray,
    ref_acc: np.ndarray,
) -> tuple[int, int, int]:
    """Every value check of one tick in one call: (input, kind, index) of the first fault,
    (0, 0, -1) if none. ``q_bounds`` is (2, n), the lowest and highest valid q; a missing
    twist or acceleration is passed as an empty array. (Few arguments: each costs dispatch
    time; the bounds and tolerance are compile-time constants.)"""
    max_position, max_rate, tol = MAX_POSITION, MAX_RATE, ROTATION_TOLERANCE
    kind, i = _interval_fault(q, q_bounds[0], q_bounds[1])
    if kind != _OK:
        return _IN_Q, kind, i
    kind, i = _bounded_fault(dq, max_rate)
    if kind != _OK:
        return _IN_DQ, kind, i
    kind = _pose_fault(p, R, max_position, tol)
    if kind != _OK:
        return _IN_BASE, kind, 0
    kind, i = _bounded_fault(twist, max_rate)
    if kind != _OK:
        return _IN_TWIST, kind, i
    kind, i = _bounded_fault(acc, max_rate)
    if kind != _OK:
        return _IN_ACC, kind, i
    kind, i = _poses_fault(ref_p, ref_R, rows, max_position, tol)
    if kind != _OK:
        return _IN_REF, kind, i
    kind, i = _bounded_fault(ref_twist, max_rate)
    if kind != _OK:
        return _IN_REF_TWIST, kind, i
    kind, i = _bounded_fault(ref_acc, max_rate)
    if kind != _OK:
        return _IN_REF_ACC, kind, i
    return _OK, _OK, -1


_NONE = np.empty(0)
_NONE.setflags(write=False)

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


@njit(cache=True, nogil=True)
def _rotations_fault(rotations: np.ndarray, count: int, tol: float) -> int:
    for i in range(count):
        if _rotation_fault(rotations[i], tol) != _OK:
            return i
    return -1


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
    """

    def __init__(self, robot: Robot, keep_state: bool = False) -> None:
        self.robot = robot
        self.nv = robot.nv
        self.q_bounds = np.array(
            (robot.lower - JOINT_LIMIT_TOLERANCE, robot.upper + JOINT_LIMIT_TOLERANCE)
        )
        self.q_bounds.setflags(write=False)
        self.keep_state = keep_state
        self.last_q: np.ndarray | None = None
        self.last_base: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        self.last_q = None
        self.last_base = None

    def check(self, arm: ArmState, base: BaseMeasurement, reference: Reference, rows: int):
        """Check one tick's arm state, base measurement and the first ``rows`` reference poses:
        shapes and types raise ``InvalidArgumentError``, bad values give ``fault``."""
        n = self.nv
        q = _vector(arm.q, self.robot.nq, "arm.q").copy()
        dq = _vector(arm.dq, n, "arm.dq").copy()
        T = base.T_world_base
        if not isinstance(T, pin.SE3):
            raise InvalidArgumentError(
                f"base.T_world_base must be a pinocchio.SE3, got {type(T).__name__}",
                name="base.T_world_base",
            )
        R, p = T.rotation, T.translation
        twist = getattr(base, "twist_world", None)
        if twist is not None:
            twist = _vector(twist, 6, "base.twist_world")
        acc = getattr(base, "acceleration_world", None)
        if acc is not None:
            acc = _vector(acc, 6, "base.acceleration_world")
        reference = self.reference(reference, rows)

        ref_acc = getattr(reference, "acceleration_world", None)
        where, kind, index = _tick_fault(
            self.robot.joint_positions(q),  # what the limits bound (q without continuous joints)
            self.q_bounds,
            dq,
            p,
            R,
            _NONE if twist is None else twist,
            _NONE if acc is None else acc,
            reference.positions,
            reference.rotations,
            rows,
            reference.twist_world,
            _NONE if ref_acc is None else ref_acc,
        )
        fault = None if where == _OK else self._describe(where, kind, index)
        if fault is None and self.keep_state:  # copies: a caller may reuse its buffers
            self.last_q = q
            self.last_base = (
                R.copy(),
                p.copy(),
                None if twist is None else twist.copy(),
                None if acc is None else acc.copy(),
            )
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
