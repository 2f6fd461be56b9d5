"""One Markdown verdict table from the JSON files ``scripts/start_study.py --json`` writes.

    python scripts/study_table.py runs/study/*/claims.json

A row per claim: the paired variants, the mean relative difference d = 1 - A/B with its
2.5-97.5 percentile interval and the bootstrap 95% CI of the mean, the fraction of variants on
which the thesis's ordering holds, the fraction of invalid runs of each method (a joint at or
past a limit, or diverged), and the verdict. Fraction claims show the fraction and its Wilson
interval in the d columns.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def rows(path: Path) -> list[str]:
    doc = json.loads(path.read_text())
    out = []
    for c in doc["claims"]:
        invalid = ", ".join(
            f"{m} {_pct(r['invalid'] / r['runs'])}" for m, r in c["runs"].items() if r["runs"]
        )
        if c["kind"] == "compare":
            a = c["all"]
            if not a.get("n"):
                cells = ["0", "-", "-", "-"]
            else:
                lo, hi = a["interval_95"]
                clo, chi = a["mean_ci_95"]
                cells = [
                    f"{a['n']} of {c['variants']}",
                    f"{_pct(a['mean'])} [{_pct(lo)}, {_pct(hi)}]",
                    f"[{_pct(clo)}, {_pct(chi)}]",
                    _pct(a["fraction_holds"]),
                ]
        else:
            f = c["all"]
            lo, hi = f["wilson_95"]
            cells = [
                f"{f['n']} of {c['variants']}",
                f"{_pct(f['fraction_holds'])} of runs",
                f"Wilson [{_pct(lo)}, {_pct(hi)}]",
                "",
            ]
        out.append(f"| {c['label']} | " + " | ".join(cells) + f" | {invalid} | {c['verdict']} |")
    return out


def main() -> int:
    print(
        "| claim | variants | mean d [2.5-97.5%] (or fraction) | 95% CI of the mean | "
        "ordering holds | invalid runs | verdict |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in sys.argv[1:]:
        print("\n".join(rows(Path(name))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
