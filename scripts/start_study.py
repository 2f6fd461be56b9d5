"""How robust is a thesis claim to the start configuration (and the sea state)? Read sweeps.

Reads one or more ``sweep.json`` files (``swell sweep ... --out DIR``; a variant per start
``initial.seed`` and, say, sea state ``base.seed``) and, for each claim, writes the distribution
over the variants to Markdown and JSON.

A claim is ``[LABEL:] BODY``, BODY one of

- ``A < B on METRIC [in SCENARIO]``: the thesis says method A's METRIC (a dotted metric path,
  ``sum_abs_torque_Nm.mean``) is lower than method B's (lower is better); ``A > B``: higher.
  Per variant where both runs exist, the relative difference d = 1 - A/B (> 0: A lower); its
  mean, median, 95% interval (2.5-97.5 percentiles), a seeded bootstrap 95% CI of the mean, and
  the fraction of variants where the ordering holds (A < B strictly; A > B for ``>``).
- ``fraction PROPERTY of M [in SCENARIO]``: the thesis says method M's runs have PROPERTY, one
  of ``valid`` (no joint reached or passed a limit, no divergence), ``invalid``, ``diverged``,
  ``torque_violations`` (a torque limit exceeded on some tick), ``no_torque_violations``; the
  fraction of variants where it does, with a Wilson 95% interval.

``in SCENARIO`` restricts the claim to the sweeps of that scenario; otherwise a claim uses every
sweep holding one of its methods. Only variants that ran (status ok) with both methods, neither
run diverged (a diverged run stops early: its mean covers another time span; ``--keep-diverged``
pairs them anyway), a finite metric and B != 0 are paired; the others are counted by reason.
For every claim, the fraction of runs of each method that are invalid, diverged, exceeded a
torque limit or were at a joint limit from t = 0 (the start itself) is listed, and the results
are broken down by ``--by KEY`` (default: ``base.seed`` when a sweep varies it).

Verdicts (stated in the output): a comparison "holds" if the ordering holds on >= 90% of the
paired variants and the bootstrap CI of the mean of d excludes 0 on the thesis's side, "holds from
some starts (X%)" if it holds on 10-90% (or on >= 90% while the CI does not exclude 0), "does not
hold" below 10%; a fraction claim "holds" at >= 90%, "holds from some starts (X%)" at 10-90%,
"does not hold" below 10%. With ``--valid-only`` the comparison pairs only variants where both
runs are valid (otherwise both the all-runs and the both-valid rows are shown and the verdict uses
all runs, as the thesis's simulations did not stop at joint limits).

    python scripts/start_study.py --sweep runs/hl/sweep.json \\
        --claim "EJTM below WLN: ejtm < wln_g05 on sum_abs_torque_Nm.mean" \\
        --claim "wln_g05 crosses a joint limit: fraction invalid of wln_g05" \\
        --claim "ejtm keeps limits: fraction valid of ejtm" --out runs/hl/claims.md

Writes FILE.md and FILE.json (``--json`` to put it elsewhere). Exit status 2 for a usage error
(a claim that does not parse, a method or metric no sweep has).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from swell.report.sweep import metric_value

HOLDS, SOME = 0.9, 0.1  # verdict thresholds on the fraction of variants
RESAMPLES, SEED = 2000, 0  # bootstrap of the mean
SMALL_N, SMALL = 10, " (fewer than 10 variants: indicative only)"
AT_START_S = 0.01  # a first joint-limit tick this early: the start itself is at a limit
PROPERTIES = ("valid", "invalid", "diverged", "torque_violations", "no_torque_violations")
RULES = (
    "Verdict rules: a comparison **holds** if the thesis's ordering holds on >= 90% of the paired "
    "variants and the bootstrap 95% CI of the mean relative difference excludes 0 on the "
    "thesis's side; it **holds from some starts (X%)** if the ordering holds on 10-90% of them "
    "(or on >= 90% while the CI does not exclude 0); it **does not hold** below 10%. A fraction "
    "claim holds at >= 90% of the variants, holds from some starts at 10-90%, does not hold below "
    "10%. Relative difference d = 1 - A/B per variant (> 0: A lower than B)."
)


class StudyError(ValueError):
    """A usage error: a claim that does not parse, a method or metric no sweep has."""


# ---------------------------------------------------------------------------- claims
_NAME = r"[A-Za-z0-9_][A-Za-z0-9_\-@+.]*"
_COMPARE = re.compile(
    rf"^(?P<a>{_NAME})\s*(?P<op><|>)\s*(?P<b>{_NAME})\s+on\s+(?P<metric>[A-Za-z0-9_.]+)"
    rf"(?:\s+in\s+(?P<scenario>{_NAME}))?$"
)
_FRACTION = re.compile(
    rf"^fraction\s+(?P<prop>[a-z_]+)\s+of\s+(?P<m>{_NAME})(?:\s+in\s+(?P<scenario>{_NAME}))?$"
)


@dataclass
class Claim:
    label: str
    text: str  # the body as given
    kind: str  # "compare" or "fraction"
    methods: tuple[str, ...]  # (A, B) or (M,)
    metric: str = ""
    op: str = "<"
    prop: str = ""
    scenario: str = ""


def parse_claim(text: str) -> Claim:
    """``[LABEL:] A < B on METRIC [in SCENARIO]`` or ``[LABEL:] fraction PROP of M [in S]``."""
    raw = " ".join(text.split())
    label, body = "", raw
    if ":" in raw:
        head, _, tail = raw.rpartition(":")
        if _COMPARE.match(tail.strip()) or _FRACTION.match(tail.strip()):
            label, body = head.strip(), tail.strip()
    if m := _COMPARE.match(body):
        if m["a"] == m["b"]:
            raise StudyError(f"claim {text!r}: compares {m['a']!r} with itself")
        return Claim(
            label or body,
            body,
            "compare",
            (m["a"], m["b"]),
            metric=m["metric"],
            op=m["op"],
            scenario=m["scenario"] or "",
        )
    if m := _FRACTION.match(body):
        if m["prop"] not in PROPERTIES:
            raise StudyError(f"claim {text!r}: property {m['prop']!r} is not one of {PROPERTIES}")
        return Claim(
            label or body, body, "fraction", (m["m"],), prop=m["prop"], scenario=m["scenario"] or ""
        )
    raise StudyError(
        f"cannot read claim {text!r}: expected '[LABEL:] A < B on METRIC [in SCENARIO]' "
        "(or A > B) or '[LABEL:] fraction PROPERTY of METHOD [in SCENARIO]' with PROPERTY one of "
        f"{', '.join(PROPERTIES)}"
    )


# ---------------------------------------------------------------------------- sweeps
@dataclass
class Sweep:
    path: str
    doc: dict

    @property
    def scenario(self) -> str:
        return str(self.doc.get("scenario", ""))

    @property
    def methods(self) -> list[str]:
        seen: list[str] = []
        for v in self.doc.get("variants", []):
            seen += [m for m in v.get("methods", {}) if m not in seen]
        return seen

    @property
    def keys(self) -> list[str]:
        return [p["key"] for p in self.doc.get("parameters", [])]


def load_sweep(path: str | Path) -> Sweep:
    path = Path(path)
    if path.is_dir():
        path = path / "sweep.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise StudyError(f"cannot read sweep {path}: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("variants"), list):
        raise StudyError(f"{path} is not a sweep.json (no 'variants' list)")
    return Sweep(str(path), doc)


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def run_properties(metrics: dict) -> dict[str, bool]:
    diverged = bool(metrics.get("diverged", False))
    valid = bool(metrics.get("valid", not diverged))
    torque = (_number(metrics.get("torque_limit_violations")) or 0.0) > 0
    first = _number(metrics.get("first_joint_limit_s"))
    return {
        "limit_at_start": first is not None and first <= AT_START_S,
        "valid": valid,
        "invalid": not valid,
        "diverged": diverged,
        "torque_violations": torque,
        "no_torque_violations": not torque,
    }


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
    ci = f"bootstrap 95% CI of the mean d [{_d(lo)}, {_d(hi)}]"
    ci += " excludes 0" if excludes else " does not exclude 0 on the thesis's side"
    why = f"ordering holds on {_pct(frac)} of {stats['n']} paired variants; {ci}"
    why += SMALL if stats["n"] < SMALL_N else ""
    if frac >= HOLDS and excludes:
        return "holds", why
    if frac >= SOME:
        return f"holds from some starts ({_pct(frac)})", why
    return "does not hold", why


def fraction_verdict(k: int, n: int) -> tuple[str, str]:
    if n == 0:
        return "no data", "no runs"
    frac = k / n
    lo, hi = wilson(k, n)
    why = f"{k} of {n} variants ({_pct(frac)}; Wilson 95% [{_pct(lo)}, {_pct(hi)}])"
    why += SMALL if n < SMALL_N else ""
    if frac >= HOLDS:
        return "holds", why
    if frac >= SOME:
        return f"holds from some starts ({_pct(frac)})", why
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
            a, b = (_number(r) for r in raw)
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


# ---------------------------------------------------------------------------- output
def _pct(x: float, digits: int = 1) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.{digits}f}%"


def _d(x: float) -> str:  # a relative difference: torque differences can be a few 0.01%
    return _pct(x, 2)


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
        _d(s["mean"]),
        f"[{_d(lo)}, {_d(hi)}]",
        f"[{_d(clo)}, {_d(chi)}]",
        f"{s['holds']} ({_pct(s['fraction_holds'])})",
    ]


def _fraction_row(name: str, s: dict) -> list[str]:
    lo, hi = s.get("wilson_95", (math.nan, math.nan))
    return [name, str(s["n"]), f"{s['holds']} ({_pct(s['fraction_holds'])})",
            f"[{_pct(lo)}, {_pct(hi)}]"]  # fmt: skip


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
        rows.append([m, str(k)] + [f"{n[p]} ({_pct(n[p] / k if k else math.nan)})" for p in shown])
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


def _jsonable(value: Any) -> Any:
    return json.loads(json.dumps(value), parse_constant=lambda _: None)


def read_claims_file(path: Path) -> list[str]:
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    return [ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--sweep", action="append", required=True, help="sweep.json (or its folder)"
    )
    parser.add_argument("--claim", action="append", default=[], help="a claim (see the docstring)")
    parser.add_argument(
        "--claims", type=Path, action="append", default=[], help="file of claims, one a line"
    )
    parser.add_argument("--out", type=Path, required=True, help="Markdown file to write")
    parser.add_argument("--json", type=Path, help="JSON file (default: --out with .json)")
    parser.add_argument("--by", action="append", help="break down by this parameter key")
    parser.add_argument("--valid-only", action="store_true", help="pair only valid runs")
    parser.add_argument(
        "--keep-diverged", action="store_true", help="pair diverged (stopped early) runs too"
    )
    parser.add_argument("--resamples", type=int, default=RESAMPLES)
    parser.add_argument("--seed", type=int, default=SEED, help="bootstrap seed")
    args = parser.parse_args(argv)
    try:
        texts = list(args.claim) + [t for f in args.claims for t in read_claims_file(f)]
        if not texts:
            raise StudyError("give at least one --claim (or --claims FILE)")
        if args.resamples < 100:
            raise StudyError(f"--resamples must be >= 100, got {args.resamples}")
        claims = [parse_claim(t) for t in texts]
        sweeps = [load_sweep(p) for p in args.sweep]
        evaluations = [
            evaluate(
                c, sweeps, args.by, args.valid_only, args.resamples, args.seed, args.keep_diverged
            )
            for c in claims
        ]
    except (StudyError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    settings = {
        "resamples": args.resamples,
        "seed": args.seed,
        "valid_only": args.valid_only,
        "keep_diverged": args.keep_diverged,
    }
    md = study_markdown(evaluations, sweeps)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(md, encoding="utf-8")
    json_path = args.json or args.out.with_suffix(".json")
    doc = _jsonable(study_document(evaluations, sweeps, settings))
    json_path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    for ev in evaluations:
        print(f"{ev.claim.label}: {ev.result['verdict']} ({ev.result['why']})")
    print(f"wrote {args.out} and {json_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
