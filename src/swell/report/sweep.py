"""The files of a parameter sweep (``swell.sim.sweep.run_sweep``): tables, JSON and a plot.

``write_sweep(result, out_dir, metric)`` writes

- ``sweep.csv`` and ``sweep.md``: one row per variant x method, and one per failed variant, with
  the parameter values, the main metrics (``COLUMNS``, and ``TORQUE_COLUMNS`` when a torque-level
  method ran), whether the run diverged and the error;
- ``sweep.json``: the sweep's settings (with the ``--methods`` kept, ``methods``, null for all,
  and what that changed, ``method_notes``) and every metric of every variant
  (``sweep_document``), with the chosen metric;
- ``sweep_METRIC.png``: the chosen metric against the first parameter, one line per method.

``sweep_console_table`` is the chosen metric per variant and method for the terminal. The
metric is checked (``check_metric``) before a sweep runs, so a typo costs nothing; by default it
is the mean position error, or the mean sum of |joint torque| when a torque-level method runs.
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from rich.markup import escape
from rich.table import Table

from swell.errors import SweepError
from swell.report.plotting import COLORS, STYLES, save_figure
from swell.report.tables import fmt_number, markdown_table
from swell.sim.scenario import TORQUE_CONTROLLERS
from swell.sim.sweep import SweepResult, VariantResult

DEFAULT_METRIC = "position_error_mm.mean"
DEFAULT_TORQUE_METRIC = "sum_abs_torque_Nm.mean"

# Top-level metric names of ``swell.sim.metrics.run_metrics`` (velocity and torque level), to
# check ``--metric`` before a sweep runs (a test checks this against real metrics).
KNOWN_METRICS = (
    "position_error_mm",
    "angle_error_deg",
    "max_joint_speed_ratio",
    "joint_speed_violations",
    "qp_failures",
    "qp_solves",
    "forecast_rejections",
    "step_time_us",
    "saturated_ticks",
    "position_limit_hits",
    "diverged",
    "valid",
    "invalid_reason",
    "torque_roughness_Nm",
    "first_joint_limit_s",
    "first_joint_limit_joint",
    "sum_abs_torque_Nm",
    "max_torque_ratio",
    "torque_limit_violations",
    "controller_torque_clips",
    "plant_torque_clips",
    "joint_limit_violations",
    "max_joint_speed_ratio_actual",
    "joint_speed_violations_actual",
)
STAT_NAMES = ("mean", "min", "max", "rms", "p50", "p99")


# The table columns: (metric path, header); the torque ones only when a torque method ran.
COLUMNS = (
    ("position_error_mm.mean", "pos. error mean (mm)"),
    ("position_error_mm.max", "pos. error max (mm)"),
    ("angle_error_deg.mean", "angle mean (deg)"),
    ("max_joint_speed_ratio", "max qd/limit (commanded)"),
)
TORQUE_COLUMNS = (
    ("max_joint_speed_ratio_actual", "max qd/limit (simulated)"),
    ("sum_abs_torque_Nm.mean", "mean sum |tau| (N m)"),
    ("torque_limit_violations", "torque limit ticks"),
)


def metric_value(metrics: dict, path: str) -> Any:
    """The value at the dotted ``path`` (``position_error_mm.mean``) of a metrics dict, or
    None where it is missing."""
    node: Any = metrics
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def check_metric(path: str) -> None:
    """``SweepError`` unless ``path`` names a scalar metric of ``run_metrics``."""
    head, _, stat = path.partition(".")
    if head not in KNOWN_METRICS or (stat and stat not in STAT_NAMES) or "." in stat:
        raise SweepError(
            f"unknown metric {path!r}; e.g. {DEFAULT_METRIC!r}, {DEFAULT_TORQUE_METRIC!r}, "
            f"'max_joint_speed_ratio'; metrics: {list(KNOWN_METRICS)} (statistics with "
            f".mean/.min/.max/.rms, step_time_us with .p50/.p99)"
        )


def torque_scenario(data: dict) -> bool:
    """True if any method of the TOML ``data`` is torque-level (its default metric is torque)."""
    return any(
        isinstance(m, dict) and m.get("controller") in TORQUE_CONTROLLERS
        for m in data.get("methods", [])
    )


def scenario_metric(data: dict) -> str:
    """The default metric of a sweep of the scenario TOML ``data``, known before it runs."""
    return DEFAULT_TORQUE_METRIC if torque_scenario(data) else DEFAULT_METRIC


def default_metric(result: SweepResult) -> str:
    """The default metric of a sweep that ran: torque if a torque-level method ran."""
    return DEFAULT_TORQUE_METRIC if result.torque_level else DEFAULT_METRIC


def format_cell(value: Any) -> str:
    """A table cell: ``n/a`` for a missing value, ``yes``/``no``, integers as they are, floats
    with three decimals (``fmt_number``)."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return fmt_number(value, 3)
    return str(value)


