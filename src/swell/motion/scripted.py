"""Scripted base motions for the UR3 experiments of Section 4.3.2, with analytic derivatives.

- ``hand_moved_board``: the moving-base test. A board carrying the arm is moved by hand: roll
  back and forth four times, pitch back and forth four times, then circles in the x-y plane four
  times. Each phase is a sinusoid under a sin^2 envelope, so pose, twist and acceleration are
  continuous and start and end at rest. Amplitudes and periods are swell's choice (the thesis
  gives none): +/- 10 deg at 2 s, circles of 50 mm radius at 2.5 s, a hand's pace.
- ``relative_target``: the relative-motion test, a fixed-base arm tracking a target carried by a
  second arm. By the argument of Section 4.1 ("all motion is relative"), a target moving along
  p_target(t) in front of a fixed base is, to a velocity-level arm, the same as a fixed target
  seen from a base moving along -p_target(t). swell simulates it that way, so the target's
  motion is what the forecaster predicts, as the thesis's camera-fed ARMA did. The default path
  is a figure of eight, 100 mm by 50 mm, every 4 s.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError
from swell.motion.trajectory import BaseTrajectory


def _scripted(
    name: str,
    t: np.ndarray,
    position: np.ndarray,
    quaternion: np.ndarray,
    twist_world: np.ndarray,
    acceleration_world: np.ndarray,
    script: dict,
    measured_dofs: list[str],
) -> BaseTrajectory:
    """The trajectory of script function ``name``, its parameters and measured DOFs recorded."""
    metadata = {"source": f"swell.motion.scripted.{name}", "script": script}
    metadata["measured_dofs"] = measured_dofs
    return BaseTrajectory(t, position, quaternion, twist_world, acceleration_world, metadata)


def _enveloped(t: np.ndarray, amplitude: float, period: float, length: float, carrier: str):
    """amplitude * f(w t) * sin^2(pi t / P) on [0, P] (0 elsewhere), with two time derivatives;
    f is sin (``carrier="sine"``) or 1 - cos (``"one_minus_cosine"``)."""
    w = 2 * np.pi / period
    inside = (t >= 0) & (t <= length)
    a = np.pi / length
    env, denv, ddenv = np.sin(a * t) ** 2, a * np.sin(2 * a * t), 2 * a * a * np.cos(2 * a * t)
    s, c = np.sin(w * t), np.cos(w * t)
    if carrier == "sine":
        f, df, ddf = s, w * c, -w * w * s
    else:
        f, df, ddf = 1 - c, w * s, w * w * c
    y = amplitude * f * env
    dy = amplitude * (df * env + f * denv)
    ddy = amplitude * (ddf * env + 2 * df * denv + f * ddenv)
    return y * inside, dy * inside, ddy * inside


def hand_moved_board(
    rate: float = 125.0,
    roll_amplitude: float = np.radians(10.0),
    pitch_amplitude: float = np.radians(10.0),
    swing_period: float = 2.0,
    circle_radius: float = 0.05,
    circle_period: float = 2.5,
    repeats: int = 4,
    rest: float = 1.0,
) -> BaseTrajectory:
    """Roll x ``repeats``, pitch x ``repeats``, circles x ``repeats`` (Section 4.3.2), at rest
    for ``rest`` seconds before, between and after the phases. One axis moves at a time, so the
    angular velocity is the Euler-angle rate about that axis."""
    if rate <= 0 or swing_period <= 0 or circle_period <= 0 or repeats < 1:
        raise InvalidArgumentError("rate, periods must be > 0 and repeats >= 1")
    swing = repeats * swing_period
    circles = repeats * circle_period
    starts = [rest, 2 * rest + swing, 3 * rest + 2 * swing]
    total = 4 * rest + 2 * swing + circles
    t = np.arange(0.0, total + 0.5 / rate, 1.0 / rate)
    n = t.size
    position = np.zeros((n, 3))
    twist = np.zeros((n, 6))
    accel = np.zeros((n, 6))
    roll, droll, ddroll = _enveloped(t - starts[0], roll_amplitude, swing_period, swing, "sine")
    pitch, dpitch, ddpitch = _enveloped(t - starts[1], pitch_amplitude, swing_period, swing, "sine")
    x, dx, ddx = _enveloped(t - starts[2], circle_radius, circle_period, circles, "sine")
    y, dy, ddy = _enveloped(
        t - starts[2], circle_radius, circle_period, circles, "one_minus_cosine"
    )
    position[:, 0], position[:, 1] = x, y
    twist[:, 0], twist[:, 1] = dx, dy
    accel[:, 0], accel[:, 1] = ddx, ddy
    twist[:, 3], twist[:, 4] = droll, dpitch  # one rotation at a time: w is the angle rate
    accel[:, 3], accel[:, 4] = ddroll, ddpitch
    quats = np.array(
        [
            pin.Quaternion(pin.rpy.rpyToMatrix(r, p, 0.0)).coeffs()
            for r, p in zip(roll, pitch, strict=True)
        ]
    )
    script = {
        "roll_amplitude_rad": roll_amplitude,
        "pitch_amplitude_rad": pitch_amplitude,
        "swing_period_s": swing_period,
        "circle_radius_m": circle_radius,
        "circle_period_s": circle_period,
        "repeats": repeats,
    }
    motion = (position, quats, twist, accel)
    return _scripted("hand_moved_board", t, *motion, script, ["x", "y", "roll", "pitch"])


def relative_target(
    duration: float,
    rate: float = 125.0,
    amplitude_y: float = 0.10,
    amplitude_z: float = 0.05,
    period: float = 4.0,
) -> BaseTrajectory:
    """The base motion equivalent to a target moving on a figure of eight in front of a fixed
    base: p_target(t) = [0, a_y sin(w t), a_z sin(2 w t)], so p_base(t) = -p_target(t)."""
    if duration <= 0 or rate <= 0 or period <= 0:
        raise InvalidArgumentError("duration, rate and period must be > 0")
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    w = 2 * np.pi / period
    n = t.size
    position = np.zeros((n, 3))
    twist = np.zeros((n, 6))
    accel = np.zeros((n, 6))
    position[:, 1] = -amplitude_y * np.sin(w * t)
    position[:, 2] = -amplitude_z * np.sin(2 * w * t)
    twist[:, 1] = -amplitude_y * w * np.cos(w * t)
    twist[:, 2] = -amplitude_z * 2 * w * np.cos(2 * w * t)
    accel[:, 1] = amplitude_y * w * w * np.sin(w * t)
    accel[:, 2] = amplitude_z * 4 * w * w * np.sin(2 * w * t)
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    script = {"amplitude_y_m": amplitude_y, "amplitude_z_m": amplitude_z, "period_s": period}
    motion = (position, quats, twist, accel)
    return _scripted("relative_target", t, *motion, script, ["y", "z"])
