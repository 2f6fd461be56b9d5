"""Small timing helpers shared by the benchmark scripts (not a test: machines are noisy)."""

from __future__ import annotations

import gc
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def time_call(fn: Callable[[], object], repeats: int = 3000, warmup: int = 200) -> dict[str, float]:
    """Median and p99 wall time of ``fn()`` in microseconds, one call per sample."""
    for _ in range(warmup):
        fn()
    samples = np.empty(repeats)
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for i in range(repeats):
            start = time.perf_counter()
            fn()
            samples[i] = time.perf_counter() - start
    finally:
        if gc_was_enabled:
            gc.enable()
    return {
        "p50_us": float(np.median(samples) * 1e6),
        "p99_us": float(np.percentile(samples, 99) * 1e6),
    }


def write_json(results: dict, path: str | None) -> None:
    """Print ``results`` and, if ``path`` is given, write them there as JSON."""
    text = json.dumps(results, indent=2)
    print(text)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
