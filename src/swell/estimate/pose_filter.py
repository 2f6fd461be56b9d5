"""Base state from pose fixes alone (no IMU): a per-DOF constant-acceleration Kalman filter.

For logs that carry only poses (motion capture, RTK GNSS with or without heading) the base state
is estimated DOF by DOF: each of ``x, y, z`` (m) and ``roll, pitch, yaw`` (rad) gets its own
white-noise-jerk Kalman filter (:mod:`swell.estimate.white_jerk`: thesis App. A Eqs. (1)-(6)
with the exact discrete process noise ``Q(dt)`` of a jerk of density ``q`` over the actual
interval). The six filters share nothing but their clock, so a fix may carry any subset of the
DOFs: NaN in a fix means "not measured" and that DOF only predicts.

**Attitude parametrisation: unwrapped roll-pitch-yaw.** The attitude states are the ZYX (URDF
rpy, :mod:`swell.motion.kinematics`) angles, kept *continuous*: each angular innovation is
wrapped to [-pi, pi) before the correction (``wrap`` in :func:`~swell.estimate.white_jerk.step`),
so a yaw fix jumping from +179.9 deg to -179.9 deg is a 0.2 deg innovation and the yaw state
walks on past 180 deg without a jump. This keeps the per-DOF structure (a fix with yaw but no
roll/pitch, as a GNSS heading gives, is one scalar update) and the filter is exactly linear.
Its limits: the angles are singular at gimbal lock, so a fix with ``|pitch| > 85 deg`` is
refused (:class:`~swell.errors.MotionDataError`; moving-base platforms stay far from it), and
modelling each Euler angle as an independent constant-acceleration process is an approximation
of rigid-body rotation that is good while pitch stays moderate (the Euler-rate map E(rpy) then
varies slowly).

**Output.** :meth:`PoseFixFilter.estimate` maps the states to a
:class:`~swell.estimate.state.BaseEstimate` in the world frame: ``omega = E(rpy) rpy_dot``,
``alpha = E rpy_ddot + dE/dt rpy_dot`` (exact maps, :mod:`swell.motion.kinematics`); a
perturbation ``d(rpy)`` is the world-frame small rotation ``dtheta = E(rpy) d(rpy)`` (because
``dR R^T = [E d(rpy)]x``), so the attitude covariance is ``E Sigma_rpy E^T``, and the angular
twist and acceleration covariances are propagated to first order through the Jacobians of those
maps with respect to (rpy, rpy_dot, rpy_ddot) (central differences). The cross-covariances
between pose, twist and acceleration are not carried (``BaseEstimate`` has none).

``observed`` (over ``x, y, z, rx, ry, rz``, world frame) is True for a position DOF once a fix
has measured it; ``rz`` once yaw has been measured (the yaw column of E is ``e_z``); ``rx`` and
``ry`` once *both* roll and pitch have (they are mixed by the yaw rotation). An unobserved DOF
keeps the prior (mean 0, broad variance) and its variance grows as the motion model says.

**Late and out-of-order fixes: a rewind buffer.** The filter keeps the last ``rewind_depth``
fixes with the posterior after each. A fix older than the newest is inserted at its place in
time: the filter restores the posterior before it and re-runs the newer fixes, so the result is
exactly what in-order arrival would have given (the test checks it to 1e-12). Rewinding rather
than rejecting, because real pose streams (motion capture over a network, GNSS with varying
latency) do reorder, and a single late fix is information worth keeping; the cost is bounded by
the depth. A fix older than the buffer's horizon (the oldest fix that has left it) cannot be
inserted exactly and is rejected and counted (``counts["too_late"]``). Fixes with a non-finite
time or an infinite value are skipped and counted (``counts["nonfinite"]``), fixes with every
value NaN too (``counts["empty"]``); nothing is dropped silently.

**Calibration** (:mod:`swell.estimate.pose_filter_fit`). :func:`fit_pose_filter` fits each
measured DOF's jerk density ``q`` and (unless given) fix variance ``r`` by maximising the exact
Gaussian log-likelihood of the filter's innovations over a log. The tests check the fit recovers
a known ``q`` on data drawn from the model, and that on synthetic sea motion with noisy fixes the
filter's errors are consistent with its covariance (NEES in the 95% band).
``scripts/estimator_real_logs.py`` applies it to the wave-tank and RTK GPS logs.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError, NotReadyError
from swell.estimate.state import BaseEstimate
from swell.estimate.white_jerk import step
from swell.motion.kinematics import angular_acceleration_from_rpy, angular_velocity_from_rpy
from swell.motion.trajectory import DOF_NAMES
from swell.spatial import rpy_to_rotation

if TYPE_CHECKING:
    pass

__all__ = ["PoseFilterConfig", "PoseFixFilter"]

#: fixes with |pitch| above this are refused (ZYX angles are singular at 90 deg)
MAX_PITCH = math.radians(85.0)
_ANGULAR = np.array([False, False, False, True, True, True])


def _six(name: str, values: Sequence[float], *, positive: bool) -> tuple[float, ...]:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (6,):
        raise InvalidArgumentError(
            f"{name} needs one value per DOF {DOF_NAMES}, got shape {arr.shape}", name=name
        )
    bad = ~np.isfinite(arr) | ((arr <= 0) if positive else (arr < 0))
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise InvalidArgumentError(
            f"{name}[{DOF_NAMES[j]}] = {arr[j]!r}; must be finite and "
            f"{'> 0' if positive else '>= 0'}",
            name=name,
        )
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class PoseFilterConfig:
    """Parameters of :class:`PoseFixFilter`, one value per DOF ``(x, y, z, roll, pitch, yaw)``.

    Attributes:
        jerk_psd: power spectral density ``q`` of the white-noise jerk driving each DOF
            (m^2/s^5 for x, y, z; rad^2/s^5 for the angles). The position variance a DOF gains
            over ``dt`` without fixes is ``q dt^5 / 20`` plus the propagated rate terms.
        fix_variance: variance ``r`` of one fix's value (m^2, rad^2).
        initial_std_linear: prior standard deviations of (position, velocity, acceleration) of
            x, y, z at the first fix (m, m/s, m/s^2); the prior mean is zero. Broad, so the first
            fixes decide the state.
        initial_std_angular: the same for roll, pitch, yaw (rad, rad/s, rad/s^2).
        rewind_depth: fixes kept for re-running after a late fix (module docstring).
        likelihood_burn: measured samples per DOF left out of the fit's log-likelihood (the
            first innovations measure the prior).
        fit_report: what :func:`fit_pose_filter` found (per-DOF log-likelihood, standard errors,
            samples, source); None for a hand-made config. Not compared by ``==``.
    """

    jerk_psd: tuple[float, ...]
    fix_variance: tuple[float, ...]
    initial_std_linear: tuple[float, float, float] = (100.0, 1.0, 1.0)
    initial_std_angular: tuple[float, float, float] = (math.pi, 1.0, 1.0)
    rewind_depth: int = 64
    likelihood_burn: int = 3
    fit_report: dict | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "jerk_psd", _six("jerk_psd", self.jerk_psd, positive=False))
        object.__setattr__(
            self, "fix_variance", _six("fix_variance", self.fix_variance, positive=True)
        )
        for name in ("initial_std_linear", "initial_std_angular"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (3,) or not (np.isfinite(arr).all() and (arr > 0).all()):
                raise InvalidArgumentError(
                    f"{name} must be 3 positive finite standard deviations (value, rate, "
                    f"acceleration), got {getattr(self, name)!r}",
                    name=name,
                )
            object.__setattr__(self, name, tuple(float(v) for v in arr))
        for name in ("rewind_depth", "likelihood_burn"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or v < 0:
                raise InvalidArgumentError(f"{name} must be an integer >= 0, got {v!r}", name=name)
            object.__setattr__(self, name, int(v))

    def prior(self, dof: int) -> tuple[np.ndarray, np.ndarray]:
        """Prior mean (3,) and covariance (3, 3) of DOF ``dof``'s state at the first fix."""
        std = self.initial_std_angular if dof >= 3 else self.initial_std_linear
        return np.zeros(3), np.diag(np.square(std))


