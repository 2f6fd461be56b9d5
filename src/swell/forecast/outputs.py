"""Write an :class:`~swell.forecast.evaluate.EvaluationResult` as the thesis's tables and figures.

Files written to the output directory:

``theil.csv``            Theil's U (Eq. 2.4), like Tables 3.1 and 3.3
``standard_error.csv``   sigma_SE (Eq. 2.5), like Tables 3.2 and 3.4: one row per model and DOF,
                         and a ``<spec>+cal`` row after online calibration
``coverage95.csv``       empirical coverage of the 95% interval, raw and ``+cal`` rows
``rmse.csv``             RMSE (Eq. 2.1) in the series' units
``tables.md``            the same tables in Markdown
``theil_heatmap.png``    heat map of U (models x DOFs by lead)
``fan_<model>.png``      forecast fan charts with 95% intervals, raw and calibrated
``summary.json``         settings and the metric arrays

CSV columns: ``model``, ``dof``, then one column per lead named by its value in seconds.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from swell.forecast.evaluate import EvaluationResult
from swell.forecast.metrics import Z95

__all__ = ["write_all", "write_tables", "plot_theil_heatmap", "plot_fans", "lead_label"]


def lead_label(seconds: float) -> str:
    """Column name of a lead: its value in seconds, e.g. ``0.2``, ``1``, ``0.02``."""
    return f"{float(seconds):g}"


def _rows(res: EvaluationResult, arr: np.ndarray, suffix: str = "") -> list[list]:
    rows = []
    for i, spec in enumerate(res.models):
        for j, dof in enumerate(res.dofs):
            rows.append([spec + suffix, dof, *(float(v) for v in arr[i, j])])
    return rows


def _write_csv(path: Path, res: EvaluationResult, rows: list[list]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["model", "dof", *(lead_label(s) for s in res.leads)])
        for r in rows:
            w.writerow([r[0], r[1], *(f"{v:.6g}" for v in r[2:])])


def _md_table(title: str, res: EvaluationResult, rows: list[list], fmt: str = "{:.2f}") -> str:
    head = ["model", "DOF", *(lead_label(s) for s in res.leads)]
    out = [f"### {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        out.append(
            "| " + " | ".join([str(r[0]), str(r[1]), *(fmt.format(v) for v in r[2:])]) + " |"
        )
    return "\n".join(out) + "\n"


def write_tables(res: EvaluationResult, out: str | Path) -> list[Path]:
    """Write the CSV and Markdown tables; returns the paths written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    theil = _rows(res, res.theil)
    se = _rows(res, res.se_raw) + _rows(res, res.se_cal, "+cal")
    cov = _rows(res, res.cov_raw) + _rows(res, res.cov_cal, "+cal")
    rm = _rows(res, res.rmse)
    paths = []
    for name, rows in (
        ("theil.csv", theil),
        ("standard_error.csv", se),
        ("coverage95.csv", cov),
        ("rmse.csv", rm),
    ):
        p = out / name
        _write_csv(p, res, rows)
        paths.append(p)
    src = res.meta.get("source", "")
    md = [
        "# Forecast evaluation",
        "",
        f"Source: `{src}`; rate {1 / res.dt:g} Hz; {res.n_origins} held-out origins from sample "
        f"{res.first_origin} (stride {res.meta.get('stride', 1)}). Leads in seconds. `+cal` rows "
        "use online per-lead variance inflation fitted only on errors known before each origin.",
        "",
        _md_table("Theil's U (Eq. 2.4): 0 perfect, 1 = last value, > 1 worse", res, theil),
        _md_table("Standard error sigma_SE (Eq. 2.5): 1 ideal, > 1.96 overconfident", res, se),
        _md_table(
            "Coverage of the 95% interval (%)",
            res,
            [[*r[:2], *(100 * v for v in r[2:])] for r in cov],
            "{:.0f}",
        ),
        _md_table("RMSE (Eq. 2.1), series units", res, rm, "{:.3g}"),
        _calibration_md(res),
    ]
    p = out / "tables.md"
    p.write_text("\n".join(md))
    paths.append(p)
    summary = {
        "models": res.models,
        "labels": res.labels,
        "dofs": res.dofs,
        "leads_s": res.leads.tolist(),
        "lead_steps": res.lead_steps.tolist(),
        "dt": res.dt,
        "n_origins": res.n_origins,
        "first_origin": res.first_origin,
        "meta": res.meta,
        "theil": np.nan_to_num(res.theil, nan=-1).tolist(),
        "se_raw": res.se_raw.tolist(),
        "se_cal": res.se_cal.tolist(),
        "cov_raw": res.cov_raw.tolist(),
        "cov_cal": res.cov_cal.tolist(),
        "rmse": res.rmse.tolist(),
        "independent_outcomes": res.independent_outcomes.tolist(),
        "calibration_check": res.calibration_check(),
    }
    p = out / "summary.json"
    p.write_text(json.dumps(summary, indent=1, default=str))
    paths.append(p)
    return paths


