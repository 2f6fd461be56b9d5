"""A base source that runs the base state estimator live: IMU samples and pose fixes fused in
``swell.estimate.ImuFusion`` as they arrive, the estimate read at each tick.

Adapters push what they receive (``add_imu``, ``add_fix``; from any thread: a lock serialises
them with ``read``), each sample stamped on the *sensors' clock* (the estimator's time base: the
IMU's, with the fixes stamped on it too, as ``ImuFusion`` asks) and, where known, with its
arrival on the runtime's clock. ``clock_offset`` converts once, at the output: a sample the
estimator describes at sensor time t is stamped t + clock_offset on the runtime's clock.

What happens to each input, as in the offline loop's estimated sensing
(``swell.sim.sensing.EstimatedSensing``), so the runtime exercises the same estimator the same
way:

- every sample first passes its stream's ``StreamGuard`` (``swell.estimate.guard``: non-finite,
  frozen, clock jumps re-stamped, an IMU out of order), if one is given;
- an IMU sample is fused at once; one stamped at or before the estimator's newest node (a fix
  applied during an IMU outage has moved it past) is dropped and counted (``imu_superseded``);
- a fix is fused once the IMU has reached its stamp (``ImuFusion`` rewinds and replays for a
  late one, so the order of arrival does not change the result); one stamped ahead of the
  newest IMU sample waits in the source, unless the IMU has been silent for longer than the
  estimator's ``imu_gap`` at the time the estimate is asked for: an outage, and the fix is
  applied on the newest readings held (``ImuFusion``'s outage rule).

``read`` (the ``BaseSource`` protocol) gives the estimate at the newest IMU sample, or, with a
``clock`` and ``latency`` given, predicted to ``now - latency`` (the newest instant the sensing
can describe; the estimator holds the newest readings over the prediction). ``read_at(t)``
gives it at sensor time t (the simulator asks on its own grid). A prediction reaches at most
the estimator's ``imu_gap`` past its newest node: the sample's stamp then stops advancing when
the sensors fall silent, and the runtime's watchdog sees the base data age (a prediction must
not make old data look new). Before the estimator has started
(it needs IMU samples and a fix with an attitude) ``read`` returns None, and the runtime's
watchdog counts the wait.
"""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np

from swell.control.acceleration import BaseMotionMeasurement
from swell.estimate import ImuFusion
from swell.estimate.guard import StreamGuard
from swell.runtime.clock import Clock
from swell.runtime.interfaces import BaseSample

_EPS = 1e-9  # s


