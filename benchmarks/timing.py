"""Interleaved timing shared by the benchmark scripts: ratios measured in one run.

These machines change speed 2-4x from one minute to the next, so an absolute time says little
and two times taken a minute apart compare badly. Every benchmark therefore times what it
compares *round-robin over the same ticks*: on tick i each callable runs once on tick i's inputs,
in an order drawn anew every tick, so a burst or a stall of the machine falls on all of them alike
and the ratio of their medians keeps its meaning. The table and the JSON give the ratios first
and the absolute figures beside them.

    group = interleave({"floor": floor, "step": step}, ticks=2000, reference="floor")
    report = Report("control_step")
    report.add_group("peec", group, "PEEC step")
    report.target("step / floor", group.ratio("step"), at_most=4.0)
    report.finish("bench/control_step.json")

A callable takes the tick index (its inputs prepared beforehand, so only the work is timed) and
may keep state from tick to tick (a controller, a forecaster): each gets every tick, in order.
The garbage collector is off while timing (``gc.collect()`` first), as in a control loop that
schedules its collections between ticks; p99 therefore leaves out collection pauses. BLAS and
OpenMP run on one thread (``threadpoolctl``), as a control loop would, so that no library's
worker threads compete with the timed callables for the two cores.

What a group holds matters: a callable that runs right after milliseconds of other work finds
the caches cold, and a 1-2 us Pinocchio call then takes 5-20 us. Interleaving puts every callable
in that state alike (which is also the state a controller's own Pinocchio calls are in, once a
tick), but a peer far heavier than the rest (cvxpy's 2-8 ms) belongs in a group of its own.
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

BENCH_DIR = Path(__file__).resolve().parent.parent / "bench"
"""Default output folder (gitignored): ``bench/`` at the repository's root."""


class Group:
    """Per-callable wall times (seconds) of one interleaved run, and their p50 ratios.

    ``reference`` names the callable every ratio is taken against (the floor, usually);
    ``samples`` maps each name to its array of times. Built by ``interleave``, or by a
    ``Collector`` from a loop whose parts are timed in turn on every tick (interleaving too).
    """

    def __init__(self, samples: Mapping[str, np.ndarray], reference: str | None) -> None:
        if reference is not None and reference not in samples:
            raise KeyError(f"reference {reference!r} is not among {list(samples)}")
        self.samples = {name: np.asarray(s, dtype=float) for name, s in samples.items()}
        self.reference = reference

    def add_sum(self, name: str, parts: list[str]) -> None:
        """Add ``name``: the tick-by-tick sum of ``parts`` (each timed on every tick), for the
        cost of parts that run one after the other in a loop."""
        sizes = {self.samples[p].size for p in parts}
        if len(sizes) != 1:
            raise ValueError(f"{parts} were not timed on the same ticks: counts {sizes}")
        self.samples[name] = np.sum([self.samples[p] for p in parts], axis=0)

    def p50(self, name: str) -> float:
        """Median of ``name`` in microseconds."""
        return float(np.median(self.samples[name]) * 1e6)

    def p99(self, name: str) -> float:
        """99th percentile of ``name`` in microseconds."""
        return float(np.percentile(self.samples[name], 99) * 1e6)

    def ratio(self, name: str, over: str | None = None) -> float:
        """p50 of ``name`` over the p50 of ``over`` (default: the reference)."""
        base = self.reference if over is None else over
        if base is None:
            raise ValueError("this group has no reference: name the denominator (over=...)")
        return self.p50(name) / self.p50(base)

    def stats(self) -> dict[str, dict[str, float]]:
        """Per callable: ratio of its p50 to the reference's (if any), p50, p99 (us), count."""
        out = {}
        for name, s in self.samples.items():
            row: dict[str, float] = {}
            if self.reference is not None:
                row["ratio_p50"] = self.ratio(name)
            row.update(p50_us=self.p50(name), p99_us=self.p99(name), n=int(s.size))
            out[name] = row
        return out

    def to_json(self) -> dict:
        """``{"reference": ..., "ratios_p50": {...}, "times": {name: {p50_us, p99_us, n}}}``."""
        stats = self.stats()
        out: dict = {"reference": self.reference}
        if self.reference is not None:
            out["ratios_p50"] = {k: v["ratio_p50"] for k, v in stats.items()}
        out["times"] = {
            k: {key: v[key] for key in ("p50_us", "p99_us", "n")} for k, v in stats.items()
        }
        return out

    def table(self, title: str) -> str:
        """A plain-text table: ratio to the reference first, then p50, p99 and the count."""
        width = max(24, *(len(n) for n in self.samples))
        head = "x " + self.reference if self.reference else "ratio"
        lines = [
            f"== {title}",
            f"{'':{width}}  {head:>22}  {'p50 us':>9}  {'p99 us':>9}  {'n':>6}",
        ]
        for name, row in self.stats().items():
            ratio = f"{row['ratio_p50']:.2f}" if "ratio_p50" in row else "-"
            lines.append(
                f"{name:{width}}  {ratio:>22}  {row['p50_us']:9.1f}  {row['p99_us']:9.1f}"
                f"  {row['n']:6d}"
            )
        return "\n".join(lines)


