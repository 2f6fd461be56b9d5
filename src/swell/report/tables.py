"""Summary tables of a scenario run, laid out like Tables 4.2-4.6 of the thesis.

Two renderings of the same numbers: ``console_table`` (a ``rich`` table for the terminal) and
``markdown_tables`` (three Markdown tables for ``report.md``: norm of position error (mm), angle
error (deg), and joint speed limits / QP status / controller step time). Missing or non-finite
values print as ``n/a``; a method whose run diverged is marked ``DIVERGED`` with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from rich import box
from rich.markup import escape
from rich.table import Table

from swell.sim.result import MethodResult, ScenarioResult, Sweep

NA = "n/a"
_ERRORS = (
    ("position_error_mm", "Norm of position error (mm)"),
    ("angle_error_deg", "Angle error (deg)"),
)
_STATS = ("mean", "min", "max", "rms")
_UNITS = {"ms": "ms", "s": "s", "mm": "mm", "m": "m", "deg": "deg", "rad": "rad", "hz": "Hz"}


# ---------------------------------------------------------------- formatting helpers
def _finite(x: Any) -> float | None:
    """``x`` as a float if it is a finite number, else None."""
    if x is None or isinstance(x, bool):
        return None
    try:
        value = float(x)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def fmt_number(x: Any, digits: int = 2) -> str:
    """A number with ``digits`` decimals (three for small values), ``n/a`` if missing or NaN."""
    value = _finite(x)
    if value is None:
        return NA
    if value != 0.0 and abs(value) < 0.1:
        digits = max(digits, 3)
    if abs(value) >= 1000:
        digits = 0
    elif abs(value) >= 100:
        digits = min(digits, 1)
    return f"{value:.{digits}f}"


def fmt_int(x: Any) -> str:
    """An integer count, ``n/a`` if missing."""
    value = _finite(x)
    return NA if value is None else str(int(value))


def fmt_percent(fraction: float | None) -> str:
    """A fraction as a percentage, ``n/a`` if missing: whole percents (0.63 -> ``63%``), and
    one or two decimals within 10% of +-100% (0.9963 -> ``99.6%``, 0.99963 -> ``99.96%``), where
    whole percents would round methods that differ several-fold in error to one "100%"."""
    value = _finite(fraction)
    if value is None:
        return NA
    percent = 100.0 * value
    gap = abs(100.0 - abs(percent))
    digits = 0 if gap >= 10.0 else (1 if gap >= 1.0 else 2)
    return f"{percent:.{digits}f}%"


def axis_label(parameter: str) -> str:
    """``latency_ms`` -> ``latency (ms)``; a parameter without a unit suffix keeps its words."""
    words = parameter.split("_")
    if len(words) > 1 and words[-1].lower() in _UNITS:
        return f"{' '.join(words[:-1])} ({_UNITS[words[-1].lower()]})"
    return " ".join(words)


def is_diverged(method: MethodResult) -> bool:
    """True if the method's run diverged (from its metrics or its log)."""
    return bool(method.metrics.get("diverged", False) or method.log.diverged)


def is_invalid(method: MethodResult) -> bool:
    """True if the run is not a fair comparison: it diverged, or a joint reached or passed a
    position limit (``metrics["valid"]``)."""
    return not method.metrics.get("valid", True) or is_diverged(method)


def status_tag(method: MethodResult) -> str:
    """``DIVERGED``, ``INVALID`` (a joint at or past a limit) or "" for a valid run."""
    if is_diverged(method):
        return "DIVERGED"
    return "INVALID" if is_invalid(method) else ""


def divergence_reason(method: MethodResult) -> str:
    """Why the method's run was stopped (empty if it did not diverge)."""
    if not is_diverged(method):
        return ""
    return str(method.metrics.get("divergence") or method.log.divergence or "reason not recorded")


def display_name(method: MethodResult) -> str:
    """``name`` plus the human-readable label when there is one: ``peec_L10 — PEEC (L = 10)``;
    ``INVALID`` after it when a joint reached or passed a limit (diverged runs are marked
    where they are shown)."""
    name = method.name
    if method.label and method.label != method.name:
        name = f"{method.name} — {method.label}"
    if is_invalid(method) and not is_diverged(method):
        name += " INVALID"
    return name


def improvement_text(result: ScenarioResult, name: str, metric: str) -> str:
    """Mean improvement of ``name`` over the baseline for ``metric`` as shown in the tables.

    Empty for the baseline itself, ``DIVERGED`` for a diverged method (its truncated run is not
    comparable), ``n/a`` when there is no usable baseline (missing, diverged or zero error).
    """
    method = result.methods[name]
    baseline = result.baseline_for(name)
    if name == baseline:
        return "baseline"
    if is_diverged(method):
        return "DIVERGED"
    base = result.methods.get(baseline)
    if base is None or is_diverged(base):
        return NA
    return fmt_percent(result.improvement(name, metric))


