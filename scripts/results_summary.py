"""Summarise `swell run` outputs as Markdown (the tables in RESULTS.md).

    python scripts/results_summary.py runs/ch4_unconstrained runs/ch4_constrained ...

Reads each folder's metrics.json; prints per method the mean/max position error (mm), mean angle
error (deg), the reduction of the mean position error against the scenario's baseline, the
largest joint speed over its limit, QP solves/failures and the controller step time. Torque-level
runs (Chapters 5-6) get a table of their own instead: the mean sum of absolute joint torques
(Table 5.2) and its reduction against the first method and against the best-tuned baseline, the
largest demanded torque over its limit, ticks over a torque limit, ticks at a joint position
limit, the tracking error and whether the run diverged.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


def _torque_table(doc: dict) -> str:
    methods = doc["methods"]
    first = next(iter(methods))
    tuned = next((n for n in methods if n.endswith("_tuned")), None)
    lines = [
        f"### {doc['scenario']}",
        "",
        "| method | mean sum abs tau (N m) | vs first | vs tuned | roughness (N m) | max tau/limit "
        "| torque-limit ticks | joint-limit ticks | pos. mean (mm) | run | step p50/p99 (us) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |",
    ]

    def gain(name: str, ref: str | None) -> str:
        if ref is None or name == ref:
            return ""
        r = methods[ref]["sum_abs_torque_Nm"]["mean"]
        return f"{100 * (1 - methods[name]['sum_abs_torque_Nm']['mean'] / r):.1f}%"

    for name, m in methods.items():
        lines.append(
            f"| {name} | {m['sum_abs_torque_Nm']['mean']:.2f} | {gain(name, first)} | "
            f"{gain(name, tuned)} | {_fmt(m.get('torque_roughness_Nm'), 2)} | "
            f"{m['max_torque_ratio']:.2f} | {m['torque_limit_violations']} | "
            f"{m['joint_limit_violations']} | {_fmt(m['position_error_mm']['mean'])} | "
            f"{'DIVERGED' if m.get('diverged') else 'ok' if m.get('valid', True) else 'INVALID'} | "
            f"{m['step_time_us']['p50']:.0f}/{m['step_time_us']['p99']:.0f} |"
        )
    for note in doc.get("notes", []):
        lines.append(f"\n- {note}")
    return "\n".join(lines) + "\n"


def summarise(folder: Path) -> str:
    doc = json.loads((folder / "metrics.json").read_text())
    methods = doc["methods"]
    if all("sum_abs_torque_Nm" in m for m in methods.values()):
        return _torque_table(doc)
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
