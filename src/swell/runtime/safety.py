"""The output stage: whatever the controller does, what reaches the arm is within its limits,
and bad or missing data brings the arm to a controlled stop.

Incoming data (``accept_arm``, ``accept_base``). A message is *refused* (kept out of the loop,
counted under ``bad_arm_message`` / ``bad_base_message`` and by reason in ``refused``, and
logged with what was wrong) when:

- arm: its joint count differs from the arm's (``count``), its joint names differ (names and
  order: ``names``), an array has the wrong length (``shape``), a position, velocity or effort
  is not finite (``nonfinite``);
- base: a pose, twist or acceleration value is not finite (``nonfinite``);
- both: its stamp is not finite (``nonfinite``), earlier than the last accepted one
  (``out_of_order``: a reordered or replayed stream), or equal to it with different data
  (``duplicate_stamp``: two messages claiming the same instant).

The very message last accepted (the same object, or equal data with the same stamp: a source
read twice) is neither new nor refused. A refusal is a *controlled stop* (latched, as below):
a driver that sends wrong names, NaN or reordered stamps is broken, and the controller must not
run on its neighbours either. With ``SafetyConfig(stop_on_bad_message=False)`` refused messages
are only dropped: the last accepted one stays the newest, so refusals that persist end, through
the watchdog, in a stale-data stop.

Watchdog (``watchdog``). Arm data older than ``stale_arm`` or base data older than
``stale_base`` (tick start minus the newest accepted stamp; from the run's first tick when
nothing has arrived yet) stop the arm.

Stops. A stale-data timeout, a controller raising (``controller_failed``), a command that is not
finite, a refused message (above), and a stop request (``request_stop``: a stop topic, a signal,
a button; the runtime polls its ``StopInput`` parts each tick) each switch to the *controlled
stop*, latched until ``reset``:

- velocity level: zero joint velocity (``swell.control.validation.safe_velocity_command``, the
  controllers' own safe command);
- torque level: gravity compensation, the torque that holds the arm still (qd = qdd = 0)
  against gravity and the base motion as last measured, tau = tau_g + tau_b (Eq. 5.8 at
  qd = qdd = 0; the formula of the torque controllers' safe command,
  ``swell.control.validation``), at the newest accepted joint position, clipped to the effort
  limits; zero torque if no joint state was ever accepted. It is recomputed at every tick from
  the newest accepted base sample: tau_g with gravity in the base frame, R_world_base^T g (the
  base attitude), and tau_b from the base's measured twist and acceleration (zero where the
  sample has none), so the hold follows the base as it rolls and heaves. Not included: the
  external wrench term of the Chapter 6 controllers (the runtime does not know the wrench: a
  payload or contact force is not held), the arm's own velocity (qd = 0: the hold does not brake
  a moving arm, the joint friction and the arm's brakes do), and base motion newer than the
  newest accepted sample (after a stale-base stop the hold uses the last attitude).

Limits on every command that goes out (``output``), each clip counted (ticks with a clip):

- ``clip_speed``: joint velocities to +-``velocity_limit``;
- ``clip_position``: at velocity level, the velocity that would carry a joint past its position
  limit within one period, from the newest measured position (a joint already past its limit
  may only move back); at torque level, a joint measured past its limit gets no more torque
  outward than the gravity-compensation torque holding it (to first order: the coupling through
  the mass matrix is ignored);
- ``clip_torque``: joint torques to +-``effort_limit``.

Every kind of event is logged once, as a warning naming what was wrong, the first time it
happens (later ones at debug level), and counted in ``counts``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np

from swell.control.base import Command
from swell.control.validation import safe_velocity_command
from swell.errors import InvalidArgumentError
from swell.gravity import STANDARD_GRAVITY
from swell.robots import Robot
from swell.robots.dynamics import BaseState, torque_split
from swell.runtime.interfaces import BaseSample, JointState

logger = logging.getLogger(__name__)

STOPS = ("stale_base", "stale_arm", "controller_error", "nonfinite_command", "stop_request")
"""Events that switch to the controlled stop."""
REFUSALS = ("bad_arm_message", "bad_base_message")
"""Messages refused."""
REASONS = ("count", "names", "shape", "nonfinite", "out_of_order", "duplicate_stamp")
"""Why a message was refused (``refused`` counts per source and reason)."""
CLIPS = ("clip_speed", "clip_position", "clip_torque")
"""Limits applied to a command."""
EVENTS = STOPS + REFUSALS + CLIPS


@dataclass(frozen=True)
class SafetyConfig:
    """Bounds of the watchdog.

    Attributes:
        stale_base: s, the oldest base data the controller may run on.
        stale_arm: s, the oldest arm data.
        stop_on_bad_message: a refused message stops the arm (True), or is only dropped.
    """

    stale_base: float = 0.1
    stale_arm: float = 0.05
    stop_on_bad_message: bool = True

    def __post_init__(self) -> None:
        for name in ("stale_base", "stale_arm"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise InvalidArgumentError(f"{name} must be > 0 s, got {value}", name)


def _first_nonfinite(x: np.ndarray) -> int:
    """The index of the first non-finite value of the 1-D ``x``, or -1 (the fast path: the dot
    product of finite values is finite unless they pass 1e154, then checked one by one)."""
    if math.isfinite(x @ x):
        return -1
    bad = np.flatnonzero(~np.isfinite(x))
    return int(bad[0]) if bad.size else -1


def _stamp_fault(stamp: float, last: float | None) -> tuple[str, str] | None:
    if not math.isfinite(stamp):
        return "nonfinite", "non-finite stamp"
    if last is None:
        return None
    if stamp < last:
        return "out_of_order", f"its stamp goes backwards (the last accepted is {last:.6f} s)"
    if stamp == last:
        return "duplicate_stamp", "its stamp is the last accepted one's, with different data"
    return None


def _equal(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return np.array_equal(a, b)


def _same_joint_data(a: JointState, b: JointState) -> bool:
    return (
        tuple(a.names) == tuple(b.names)
        and _equal(a.q, b.q)
        and _equal(a.dq, b.dq)
        and _equal(a.effort, b.effort)
    )


def _same_base_data(a: BaseSample, b: BaseSample) -> bool:
    ma, mb = a.measurement, b.measurement
    return (
        _equal(ma.T_world_base.homogeneous, mb.T_world_base.homogeneous)
        and _equal(ma.twist_world, mb.twist_world)
        and _equal(getattr(ma, "acceleration_world", None), getattr(mb, "acceleration_world", None))
    )


class SafetyStage:
    """The output stage of one arm (module docstring).

    Args:
        robot: the arm's model (limits, and the gravity compensation of the torque-level stop).
        period: the control period (s): how far a velocity command carries a joint.
        torque_level: True if the arm takes torques.
        config: the watchdog's bounds.
        joint_names: the names arm messages must carry, in order (default: the robot's).
        gravity_world: gravity in the world frame (m/s^2), for the torque-level hold.
    """

    def __init__(
        self,
        robot: Robot,
        period: float,
        torque_level: bool,
        config: SafetyConfig | None = None,
        joint_names: tuple[str, ...] | None = None,
        gravity_world: np.ndarray = STANDARD_GRAVITY,
    ) -> None:
        if not period > 0:
            raise InvalidArgumentError(f"period must be > 0 s, got {period}", "period")
        self.robot = robot
        self.nv = robot.nv
        self.period = float(period)
        self.torque_level = bool(torque_level)
        self.config = config or SafetyConfig()
        self.joint_names = tuple(robot.joint_names if joint_names is None else joint_names)
        if len(self.joint_names) != self.nv:
            raise InvalidArgumentError(
                f"{len(self.joint_names)} joint names for an arm of {self.nv} joints",
                "joint_names",
            )
        self.gravity_world = np.asarray(gravity_world, dtype=float)
        self.counts = dict.fromkeys(EVENTS, 0)
        self.refused = {"arm": dict.fromkeys(REASONS, 0), "base": dict.fromkeys(REASONS, 0)}
        self.messages: dict[str, str] = {}  # the first message of each kind of event
        self.stopped: str | None = None
        self.arm: JointState | None = None
        self.base: BaseSample | None = None
        self.started: float | None = None

    # ------------------------------------------------------------------ events
    def _event(self, kind: str, message: str) -> None:
        """Count an event; log it as a warning the first time its kind happens."""
        self.counts[kind] += 1
        if kind not in self.messages:
            self.messages[kind] = message
            logger.warning("safety: %s: %s", kind, message)
        else:
            logger.debug("safety: %s: %s (%d so far)", kind, message, self.counts[kind])

    def _stop(self, kind: str, message: str) -> None:
        """Latch the controlled stop (the first reason is kept) and record the event."""
        if self.stopped is None:
            self.stopped = f"{kind}: {message}"
            self._event(kind, message)
        elif kind == "stop_request" or kind not in self.messages:
            self._event(kind, message)

    def request_stop(self, reason: str = "stop requested") -> None:
        """A stop input: the controlled stop, latched until ``reset``."""
        self._stop("stop_request", reason)

    def controller_failed(self, exc: BaseException, who: str = "controller") -> None:
        """The controller (or the forecaster: ``who``) raised: the controlled stop, with the
        exception's type and message."""
        self._stop("controller_error", f"the {who} raised {type(exc).__name__}: {exc}")

    def reset(self) -> None:
        """Leave the controlled stop (the operator's decision, after fixing the cause). The
        counts are kept; the watchdog measures from the next tick."""
        self.stopped = None
        self.started = None

    # ------------------------------------------------------------------ incoming data
    def accept_arm(self, msg: JointState | None) -> JointState | None:
        """Check an arm message; returns the newest accepted joint state (None: none yet)."""
        last = self.arm
        if msg is None or msg is last:
            return last
        if last is not None and msg.stamp == last.stamp and _same_joint_data(msg, last):
            return last  # the same message read again
        fault = self._arm_fault(msg)
        if fault is not None:
            self._refuse("arm", fault[0], f"refused an arm message stamped {msg.stamp:.6f} s: "
                         f"{fault[1]}")  # fmt: skip
            return last
        self.arm = msg
        return msg

    def _refuse(self, source: str, reason: str, message: str) -> None:
        self.refused[source][reason] += 1
        kind = f"bad_{source}_message"
        if self.config.stop_on_bad_message:
            if self.stopped is None:
                self.stopped = f"{kind}: {message}"
        self._event(kind, message)

    def _arm_fault(self, msg: JointState) -> tuple[str, str] | None:
        names = tuple(msg.names)
        if len(names) != self.nv:
            return "count", f"it names {len(names)} joints, the arm has {self.nv}"
        if names != self.joint_names:
            wrong = [
                i for i, (a, b) in enumerate(zip(names, self.joint_names, strict=True)) if a != b
            ]
            i = wrong[0]
            return "names", f"joint {i} is named {names[i]!r}, expected {self.joint_names[i]!r}"
        for field_name in ("q", "dq", "effort"):
            value = getattr(msg, field_name)
            if value is None and field_name == "effort":
                continue
            arr = np.asarray(value, dtype=float)
            if arr.shape != (self.nv,):
                return "shape", f"{field_name} has shape {arr.shape}, expected ({self.nv},)"
            i = _first_nonfinite(arr)
            if i >= 0:
                return "nonfinite", f"non-finite {field_name}[{i}] ({arr[i]})"
        return _stamp_fault(msg.stamp, None if self.arm is None else self.arm.stamp)

    def accept_base(self, sample: BaseSample | None) -> BaseSample | None:
        """Check a base sample; returns the newest accepted one (None: none yet)."""
        last = self.base
        if sample is None or sample is last:
            return last
        if last is not None and sample.stamp == last.stamp and _same_base_data(sample, last):
            return last  # the same sample read again
        fault = self._base_fault(sample)
        if fault is not None:
            self._refuse("base", fault[0], f"refused a base sample stamped {sample.stamp:.6f} s: "
                         f"{fault[1]}")  # fmt: skip
            return last
        self.base = sample
        return sample

    def _base_fault(self, sample: BaseSample) -> tuple[str, str] | None:
        m = sample.measurement
        T = m.T_world_base
        if _first_nonfinite(T.homogeneous.ravel()) >= 0:
            return "nonfinite", "non-finite pose"
        for name in ("twist_world", "acceleration_world"):
            value = getattr(m, name, None)
            if value is not None and _first_nonfinite(np.asarray(value, dtype=float)) >= 0:
                return "nonfinite", f"non-finite {name}"
        if sample.quaternion is not None and _first_nonfinite(sample.quaternion) >= 0:
            return "nonfinite", "non-finite quaternion"
        return _stamp_fault(sample.stamp, None if self.base is None else self.base.stamp)

    def watchdog(self, now: float) -> tuple[float | None, float | None]:
        """Stop on stale data; returns the ages (s) of the newest base and arm data (None:
        none accepted yet)."""
        if self.started is None:
            self.started = now
        ages = []
        for kind, newest, bound in (
            ("stale_base", self.base, self.config.stale_base),
            ("stale_arm", self.arm, self.config.stale_arm),
        ):
            what = kind.removeprefix("stale_")
            age = None if newest is None else now - newest.stamp
            waited = now - self.started if newest is None else age
            if waited > bound:
                if newest is None:
                    message = f"no {what} data for {1e3 * waited:.1f} ms since the run started"
                else:
                    message = f"the newest {what} data is {1e3 * age:.1f} ms old"
                self._stop(kind, f"{message} (bound {1e3 * bound:.1f} ms)")
            ages.append(age)
        return ages[0], ages[1]

    # ------------------------------------------------------------------ outgoing commands
    def output(self, command: Command | None) -> Command:
        """What goes to the arm: the controlled stop if stopped (or no command), else
        ``command`` within the limits (module docstring)."""
        if self.stopped is None and command is not None:
            fault = self._command_fault(command)
            if fault is not None:
                self._stop("nonfinite_command", fault)
        if self.stopped is not None or command is None:
            return self.hold(self.stopped or "no command")
        return self._torque_limits(command) if self.torque_level else self._velocity(command)

    def _command_fault(self, command: Command) -> str | None:
        name = "joint_torque" if self.torque_level else "joint_velocity"
        value = getattr(command, name)
        if value is None:
            return f"the command has no {name}"
        arr = np.asarray(value, dtype=float)
        if arr.shape != (self.nv,):
            return f"command {name} has shape {arr.shape}, expected ({self.nv},)"
        i = _first_nonfinite(arr)
        return None if i < 0 else f"non-finite command {name}[{i}] ({arr[i]})"

    def _velocity(self, command: Command) -> Command:
        robot = self.robot
        v = np.asarray(command.joint_velocity, dtype=float)
        limit = robot.velocity_limit
        clipped = False
        if (np.abs(v) > limit).any():
            self._event("clip_speed", f"joint velocity {np.round(v, 4).tolist()} beyond the "
                        f"speed limits {np.round(limit, 4).tolist()} rad/s")  # fmt: skip
            v = np.clip(v, -limit, limit)
            clipped = True
        if self.arm is not None:
            q = np.asarray(self.arm.q, dtype=float)
            hi = np.maximum((robot.upper - q) / self.period, 0.0)
            lo = np.minimum((robot.lower - q) / self.period, 0.0)
            if (v > hi).any() or (v < lo).any():
                i = int(np.flatnonzero((v > hi) | (v < lo))[0])
                self._event("clip_position", f"joint {i} at {q[i]:.4f} rad commanded "
                            f"{v[i]:.4f} rad/s would pass its limits [{robot.lower[i]:.4f}, "
                            f"{robot.upper[i]:.4f}] within {self.period:g} s")  # fmt: skip
                v = np.clip(v, lo, hi)
                clipped = True
        if not clipped:
            return command
        return replace(command, joint_velocity=v, saturated=True, status="clipped")

    def _torque_limits(self, command: Command) -> Command:
        robot = self.robot
        tau = np.asarray(command.joint_torque, dtype=float)
        clipped = False
        if self.arm is not None:
            q, dq = np.asarray(self.arm.q, dtype=float), np.asarray(self.arm.dq, dtype=float)
            above, below = q > robot.upper, q < robot.lower
            if above.any() or below.any():
                hold = self._gravity_hold()
                cut = np.where(above, np.minimum(tau, hold), tau)
                cut = np.where(below, np.maximum(cut, hold), cut)
                if (cut != tau).any():
                    i = int(np.flatnonzero(cut != tau)[0])
                    self._event("clip_position", f"joint {i} at {q[i]:.4f} rad (moving "
                                f"{dq[i]:.4f} rad/s) is past its limits [{robot.lower[i]:.4f}, "
                                f"{robot.upper[i]:.4f}]: torque cut to what holds it")  # fmt: skip
                    tau, clipped = cut, True
        limit = robot.effort_limit
        if (np.abs(tau) > limit).any():
            i = int(np.flatnonzero(np.abs(tau) > limit)[0])
            self._event("clip_torque", f"joint {i} torque {tau[i]:.3f} N m beyond its limit "
                        f"{limit[i]:.3f} N m")  # fmt: skip
            tau = np.clip(tau, -limit, limit)
            clipped = True
        if not clipped:
            return command
        return replace(command, joint_torque=tau, saturated=True, status="clipped")

    def _gravity_hold(self) -> np.ndarray:
        """tau_g + tau_b at qd = qdd = 0 at the newest accepted q and base (zero if no q),
        clipped to the effort limits (module docstring)."""
        robot = self.robot
        if self.arm is None:
            return np.zeros(self.nv)
        base = BaseState()
        if self.base is not None:
            m = self.base.measurement
            twist = m.twist_world if m.twist_world is not None else np.zeros(6)
            acc = getattr(m, "acceleration_world", None)
            base = BaseState(m.T_world_base.rotation, twist, np.zeros(6) if acc is None else acc)
        q = np.clip(np.asarray(self.arm.q, dtype=float), robot.lower, robot.upper)
        zero = np.zeros(self.nv)
        q = robot.configuration(q) if robot.nq != robot.nv else q  # joint positions -> q
        split = torque_split(robot, q, zero, zero, base, self.gravity_world)
        tau = split.gravity + split.base
        if not np.isfinite(tau).all():
            return zero
        return np.clip(tau, -robot.effort_limit, robot.effort_limit)

    def hold(self, status: str) -> Command:
        """The controlled stop's command (module docstring), with ``status``."""
        status = f"stop: {status}"
        if not self.torque_level:
            return safe_velocity_command(self.nv, status)
        zero = np.zeros(self.nv)
        return Command(
            joint_velocity=zero,
            joint_torque=self._gravity_hold(),
            joint_acceleration=zero.copy(),
            fallback=True,
            status=status,
        )

    def report(self) -> dict:
        """The counts, the refusals by source and reason, the first message of each kind, and
        the latched stop (None if none)."""
        return {
            "counts": dict(self.counts),
            "refused": {source: dict(reasons) for source, reasons in self.refused.items()},
            "first": dict(self.messages),
            "stopped": self.stopped,
        }
