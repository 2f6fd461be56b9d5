"""What recording (``swell serve --record``) costs the loop: runs of the same rig on the wall
clock without and with a recording, alternated in one process (default: PEEC L = 10 on Sawyer,
ch4_unconstrained's ``peec_L10``, 500 Hz, 3 pairs of 10 s runs), then a replay of the last
recording.

For each run: ticks, overruns, jitter and latency p99, the controller part's p50 and, with a
recording, the decorators' cost on the loop's thread per tick (p50, p99) beside the
controller's own step time (p50), their ratio, the time spent writing in the loop's sleeps
(p50, p99), the largest backlog, and the bag's size. The machine is shared and noisy: compare
the runs of one invocation with each other.

    PYTHONPATH=src python benchmarks/recording_cost.py --json recording_cost.json
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import tempfile
from pathlib import Path

from threadpoolctl import threadpool_limits

from swell.runtime.clock import MonotonicClock
from swell.runtime.recording import Recorder
from swell.runtime.replay import replay, scenario_metadata
from swell.runtime.sim import build_sim
from swell.sim.scenario import load_scenario


def one_run(args, directory: Path | None) -> dict:
    rig = build_sim(load_scenario(args.scenario), MonotonicClock(), method=args.method,
                    rate=args.rate, seconds=args.seconds)  # fmt: skip
    runtime = rig.runtime()
    recorder = None
    if directory is not None:
        meta = scenario_metadata(args.scenario, rig.method.name, rig.scenario.rate, args.seconds)
        recorder = Recorder(directory, meta)
        recorder.attach(runtime)
    stats = runtime.run(args.seconds).as_dict()
    out = {
        "recorded": recorder is not None,
        "ticks": stats["ticks"],
        "overruns": stats["overruns"],
        "overrun_fraction": stats["overrun_fraction"],
        "jitter_p99_us": stats["jitter_us"]["p99"],
        "latency_p99_us": stats["latency_us"]["p99"],
        "controller_part_p50_us": stats["part_us"]["controller"]["p50"],
    }
    if recorder is not None:
        figures = recorder.close(stats)
        out.update(
            hot_path_p50_us=figures["hot_path_us"]["p50"],
            hot_path_p99_us=figures["hot_path_us"]["p99"],
            controller_step_p50_us=figures["controller_us"]["p50"],
            hot_path_over_controller_p50=figures["hot_path_over_controller_p50"],
            writing_in_sleep_p50_us=figures["writing_us"]["p50"],
            writing_in_sleep_p99_us=figures["writing_us"]["p99"],
            backlog_max=figures["backlog_max"],
            bag_bytes=sum(p.stat().st_size for p in directory.iterdir()),
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=500.0)
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--scenario", default="ch4_unconstrained")
    parser.add_argument("--method", default="peec_L10")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="swell-recording-cost-"))
    runs = []
    try:
        with threadpool_limits(limits=1):
            for i in range(args.pairs):
                runs.append(one_run(args, None))
                runs.append(one_run(args, root / f"run{i}"))
                print(json.dumps(runs[-2]), json.dumps(runs[-1]), sep="\n", flush=True)
            check = replay(root / f"run{args.pairs - 1}").as_dict()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    plain = [r for r in runs if not r["recorded"]]
    recorded = [r for r in runs if r["recorded"]]
    result = {
        "scenario": args.scenario,
        "method": args.method,
        "rate_hz": args.rate,
        "seconds": args.seconds,
        "machine": {"python": platform.python_version(), "cpu": platform.processor()},
        "runs": runs,
        "overrun_fraction_plain": sum(r["overruns"] for r in plain)
        / sum(r["ticks"] for r in plain),
        "overrun_fraction_recorded": sum(r["overruns"] for r in recorded)
        / sum(r["ticks"] for r in recorded),
        "replay_of_last": {k: check[k] for k in ("ticks_compared", "max_command_difference")},
    }
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=2))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
