"""The files a start study (``scripts/start_study.py``) writes: each claim's tables and verdict
as Markdown (``claim_markdown``, the whole study with its sweeps and rules: ``study_markdown``)
and everything as one JSON document (``study_document``).
"""

from __future__ import annotations

import json
import math

from start_study_claims import Sweep
from start_study_verdicts import (
    HOLDS,
    RULES,
    SMALL_N,
    SOME,
    Evaluation,
    percent,
    percent_difference,
)


def _num(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.4g}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return out + ["| " + " | ".join(r) + " |" for r in rows]


def _compare_row(name: str, s: dict) -> list[str]:
    if not s.get("n"):
        return [name, "0", *["n/a"] * 6]
    lo, hi = s["interval_95"]
    clo, chi = s["mean_ci_95"]
    return [
        name,
        str(s["n"]),
        _num(s.get("mean_a")),
        _num(s.get("mean_b")),
        percent_difference(s["mean"]),
        f"[{percent_difference(lo)}, {percent_difference(hi)}]",
        f"[{percent_difference(clo)}, {percent_difference(chi)}]",
        f"{s['holds']} ({percent(s['fraction_holds'])})",
    ]


def _fraction_row(name: str, s: dict) -> list[str]:
    lo, hi = s.get("wilson_95", (math.nan, math.nan))
    return [name, str(s["n"]), f"{s['holds']} ({percent(s['fraction_holds'])})",
            f"[{percent(lo)}, {percent(hi)}]"]  # fmt: skip


def claim_markdown(ev: Evaluation) -> list[str]:
    c, r = ev.claim, ev.result
    lines = [f"## {c.label}", "", f"- claim: `{c.text}`"]
    if c.kind == "compare":
        a, b = c.methods
        side = "lower" if c.op == "<" else "higher"
        lines.append(
            f"- the thesis: {a}'s {c.metric} is {side} than {b}'s; d = 1 - {a}/{b} per variant"
        )
    else:
        lines.append(f"- the thesis: {c.methods[0]}'s runs are {c.prop.replace('_', ' ')}")
    lines.append(f"- sweeps: {', '.join(f'`{p}`' for p in ev.sweeps)}")
    used = r.get("paired", r.get("counted", 0))
    what = "paired" if c.kind == "compare" else "counted"
    lines.append(
        f"- variants: {ev.considered}; {what}: {used}; dropped: {sum(ev.dropped.values())}"
    )
    lines += [f"  - {n} x {why}" for why, n in ev.dropped.items()]
    lines.append("")
    if c.kind == "compare":
        a, b = c.methods
        op = c.op
        header = ["runs", "n", f"mean {a}", f"mean {b}", "mean d", "d: 2.5-97.5 pct",
                  "mean d: bootstrap 95% CI", f"{a} {op} {b} in"]  # fmt: skip
        lines += _table(
            header,
            [_compare_row("all paired", r["all"]), _compare_row("both valid", r["both_valid"])],
        )
    else:
        header = ["runs", "n", c.prop.replace("_", " "), "Wilson 95%"]
        lines += _table(header, [_fraction_row("all", r["all"])])
    lines += ["", "Runs of each method (variants that ran):", ""]
    header = ["method", "runs", "invalid", "diverged", "torque-limit violations",
              "at a joint limit from t = 0"]  # fmt: skip
    rows = []
    for m, n in r["runs"].items():
        k = n["runs"]
        shown = ("invalid", "diverged", "torque_violations", "limit_at_start")
        rows.append(
            [m, str(k)] + [f"{n[p]} ({percent(n[p] / k if k else math.nan)})" for p in shown]
        )
    lines += _table(header, rows)
    for key, groups in r["by"].items():
        if not groups:
            lines += ["", f"By `{key}`: no variants."]
            continue
        lines += ["", f"By `{key}`{' (both runs valid)' if r.get('valid_only') else ''}:", ""]
        if c.kind == "compare":
            header[:] = [key, "n", f"mean {c.methods[0]}", f"mean {c.methods[1]}", "mean d",
                         "d: 2.5-97.5 pct", "mean d: bootstrap 95% CI",
                         f"{c.methods[0]} {c.op} {c.methods[1]} in"]  # fmt: skip
            rows = [_compare_row(str(json.loads(v)), s) for v, s in groups.items()]
        else:
            header[:] = [key, "n", c.prop.replace("_", " "), "Wilson 95%"]
            rows = [_fraction_row(str(json.loads(v)), s) for v, s in groups.items()]
        lines += _table(header, rows)
    basis = " (pairs with both runs valid)" if r.get("valid_only") else ""
    lines += ["", f"**Verdict: {r['verdict']}**{basis}: {r['why']}.", ""]
    return lines


def study_markdown(evaluations: list[Evaluation], sweeps: list[Sweep]) -> str:
    lines = ["# Start-configuration study", "", "Sweeps:", ""]
    for s in sweeps:
        d = s.doc
        params = "; ".join(f"{p['key']} x {len(p['values'])}" for p in d.get("parameters", []))
        dur = d.get("duration")
        lines.append(
            f"- `{s.path}`: {s.scenario}, {len(d['variants'])} variants ({d.get('mode')} of "
            f"{params}), {'full length' if dur is None else f'{dur:g} s'}, methods "
            f"{', '.join(s.methods)}, {d.get('failures', 0)} failed"
        )
    lines += ["", RULES + f" Fewer than {SMALL_N} variants: indicative only.", ""]
    lines += ["| claim | variants used | verdict |", "|---|---|---|"]
    for ev in evaluations:
        n = ev.result.get("paired", ev.result.get("counted", 0))
        lines.append(f"| {ev.claim.label} | {n} of {ev.considered} | {ev.result['verdict']} |")
    lines.append("")
    for ev in evaluations:
        lines += claim_markdown(ev)
    return "\n".join(lines)


def study_document(evaluations: list[Evaluation], sweeps: list[Sweep], settings: dict) -> dict:
    return {
        "sweeps": [{"path": s.path, "scenario": s.scenario, "methods": s.methods} for s in sweeps],
        "settings": settings,
        "thresholds": {"holds": HOLDS, "some": SOME},
        "rules": RULES,
        "claims": [
            {
                "label": ev.claim.label,
                "claim": ev.claim.text,
                "kind": ev.claim.kind,
                "methods": list(ev.claim.methods),
                "metric": ev.claim.metric,
                "op": ev.claim.op,
                "property": ev.claim.prop,
                "sweeps": ev.sweeps,
                "variants": ev.considered,
                **ev.result,
                "rows": ev.rows,
            }
            for ev in evaluations
        ],
    }
