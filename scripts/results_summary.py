"""Summarise `swell run` outputs as Markdown (the tables in RESULTS.md).

    python scripts/results_summary.py runs/ch4_unconstrained runs/ch4_constrained ...

Reads each folder's metrics.json; prints per method the mean/max position error (mm), mean angle
error (deg), the reduction of the mean position error against the scenario's baseline, the
largest joint speed over its limit, QP solves/failures and the controller step time.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


def summarise(folder: Path) -> str:
    doc = json.loads((folder / "metrics.json").read_text())
    methods = doc["methods"]
    lines = [
        f"### {doc['scenario']}",
        "",
        "| method | pos. mean (mm) | pos. max (mm) | angle mean (deg) | vs first | max qd/limit "
        "| QP solves/fail | step p50/p99 (us) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    first = next(iter(methods))
    for name, m in methods.items():
        # in a sweep compare with the first method at the same condition
        ref_name = first.split("@")[0] + ("@" + name.split("@", 1)[1] if "@" in name else "")
        ref = methods.get(ref_name, methods[first])["position_error_mm"]["mean"]
        mean = m["position_error_mm"]["mean"]
        gain = "" if name == ref_name or not ref else f"{100 * (1 - mean / ref):.0f}%"
        lines.append(
            f"| {name} | {_fmt(mean)} | {_fmt(m['position_error_mm']['max'])} | "
            f"{_fmt(m['angle_error_deg']['mean'])} | {gain} | {m['max_joint_speed_ratio']:.3f} | "
            f"{m.get('qp_solves', 0)}/{m['qp_failures']} | "
            f"{m['step_time_us']['p50']:.0f}/{m['step_time_us']['p99']:.0f} |"
        )
    for note in doc.get("notes", []):
        lines.append(f"\n- {note}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print("\n".join(summarise(Path(arg)) for arg in sys.argv[1:]))
