"""Base state from an IMU and pose fixes: an error-state Kalman filter with late-fix replay.

:class:`ImuFusion` fuses a strapdown IMU at the base origin (gyro ``omega_B = R^T omega_world``,
accelerometer ``f_B = R^T (a_world - g_world)``, the model of :mod:`swell.motion.imu`; 100-1000 Hz)
with pose fixes (position, optionally attitude: motion capture, RTK-GNSS, vision; 5-100 Hz, late,
noisy, sometimes missing) and gives a :class:`~swell.estimate.state.BaseEstimate` at any time.

**Filter.** Nominal state ``p, v`` (world), ``R_world_base``, accelerometer bias ``b_a`` and gyro
bias ``b_g`` (base frame); 15-D error state ``[dp, dv, dtheta, db_a, db_g]`` with ``dtheta`` a
small rotation in the *world* frame (Solà 2017, "Quaternion kinematics for the error-state Kalman
filter", Sec. 7, global angular errors), so the pose covariance is already the one
``BaseEstimate`` asks for. Each IMU interval is integrated with the readings linear in time
between its two samples (trapezoid; the one-sample Euler form of Solà Eq. (260) leaves a
half-sample lag in velocity that is a visible fraction of the velocity error at 200 Hz), and the
covariance with the exact Jacobian of that step and the noise of Solà Eqs. (269)-(272). A fix
is an update as in the thesis's App. A Eqs. (4)-(6) (Joseph form), followed by error injection
and reset. The arithmetic and its equations are in :mod:`swell.estimate._fusion_kernels`.

**Why written here.** The registry's Kalman libraries do not fit: ``filterpy`` (last release
2018) has no error-state or quaternion filter and no out-of-sequence measurements; ``gtsam``'s
IMU preintegration and iSAM2 handle late fixes by smoothing, at a step cost far above the 30 us
per IMU sample a control loop can spend, and pull a large C++ dependency in; ``ahrs`` (already a
dependency) estimates attitude only, without position, velocity, biases or covariance. The
filter is small and is checked against a dense Kalman filter written from App. A in the tests
(the linear case, to 1e-9) and against a numpy form of every compiled kernel.

**Time.** The state lives at the IMU sample times. A ring buffer (``buffer_duration``, default
1 s) keeps every sample and the filter state after it. A fix is applied at its *stamp*: if the
stamp lies between samples ``k-1`` and ``k`` the filter propagates from the state after ``k-1``
to the stamp exactly (readings interpolated), updates, and propagates on to ``k``. A fix stamped
before the newest sample (late, or out of order) rewinds to the sample before its stamp and
replays every later sample and every later fix already applied, so the result equals what the
fix would have given on time (``tests/test_estimate_imu_fusion.py`` checks to 1e-9). A fix
stamped after the newest sample waits until the IMU sample that follows its stamp arrives (at
most one IMU period). A fix older than the buffer is rejected and counted.

**Outputs** at the newest sample, or predicted to a later ``t`` with the newest readings held:
twist, accelerations and their covariances, as :mod:`swell.estimate._fusion_outputs` derives them.

The calibration figures (NEES of pose and velocity, RMS errors) come from
``scripts/estimator_nees.py``; the per-sample cost from ``benchmarks/estimator_step.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.stats import chi2

from swell.errors import InvalidArgumentError, NotReadyError
from swell.estimate import _fusion_kernels as kernels
from swell.estimate import _fusion_outputs as output_kernel
from swell.estimate.fusion_config import FixStatus, FusionCounters, ImuBiases, ImuFusionConfig
from swell.estimate.fusion_fixes import (
    FixBuffers,
    FixRecord,
    check_fix,
    check_initial_pose,
    fixes_to_replay,
    insert_fix,
    start_state,
)
from swell.estimate.state import BaseEstimate

__all__ = ["FixStatus", "FusionCounters", "ImuBiases", "ImuFusion", "ImuFusionConfig"]


class ImuFusion:
    """IMU + pose-fix error-state Kalman filter (module docstring), for a real control loop.

    Feed :meth:`add_imu` every IMU sample in time order and :meth:`add_fix` every pose fix as it
    arrives (any order, stamped on the IMU's clock); read :meth:`estimate` whenever needed. The
    filter starts at the first fix with an attitude (or :meth:`initialize`); before that
    :attr:`ready` is False and :meth:`estimate` raises :class:`~swell.errors.NotReadyError`.
    """

    def __init__(self, config: ImuFusionConfig | None = None) -> None:
        self.config = config if config is not None else ImuFusionConfig()
        c = self.config
        self._noise = np.array(
            [
                c.gyro_noise_density**2,
                c.accel_noise_density**2,
                c.gyro_bias_random_walk**2,
                c.accel_bias_random_walk**2,
                c.imu_gap,
                c.gap_acceleration_std**2,
                c.gap_rate_std**2,
            ]
        )
        self._gravity = np.array(c.gravity)
        if c.gate_probability is None:
            self._gate = {3: math.inf, 6: math.inf}
        else:
            self._gate = {m: float(chi2.ppf(c.gate_probability, m)) for m in (3, 6)}
        self._default_noise = {
            3: np.eye(3) * c.fix_position_std**2,
            6: np.diag([c.fix_position_std**2] * 3 + [c.fix_attitude_std**2] * 3),
        }
        cap = 256
        self._t = np.empty(cap)
        self._w = np.empty((cap, 3))
        self._f = np.empty((cap, 3))
        self._x = np.empty((cap, kernels.NOMINAL_SIZE))
        self._P = np.empty((cap, kernels.ERROR_SIZE, kernels.ERROR_SIZE))
        self._valid = np.zeros(cap, dtype=bool)
        self._lo = 0  # live nodes are [lo, hi)
        self._hi = 0
        self._records: list[FixRecord] = []  # live fixes, sorted by (t, seq)
        self._seq = 0
        self._init: FixRecord | None = None
        self._attitude_seen = False
        self._max_fix_t = -math.inf
        self._counts = dataclasses.asdict(FusionCounters())
        self._pred_x = np.empty(kernels.NOMINAL_SIZE)
        self._pred_P = np.empty((kernels.ERROR_SIZE, kernels.ERROR_SIZE))
        self._cached: BaseEstimate | None = None  # the last estimate, until the state changes
        self._cached_newest = False  # ... and whether it is at the newest sample
        self._fixes = FixBuffers(8)  # the fixes a replay applies, packed for kernels.replay

    # ------------------------------------------------------------------ public state
    @property
    def ready(self) -> bool:
        """True once the filter has started (first attitude fix applied, or initialised)."""
        return self._hi > self._lo and bool(self._valid[self._hi - 1])

    @property
    def time(self) -> float | None:
        """Stamp of the newest node (s): the newest IMU sample, or a fix applied after it during
        an IMU outage; None before the first sample."""
        return float(self._t[self._hi - 1]) if self._hi > self._lo else None

    @property
    def counters(self) -> FusionCounters:
        """A snapshot of the input counters (see :class:`FusionCounters`)."""
        counts = dict(self._counts)
        counts["fixes_waiting"] = sum(r.status is FixStatus.WAITING for r in self._records)
        return FusionCounters(**counts)

    def biases(self) -> ImuBiases:
        """The estimated IMU biases at the newest sample (raises NotReadyError before ready)."""
        x, P = self._newest()
        sd = np.sqrt(np.diag(P))
        return ImuBiases(x[10:13].copy(), x[13:16].copy(), sd[9:12], sd[12:15])

    # ------------------------------------------------------------------ inputs
    def add_imu(self, t: float, angular_velocity: np.ndarray, specific_force: np.ndarray) -> bool:
        """One IMU sample: stamp ``t`` (s), gyro (3,) rad/s and specific force (3,) m/s^2, base
        frame. Returns False (and counts ``imu_invalid``) for a non-finite sample, which is
        ignored. Raises InvalidArgumentError for a wrong shape or a stamp not after the newest.
        """
        w = np.asarray(angular_velocity, dtype=np.float64)
        f = np.asarray(specific_force, dtype=np.float64)
        if w.shape != (3,) or f.shape != (3,):
            raise InvalidArgumentError(
                "ImuFusion.add_imu: angular_velocity and specific_force must have shape (3,), "
                f"got {w.shape} and {f.shape}",
                name="angular_velocity" if w.shape != (3,) else "specific_force",
            )
        t = float(t)
        if not (math.isfinite(t) and np.isfinite(w).all() and np.isfinite(f).all()):
            self._counts["imu_invalid"] += 1
            return False
        hi = self._hi
        if hi > self._lo and t <= self._t[hi - 1]:
            raise InvalidArgumentError(
                f"ImuFusion.add_imu: IMU samples must arrive in time order; t = {t!r} s is not "
                f"after the newest sample at {self._t[hi - 1]!r} s (or after a fix applied "
                "during an IMU outage)",
                name="t",
            )
        self._counts["imu_samples"] += 1
        self._append(t, w, f)
        return True

    def _append(self, t: float, w: np.ndarray, f: np.ndarray) -> None:
        """A node at ``t`` with readings ``w``, ``f``, propagated from the newest node (or the
        start of the filter, if this is the first)."""
        hi = self._hi
        if hi == self._t.shape[0]:
            self._make_room()
            hi = self._hi
        self._cached = None
        self._t[hi] = t
        self._w[hi] = w
        self._f[hi] = f
        self._valid[hi] = False
        self._hi = hi + 1
        if hi > self._lo and t - self._t[hi - 1] > self.config.imu_gap:
            self._counts["imu_gaps"] += 1
        if hi > self._lo and self._valid[hi - 1]:
            if self._records and self._records[-1].t > self._t[hi - 1]:
                self._replay(hi)
            else:  # the hot path: no fix in this interval
                kernels.propagate(
                    self._x[hi - 1],
                    self._P[hi - 1],
                    self._w[hi - 1],
                    self._f[hi - 1],
                    w,
                    f,
                    t - self._t[hi - 1],
                    self._noise,
                    self._gravity,
                    self._x[hi],
                    self._P[hi],
                )
                self._valid[hi] = True
        else:
            self._try_start()
        self._evict()

    def add_imu_batch(
        self, t: np.ndarray, angular_velocity: np.ndarray, specific_force: np.ndarray
    ) -> int:
        """:meth:`add_imu` for each row of (N,) stamps and (N, 3) readings; returns how many
        were used (the rest were not finite)."""
        t = np.asarray(t, dtype=np.float64)
        w = np.asarray(angular_velocity, dtype=np.float64)
        f = np.asarray(specific_force, dtype=np.float64)
        if t.ndim != 1 or w.shape != (t.size, 3) or f.shape != (t.size, 3):
            raise InvalidArgumentError(
                "ImuFusion.add_imu_batch: need t (N,), angular_velocity and specific_force "
                f"(N, 3); got {t.shape}, {w.shape}, {f.shape}",
                name="angular_velocity",
            )
        return sum(self.add_imu(t[i], w[i], f[i]) for i in range(t.size))

    def add_fix(
        self,
        t: float,
        position: np.ndarray,
        attitude: np.ndarray | None = None,
        covariance: np.ndarray | None = None,
    ) -> FixStatus:
        """A pose fix stamped ``t`` (s, the IMU's clock): ``position`` (3,) p_world_base (m),
        ``attitude`` R_world_base as a (4,) quaternion (x, y, z, w) or a (3, 3) matrix, or None
        for a position-only fix; ``covariance`` (6, 6) over [dp; dtheta] (world-frame small
        rotation) or (3, 3) for position only, default from the config.

        Returns what was done with it. Non-finite values are counted (``fixes_invalid``) and
        ignored; wrong shapes raise InvalidArgumentError.
        """
        self._counts["fixes_received"] += 1
        t, p, q, V, finite = check_fix(t, position, attitude, covariance, self._default_noise)
        if not finite:
            self._counts["fixes_invalid"] += 1
            return FixStatus.INVALID
        if t < self._max_fix_t:
            self._counts["fixes_out_of_order"] += 1
        self._max_fix_t = max(self._max_fix_t, t)
        fix = FixRecord(t, self._seq, p, q, V)
        self._seq += 1
        if self._init is None:
            return self._add_fix_before_start(fix)
        return self._add_fix_running(fix)

    def initialize(
        self,
        t: float,
        position: np.ndarray,
        rotation: np.ndarray,
        pose_covariance: np.ndarray,
        velocity: np.ndarray | None = None,
    ) -> FixStatus:
        """Start the filter at ``t`` from a known pose (instead of the first attitude fix):
        ``position`` (3,), ``rotation`` (4,) quaternion (x, y, z, w) or (3, 3), and its (6, 6)
        covariance over [dp; dtheta] (may be singular, e.g. a known attitude); ``velocity``
        (3,) with the config's velocity prior (default zero). The stamp must lie within the IMU
        samples received, or after the newest (then it waits). Raises InvalidArgumentError if the
        filter has already started or the values are not finite.
        """
        if self._init is not None:
            raise InvalidArgumentError(
                "ImuFusion.initialize: the filter has already started", name="t"
            )
        t0, p, q, cov, v = check_initial_pose(t, position, rotation, pose_covariance, velocity)
        fix = FixRecord(t0, self._seq, p, q, cov, from_initialize=True, velocity=v)
        self._seq += 1
        status = self._add_fix_before_start(fix)
        if status is FixStatus.TOO_OLD:
            raise InvalidArgumentError(
                f"ImuFusion.initialize: t = {t} s is before the oldest IMU sample in the buffer",
                name="t",
            )
        return status

    # ------------------------------------------------------------------ output
    def estimate(self, t: float | None = None) -> BaseEstimate:
        """The base state at the newest IMU sample, or predicted to a later ``t`` (s) with the
        newest readings held (no fix applied, the filter's state unchanged).

        The estimate's arrays are read-only: asked again for the same time with nothing new
        received, the filter returns the same (frozen) estimate.

        Raises NotReadyError before the filter has started, InvalidArgumentError for a ``t``
        before the newest sample.
        """
        cached = self._cached
        if cached is not None and (t == cached.t or (t is None and self._cached_newest)):
            return cached  # nothing received since it was made
        if not self.ready:
            self._newest()  # raises
        k = self._hi - 1
        t_now = float(self._t[k])
        x, P = self._x[k], self._P[k]
        w, f = self._w[k], self._f[k]
        newest = t is None or float(t) == t_now
        if not newest:
            t = float(t)
            if not (math.isfinite(t) and t > t_now):
                raise InvalidArgumentError(
                    f"ImuFusion.estimate: t = {t} s must be at or after the newest IMU sample "
                    f"({t_now} s): the filter predicts forward only",
                    name="t",
                )
            step = max(float(self._t[k] - self._t[k - 1]) if k > self._lo else 0.01, 1e-4)
            x, P = self._pred_x, self._pred_P
            kernels.predict(
                self._x[k], self._P[k], w, f, t_now, t, step, self._noise, self._gravity, x, P
            )
            t_now = t
        e = self._build_estimate(t_now, x, P, w, f, k)
        self._cached, self._cached_newest = e, newest
        return e

    # ------------------------------------------------------------------ internals
    def _newest(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.ready:
            raise NotReadyError(
                "ImuFusion has not started: it needs IMU samples and a first pose fix with an "
                "attitude (or initialize())"
                + (f"; {self._counts['imu_samples']} IMU samples so far" if self._hi else "")
            )
        k = self._hi - 1
        return self._x[k], self._P[k]

    def _build_estimate(
        self, t: float, x: np.ndarray, P: np.ndarray, w: np.ndarray, f: np.ndarray, k: int
    ) -> BaseEstimate:
        """The outputs of :func:`~swell.estimate._fusion_outputs.outputs` as a BaseEstimate."""
        c = self.config
        out = np.empty(output_kernel.OUT_SIZE)
        output_kernel.outputs(
            x, P, w, f, self._t, self._w, self._lo, k, c.angular_acceleration_window,
            c.gyro_noise_density, c.accel_noise_density, self._gravity, out,
        )  # fmt: skip
        return output_kernel.as_estimate(t, out, full_pose=self._attitude_seen)

    def _add_fix_before_start(self, fix: FixRecord) -> FixStatus:
        if fix.quaternion is None:
            self._counts["fixes_before_ready"] += 1
            return FixStatus.BEFORE_READY
        lo, hi = self._lo, self._hi
        if hi > lo and fix.t < self._t[lo]:
            self._counts["fixes_too_old"] += 1
            return FixStatus.TOO_OLD
        if hi == lo or fix.t > self._t[hi - 1]:
            insert_fix(self._records, fix)
            return FixStatus.WAITING
        self._start_from(fix)
        return FixStatus.INITIALIZED

    def _try_start(self) -> None:
        """Not started: start from the first waiting attitude fix the new sample has passed."""
        t_new = self._t[self._hi - 1]
        for rec in self._records:
            if rec.t > t_new:
                return
            if rec.quaternion is not None:
                self._start_from(rec)
                return

    def _start_from(self, fix: FixRecord) -> None:
        """Start at ``fix``: earlier waiting fixes are dropped, later ones are kept."""
        lo, hi = self._lo, self._hi
        if fix.t < self._t[lo]:  # the buffer moved past it while it waited
            self._records.remove(fix)
            self._counts["fixes_too_old"] += 1
            return
        dropped = [r for r in self._records if r.key < fix.key]
        for r in dropped:
            self._records.remove(r)
            self._counts["fixes_before_ready" if r.quaternion is None else "fixes_too_old"] += 1
        if fix not in self._records:
            insert_fix(self._records, fix)
        fix.status = FixStatus.INITIALIZED
        if not fix.from_initialize:
            self._counts["fixes_applied"] += 1  # the first fix is used: it sets the state
            self._attitude_seen = True
        self._init = fix
        fix.x0, fix.P0 = start_state(fix, self.config)
        k = lo + int(np.searchsorted(self._t[lo:hi], fix.t))  # t[k-1] < fix.t <= t[k]
        self._replay(k)

    def _add_fix_running(self, fix: FixRecord) -> FixStatus:
        lo, hi = self._lo, self._hi
        if fix.t <= self._t[lo] or fix.key < self._init.key:
            self._counts["fixes_too_old"] += 1
            return FixStatus.TOO_OLD
        insert_fix(self._records, fix)
        if fix.t > self._t[hi - 1]:
            if not (fix.t - self._t[hi - 1] > self.config.imu_gap and self._valid[hi - 1]):
                return FixStatus.WAITING
            # the IMU is out: apply the fix now, at a node whose readings are the newest held
            # (the outage's unmeasured motion enters its propagation); the next IMU sample must
            # come after it
            self._counts["fixes_during_outage"] += 1
            self._append(fix.t, self._w[hi - 1].copy(), self._f[hi - 1].copy())
            return fix.status
        self._counts["fixes_late"] += 1
        k = lo + int(np.searchsorted(self._t[lo:hi], fix.t))  # t[k-1] < fix.t <= t[k]
        self._replay(k)
        return fix.status

    def _set_status(self, fix: FixRecord, status: FixStatus) -> None:
        counter = _STATUS_COUNTER
        if fix.status in counter:
            self._counts[counter[fix.status]] -= 1
        if status in counter:
            self._counts[counter[status]] += 1
        fix.status = status
        if status is FixStatus.APPLIED and fix.quaternion is not None:
            self._attitude_seen = True

    def _replay(self, k: int) -> None:
        """Recompute nodes k..hi-1 from node k-1 (or from the start fix), applying every live
        fix in each interval at its stamp: the fixes concerned are packed into arrays and the
        loop runs in :func:`~swell.estimate._fusion_kernels.replay`."""
        self._cached = None
        records = self._records
        init = self._init
        lo, hi = self._lo, self._hi
        t = self._t
        after = t[k - 1] if k > lo and self._valid[k - 1] else None
        used = fixes_to_replay(records, after, init, t[hi - 1])
        fixes = self._fixes
        n = fixes.pack(used, self._gate)
        if init is None:
            init_t, init_x, init_P = math.inf, self._pred_x, self._pred_P  # never used
        else:
            init_t, init_x, init_P = init.t, init.x0, init.P0
        kernels.replay(
            k, lo, hi, t, self._w, self._f, self._x, self._P, self._valid,
            init_t, init_x, init_P,
            fixes.t, fixes.p, fixes.q, fixes.V, fixes.att, fixes.gate, n, self._noise,
            self._gravity, fixes.nis,
        )  # fmt: skip
        nis, fix_gate = fixes.nis, fixes.gate
        for i, fix in enumerate(used):
            v = nis[i]
            if v == v:  # reached (always, for a fix stamped within the replayed span)
                accepted = 0.0 <= v <= fix_gate[i]
                self._set_status(fix, FixStatus.APPLIED if accepted else FixStatus.OUTLIER)
        self._counts["replayed_samples"] += max(0, hi - k - 1)

    def _evict(self) -> None:
        """Drop nodes (and the fixes among them) older than the buffer needs: keep the newest
        node at or before ``t_newest - buffer_duration`` so fixes inside the window can rewind."""
        t = self._t
        horizon = t[self._hi - 1] - self.config.buffer_duration
        lo = self._lo
        if lo + 1 < self._hi and t[lo + 1] <= horizon:
            while lo + 1 < self._hi and t[lo + 1] <= horizon:
                lo += 1
            self._lo = lo
            records = self._records
            n = 0
            while n < len(records) and records[n].t <= t[lo]:
                if records[n].status is FixStatus.WAITING:  # never used: the buffer passed it
                    self._counts["fixes_too_old"] += 1
                n += 1
            if n:
                del records[:n]

    def _make_room(self) -> None:
        live = self._hi - self._lo
        cap = self._t.shape[0]
        new_cap = cap * 2 if live > cap // 2 else cap
        arrays = ("_t", "_w", "_f", "_x", "_P", "_valid")
        for name in arrays:
            old = getattr(self, name)
            new = np.empty((new_cap,) + old.shape[1:], dtype=old.dtype) if new_cap != cap else old
            new[:live] = old[self._lo : self._hi]
            setattr(self, name, new)
        self._lo, self._hi = 0, live


_STATUS_COUNTER = {FixStatus.APPLIED: "fixes_applied", FixStatus.OUTLIER: "fixes_outliers"}
