"""Fingerprint every shipped scenario's metrics.json (timings aside), and compare fingerprints.

Refactors must not change results. Run this before and after a change and compare:

    .venv/bin/python scripts/metrics_fingerprint.py --out /tmp/before          # on the old code
    .venv/bin/python scripts/metrics_fingerprint.py --out /tmp/after           # on the new code
    .venv/bin/python scripts/metrics_fingerprint.py --compare /tmp/before /tmp/after

``--duration S`` shortens every scenario (a quick check; the test suite runs a short version of
this against itself, in process and in a fresh process). Wall-clock timings (``step_time_us``)
are removed before writing; everything else is kept to the last bit (floats are written with
``repr``), so ``--compare`` reports any difference at all, with its key path.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

TIMING_KEYS = ("step_time_us",)


def strip_timings(obj):
    """``obj`` (a metrics document) without wall-clock timings, recursively."""
    if isinstance(obj, dict):
        return {k: strip_timings(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [strip_timings(v) for v in obj]
    return obj


def fingerprint(name: str, duration: float | None) -> dict:
    """The timing-free metrics document of shipped scenario ``name``."""
    from threadpoolctl import threadpool_limits

    from swell.sim.scenario import load_scenario
    from swell.sim.study import run_scenario

    scenario = load_scenario(name)
    if duration is not None:
        scenario = scenario.shortened(duration)
    with threadpool_limits(limits=1):  # BLAS results depend (in the last bits) on thread count
        result = run_scenario(scenario)
    doc = strip_timings(result.metrics_document())
    doc.get("settings", {}).pop("source", None)
    return doc


def differences(a, b, path: str = "") -> list[str]:
    """Every key path where ``a`` and ``b`` differ (values compared exactly)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            where = f"{path}.{key}" if path else key
            if key not in a or key not in b:
                out.append(f"{where}: only in {'after' if key not in a else 'before'}")
            else:
                out += differences(a[key], b[key], where)
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        out = []
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            out += differences(x, y, f"{path}[{i}]")
        return out
    return [] if a == b else [f"{path}: {a!r} -> {b!r}"]


def compare(before: Path, after: Path) -> int:
    files = sorted({p.name for p in before.glob("*.json")} | {p.name for p in after.glob("*.json")})
    bad = 0
    for name in files:
        a, b = before / name, after / name
        if not (a.exists() and b.exists()):
            print(f"{name}: missing in {'before' if not a.exists() else 'after'}")
            bad += 1
            continue
        diffs = differences(json.loads(a.read_text()), json.loads(b.read_text()))
        print(f"{name}: {'identical' if not diffs else f'{len(diffs)} difference(s)'}")
        for line in diffs[:20]:
            print(f"  {line}")
        bad += bool(diffs)
    return 1 if bad else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="folder for one NAME.json per scenario")
    parser.add_argument("--duration", type=float, help="shorten every scenario to this (s)")
    parser.add_argument("--only", nargs="*", help="scenario names (default: all shipped)")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    args = parser.parse_args()
    if args.compare:
        return compare(*args.compare)
    if args.out is None:
        parser.error("give --out DIR or --compare BEFORE AFTER")
    from swell.sim.scenario import shipped_scenarios

    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.only or shipped_scenarios():
        doc = fingerprint(name, args.duration)
        (args.out / f"{name}.json").write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
        print(f"{name}: written", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