def sweep_columns(result: SweepResult) -> list[tuple[str, str]]:
    """The (metric path, header) columns of the sweep's tables."""
    return list(COLUMNS) + (list(TORQUE_COLUMNS) if result.torque_level else [])


def sweep_rows(result: SweepResult) -> list[dict[str, Any]]:
    """One row per variant x method (and one per failed variant): the parameter values,
    ``method``, ``status``, the metrics of ``sweep_columns``, ``diverged`` and ``error``."""
    metrics = [path for path, _ in sweep_columns(result)]
    out = []
    for v in result.variants:
        base = {p.key: v.params[p.key] for p in result.parameters}
        if v.status != "ok":
            row = {**base, "method": "", "status": v.status}
            row.update({path: None for path in metrics})
            out.append({**row, "diverged": None, "valid": None, "error": v.error})
            continue
        for name, m in v.methods.items():
            row = {**base, "method": name, "status": "ok"}
            row.update({path: metric_value(m["metrics"], path) for path in metrics})
            diverged = bool(m["metrics"].get("diverged", False))
            reason = m["metrics"].get("divergence", "") if diverged else ""
            valid = bool(m["metrics"].get("valid", not diverged))
            reason = reason or ("" if valid else m["metrics"].get("invalid_reason", ""))
            out.append({**row, "diverged": diverged, "valid": valid, "error": reason or ""})
    return out


# ---------------------------------------------------------------- tables
def sweep_markdown(result: SweepResult, plot: Path | None = None) -> str:
    """``sweep.md``: settings, one table row per variant x method, the failures."""
    keys = [p.key for p in result.parameters]
    columns = sweep_columns(result)
    header = [*keys, "method", *[h for _, h in columns], "run"]
    rows = []
    for row in sweep_rows(result):
        if row["status"] != "ok":
            continue
        cells = [str(row[k]) for k in keys] + [row["method"]]
        cells += [format_cell(row[path]) for path, _ in columns]
        cells.append("DIVERGED" if row["diverged"] else "ok" if row["valid"] else "INVALID")
        rows.append(cells)
    params = "; ".join(f"`{p.key}` = {', '.join(map(repr, p.values))}" for p in result.parameters)
    runner = result.runner
    lines = [
        f"# Sweep: {result.scenario}",
        "",
        f"- scenario: `{result.source}`",
        f"- parameters ({result.mode}): {params}",
        f"- variants: {len(result.variants)}, failed: {len(result.failures)}",
    ]
    if result.methods is not None:
        lines.append(f"- methods (--methods): {', '.join(result.methods)}")
        lines += [f"  - {note}" for note in result.method_notes]
    if result.duration is not None:
        lines.append(f"- duration: shortened to {result.duration:g} s")
    if runner:
        lines.append(
            f"- ran on: {runner.get('scheduler')}, {runner.get('workers')} worker(s), "
            f"{runner.get('wall_time_s', float('nan')):.1f} s wall time"
        )
    align = "l" * (len(keys) + 1) + "r" * (len(header) - 1 - len(keys))
    lines += ["", markdown_table(header, rows, align)]
    lines += [
        "",
        "max qd/limit (commanded) is the largest commanded joint speed over its limit; for "
        "torque-level methods the simulated one is in its own column (torque control does not "
        "bound joint speed).",
    ]
    if result.failures:
        lines += ["", "## Failed variants", ""]
        lines += [f"- {v.describe()} ({v.status}): {v.error}" for v in result.failures]
    if plot is not None:
        lines += ["", "## Figure", "", f"![{plot.stem}]({plot.name})"]
    return "\n".join(lines) + "\n"