class Collector:
    """Times of the parts of a loop, gathered tick by tick: ``add(name, seconds)``.

    For a loop whose parts feed each other (an estimator feeding a controller), which cannot be
    replayed part by part: each tick runs every part once, so the parts are interleaved as
    ``interleave`` would have them.
    """

    def __init__(self) -> None:
        self._samples: dict[str, list[float]] = {}

    def add(self, name: str, seconds: float) -> None:
        self._samples.setdefault(name, []).append(seconds)

    def group(self, reference: str | None, skip: Mapping[str, int] | None = None) -> Group:
        """The ``Group`` of the times so far, without the first ``skip[name]`` of a part
        (compiled kernels load on the first ticks: a one-off per process, not a tick's cost)."""
        skip = skip or {}
        return Group(
            {k: np.asarray(v[skip.get(k, 0) :]) for k, v in self._samples.items()}, reference
        )


def interleave(
    calls: Mapping[str, Callable[[int], object]],
    ticks: int,
    reference: str | None = None,
    warmup: int = 0,
    every: Mapping[str, int] | None = None,
) -> Group:
    """Time each callable once per tick, round-robin, over ``warmup + ticks`` ticks.

    On tick i the callables run in an order drawn at random for that tick (seeded, so a rerun
    draws the same orders), so that no callable always follows the same neighbour: a rotation
    of a fixed order would put each one after the same other on almost every tick (the floor
    after a plant floor making the same Pinocchio calls finds warm caches, one controller after
    its own variant likewise). Each is called as ``fn(i)``. The first ``warmup`` ticks run but
    are not recorded (first calls load caches and compiled kernels). ``every[name] = k`` runs
    ``name`` only on the ticks i with i % k == 0 (a peer far slower than the rest, still on the
    same ticks as the others). Returns the ``Group`` of recorded times.
    """
    names = list(calls)
    fns = [calls[n] for n in names]
    strides = [max(1, int((every or {}).get(n, 1))) for n in names]
    samples: list[list[float]] = [[] for _ in names]
    count = len(names)
    orders = np.argsort(np.random.default_rng(0).random((warmup + ticks, count)), axis=1)
    clock = time.perf_counter
    gc.collect()
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        with threadpool_limits(limits=1):
            for i in range(warmup + ticks):
                record = i >= warmup
                for slot in orders[i].tolist():
                    if i % strides[slot]:
                        continue
                    fn = fns[slot]
                    start = clock()
                    fn(i)
                    elapsed = clock() - start
                    if record:
                        samples[slot].append(elapsed)
    finally:
        if gc_was_enabled:
            gc.enable()
    return Group({n: np.asarray(s) for n, s in zip(names, samples, strict=True)}, reference)