@dataclass
class _Entry:
    """A fix the filter used, and the per-DOF state right after it."""

    t: float
    fix: np.ndarray
    x: np.ndarray
    P: np.ndarray
    measured: np.ndarray  # DOFs measured by this fix or any before it


class PoseFixFilter:
    """Online filter of pose fixes at irregular times (module docstring for the model).

    Feed fixes with :meth:`update`; ask for the state with :meth:`estimate` (a
    :class:`BaseEstimate`) or :meth:`dof_state` (the per-DOF filter states).
    """

    def __init__(self, config: PoseFilterConfig) -> None:
        if not isinstance(config, PoseFilterConfig):
            raise InvalidArgumentError(
                f"config must be a PoseFilterConfig, got {type(config).__name__}", name="config"
            )
        self.config = config
        self._q = np.asarray(config.jerk_psd)
        self._r = np.asarray(config.fix_variance)
        self.reset()

    def reset(self) -> None:
        """Forget every fix: back to the prior, counters at zero."""
        x0 = np.zeros((6, 3))
        P0 = np.stack([self.config.prior(i)[1] for i in range(6)])
        # the state before the oldest buffered fix (t None: before any fix)
        self._base = _Entry(math.nan, np.full(6, np.nan), x0, P0, np.zeros(6, dtype=bool))
        self._base_t: float | None = None
        self._entries: list[_Entry] = []
        #: fixes used, late ones re-run into place, refused as too late, skipped as non-finite
        #: or empty
        self.counts: dict[str, int] = {
            "used": 0,
            "late": 0,
            "too_late": 0,
            "nonfinite": 0,
            "empty": 0,
        }

    # ------------------------------------------------------------------ feeding
    @property
    def t_last(self) -> float | None:
        """Time of the newest fix used (s), None before the first."""
        return self._entries[-1].t if self._entries else None

    def _apply(self, prev: _Entry, prev_t: float | None, t: float, fix: np.ndarray) -> _Entry:
        x, P = prev.x.copy(), prev.P.copy()
        dt = 0.0 if prev_t is None else t - prev_t
        for i in range(6):
            step(x[i], P[i], dt, self._q[i], fix[i], self._r[i], bool(_ANGULAR[i]))
        return _Entry(t, fix, x, P, prev.measured | ~np.isnan(fix))

    def update(self, t: float, fix: Sequence[float]) -> bool:
        """Use one fix ``(x, y, z, roll, pitch, yaw)`` (m, rad; NaN = not measured) taken at
        time ``t`` (s). Returns True if the fix was used, False if skipped (see ``counts``).

        A fix older than the newest is re-run into place (module docstring). Raises
        :class:`~swell.errors.MotionDataError` for a fix with ``|pitch| > 85 deg`` and
        :class:`~swell.errors.InvalidArgumentError` for a fix that is not 6 numbers.
        """
        arr = np.array(fix, dtype=float).reshape(-1)
        if arr.shape != (6,):
            raise InvalidArgumentError(
                f"a fix is 6 values (x, y, z, roll, pitch, yaw), got {np.shape(fix)} at t = {t}",
                name="fix",
            )
        t = float(t)
        if not math.isfinite(t) or np.isinf(arr).any():
            self.counts["nonfinite"] += 1
            return False
        if np.isnan(arr).all():
            self.counts["empty"] += 1
            return False
        if abs(arr[4]) > MAX_PITCH:
            raise MotionDataError(
                f"fix at t = {t:.6g} s has pitch {math.degrees(arr[4]):.1f} deg, beyond "
                f"{math.degrees(MAX_PITCH):.0f} deg: roll-pitch-yaw states are singular near "
                "gimbal lock",
                source="PoseFixFilter",
                time=t,
            )
        entries = self._entries
        if not entries or t >= entries[-1].t:
            prev, prev_t = (entries[-1], entries[-1].t) if entries else (self._base, self._base_t)
            entries.append(self._apply(prev, prev_t, t, arr))
        else:
            if self._base_t is not None and t < self._base_t:
                self.counts["too_late"] += 1
                return False
            i = bisect.bisect_right([e.t for e in entries], t)
            prev, prev_t = (entries[i - 1], entries[i - 1].t) if i else (self._base, self._base_t)
            replayed = [self._apply(prev, prev_t, t, arr)]
            for e in entries[i:]:
                replayed.append(self._apply(replayed[-1], replayed[-1].t, e.t, e.fix))
            entries[i:] = replayed
            self.counts["late"] += 1
        while len(entries) > max(self.config.rewind_depth, 1):
            self._base = entries.pop(0)
            self._base_t = self._base.t
        self.counts["used"] += 1
        return True

    # ------------------------------------------------------------------ output
    def dof_state(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per-DOF filter states ``(6, 3)`` [value, rate, acceleration] (rows x, y, z, roll,
        pitch, yaw; angles unwrapped) and covariances ``(6, 3, 3)``, at the newest fix
        (``t=None``) or predicted to a later ``t`` (s)."""
        if not self._entries:
            raise NotReadyError("PoseFixFilter has no fix yet; call update(t, fix) first")
        last = self._entries[-1]
        if t is None or t == last.t:
            return last.x.copy(), last.P.copy()
        t = float(t)
        if not math.isfinite(t) or t < last.t:
            raise InvalidArgumentError(
                f"estimate asked at t = {t!r} s, before the newest fix at {last.t:.6g} s; the "
                "filter predicts forward only (it does not smooth)",
                name="t",
            )
        x, P = last.x.copy(), last.P.copy()
        for i in range(6):
            step(x[i], P[i], t - last.t, self._q[i], math.nan, self._r[i], False)
        return x, P

    @property
    def observed(self) -> tuple[bool, ...]:
        """Which pose DOFs ``(x, y, z, rx, ry, rz)`` the fixes so far constrain (module
        docstring)."""
        m = self._entries[-1].measured if self._entries else np.zeros(6, dtype=bool)
        roll_pitch = bool(m[3] and m[4])
        return (bool(m[0]), bool(m[1]), bool(m[2]), roll_pitch, roll_pitch, bool(m[5]))

    def estimate(self, t: float | None = None) -> BaseEstimate:
        """The base state at the newest fix (``t=None``) or predicted to a later ``t`` (s).

        Raises :class:`~swell.errors.NotReadyError` before the first fix.
        """
        x, P = self.dof_state(t)
        return states_to_estimate(
            self._entries[-1].t if t is None else float(t), x, P, self.observed
        )


def _angular_maps(u: np.ndarray) -> np.ndarray:
    """(K, 9) rows (rpy, rpy_dot, rpy_ddot) -> (K, 6) rows (omega, alpha), world frame."""
    rpy, rd, rdd = u[:, :3], u[:, 3:6], u[:, 6:]
    return np.column_stack(
        [angular_velocity_from_rpy(rpy, rd), angular_acceleration_from_rpy(rpy, rd, rdd)]
    )


def states_to_estimate(
    t: float, x: np.ndarray, P: np.ndarray, observed: Sequence[bool]
) -> BaseEstimate:
    """Per-DOF states ``(6, 3)`` and covariances ``(6, 3, 3)`` -> :class:`BaseEstimate` (world
    frame; the maps and the first-order covariance propagation are in the module docstring)."""
    rpy = x[3:, 0]
    u = np.concatenate([x[3:, 0], x[3:, 1], x[3:, 2]])
    # covariance of u: DOF i's (value, rate, acceleration) sit at indices i, 3 + i, 6 + i
    U = np.zeros((9, 9))
    for i in range(3):
        idx = np.array([i, 3 + i, 6 + i])
        U[np.ix_(idx, idx)] = P[3 + i]
    E = angular_velocity_from_rpy(np.tile(rpy, (3, 1)), np.eye(3)).T  # columns E e_j
    h = 1e-6
    probes = np.concatenate([u + h * np.eye(9), u - h * np.eye(9)])
    vals = _angular_maps(probes)
    J = ((vals[:9] - vals[9:]) / (2 * h)).T  # (6, 9): d(omega, alpha) / du
    ang = _angular_maps(u[None])[0]
    pose_cov = np.zeros((6, 6))
    twist_cov = np.zeros((6, 6))
    acc_cov = np.zeros((6, 6))
    for i in range(3):
        pose_cov[i, i] = P[i, 0, 0]
        twist_cov[i, i] = P[i, 1, 1]
        acc_cov[i, i] = P[i, 2, 2]
    pose_cov[3:, 3:] = E @ U[:3, :3] @ E.T
    twist_cov[3:, 3:] = J[:3] @ U @ J[:3].T
    acc_cov[3:, 3:] = J[3:] @ U @ J[3:].T
    return BaseEstimate(
        t=float(t),
        position=x[:3, 0].copy(),
        rotation=rpy_to_rotation(rpy),
        twist_world=np.concatenate([x[:3, 1], ang[:3]]),
        acceleration_world=np.concatenate([x[:3, 2], ang[3:]]),
        pose_covariance=0.5 * (pose_cov + pose_cov.T),
        twist_covariance=0.5 * (twist_cov + twist_cov.T),
        acceleration_covariance=0.5 * (acc_cov + acc_cov.T),
        observed=tuple(bool(o) for o in observed),
    )
