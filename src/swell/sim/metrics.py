"""Metrics of a run (Tables 4.2-4.6): tracking error, joint speed use, QP status, step time."""

from __future__ import annotations

import numpy as np

from swell.sim.log import RunLog


def _stats(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"mean": float("nan"), "min": float("nan"), "max": float("nan"), "rms": float("nan")}
    return {
        "mean": float(np.mean(values)),
        "min": float(np.min(values)),
        "max": float(np.max(values)),
        "rms": float(np.sqrt(np.mean(values**2))),
    }


def run_metrics(log: RunLog, skip: float = 0.0) -> dict:
    """Metrics of ``log``, ignoring the first ``skip`` seconds (transient).

    - ``position_error_mm``: norm of the world-frame position error, mean/min/max/rms (mm);
    - ``angle_error_deg``: rotation angle between reference and actual orientation (deg);
    - ``max_joint_speed_ratio``: largest |commanded qd_i| / qd_max_i over the run;
    - ``joint_speed_violations``: ticks with any commanded joint speed over its limit;
    - ``qp_failures`` (and ``qp_solves``): QP failures that fell back to the scaled solution;
    - ``forecast_rejections``: broken base forecasts PEEC replaced by the measured pose;
    - ``step_time_us``: controller step wall time, p50 and p99 (us);
    - ``saturated_ticks``, ``position_limit_hits``, ``diverged`` (+ reason).
    """
    n = log.n
    start = min(int(round(skip / log.dt)), max(n - 1, 0))
    err = log.position_error_norm[start:] * 1000.0
    ang = np.degrees(log.angle_error[start:n])
    ratio = np.abs(log.dq_command[:n]) / log.velocity_limit
    violations = int(np.sum(np.any(ratio > 1.0 + 1e-9, axis=1)))
    times = log.step_time[:n] * 1e6
    out = {
        "position_error_mm": _stats(err),
        "angle_error_deg": _stats(ang),
        "max_joint_speed_ratio": float(ratio.max()) if n else float("nan"),
        "joint_speed_violations": violations,
        "qp_failures": int(log.qp_failures),
        "qp_solves": int(log.qp_solves),
        "forecast_rejections": int(log.forecast_rejections),
        "step_time_us": {
            "p50": float(np.percentile(times, 50)) if n else float("nan"),
            "p99": float(np.percentile(times, 99)) if n else float("nan"),
        },
        "saturated_ticks": int(np.sum(log.saturated[:n])),
        "position_limit_hits": int(log.position_limit_hits),
        "diverged": bool(log.diverged),
    }
    if log.diverged:
        out["divergence"] = log.divergence
    return out
