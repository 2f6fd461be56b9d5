"""Time the torque-level control steps (WLN, PJTM L = 0 and L = 30, EJTM, EJTM + PJTM) for Sawyer.

    python benchmarks/torque_step.py [--json FILE] [--ticks N]

The ticks replay a closed-loop torque run on `spir` motion at 100 Hz (the ch5_pjtm task, perfect
forecast of the base rotations), so each step sees realistic states. Timed per tick: the
controller step alone (the per-tick dynamics from Pinocchio, the PD law of Eq. 5.20, the
resolution of Eq. 5.12 or 5.14 and, for PJTM, the predicted gravity of Eq. 5.17 and dM/dt). Also
the wall time of the torque plant per control tick (RK4, 10 substeps: ``plant_step_*``, timed
around ``TorquePlant.step``), the rest of the loop per tick and the real-time factor of the whole
loop. The EJTM runs (Chapter 6) hold a 3 kg payload (a world-frame wrench at the
end-effector, applied by the plant too) and add the wrench torque, the cost gradient of
Eqs. 6.9-6.10 (dJ/dq from 7 Jacobian time variations) and the weighting of Eqs. 6.17-6.18.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from swell.control.ejtm import EJTM  # noqa: E402
from swell.control.pjtm import PJTM  # noqa: E402
from swell.control.wln import WLN  # noqa: E402
from swell.motion import generate  # noqa: E402
from swell.robots import ExternalWrench, load  # noqa: E402
from swell.sim.loop import LoopConfig, run_closed_loop  # noqa: E402
from swell.sim.metrics import run_metrics  # noqa: E402
from swell.sim.reference import straight_line  # noqa: E402
from swell.sim.torque_plant import TorquePlant, TorquePlantConfig  # noqa: E402
from timing import write_json  # noqa: E402

DT = 0.01
DOWN = np.diag([1.0, -1.0, -1.0])


PAYLOAD = ExternalWrench.payload(3.0)


def replay(name: str, make, ticks: int, wrench=None) -> dict:
    robot = load("sawyer")
    duration = ticks * DT
    base = generate("spir", duration=duration + 2.0, rate=100, seed=1)
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 1.0, duration - 1.0)
    config = LoopConfig(DT, duration, warmup=0.0, plant=TorquePlantConfig(wrench=wrench))
    controller = make(robot)
    plant_times: list[float] = []
    untimed = TorquePlant.step

    def timed(self, *args, **kwargs):
        t0 = time.perf_counter()
        out = untimed(self, *args, **kwargs)
        plant_times.append(time.perf_counter() - t0)
        return out

    TorquePlant.step = timed
    try:
        start = time.perf_counter()
        log = run_closed_loop(robot, controller, base, line, config, name=name)
        wall = time.perf_counter() - start
    finally:
        TorquePlant.step = untimed
    steps = log.step_time[: log.n] * 1e6
    plant = np.array(plant_times) * 1e6
    metrics = run_metrics(log)
    return {
        "ticks": int(log.n),
        "step_p50_us": float(np.median(steps)),
        "step_p99_us": float(np.percentile(steps, 99)),
        "plant_step_p50_us": float(np.median(plant)),
        "plant_step_mean_us": float(plant.mean()),
        "plant_and_loop_per_tick_us": float((wall - steps.sum() * 1e-6) / log.n * 1e6),
        "realtime_factor": float(log.n * DT / wall),
        "mean_sum_abs_torque_Nm": metrics["sum_abs_torque_Nm"]["mean"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write results to this JSON file")
    parser.add_argument("--ticks", type=int, default=1000)
    args = parser.parse_args()
    methods = {
        "wln": lambda r: WLN(r, DT, gamma=0.5),
        "pjtm_L0": lambda r: PJTM(r, DT, horizon=0, gamma=0.5),
        "pjtm_L30": lambda r: PJTM(r, DT, horizon=30, gamma=0.5),
    }
    replay("warmup", methods["wln"], 200)  # imports, caches, first-call costs: not reported
    results = {
        "robot": "sawyer",
        "rate_hz": 1 / DT,
        "plant": "RK4, 10 substeps per tick (1 kHz)",
        **{name: replay(name, make, args.ticks) for name, make in methods.items()},
        "ejtm": replay("ejtm", lambda r: EJTM(r, DT, PAYLOAD, 0.8, 1.0, 0.2), args.ticks, PAYLOAD),
        "ejtm_pjtm_L30": replay(
            "ejtm_pjtm_L30",
            lambda r: EJTM(r, DT, PAYLOAD, 0.8, 1.0, 0.2, horizon=30),
            args.ticks,
            PAYLOAD,
        ),
        "targets": {"step_p50_us": 200.0},
    }
    write_json(results, args.json)


if __name__ == "__main__":
    main()
