"""Optional extras: each feature that needs one names it when it is missing, the core never
imports an optional package, and pyproject.toml declares the extras the code asks for.

A missing package is simulated with ``sys.modules[name] = None``, which makes ``import name``
raise ``ModuleNotFoundError`` as an uninstalled package does. ``scripts/check_wheel.sh`` makes
the same check for real: a clean virtual environment with the core alone.
"""

from __future__ import annotations

import ast
import importlib.metadata
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import swell
from swell._extras import MissingExtraError, require
from swell.errors import SwellError

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
EXTRAS = PYPROJECT["project"]["optional-dependencies"]

# module -> the extra that provides it, as swell/_extras.py documents them
OPTIONAL = {
    "distributed": "sweep",
    "sklearn": "gp",
    "rosbags": "ros",
    "ahrs": "imu",
    "statsmodels": "analysis",
    "cyclonedds": "ros",
    "rerun": "view",
}


def blocked(monkeypatch, module: str) -> None:
    """Make ``module`` (and every submodule already imported) unimportable, as if absent."""
    for name in [m for m in sys.modules if m == module or m.startswith(module + ".")]:
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setitem(sys.modules, module, None)


def test_require_returns_the_module_or_names_the_extra():
    assert require("json", extra="none", feature="reading JSON") is sys.modules["json"]
    with pytest.raises(MissingExtraError) as caught:
        require("swell_no_such_package", extra="sweep", feature="swell sweep")
    error = caught.value
    assert isinstance(error, SwellError) and isinstance(error, ImportError)
    assert (error.module, error.extra, error.feature) == (
        "swell_no_such_package",
        "sweep",
        "swell sweep",
    )
    assert str(error) == (
        "swell sweep needs the optional package 'swell_no_such_package', which is not "
        "installed: pip install 'swell[sweep]'"
    )


