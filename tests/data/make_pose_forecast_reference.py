"""Record the pose forecaster's forecasts tick by tick: tests/data/pose_forecast_reference.npz.

    PYTHONPATH=src python tests/data/make_pose_forecast_reference.py

``PoseForecaster("arma:5,0", window=100)`` (Euler angles, Kalman on: what PEEC's loop and the
real-time runtime call every tick) is fed ``TICKS`` base poses of generated ``antarctic_auv``
motion turned about the vertical at 0.04 rad per tick, so the yaw wraps through +/-pi twice, and
forecasts ``STEPS`` leads after each update. Every forecast from tick ``FIRST`` on is kept (the
warm-up's last ticks, the first fit, two rebuilds of the normal matrix).
``tests/test_forecast_pose_replay.py`` feeds the same poses to a fresh forecaster and checks each
forecast against the kept one. The recording was made with the code before the fused per-tick
kernels (main at 1ba9f64). Rerun this script only on purpose (a change of results that is meant),
and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swell.forecast.pose import PoseForecaster
from swell.motion import generate
from swell.spatial import rotation_to_quaternion

OUT = Path(__file__).resolve().parent / "pose_forecast_reference.npz"
TICKS, FIRST, STEPS, WINDOW = 340, 90, 10, 100
YAW_RATE = 0.04  # rad per tick


def inputs() -> tuple[np.ndarray, np.ndarray]:
    """Base positions (TICKS, 3) and quaternions (TICKS, 4), (x, y, z, w)."""
    motion = generate("antarctic_auv", duration=TICKS / 100, rate=100, seed=3)
    yaw = YAW_RATE * np.arange(TICKS)
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.zeros((TICKS, 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    rotations = Rz @ motion.rotation[:TICKS]
    return np.ascontiguousarray(motion.position[:TICKS]), rotation_to_quaternion(rotations)


def record() -> dict[str, np.ndarray]:
    positions, quaternions = inputs()
    forecaster = PoseForecaster("arma:5,0", window=WINDOW)
    kept = {"positions": [], "rotations": [], "variance": []}
    for i in range(TICKS):
        forecaster.update(positions[i], quaternions[i])
        fc = forecaster.forecast(STEPS)
        if i >= FIRST:
            kept["positions"].append(fc.positions)
            kept["rotations"].append(fc.rotations)
            kept["variance"].append(fc.variance)
    out = {k: np.stack(v) for k, v in kept.items()}
    out["input_positions"], out["input_quaternions"] = positions, quaternions
    return out


if __name__ == "__main__":
    np.savez_compressed(OUT, **record())
    print(f"wrote {OUT}")