def plot_theil_heatmap(res: EvaluationResult, path: str | Path) -> Path:
    """Heat map of Theil's U: rows model/DOF, columns leads (green good, red worse than naive)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    M, D, K = res.theil.shape
    data = res.theil.reshape(M * D, K)
    labels = [f"{lab} {d}" for lab in res.labels for d in res.dofs]
    fig, ax = plt.subplots(figsize=(max(6, 0.45 * K + 3), max(3, 0.28 * M * D + 1.5)))
    im = ax.imshow(data, cmap="RdYlGn_r", vmin=0.0, vmax=1.5, aspect="auto")
    ax.set_xticks(range(K), [lead_label(s) for s in res.leads], rotation=90, fontsize=7)
    ax.set_yticks(range(M * D), labels, fontsize=7)
    ax.set_xlabel("forecast lead (s)")
    if K * M * D <= 600:
        for r in range(M * D):
            for c in range(K):
                v = data[r, c]
                ax.text(
                    c,
                    r,
                    "" if not np.isfinite(v) else f"{v:.2f}",
                    ha="center",
                    va="center",
                    fontsize=5,
                )
    fig.colorbar(im, ax=ax, label="Theil's U")
    ax.set_title("Theil's U (Eq. 2.4)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", s).strip("_")


def plot_fans(res: EvaluationResult, out: str | Path, context_s: float = 3.0) -> list[Path]:
    """One figure per model: each DOF's forecast from one origin with 95% intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    paths = []
    dt = res.dt
    for spec, lab in zip(res.models, res.labels, strict=True):
        D = len(res.dofs)
        fig, axes = plt.subplots(D, 1, figsize=(8, 1.9 * D + 0.6), squeeze=False)
        for ax, dof in zip(axes[:, 0], res.dofs, strict=True):
            fans = res.fans.get((spec, dof))
            if not fans:
                ax.set_visible(False)
                continue
            fan = fans[len(fans) // 2]
            t0 = fan["origin"]
            y = res.signals[dof]
            L = fan["mean"].size
            lo = max(0, t0 - int(context_s / dt))
            hi = min(y.size, t0 + L + 1)
            tt = (np.arange(lo, hi) - t0) * dt
            ax.plot(tt, y[lo:hi], color="k", lw=0.9, label="observed")
            tf = np.arange(1, L + 1) * dt
            sd = np.sqrt(fan["var"])
            sdc = np.sqrt(fan["var_cal"])
            ax.fill_between(
                tf,
                fan["mean"] - Z95 * sd,
                fan["mean"] + Z95 * sd,
                color="0.75",
                label="95% (model)",
            )
            ax.plot(tf, fan["mean"] - Z95 * sdc, "b--", lw=0.8, label="95% (calibrated)")
            ax.plot(tf, fan["mean"] + Z95 * sdc, "b--", lw=0.8)
            ax.plot(tf, fan["mean"], color="r", lw=1.2, label="forecast")
            ax.axvline(0.0, color="0.4", lw=0.6)
            ax.set_ylabel(dof)
            span = np.ptp(y[lo:hi]) or 1.0
            mid = 0.5 * (y[lo:hi].max() + y[lo:hi].min())
            ax.set_ylim(mid - 1.5 * span, mid + 1.5 * span)
        axes[0, 0].legend(fontsize=7, ncol=4, loc="upper left")
        axes[-1, 0].set_xlabel("time from forecast origin (s)")
        fig.suptitle(f"{lab}: forecasts with 95% intervals")
        fig.tight_layout()
        p = out / f"fan_{_slug(spec)}.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)
    return paths


def _calibration_md(res: EvaluationResult) -> str:
    """The calibration check as Markdown: cells in the target bands, raw and calibrated."""
    chk = res.calibration_check()
    lo, hi = chk["se_band"]
    clo, chi = chk["coverage_band"]
    lines = [
        "### Calibration check",
        "",
        f"Cells (model x DOF x lead) with sigma_SE in [{lo:g}, {hi:g}] and 95% coverage in "
        f"[{100 * clo:.0f}%, {100 * chi:.0f}%]:",
        "",
        "| | sigma_SE in band | coverage in band | both |",
        "|---|---|---|---|",
    ]
    for tag, name in (("raw", "raw"), ("cal", "calibrated")):
        c = chk[tag]
        lines.append(
            f"| {name} | {c['se_in_band']}/{c['cells']} | {c['coverage_in_band']}/{c['cells']} "
            f"| {c['both_in_band']}/{c['cells']} ({100 * c['fraction_both']:.0f}%) |"
        )
    ind = ", ".join(
        f"{lead_label(s)} s: {n:.0f}"
        for s, n in zip(res.leads, res.independent_outcomes, strict=True)
    )
    lines += [
        "",
        "Roughly independent held-out outcomes per lead (one per lead length; a coverage figure "
        f"resting on a few dozen of them scatters by several percent): {ind}.",
    ]
    if chk["failing_cal"]:
        worst = sorted(chk["failing_cal"], key=lambda c: abs(c["coverage"] - 0.95), reverse=True)
        shown = "; ".join(
            f"{c['model']} {c['dof']} {lead_label(c['lead_s'])} s "
            f"(SE {c['se']:.2f}, {100 * c['coverage']:.0f}%)"
            for c in worst[:12]
        )
        more = len(worst) - 12
        lines += [
            "",
            f"Calibrated cells outside the bands: {shown}"
            + (f"; and {more} more." if more > 0 else "."),
        ]
    return "\n".join(lines) + "\n"


def write_all(res: EvaluationResult, out: str | Path) -> list[Path]:
    """Tables, heat map and fan charts."""
    out = Path(out)
    paths = write_tables(res, out)
    paths.append(plot_theil_heatmap(res, out / "theil_heatmap.png"))
    paths += plot_fans(res, out)
    return paths