def variant_document(variant: VariantResult) -> dict:
    """One variant in ``sweep.json``: parameters, status, error, baseline, notes, metrics."""
    return {
        "index": variant.index,
        "parameters": dict(variant.params),
        "status": variant.status,
        "error": variant.error,
        "baseline": variant.baseline,
        "notes": list(variant.notes),
        "elapsed_s": variant.elapsed_s,
        "methods": variant.methods,
    }


def sweep_document(result: SweepResult, metric: str) -> dict:
    """The ``sweep.json`` content: settings, the chosen metric and every variant's metrics."""
    return {
        "scenario": result.scenario,
        "source": result.source,
        "mode": result.mode,
        "duration": result.duration,
        "parameters": [{"key": p.key, "values": list(p.values)} for p in result.parameters],
        "runner": dict(result.runner),
        "failures": len(result.failures),
        "methods": None if result.methods is None else list(result.methods),
        "method_notes": list(result.method_notes),
        "variants": [variant_document(v) for v in result.variants],
        "metric": metric,
    }


def write_sweep_json(result: SweepResult, metric: str, path: Path) -> Path:
    """``sweep.json``: ``sweep_document``; a non-finite number (JSON has none) is written null."""
    text = json.dumps(sweep_document(result, metric))
    plain = json.loads(text, parse_constant=lambda _: None)  # NaN, Infinity -> None
    path = Path(path)
    path.write_text(json.dumps(plain, indent=2) + "\n", encoding="utf-8")
    return path


def _csv_cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, list | dict):
        return json.dumps(value)
    return value


def write_sweep_csv(result: SweepResult, path: Path) -> Path:
    """``sweep.csv``: the rows of ``sweep_rows`` (missing and non-finite values empty)."""
    path = Path(path)
    fields = [p.key for p in result.parameters] + ["method", "status"]
    fields += [metric for metric, _ in sweep_columns(result)] + ["diverged", "error"]
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for row in sweep_rows(result):
            writer.writerow({k: _csv_cell(row[k]) for k in fields})
    return path


def sweep_console_table(result: SweepResult, metric: str) -> Table:
    """``metric`` per variant (rows) and method (columns) for the terminal; a variant that did
    not run shows its status, a diverged run ``DIVERGED``."""
    keys = [p.key for p in result.parameters]
    table = Table(title=escape(f"{result.scenario}: {metric}"), title_justify="left")
    for key in keys:
        table.add_column(escape(key))
    methods: list[str] = []
    for v in result.variants:
        methods += [m for m in v.methods if m not in methods]
    for m in methods:
        table.add_column(escape(m), justify="right")
    for v in result.variants:
        cells = [str(v.params[k]) for k in keys]
        for m in methods:
            entry = v.methods.get(m)
            if v.status != "ok":
                cells.append(v.status.upper())
            elif entry is None:
                cells.append("-")
            else:
                value = format_cell(metric_value(entry["metrics"], metric))
                metrics = entry["metrics"]
                tag = " DIVERGED" if metrics.get("diverged") else ""
                tag = tag or ("" if metrics.get("valid", True) else " INVALID")
                cells.append(value + tag)
        table.add_row(*(escape(c) for c in cells))
    return table


