"""From IMU samples back to base motion (thesis Section 5.4.1): attitude with ``ahrs``, then
band-limited position.

The IMU data "was extrapolated from the acceleration and velocity levels through to the
position level" (Section 5.4.1); :func:`imu_to_trajectory` does it in three steps:

1. Attitude: an ``ahrs`` filter (Mahony by default, also Madgwick or the complementary filter)
   on gyro + accelerometer. The initial tilt comes from the mean specific force over the first
   ``init_window`` seconds (wave accelerations average out over several periods); yaw is not
   observable without a magnetometer or heading sensor, so it starts at ``initial_yaw`` and
   follows the gyro. Gyro samples are averaged over each interval before they are fed to the
   filter (the filters apply the sample at the end of the step; the mean over the step removes
   a half-sample lag).
2. World acceleration ``a = R f_B + g_world`` (sensor model in :mod:`swell.motion.imu`).
3. Drift removal by band-limited integration: the acceleration is linearly detrended,
   reflection-padded, and integrated in the frequency domain (``V = A / (i w)``,
   ``P = -A / w^2``) under a zero-phase Butterworth high-pass of order ``highpass_order`` at
   ``highpass_hz``. Below that frequency nothing is recovered (a constant accelerometer bias, a
   slow tilt error and any genuine slow drift are removed alike); the cut-off is recorded in
   metadata. With ``highpass_hz=None`` it is a quarter of the spectral peak frequency of the
   vertical acceleration, clipped to [0.02, 0.5] Hz.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import welch
from scipy.spatial.transform import Rotation

from swell.errors import InvalidArgumentError, MotionDataError
from swell.motion.imu import ImuSeries
from swell.motion.trajectory import GRAVITY, BaseTrajectory
from swell.motion.validation import location
from swell.spatial import quaternion_continuity, quaternion_to_rpy

__all__ = [
    "attitude_error_deg",
    "band_limited_integration",
    "coarse_alignment",
    "estimate_attitude",
    "imu_to_trajectory",
]


# ---------------------------------------------------------------------------- attitude
FilterName = Literal["mahony", "madgwick", "complementary"]


def _tilt_quaternion(f_mean: np.ndarray, yaw: float) -> np.ndarray:
    """R_world_base (x, y, z, w) whose z axis in base coordinates is along ``f_mean``."""
    fx, fy, fz = f_mean / np.linalg.norm(f_mean)
    roll = np.arctan2(fy, fz)
    pitch = np.arctan2(-fx, np.hypot(fy, fz))
    return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()


def coarse_alignment(
    gyr: np.ndarray, acc: np.ndarray, rate: float, window: float, initial_yaw: float = 0.0
) -> np.ndarray:
    """Initial attitude (x, y, z, w) from the first ``window`` seconds of a moving IMU.

    Each specific-force sample is rotated into the sensor frame of the first sample with the
    gyro-integrated relative rotation, then averaged: the platform's own (zero-mean, wave)
    acceleration averages out and the mean points along gravity in that frame. Yaw is
    unobservable and set to ``initial_yaw``.
    """
    n0 = max(2, min(len(acc), int(round(window * rate))))
    w_mid = 0.5 * (gyr[1:n0] + gyr[: n0 - 1])
    steps = Rotation.from_rotvec(w_mid / rate)
    rel = [Rotation.identity()]
    for step in steps:
        rel.append(rel[-1] * step)
    rel_all = Rotation.concatenate(rel)
    f0 = rel_all.apply(acc[:n0])
    return _tilt_quaternion(f0.mean(axis=0), initial_yaw)


def estimate_attitude(
    imu: ImuSeries,
    filter: FilterName = "mahony",
    *,
    gain: float | None = None,
    k_i: float = 0.01,
    init_window: float = 5.0,
    initial_yaw: float = 0.0,
    q0: np.ndarray | None = None,
) -> tuple[np.ndarray, dict]:
    """Attitude ``R_world_base`` (N, 4), (x, y, z, w), from gyro and accelerometer with ``ahrs``.

    ``filter``: ``"mahony"`` (proportional ``gain`` = k_P, default 0.2, integral ``k_i`` for gyro
    bias), ``"madgwick"`` (``gain`` = beta, default 0.005) or ``"complementary"`` (``gain`` =
    weight of the gyro path, default 0.995). Low gains trust the gyro at wave frequencies,
    where the accelerometer is disturbed by the platform's own acceleration. Returns the
    quaternions and a report for metadata (filter, gains, initial attitude, final bias estimate).
    """
    from swell._extras import require

    require("ahrs", extra="imu", feature="attitude from an IMU log")
    from ahrs.filters import Complementary, Madgwick, Mahony  # imported lazily: slow import

    fs = imu.rate
    gyr = np.array(imu.angular_velocity)
    acc = np.array(imu.specific_force)
    # interval-mean gyro: the filters apply sample k over the step ending at k
    gyr_step = gyr.copy()
    gyr_step[1:] = 0.5 * (gyr[1:] + gyr[:-1])
    if q0 is None:
        q0 = coarse_alignment(gyr, acc, fs, init_window, initial_yaw)
    q0 = np.asarray(q0, dtype=float)
    q0_wxyz = np.array([q0[3], q0[0], q0[1], q0[2]])
    report: dict[str, Any] = {
        "filter": filter,
        "rate": fs,
        "init_window": init_window,
        "initial_yaw": initial_yaw,
        "yaw": "relative: from the gyro only, starting at initial_yaw",
    }
    if filter == "mahony":
        kp = 0.2 if gain is None else gain
        f = Mahony(gyr=gyr_step, acc=acc, frequency=fs, k_P=kp, k_I=k_i, q0=q0_wxyz)
        report.update(k_P=kp, k_I=k_i, gyro_bias_estimate=[float(b) for b in f.b])
    elif filter == "madgwick":
        beta = 0.005 if gain is None else gain
        f = Madgwick(gyr=gyr_step, acc=acc, frequency=fs, gain=beta, q0=q0_wxyz)
        report.update(beta=beta)
    elif filter == "complementary":
        g = 0.995 if gain is None else gain
        f = Complementary(gyr=gyr_step, acc=acc, frequency=fs, gain=g, q0=q0_wxyz)
        report.update(gain=g)
    else:
        raise InvalidArgumentError(
            f"filter must be 'mahony', 'madgwick' or 'complementary', got {filter!r}",
            name="filter",
        )
    q_wxyz = np.asarray(f.Q)
    quat = q_wxyz[:, [1, 2, 3, 0]]
    quat = quat / np.linalg.norm(quat, axis=1)[:, None]
    return quaternion_continuity(quat), report


# ---------------------------------------------------------------------------- integration
def _highpass(f: np.ndarray, fc: float, order: int) -> np.ndarray:
    with np.errstate(divide="ignore"):
        r = (f / fc) ** order
    return r / np.sqrt(1.0 + r * r)


def _ar_extend(x: np.ndarray, order: int, npad: int) -> np.ndarray:
    """Extend a 1-D record by ``npad`` samples on both ends by least-squares linear prediction
    (AR(``order``) fitted forwards for the end, backwards for the start), tapered to zero with a
    cos^2 window over the pad so that even a poorly fitted model stays bounded."""
    out = [x]
    for direction in (1, -1):
        y = x if direction == 1 else x[::-1]
        rows = np.lib.stride_tricks.sliding_window_view(y, order + 1)
        coef = np.linalg.lstsq(rows[:, :order], rows[:, order], rcond=None)[0]
        buf = np.empty(order + npad)
        buf[:order] = y[-order:]
        for k in range(npad):
            buf[order + k] = buf[k : k + order] @ coef
        ext = buf[order:] * np.cos(np.linspace(0.0, np.pi / 2, npad)) ** 2
        out.append(ext if direction == 1 else ext[::-1])
    return np.concatenate([out[2], out[0], out[1]])


def band_limited_integration(
    accel: np.ndarray,
    rate: float,
    highpass_hz: float,
    order: int = 4,
    pad_seconds: float | None = None,
    ar_order: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity and position from acceleration, band-limited above ``highpass_hz``.

    ``accel`` is (N,) or (N, K) sampled uniformly at ``rate`` Hz. Per column: remove the mean,
    extend both ends by ``pad_seconds`` (default 2 / highpass_hz) with least-squares linear
    prediction (AR of ``ar_order``, default one second of samples, clipped to [8, 200] and N/4)
    tapered to zero -- this keeps the filter's edge transients small -- then in the frequency
    domain ``A_hp = H A``, ``V = H A / (i w)``, ``P = -H A / w^2`` with H the zero-phase
    magnitude of an order-``order`` Butterworth high-pass. Returns (acceleration_hp, velocity,
    position), each with the shape of ``accel``.
    """
    a = np.asarray(accel, dtype=float)
    one_d = a.ndim == 1
    if one_d:
        a = a[:, None]
    n = a.shape[0]
    if highpass_hz <= 0 or highpass_hz >= rate / 2:
        raise InvalidArgumentError(
            f"highpass_hz must be in (0, {rate / 2}) Hz, got {highpass_hz}", name="highpass_hz"
        )
    if n < 16:
        raise InvalidArgumentError(
            f"band-limited integration needs at least 16 samples, got {n}", name="accel"
        )
    a_d = a - a.mean(axis=0)
    pad = int(round((2.0 / highpass_hz if pad_seconds is None else pad_seconds) * rate))
    p = int(np.clip(round(rate) if ar_order is None else ar_order, 8, 200))
    p = max(2, min(p, n // 4))
    a_p = np.column_stack([_ar_extend(a_d[:, j], p, pad) for j in range(a.shape[1])])
    m = a_p.shape[0]
    spec = np.fft.rfft(a_p, axis=0)
    f = np.fft.rfftfreq(m, d=1.0 / rate)
    h = _highpass(f, highpass_hz, order)
    h[0] = 0.0
    w = 2 * np.pi * f
    w[0] = 1.0
    acc_hp = np.fft.irfft(spec * h[:, None], n=m, axis=0)[pad : pad + n]
    vel = np.fft.irfft(spec * (h / (1j * w))[:, None], n=m, axis=0)[pad : pad + n]
    pos = np.fft.irfft(spec * (-h / w**2)[:, None], n=m, axis=0)[pad : pad + n]
    if one_d:
        return acc_hp[:, 0], vel[:, 0], pos[:, 0]
    return acc_hp, vel, pos


def _auto_highpass(a_vertical: np.ndarray, rate: float) -> float:
    nper = min(len(a_vertical), int(2 ** np.ceil(np.log2(max(16.0, 30 * rate)))))
    f, p = welch(a_vertical - a_vertical.mean(), fs=rate, nperseg=nper)
    f_peak = f[1:][np.argmax(p[1:])]
    return float(np.clip(f_peak / 4.0, 0.02, 0.5))


def imu_to_trajectory(
    imu: ImuSeries,
    *,
    filter: FilterName = "mahony",
    gain: float | None = None,
    k_i: float = 0.01,
    highpass_hz: float | None = None,
    highpass_order: int = 4,
    init_window: float = 5.0,
    initial_yaw: float = 0.0,
    use_sensor_orientation: bool = False,
) -> BaseTrajectory:
    """Base trajectory from IMU samples: ahrs attitude + band-limited double integration.

    See the module docstring for the method (Section 5.4.1). The IMU must be uniformly sampled
    (resample first otherwise). ``use_sensor_orientation`` uses ``imu.orientation`` (e.g. from
    a ROS ``sensor_msgs/Imu`` with its own filter) instead of running ``ahrs``.
    Metadata records the filter, cut-off, and that position is band-limited, yaw relative and
    twist/acceleration derived.
    """
    dt = np.diff(imu.t)
    if np.max(np.abs(dt - np.median(dt))) > 0.05 * np.median(dt):
        i = int(np.argmax(np.abs(dt - np.median(dt))))
        raise MotionDataError(
            f"IMU samples are not uniform: interval {dt[i]:.4g} s at t = {imu.t[i]:.6g} s vs "
            f"median {np.median(dt):.4g} s; band-limited integration needs a uniform rate",
            **location(i, imu.t, None, str(imu.metadata.get("source", ""))),
        )
    fs = imu.rate
    if use_sensor_orientation:
        if imu.orientation is None:
            raise InvalidArgumentError(
                "use_sensor_orientation=True but the IMU series has no orientation",
                name="use_sensor_orientation",
            )
        quat = np.asarray(imu.orientation)
        att_report: dict[str, Any] = {"filter": "sensor orientation"}
    else:
        quat, att_report = estimate_attitude(
            imu, filter, gain=gain, k_i=k_i, init_window=init_window, initial_yaw=initial_yaw
        )
    rot = Rotation.from_quat(quat)
    bias = np.asarray(att_report.get("gyro_bias_estimate", [0.0, 0.0, 0.0]))
    omega_world = rot.apply(np.array(imu.angular_velocity) - bias)
    a_world = rot.apply(np.array(imu.specific_force)) - np.array([0.0, 0.0, GRAVITY])
    fc = _auto_highpass(a_world[:, 2], fs) if highpass_hz is None else float(highpass_hz)
    acc_hp, vel, pos = band_limited_integration(a_world, fs, fc, order=highpass_order)
    alpha = CubicSpline(imu.t, omega_world, axis=0)(imu.t, 1)
    meta = {
        "source": imu.metadata.get("source", "imu"),
        "imu_metadata": {k: v for k, v in imu.metadata.items() if k != "policies"},
        "policies": list(imu.metadata.get("policies", []))
        + [
            {
                "policy": "band-limited double integration",
                "highpass_hz": fc,
                "highpass_order": highpass_order,
                "note": "motion below highpass_hz (drift, bias, tilt error) is removed",
            },
        ],
        "attitude": att_report,
        # Yaw is measured only with the sensor's own orientation; from gyro + accelerometer it
        # is the integrated gyro, which drifts without a heading reference (issue 14).
        "measured_dofs": ["x", "y", "z", "roll", "pitch"]
        + (["yaw"] if use_sensor_orientation else []),
        "dof_notes": {
            "x,y,z": f"band-limited above {fc:.3g} Hz",
            "yaw": "the sensor's orientation"
            if use_sensor_orientation
            else "not measured: integrated gyro from initial_yaw, drifting without a heading "
            "reference (no magnetometer or heading sensor)",
        },
        "derivatives": {
            "estimated": True,
            "method": (
                "linear velocity by band-limited integration of the world acceleration; angular "
                "velocity = R (gyro - bias estimate); angular acceleration = derivative of a cubic "
                "spline through it"
            ),
        },
    }
    return BaseTrajectory(
        t=imu.t,
        position=pos,
        quaternion=quat,
        twist_world=np.column_stack([vel, omega_world]),
        acceleration_world=np.column_stack([acc_hp, alpha]),
        metadata=meta,
    )


def attitude_error_deg(
    estimate: BaseTrajectory | np.ndarray, truth: BaseTrajectory | np.ndarray
) -> dict[str, float]:
    """RMS attitude error in degrees: geodesic angle and per roll/pitch/yaw (for reports/tests)."""
    qe = estimate.quaternion if isinstance(estimate, BaseTrajectory) else np.asarray(estimate)
    qt = truth.quaternion if isinstance(truth, BaseTrajectory) else np.asarray(truth)
    rel = Rotation.from_quat(qt).inv() * Rotation.from_quat(qe)
    ang = np.degrees(np.linalg.norm(rel.as_rotvec(), axis=1))
    de = quaternion_to_rpy(qe, unwrap=True) - quaternion_to_rpy(qt, unwrap=True)
    de = np.degrees((de + np.pi) % (2 * np.pi) - np.pi)
    rms = np.sqrt(np.mean(de**2, axis=0))
    return {
        "angle": float(np.sqrt(np.mean(ang**2))),
        "roll": float(rms[0]),
        "pitch": float(rms[1]),
        "yaw": float(rms[2]),
    }