class Report:
    """What one benchmark script measured: its groups, its targets and a few plain figures.

    ``target`` records a ratio against its bound (``at_most`` or ``at_least``); ``print``
    writes the targets first, then each group's table; ``write`` the JSON.
    """

    def __init__(self, script: str, **about: object) -> None:
        self.script = script
        self.about = dict(about)
        self.groups: dict[str, tuple[str, Group]] = {}
        self.targets: list[dict] = []
        self.figures: dict[str, object] = {}
        self.notes: list[str] = []

    def add_group(self, key: str, group: Group, title: str) -> Group:
        """Keep ``group`` under ``key`` (its table printed under ``title``)."""
        self.groups[key] = (title, group)
        return group

    def target(
        self,
        what: str,
        value: float,
        at_most: float | None = None,
        at_least: float | None = None,
        unit: str = "x",
    ) -> None:
        """Record ``value`` (a ratio, or a real-time factor) against its bound."""
        if (at_most is None) == (at_least is None):
            raise ValueError("give exactly one of at_most, at_least")
        bound = at_most if at_most is not None else at_least
        met = value <= at_most if at_most is not None else value >= at_least
        self.targets.append(
            {
                "what": what,
                "value": float(value),
                "bound": "<=" if at_most is not None else ">=",
                "target": float(bound),
                "unit": unit,
                "met": bool(met),
            }
        )

    def note(self, text: str) -> None:
        """A line printed with the results and kept in the JSON (a peer skipped, say)."""
        self.notes.append(text)

    def text(self) -> str:
        """Targets first (each a ratio measured in this run), then the notes and the tables."""
        lines = [f"#### {self.script}"]
        for k, v in self.about.items():
            lines.append(f"{k}: {v}")
        if self.targets:
            width = max(len(t["what"]) for t in self.targets)
            lines.append("")
            lines.append(f"{'target':{width}}  {'measured':>9}  {'bound':>9}")
            for t in self.targets:
                bound = f"{t['bound']} {t['target']:g}{t['unit']}"
                verdict = "met" if t["met"] else "NOT MET"
                lines.append(
                    f"{t['what']:{width}}  {t['value']:8.2f}{t['unit']}  {bound:>9}  {verdict}"
                )
        for text in self.notes:
            lines.append(f"note: {text}")
        for title, group in self.groups.values():
            lines.append("")
            lines.append(group.table(title))
        if self.figures:
            lines.append("")
            for k, v in self.figures.items():
                lines.append(f"{k}: {_fmt(v)}")
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {
            "script": self.script,
            **self.about,
            "targets": self.targets,
            "notes": self.notes,
            "groups": {k: {"title": t, **g.to_json()} for k, (t, g) in self.groups.items()},
            "figures": self.figures,
            "machine": machine(),
        }

    def finish(self, path: str | Path) -> None:
        """Print the report and write its JSON to ``path``."""
        print(self.text(), flush=True)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_json(), indent=2) + "\n")
        print(f"\nwrote {path}", flush=True)


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_fmt(v)}" for k, v in value.items())
    return str(value)


def machine() -> dict[str, str]:
    """Python, numpy and Pinocchio versions and the platform (for reading a JSON later)."""
    import pinocchio

    return {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "pinocchio": pinocchio.__version__,
        "platform": platform.platform(),
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def arguments(doc: str, name: str, ticks: int) -> argparse.Namespace:
    """The scripts' common options: ``--json FILE`` (default ``bench/<name>.json``), ``--ticks``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument(
        "--json", default=str(BENCH_DIR / f"{name}.json"), help="write the results here"
    )
    parser.add_argument("--ticks", type=int, default=ticks, help="timed ticks per group")
    args = parser.parse_args()
    threadpool_limits(limits=1)  # the libraries loaded so far; ``interleave`` covers later ones
    return args