# ---------------------------------------------------------------- plot
def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def plot_sweep(result: SweepResult, metric: str, path: Path) -> Path:
    """``metric`` against the first parameter: one line per method (and per combination of the
    other parameters, in grid mode); diverged points marked with a red X, failed ones absent."""
    first = result.parameters[0]
    others = [p.key for p in result.parameters[1:]] if result.mode == "grid" else []
    values = list(first.values)
    numeric = all(_is_number(v) for v in values)
    x_of = {repr(v): (float(v) if numeric else float(i)) for i, v in enumerate(values)}
    lines: dict[tuple[str, tuple], dict[float, tuple[float, bool]]] = {}
    methods: list[str] = []
    for v in result.variants:
        for name, m in v.methods.items():
            if name not in methods:
                methods.append(name)
            y = metric_value(m["metrics"], metric)
            y = float(y) if _is_number(y) else float("nan")
            other = tuple((k, repr(v.params[k])) for k in others)  # hashable
            diverged = bool(m["metrics"].get("diverged", False))
            lines.setdefault((name, other), {})[x_of[repr(v.params[first.key])]] = (y, diverged)
    combos: list[tuple] = []
    for _, other in lines:
        if other not in combos:
            combos.append(other)
    fig = Figure(figsize=(8, 5))
    fig.subplots_adjust(left=0.11, right=0.97, top=0.9, bottom=0.12)
    ax = fig.subplots()
    any_diverged = False
    for (name, other), points in lines.items():
        xs = sorted(points)
        ys = np.array([points[x][0] for x in xs])
        color = COLORS[methods.index(name) % len(COLORS)]
        style = STYLES[combos.index(other) % len(STYLES)]
        label = name + ("" if not other else " (" + ", ".join(f"{k}={v}" for k, v in other) + ")")
        ax.plot(xs, ys, style, marker="o", ms=4, color=color, label=label)
        bad = [x for x in xs if points[x][1]]
        if bad:
            any_diverged = True
            ax.plot(bad, [points[x][0] for x in bad], "x", color="red", ms=9, mew=2.2)
    if any_diverged:
        ax.plot([], [], "x", color="red", ms=9, mew=2.2, label="diverged")
    finite = [y for pts in lines.values() for y, _ in pts.values() if math.isfinite(y) and y > 0]
    if finite and max(finite) / min(finite) > 20.0:  # methods orders of magnitude apart
        ax.set_yscale("log")
    if not numeric:
        ax.set_xticks([x_of[repr(v)] for v in values], [str(v) for v in values])
    ax.set_xlabel(first.key)
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)
    if lines:
        ax.legend(fontsize="small", loc="best")
    fails = len(result.failures)
    note = f" ({fails} variant(s) failed, not shown)" if fails else ""
    fig.suptitle(f"{result.scenario}: {metric} against {first.key}{note}", fontsize="medium")
    return save_figure(fig, path)


# ---------------------------------------------------------------- all files
def write_sweep(result: SweepResult, out_dir: Path, metric: str | None = None) -> dict[str, Path]:
    """``sweep.csv``, ``sweep.md``, ``sweep.json`` and ``sweep_METRIC.png`` in ``out_dir``.

    ``metric`` (default ``default_metric(result)``) is plotted; ``SweepError`` if it is not a
    metric a run produces (``check_metric``).
    """
    metric = metric or default_metric(result)
    check_metric(metric)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = write_sweep_csv(result, out_dir / "sweep.csv")
    json_path = write_sweep_json(result, metric, out_dir / "sweep.json")
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", metric)
    plot = plot_sweep(result, metric, out_dir / f"sweep_{safe}.png")
    md_path = out_dir / "sweep.md"
    md_path.write_text(sweep_markdown(result, plot), encoding="utf-8")
    return {"csv": csv_path, "markdown": md_path, "json": json_path, "plot": plot}
