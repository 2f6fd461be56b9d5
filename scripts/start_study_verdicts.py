"""The statistics and verdicts of a start study (``scripts/start_study.py``): for each claim, the
variants of its sweeps paired (or counted) with the reason each left-out one was dropped
(``evaluate``), the distribution of the relative differences with a seeded bootstrap CI of
their mean (``describe``), a Wilson interval for a fraction (``wilson``), and the verdict by the
rules of ``RULES`` (``compare_verdict``, ``fraction_verdict``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from start_study_claims import PROPERTIES, Claim, StudyError, Sweep, number, run_properties

from swell.report.sweep import metric_value

HOLDS, SOME = 0.9, 0.1  # verdict thresholds on the fraction of variants
RESAMPLES, SEED = 2000, 0  # bootstrap of the mean
SMALL_N, SMALL = 10, " (fewer than 10 variants: indicative only)"
RULES = (
    "Verdict rules: a comparison **holds** if the thesis's ordering holds on >= 90% of the paired "
    "variants and the bootstrap 95% CI of the mean relative difference excludes 0 on the "
    "thesis's side; it **holds from some starts (X%)** if the ordering holds on 10-90% of them "
    "(or on >= 90% while the CI does not exclude 0); it **does not hold** below 10%. A fraction "
    "claim holds at >= 90% of the variants, holds from some starts at 10-90%, does not hold below "
    "10%. Relative difference d = 1 - A/B per variant (> 0: A lower than B)."
)


# ---------------------------------------------------------------------------- statistics
def bootstrap_mean_ci(values: np.ndarray, resamples: int, seed: int) -> tuple[float, float]:
    """Percentile bootstrap 95% CI of the mean (seeded; numpy only)."""
    if values.size == 0:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, (resamples, values.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def wilson(k: int, n: int, z: float = 1.959963985) -> tuple[float, float]:
    """Wilson score 95% interval of a fraction k/n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def describe(d: np.ndarray, holds: np.ndarray, resamples: int, seed: int) -> dict:
    """The distribution of the relative differences ``d`` and the fraction of ``holds``."""
    n = int(d.size)
    if n == 0:
        return {"n": 0}
    lo, hi = np.percentile(d, [2.5, 97.5])
    ci = bootstrap_mean_ci(d, resamples, seed)
    return {
        "n": n,
        "mean": float(d.mean()),
        "median": float(np.median(d)),
        "interval_95": [float(lo), float(hi)],
        "mean_ci_95": list(ci),
        "holds": int(holds.sum()),
        "fraction_holds": float(holds.mean()),
    }


def compare_verdict(stats: dict, op: str) -> tuple[str, str]:
    """(verdict, why) of a comparison from ``describe``'s numbers."""
    if stats.get("n", 0) == 0:
        return "no data", "no paired variants"
    frac = stats["fraction_holds"]
    lo, hi = stats["mean_ci_95"]
    excludes = lo > 0 if op == "<" else hi < 0
    ci = f"bootstrap 95% CI of the mean d [{percent_difference(lo)}, {percent_difference(hi)}]"
    ci += " excludes 0" if excludes else " does not exclude 0 on the thesis's side"
    why = f"ordering holds on {percent(frac)} of {stats['n']} paired variants; {ci}"
    why += SMALL if stats["n"] < SMALL_N else ""
    if frac >= HOLDS and excludes:
        return "holds", why
    if frac >= SOME:
        return f"holds from some starts ({percent(frac)})", why
    return "does not hold", why


def fraction_verdict(k: int, n: int) -> tuple[str, str]:
    if n == 0:
        return "no data", "no runs"
    frac = k / n
    lo, hi = wilson(k, n)
    why = f"{k} of {n} variants ({percent(frac)}; Wilson 95% [{percent(lo)}, {percent(hi)}])"
    why += SMALL if n < SMALL_N else ""
    if frac >= HOLDS:
        return "holds", why
    if frac >= SOME:
        return f"holds from some starts ({percent(frac)})", why
    return "does not hold", why


# ---------------------------------------------------------------------------- evaluation
@dataclass
class Evaluation:
    claim: Claim
    sweeps: list[str]
    considered: int = 0
    rows: list[dict] = field(default_factory=list)  # per paired variant / per run
    dropped: dict[str, int] = field(default_factory=dict)
    result: dict = field(default_factory=dict)


def _drop(ev: Evaluation, reason: str) -> None:
    ev.dropped[reason] = ev.dropped.get(reason, 0) + 1


def _sweeps_for(claim: Claim, sweeps: list[Sweep]) -> list[Sweep]:
    chosen = [s for s in sweeps if not claim.scenario or s.scenario == claim.scenario]
    if claim.scenario and not chosen:
        have = sorted({s.scenario for s in sweeps})
        raise StudyError(f"claim {claim.text!r}: no sweep of scenario {claim.scenario!r}; {have}")
    chosen = [s for s in chosen if any(m in s.methods for m in claim.methods)]
    if not chosen:
        have = sorted({m for s in sweeps for m in s.methods})
        raise StudyError(
            f"claim {claim.text!r}: no sweep ran {list(claim.methods)}; methods: {have}"
        )
    missing = [m for m in claim.methods if not any(m in s.methods for s in chosen)]
    if missing:
        have = sorted({m for s in chosen for m in s.methods})
        raise StudyError(f"claim {claim.text!r}: no sweep ran {missing}; methods: {have}")
    return chosen


