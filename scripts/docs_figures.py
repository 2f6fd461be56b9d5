"""Figures for the documentation site: one shipped scenario per family, shortened and run.

    .venv/bin/python scripts/docs_figures.py            # the runs that are missing or stale
    .venv/bin/python scripts/docs_figures.py --force    # every run again

Each run is ``swell run NAME --duration D`` (``Scenario.with_duration``) written with
``swell.report.write_run`` into ``docs/figures/NAME/`` (gitignored, never committed), plus two
snippets the family pages include: ``results.md`` (the run report's result sections) and
``run.md`` (what was run and the command that reproduces it). A run is redone when its key
changes: the scenario file, the duration, every source file of swell and this script, so the
figures always show what the code does now. ``make docs`` calls this before
``mkdocs build --strict``; a page whose figure or snippet is missing fails that build.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"
SOURCE = ROOT / "src" / "swell"


@dataclass(frozen=True)
class DocsRun:
    """One shipped scenario run for the docs, shortened to ``duration`` seconds."""

    scenario: str
    duration: float


RUNS = (
    DocsRun("ch4_unconstrained", 8.0),
    DocsRun("ch5_pjtm", 8.0),
    DocsRun("ch6_heavy_lifting", 10.0),
    DocsRun("ch4_faults", 30.0),  # whole: its scripted faults reach to 25 s
)


def run_key(run: DocsRun, scenario_text: str) -> str:
    """The hash that decides whether a run is current: scenario text, duration, swell's code
    and this script."""
    digest = hashlib.sha256()
    digest.update(f"{run.scenario} {run.duration!r}\n".encode())
    digest.update(scenario_text.encode())
    digest.update(Path(__file__).read_bytes())  # this script: what the snippets say
    for path in sorted(SOURCE.rglob("*")):
        if path.is_file() and path.suffix in (".py", ".toml", ".urdf"):
            digest.update(path.relative_to(SOURCE).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


RESULT_SECTIONS_END = ("## Notes", "## Figures", "## Reproduce")


def results_section(report_md: str) -> str:
    """The result sections of a run's ``report.md``: from ``## Results`` up to its notes
    (the torque and sensor-fault tables included), headings one level down for the page."""
    lines = report_md.splitlines()
    try:
        start = lines.index("## Results")
    except ValueError as exc:
        raise SystemExit(
            "report.md has no '## Results' section: the report format changed"
        ) from exc
    end = next(
        (i for i in range(start, len(lines)) if lines[i].startswith(RESULT_SECTIONS_END)),
        len(lines),
    )
    body = [("#" + line) if line.startswith("## ") else line for line in lines[start:end]]
    return "\n".join(body).strip() + "\n"


def run_note(run: DocsRun, full_duration: float, elapsed: float) -> str:
    """The ``run.md`` snippet: what ran, for how long, and the command that reproduces it."""
    if run.duration < full_duration:
        what = (
            f"`{run.scenario}` shortened from {full_duration:g} s to {run.duration:g} s "
            "(tuning runs at most as long)"
        )
        command = f"swell run {run.scenario} --duration {run.duration:g}"
    else:
        what, command = (
            f"the whole {full_duration:g} s of `{run.scenario}`",
            f"swell run {run.scenario}",
        )
    return (
        f"From {what}, built with these pages by `scripts/docs_figures.py` in {elapsed:.0f} s. "
        f"The same run: `{command}`. The figures of record are in `RESULTS.md`, with the "
        "commands that produced them.\n"
    )


def build(run: DocsRun, force: bool) -> bool:
    """Run ``run`` into ``docs/figures/NAME/`` unless it is current; True if it ran."""
    from swell.report import write_run
    from swell.sim.scenario import load_scenario, shipped_scenario_text
    from swell.sim.study import run_scenario

    out = FIGURES / run.scenario
    key = run_key(run, shipped_scenario_text(run.scenario))
    key_file = out / "key.txt"
    if not force and key_file.exists() and key_file.read_text().strip() == key:
        return False
    scenario = load_scenario(run.scenario)
    start = time.perf_counter()
    result = run_scenario(scenario.with_duration(run.duration))
    if result.failures:
        failed = "; ".join(f"{n}: {f.describe()}" for n, f in result.failures.items())
        raise SystemExit(f"{run.scenario}: a method failed, no figures written: {failed}")
    files = write_run(result, out)
    elapsed = time.perf_counter() - start
    (out / "results.md").write_text(results_section(files["report"].read_text()))
    (out / "run.md").write_text(run_note(run, scenario.duration, elapsed))
    key_file.write_text(key + "\n")
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", action="store_true", help="run every scenario again")
    args = parser.parse_args()
    for run in RUNS:
        start = time.perf_counter()
        ran = build(run, args.force)
        state = f"ran in {time.perf_counter() - start:.1f} s" if ran else "current"
        print(f"docs/figures/{run.scenario}/: {state}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
