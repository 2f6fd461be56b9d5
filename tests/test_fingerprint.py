"""Results do not change by accident: short runs of five shipped scenarios against the metrics
the code gave when these files were written (``scripts/metrics_fingerprint.py --duration 1``).

A deliberate change of results regenerates the files with that command (and says why in the
commit); the script's ``--compare`` mode, on full-length runs, is the exact check. Here floats
are compared to 1e-9 relative, so that a different BLAS build does not fail the suite while any
change of the method does.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).parent / "data" / "fingerprints_1s"


def _script():
    spec = importlib.util.spec_from_file_location(
        "fingerprint", ROOT / "scripts/metrics_fingerprint.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _close(a, b, path=""):
    if isinstance(a, dict) and isinstance(b, dict):
        assert set(a) == set(b), f"{path}: keys {sorted(set(a) ^ set(b))}"
        for key in a:
            _close(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(p.stem for p in GOLDEN.glob("*.json")))
def test_short_run_metrics_match_the_recorded_fingerprint(name):
    expected = json.loads((GOLDEN / f"{name}.json").read_text())
    actual = json.loads(json.dumps(_script().fingerprint(name, 1.0)))
    _close(actual, expected, name)


def test_the_comparison_reports_a_changed_value(tmp_path):
    module = _script()
    before, after = tmp_path / "before", tmp_path / "after"
    before.mkdir()
    after.mkdir()
    (before / "x.json").write_text(json.dumps({"methods": {"pid": {"e": 1.0}}}))
    (after / "x.json").write_text(json.dumps({"methods": {"pid": {"e": 1.0 + 1e-15}}}))
    assert module.differences({"a": 1.0}, {"a": 1.0}) == []
    assert module.compare(before, after) == 1