def test_a_package_that_fails_while_importing_keeps_its_own_error(tmp_path, monkeypatch):
    (tmp_path / "swell_broken_package.py").write_text("raise RuntimeError('broken on import')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(RuntimeError, match="broken on import"):
        require("swell_broken_package", extra="x", feature="a feature")


def _gp(monkeypatch):
    from swell.forecast.gp import GaussianProcess

    GaussianProcess("matern", window=10, dt=0.02)


def _pose_forecaster_gp(monkeypatch):
    from swell.forecast import PoseForecaster

    PoseForecaster("gp:matern", window=100, dt=0.01)


def _analysis(monkeypatch):
    from swell.forecast.analysis import acf

    acf(np.sin(np.arange(100.0)), nlags=5)


def _rosbag(monkeypatch):
    from swell.motion.io.rosbag import read_rosbag

    read_rosbag(ROOT / "no_such.bag")


def _imu(monkeypatch):
    import swell
    from swell.motion import synthesize_imu

    sea = swell.generate_motion("antarctic_auv", duration=2.0, rate=50, seed=1)
    synthesize_imu(sea, rate=50.0, seed=1).to_trajectory()


def _sweep(monkeypatch):
    from swell.sim.sweep import run_sweep
    from swell.sim.sweep_params import parse_set

    run_sweep("ch4_unconstrained", [parse_set("sensor.latency=0.0,0.02")], workers=2, duration=1)


def _sweep_scheduler(monkeypatch):
    from swell.cli.sweep import check_scheduler

    check_scheduler("tcp://127.0.0.1:1", timeout=0.1)


FEATURES = [
    ("sklearn", "gp", _gp),
    ("sklearn", "gp", _pose_forecaster_gp),
    ("statsmodels", "analysis", _analysis),
    ("rosbags", "ros", _rosbag),
    ("ahrs", "imu", _imu),
    ("distributed", "sweep", _sweep),
    ("distributed", "sweep", _sweep_scheduler),
]


@pytest.mark.parametrize(
    ("module", "extra", "use"), FEATURES, ids=lambda v: getattr(v, "__name__", v)
)
def test_each_feature_names_its_extra_when_its_package_is_missing(monkeypatch, module, extra, use):
    blocked(monkeypatch, module)
    with pytest.raises(MissingExtraError, match=rf"pip install 'swell\[{extra}\]'") as caught:
        use(monkeypatch)
    assert caught.value.module == module


def test_the_sweep_runs_in_process_without_its_extra(monkeypatch):
    """``--workers 1`` needs no Dask, so the error only comes when worker processes are asked."""
    from swell.sim.sweep import run_sweep
    from swell.sim.sweep_params import parse_set

    blocked(monkeypatch, "distributed")
    latency = [parse_set("sensor.latency=0.0")]
    result = run_sweep("ch4_unconstrained", latency, workers=1, duration=0.5, methods=["pid"])
    assert result.runner["scheduler"] == "in-process" and len(result.variants) == 1


IMPORT_EVERYTHING = """
import importlib, pkgutil, sys
OPTIONAL = {optional!r}
for name in OPTIONAL:
    sys.modules[name] = None  # as if not installed: importing it raises ModuleNotFoundError
import swell
assert not [m for m in OPTIONAL if sys.modules.get(m) is not None]
from swell._extras import MissingExtraError
gated = []  # modules that are a binding's own wrappers: they may refuse to import without it
for info in pkgutil.walk_packages(swell.__path__, "swell."):
    if not info.name.endswith("__main__"):
        try:
            importlib.import_module(info.name)
        except MissingExtraError as exc:
            gated.append(info.name + ":" + exc.extra)
print(" ".join(gated))
sys.argv = ["swell", "--version"]
from swell.cli import main
main()
"""


def _python(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter on this checkout's ``src``."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )


def test_every_module_imports_and_version_runs_without_the_optional_packages():
    done = _python(IMPORT_EVERYTHING.format(optional=sorted(OPTIONAL)))
    assert done.returncode == 0, done.stderr[-3000:]
    gated, version = done.stdout.strip().split("\n")[-2:]
    assert version == f"swell {swell.__version__}"
    # only the DDS message and transport layers need their binding at import, and say which extra
    for entry in gated.split():
        module, extra = entry.split(":")
        assert module.startswith("swell.runtime.ros2.") and extra == "ros", entry


def test_import_swell_imports_no_optional_package():
    done = _python(
        f"import sys, swell; print(sorted(set({sorted(OPTIONAL)!r}) & set(sys.modules)))"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def _require_calls() -> list[tuple[str, str, str]]:
    """Every ``require("module", extra=...)`` call in swell's source: (file, module, extra)."""
    calls = []
    for path in (ROOT / "src" / "swell").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "require":
                extra = next(k.value.value for k in node.keywords if k.arg == "extra")
                calls.append((path.name, node.args[0].value, extra))
    return calls


def _distribution_name(requirement: str) -> str:
    name = requirement.split(";")[0]
    for stop in "<>=![ ~":
        name = name.split(stop)[0]
    return name.strip().lower().replace("_", "-")


def test_pyproject_declares_the_extras_the_code_asks_for():
    calls = _require_calls()
    assert {(module, extra) for _, module, extra in calls} == set(OPTIONAL.items())
    provides = importlib.metadata.packages_distributions()
    core = {_distribution_name(r) for r in PYPROJECT["project"]["dependencies"]}
    for module, extra in OPTIONAL.items():
        listed = {_distribution_name(r) for r in EXTRAS[extra]}
        providers = {d.lower() for d in provides.get(module, [])}
        assert providers, (
            f"{module!r} is not installed: the suite needs pip install -e '.[test,all]'"
        )
        assert providers & listed, f"extra {extra!r} ({listed}) does not install {module!r}"
        assert not providers & core, f"{module!r} is optional but a core dependency too"
    (everything,) = EXTRAS["all"]
    assert everything.startswith("swell[")
    assert set(OPTIONAL.values()) <= set(everything[len("swell[") : -1].split(","))
