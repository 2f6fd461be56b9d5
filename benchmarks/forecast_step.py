"""Time per tick of update + forecast for the swell forecasters (issue 4 targets).

Cases: ARMA(5,0) l=100 L=10, ARMA(40,0) l=250 L=250, Fourier m=10 L=250, GP l=100 L=50, the
6-DOF PoseForecaster with ARMA(5,0) l=100 L=10 (the predictive controller's path), and
statsmodels AutoReg refit + forecast on the same ARMA(40,0) window, measured in the same run
so the ratio is meaningful. Per-tick times are medians (and p99) over many ticks.

    python benchmarks/forecast_step.py [--json FILE] [--ticks N]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import warnings

import numpy as np

from swell.forecast import ARMA, FourierEKF, GaussianProcess, PoseForecaster


def _signal(n: int, dt: float = 0.02, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    return (
        np.sin(2 * np.pi * t / 1.2)
        + 0.4 * np.sin(2 * np.pi * t / 3.1 + 1.0)
        + 0.05 * rng.standard_normal(n)
    )


def _time_scalar(f, y: np.ndarray, warm: int, ticks: int, steps: int) -> np.ndarray:
    for k in range(warm):
        f.update(y[k])
    out = np.empty(ticks)
    pc = time.perf_counter
    for i in range(ticks):
        v = y[warm + i]
        t0 = pc()
        f.update(v)
        f.forecast(steps)
        out[i] = pc() - t0
    return out


def _stats(ts: np.ndarray) -> dict:
    return {
        "median_us": float(np.median(ts) * 1e6),
        "p99_us": float(np.percentile(ts, 99) * 1e6),
        "mean_us": float(np.mean(ts) * 1e6),
        "ticks": int(ts.size),
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write results to this JSON file")
    ap.add_argument("--ticks", type=int, default=3000, help="timed ticks per case")
    args = ap.parse_args(argv)
    ticks = args.ticks
    y = _signal(20000)
    res: dict = {}

    res["arma_5_0_l100_L10"] = _stats(_time_scalar(ARMA(5, 0, window=100), y, 200, ticks, 10))
    res["arma_40_0_l250_L250"] = _stats(_time_scalar(ARMA(40, 0, window=250), y, 300, ticks, 250))
    res["arma_40_0_l250_L250_nokalman"] = _stats(
        _time_scalar(ARMA(40, 0, window=250, kalman=False), y, 300, ticks, 250)
    )
    res["fourier_10_l400_L250"] = _stats(
        _time_scalar(FourierEKF(10, window=400, dt=0.02), y, 450, ticks, 250)
    )
    res["gp_matern_l100_L50"] = _stats(
        _time_scalar(
            GaussianProcess("matern", window=100, dt=0.02, fit_window=300, restarts=0),
            y,
            350,
            ticks,
            50,
        )
    )
    # 6-DOF pose forecaster, ARMA(5,0) window 100, L = 10 (the controller's call)
    pf = PoseForecaster("arma:5,0", window=100)
    rng = np.random.default_rng(1)
    n = 200 + ticks
    pos = np.stack([_signal(n, seed=s) for s in range(3)], axis=1) * 0.1
    ang = np.stack([_signal(n, seed=s) for s in range(3, 6)], axis=1) * 0.05
    from swell.spatial import rpy_to_quaternion

    quats = rpy_to_quaternion(ang, continuous=False)  # x, y, z, w
    del rng
    for k in range(200):
        pf.update(pos[k], quats[k])
    ts = np.empty(ticks)
    pc = time.perf_counter
    for i in range(ticks):
        k = 200 + i
        t0 = pc()
        pf.update(pos[k], quats[k])
        pf.forecast(10)
        ts[i] = pc() - t0
    res["pose_6dof_arma_5_0_l100_L10"] = _stats(ts)

    # statsmodels AutoReg refit + forecast on the same ARMA(40,0) window
    from statsmodels.tsa.ar_model import AutoReg

    sm_ticks = max(50, ticks // 20)
    ts = np.empty(sm_ticks)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(sm_ticks):
            w = y[i : i + 250]
            t0 = pc()
            AutoReg(w, lags=40, trend="n").fit().forecast(250)
            ts[i] = pc() - t0
    res["statsmodels_autoreg_40_l250_L250"] = _stats(ts)
    res["autoreg_over_swell_arma40_ratio"] = (
        res["statsmodels_autoreg_40_l250_L250"]["median_us"]
        / res["arma_40_0_l250_L250_nokalman"]["median_us"]
    )
    targets = {
        "arma_5_0_l100_L10": 50.0,
        "arma_40_0_l250_L250": 1000.0,
    }
    res["targets_us"] = targets
    res["targets_met"] = {k: res[k]["median_us"] < v for k, v in targets.items()}
    res["machine"] = {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "platform": platform.platform(),
        "processor": platform.processor(),
    }
    for k, v in res.items():
        if isinstance(v, dict) and "median_us" in v:
            print(f"{k:36s} median {v['median_us']:9.1f} us   p99 {v['p99_us']:9.1f} us")
    print(
        f"AutoReg / swell ARMA(40,0) (kalman=False): {res['autoreg_over_swell_arma40_ratio']:.1f}x"
    )
    print("targets met:", res["targets_met"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)
    return res


if __name__ == "__main__":
    main()