class EstimatedBaseSource:
    """``ImuFusion`` as a ``BaseSource`` (module docstring).

    Args:
        fusion: the estimator.
        imu_guard, fix_guard: the streams' guards (None: unchecked).
        clock_offset: runtime clock minus sensor clock (s).
        clock: the runtime's clock, for ``read``'s prediction (None: no prediction).
        latency: s, how far behind ``now`` the sensing can describe the base (with ``clock``).
    """

    def __init__(
        self,
        fusion: ImuFusion,
        imu_guard: StreamGuard | None = None,
        fix_guard: StreamGuard | None = None,
        clock_offset: float = 0.0,
        clock: Clock | None = None,
        latency: float = 0.0,
    ) -> None:
        self.fusion = fusion
        self.imu_guard, self.fix_guard = imu_guard, fix_guard
        self.clock_offset = float(clock_offset)
        self.clock = clock
        self.latency = float(latency)
        self.imu_superseded = 0
        self._lock = threading.Lock()
        self._pending: list[tuple[float, np.ndarray, np.ndarray, np.ndarray | None]] = []
        self._last_imu_stamp = -math.inf
        self._last_arrival: float | None = None
        self._cached: tuple[object, float, BaseSample] | None = None  # estimate, offset, sample

    # ------------------------------------------------------------------ inputs
    def add_imu(
        self,
        stamp: float,
        angular_velocity: np.ndarray,
        specific_force: np.ndarray,
        arrival: float | None = None,
    ) -> bool:
        """One IMU sample (sensor clock; gyro rad/s, specific force m/s^2, base frame); True if
        fused."""
        w = np.asarray(angular_velocity, dtype=float)
        f = np.asarray(specific_force, dtype=float)
        with self._lock:
            if self.imu_guard is not None:
                checked = self.imu_guard.check(stamp, np.concatenate((w, f)), arrival)
                if checked is None:
                    return False
                stamp = checked
            newest = self.fusion.time
            if newest is not None and stamp <= newest + _EPS:
                self.imu_superseded += 1
                return False
            used = self.fusion.add_imu(stamp, w, f)
            if used:
                self._last_imu_stamp = stamp
                self._last_arrival = arrival
                self._fuse_pending(stamp)
            return used

    def add_fix(
        self,
        stamp: float,
        position: np.ndarray,
        quaternion: np.ndarray | None,
        arrival: float | None = None,
        covariance: np.ndarray | None = None,
    ) -> bool:
        """One pose fix (sensor clock; p_world_base m, attitude quaternion (x, y, z, w) or None);
        False if its guard dropped it."""
        p = np.asarray(position, dtype=float)
        q = None if quaternion is None else np.asarray(quaternion, dtype=float)
        with self._lock:
            if self.fix_guard is not None:
                values = p if q is None else np.concatenate((p, q))
                checked = self.fix_guard.check(stamp, values, arrival)
                if checked is None:
                    return False
                stamp = checked
            self._pending.append((float(stamp), p, q, covariance))
            self._fuse_pending(self._last_imu_stamp)
            return True

    def _fuse_pending(self, limit: float) -> None:
        """Fuse the waiting fixes stamped by ``limit`` (s, sensor clock)."""
        if not self._pending:
            return
        due = [fix for fix in self._pending if fix[0] <= limit + _EPS]
        if not due:
            return
        self._pending = [fix for fix in self._pending if fix[0] > limit + _EPS]
        for stamp, p, q, cov in due:
            self.fusion.add_fix(stamp, p, q, cov)

    # ------------------------------------------------------------------ output
    def read(self) -> BaseSample | None:
        """The estimate now (module docstring), or None before the estimator has started."""
        t = None
        if self.clock is not None:
            t = self.clock.now() - self.clock_offset - self.latency
        return self.read_at(t)

    def read_at(self, t: float | None) -> BaseSample | None:
        """The estimate at sensor time ``t`` (None: at the newest IMU sample; a ``t`` before it
        is taken as it), or None before the estimator has started."""
        with self._lock:
            fusion = self.fusion
            if t is not None and t - self._last_imu_stamp > fusion.config.imu_gap:
                self._fuse_pending(t)  # the IMU is out: fixes are applied on the readings held
            if not fusion.ready:
                return None
            if t is not None:
                newest = fusion.time
                t = min(max(t, newest), newest + fusion.config.imu_gap)
            e = fusion.estimate(t)
            cached, offset = self._cached, self.clock_offset
            if cached is not None and cached[0] is e and cached[1] == offset:
                return cached[2]  # nothing new: the same sample
            measurement = BaseMotionMeasurement(e.T_world_base, e.twist_world, e.acceleration_world)
            sample = BaseSample(e.t + offset, measurement, e.quaternion, self._last_arrival)
            self._cached = (e, offset, sample)
            return sample

    def report(self) -> dict:
        """The estimator's counters, the guards' counts, the superseded IMU samples and the
        fixes still waiting."""
        out = {
            "estimator": dataclasses.asdict(self.fusion.counters),
            "imu_superseded": self.imu_superseded,
            "fixes_pending": len(self._pending),
        }
        guards = {"imu": self.imu_guard, "fixes": self.fix_guard}
        out["guards"] = {name: dict(g.counts) for name, g in guards.items() if g is not None}
        return out