def _stat(method: MethodResult, metric: str, stat: str) -> Any:
    return (method.metrics.get(metric) or {}).get(stat)


def markdown_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]], align: str = "") -> str:
    """A GitHub-flavoured Markdown table; first column left-aligned, the rest right-aligned."""
    seps = [":---"] + ["---:"] * (len(header) - 1)
    if align:
        seps = [{"l": ":---", "r": "---:", "c": ":---:"}[a] for a in align]
    lines = [markdown_row(header), markdown_row(seps)]
    lines += [markdown_row(r) for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------- console (rich)
def _rich_table(title: str) -> Table:
    return Table(
        title=title,
        title_justify="left",
        title_style="bold",
        header_style="bold",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )


def _method_cell(method: MethodResult) -> str:
    tag = status_tag(method)
    return escape(method.name) + (f" [bold]{escape(tag)}[/bold]" if tag else "")


def console_table(result: ScenarioResult) -> Table:
    """The run summary for the terminal, laid out like Tables 4.2 and 4.3.

    A grid of three stacked tables, each one row per method: the norm of the position error (mm)
    and the angle error (deg) with mean, min, max, rms and the mean improvement against
    ``result.baseline``; then the largest commanded joint speed over its limit, ticks over a
    limit, QP failures / solves and the controller step time p50/p99 (us). Diverged methods are
    shown in red as ``DIVERGED`` with the reason (no improvement is claimed for a truncated run).
    Each part fits an 80-column terminal.
    """
    outer = Table.grid(padding=(0, 0, 1, 0))
    outer.title = escape(f"{result.scenario}: results (improvements against {result.baseline})")
    outer.title_justify = "left"
    outer.title_style = "bold"
    outer.add_column()
    for metric, title in _ERRORS:
        table = _rich_table(title)
        table.add_column("method", no_wrap=True)
        for stat in _STATS:
            table.add_column(stat, justify="right", no_wrap=True)
        table.add_column("mean impr.", justify="right", no_wrap=True)
        for name, method in result.methods.items():
            cells = [_method_cell(method)]
            cells += [fmt_number(_stat(method, metric, s)) for s in _STATS]
            impr = improvement_text(result, name, metric)
            cells.append("-" if impr == "baseline" else impr)
            table.add_row(*cells, style="red" if is_diverged(method) else None)
        outer.add_row(table)

    limits = _rich_table("Joint speed limits, QP and controller step time")
    limits.add_column("method", no_wrap=True)
    headers = ("max\n|qd|/limit", "ticks\nover", "QP fail\n/solves", "step p50\n(us)", "p99\n(us)")
    for header in headers:
        limits.add_column(header, justify="right", no_wrap=True)
    reasons = []
    for name, method in result.methods.items():
        m = method.metrics
        step = m.get("step_time_us") or {}
        limits.add_row(
            _method_cell(method),
            fmt_number(m.get("max_joint_speed_ratio")),
            fmt_int(m.get("joint_speed_violations")),
            f"{fmt_int(m.get('qp_failures'))}/{fmt_int(m.get('qp_solves'))}",
            fmt_number(step.get("p50"), 0),
            fmt_number(step.get("p99"), 0),
            style="red" if is_diverged(method) else None,
        )
        if is_diverged(method):
            reasons.append(f"[red]{escape(f'DIVERGED {name}: {divergence_reason(method)}')}[/red]")
    outer.add_row(limits)
    notes = reasons + [
        "[dim]impr. = reduction of the mean against the baseline; |qd|/limit = largest commanded "
        "joint speed over its limit; ticks over = control ticks with any joint above it[/dim]"
    ]
    outer.add_row("\n".join(notes))
    return outer


# ---------------------------------------------------------------- Markdown
def error_table_markdown(result: ScenarioResult, metric: str) -> str:
    """One error table (Table 4.2 layout): mean, min, max, rms and mean improvement."""
    rows = []
    for name, method in result.methods.items():
        cells = [display_name(method)]
        cells += [fmt_number(_stat(method, metric, s)) for s in _STATS]
        cells.append(improvement_text(result, name, metric))
        rows.append(cells)
    return markdown_table(["method", "mean", "min", "max", "rms", "mean improvement"], rows)


def limits_table_markdown(result: ScenarioResult) -> str:
    """Joint speed use, QP status, controller step time and run status per method.

    A forecast-rejections column (broken forecasts PEEC replaced by the measured pose) is added
    when any method reports one.
    """
    rejections = any("forecast_rejections" in m.metrics for m in result.methods.values())
    rows = []
    for method in result.methods.values():
        m = method.metrics
        step = m.get("step_time_us") or {}
        status = f"DIVERGED: {divergence_reason(method)}" if is_diverged(method) else "ok"
        row = [
            display_name(method),
            fmt_number(m.get("max_joint_speed_ratio")),
            fmt_int(m.get("joint_speed_violations")),
            fmt_int(m.get("saturated_ticks")),
            fmt_int(m.get("qp_failures")),
            fmt_int(m.get("qp_solves")),
        ]
        if rejections:
            row.append(fmt_int(m.get("forecast_rejections")))
        row += [fmt_number(step.get("p50"), 0), fmt_number(step.get("p99"), 0), status]
        rows.append(row)
    header = [
        "method",
        "max joint speed / limit",
        "ticks over limit",
        "saturated ticks",
        "QP failures",
        "QP solves",
    ]
    if rejections:
        header.append("forecast rejections")
    header += ["step p50 (us)", "step p99 (us)", "status"]
    return markdown_table(header, rows, align="l" + "r" * (len(header) - 2) + "l")


def markdown_tables(result: ScenarioResult) -> str:
    """The summary as Markdown: position error, angle error (like Tables 4.2/4.3), and limits.

    Improvements are reductions of the mean against ``result.baseline``.
    """
    parts = []
    for metric, title in _ERRORS:
        parts.append(f"**{title}**\n\n{error_table_markdown(result, metric)}")
    parts.append(
        "**Joint speed limits, QP and controller step time**\n\n"
        f"{limits_table_markdown(result)}\n\n"
        "Joint speed / limit is the largest |commanded qd_i| / qd_max_i over the run; ticks over "
        "limit counts control ticks with any commanded joint speed above its limit."
    )
    return "\n\n".join(parts)


def _sweep_value(sweep: Sweep, method: str, condition: str, i: int) -> float | None:
    """The mean error at ``sweep.values[i]``; None if missing, NaN or diverged there."""
    if any(_same(sweep.values[i], d) for d in sweep.diverged.get(method, {}).get(condition, [])):
        return None
    series = sweep.series[method][condition]
    return _finite(series[i]) if i < len(series) else None


def sweep_table_markdown(sweep: Sweep) -> str:
    """Mean position error (mm) per sweep value (rows) and method/condition (columns).

    With two or more methods, a second table gives each method's reduction of the mean error
    against the first method under the same condition and at the same value (e.g. PEEC against
    the best-tuned PID with feedforward at each latency, without and with noise).
    """
    columns = [(m, c) for m, conds in sweep.series.items() for c in conds]
    label = axis_label(sweep.parameter)

    def column(m: str, c: str) -> str:
        return f"{m} ({c})" if c else m

    def value_cell(value: float) -> str:
        return fmt_number(value, 0 if float(value).is_integer() else 2)

    rows = []
    for i, value in enumerate(sweep.values):
        cells = [value_cell(value)]
        for m, c in columns:
            diverged = sweep.diverged.get(m, {}).get(c, [])
            if any(_same(value, d) for d in diverged):
                cells.append("DIVERGED")
            else:
                cells.append(fmt_number(_sweep_value(sweep, m, c, i)))
        rows.append(cells)
    text = markdown_table([label] + [column(m, c) for m, c in columns], rows)

    methods = list(sweep.series)
    if len(methods) < 2:
        return text
    reference = methods[0]
    others = [(m, c) for m, c in columns if m != reference and c in sweep.series[reference]]
    if not others:
        return text
    rows = []
    for i, value in enumerate(sweep.values):
        cells = [value_cell(value)]
        for m, c in others:
            base, mine = _sweep_value(sweep, reference, c, i), _sweep_value(sweep, m, c, i)
            ok = base is not None and mine is not None and base > 0
            cells.append(fmt_percent(1.0 - mine / base) if ok else NA)
        rows.append(cells)
    header = [label] + [column(m, c) for m, c in others]
    text += (
        f"\n\nReduction of the mean position error against `{reference}` under the same "
        f"condition and {label} (n/a where either run diverged):\n\n" + markdown_table(header, rows)
    )
    return text


def _same(a: Any, b: Any) -> bool:
    fa, fb = _finite(a), _finite(b)
    return fa is not None and fb is not None and math.isclose(fa, fb, rel_tol=1e-9, abs_tol=1e-9)