def _group_keys(by: list[str] | None, sweeps: list[Sweep]) -> list[str]:
    if by is not None:
        return by
    return ["base.seed"] if any("base.seed" in s.keys for s in sweeps) else []


def evaluate(
    claim: Claim,
    sweeps: list[Sweep],
    by: list[str] | None = None,
    valid_only: bool = False,
    resamples: int = RESAMPLES,
    seed: int = SEED,
    keep_diverged: bool = False,
) -> Evaluation:
    chosen = _sweeps_for(claim, sweeps)
    ev = Evaluation(claim, [s.path for s in chosen])
    groups = _group_keys(by, chosen)
    counted = (*PROPERTIES, "limit_at_start")
    runs = {m: {"runs": 0, **{p: 0 for p in counted}} for m in claim.methods}
    any_metric = False
    for s in chosen:
        for v in s.doc["variants"]:
            ev.considered += 1
            params = v.get("parameters", {})
            where = {"sweep": s.path, "index": v.get("index"), "parameters": params}
            if v.get("status") != "ok":
                _drop(ev, f"variant {v.get('status')} (did not run)")
                continue
            for m in claim.methods:
                if m in v.get("methods", {}):
                    props = run_properties(v["methods"][m]["metrics"])
                    runs[m]["runs"] += 1
                    for p in counted:
                        runs[m][p] += props[p]
                    found = metric_value(v["methods"][m]["metrics"], claim.metric or "-")
                    any_metric = any_metric or found is not None
            missing = [m for m in claim.methods if m not in v.get("methods", {})]
            if missing:
                _drop(ev, f"{', '.join(missing)} not run in this variant")
                continue
            metrics = [v["methods"][m]["metrics"] for m in claim.methods]
            if claim.kind == "fraction":
                ev.rows.append({**where, "holds": run_properties(metrics[0])[claim.prop]})
                continue
            stopped = [m for m, x in zip(claim.methods, metrics, strict=True) if x.get("diverged")]
            if stopped and not keep_diverged:
                _drop(ev, f"{', '.join(stopped)} diverged (the run stopped early)")
                continue
            raw = [metric_value(x, claim.metric) for x in metrics]
            a, b = (number(r) for r in raw)
            if a is None or b is None:
                side = claim.methods[0] if a is None else claim.methods[1]
                _drop(ev, f"{claim.metric} missing or not finite for {side}")
                continue
            if b == 0:
                _drop(ev, f"{claim.metric} of {claim.methods[1]} is 0 (1 - A/B undefined)")
                continue
            valid = [run_properties(x)["valid"] for x in metrics]
            ev.rows.append(
                {
                    **where,
                    "a": a,
                    "b": b,
                    "d": 1.0 - a / b,
                    "holds": a < b if claim.op == "<" else a > b,
                    "valid_a": valid[0],
                    "valid_b": valid[1],
                }
            )
    if claim.kind == "compare" and not any_metric and any(n["runs"] for n in runs.values()):
        raise StudyError(f"claim {claim.text!r}: no run has the metric {claim.metric!r}")

    def summary(rows: list[dict]) -> dict:
        if claim.kind == "fraction":
            k, n = sum(r["holds"] for r in rows), len(rows)
            return {"n": n, "holds": k, "fraction_holds": k / n if n else math.nan,
                    "wilson_95": list(wilson(k, n))}  # fmt: skip
        d = np.array([r["d"] for r in rows], dtype=float)
        holds = np.array([r["holds"] for r in rows], dtype=bool)
        out = describe(d, holds, resamples, seed)
        if rows:
            out["mean_a"] = float(np.mean([r["a"] for r in rows]))
            out["mean_b"] = float(np.mean([r["b"] for r in rows]))
        return out

    result: dict[str, Any] = {"runs": runs, "group_keys": groups}
    if claim.kind == "fraction":
        result["all"] = summary(ev.rows)
        verdict, why = fraction_verdict(result["all"]["holds"], result["all"]["n"])
        used = ev.rows
    else:
        both = [r for r in ev.rows if r["valid_a"] and r["valid_b"]]
        result["all"] = summary(ev.rows)
        result["both_valid"] = summary(both)
        if valid_only:
            for _ in range(len(ev.rows) - len(both)):
                _drop(ev, "a run is invalid (--valid-only)")
        used = both if valid_only else ev.rows
        verdict, why = compare_verdict(result["both_valid" if valid_only else "all"], claim.op)
    result["verdict"], result["why"] = verdict, why
    result["valid_only"] = valid_only and claim.kind == "compare"
    by_group: dict[str, dict] = {}
    for key in groups:
        values: list[Any] = []
        for r in used:
            value = r["parameters"].get(key)
            if value not in values:
                values.append(value)
        by_group[key] = {
            json.dumps(value): summary([r for r in used if r["parameters"].get(key) == value])
            for value in values
        }
    result["by"] = by_group
    result["paired" if claim.kind == "compare" else "counted"] = len(used)
    result["dropped"] = dict(ev.dropped)
    ev.result = result
    return ev


# ---------------------------------------------------------------------------- formatting
def percent(x: float, digits: int = 1) -> str:
    """A fraction as a percentage ("n/a" if missing or not finite)."""
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.{digits}f}%"


def percent_difference(
    x: float,
) -> str:  # a relative difference: torque differences can be a few 0.01%
    return percent(x, 2)
