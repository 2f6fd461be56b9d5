"""The output folder of a scenario run: ``write_run`` writes every file ``swell run`` leaves.

- ``metrics.json``: ``ScenarioResult.metrics_document()`` (schema ``swell.sim.result``), as
  ``metrics_json`` writes it; an interrupted or partly failed run says so there
  (``interrupted``, ``interrupted_during``, ``not_run``, ``failed``) and in ``report.md``'s notes,
  and the other files hold the methods that finished;
- ``timeseries.npz``: every method's ``RunLog.arrays()``, keys ``METHOD/signal``
  (``pid/t``, ``peec_L10/position_error``, ``wln_tuned/tau_applied``...);
- ``robot.json``: which robot ran (``swell.report.view_run.robot_description``), what the 3-D
  view (``swell view RUN_DIR``) needs besides the time series to redraw the arm;
- ``report.md`` and the PNG figures (``swell.report.markdown.write_report``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from swell.report.markdown import write_report
from swell.report.view_run import ROBOT_FILE, robot_description
from swell.sim.result import ScenarioResult, without_timings


def metrics_json(result: ScenarioResult, timings: bool = True) -> str:
    """The text of ``metrics.json``. ``timings=False`` leaves out the wall-clock
    ``TIMING_METRICS``: what two runs of one scenario and seed give byte for byte."""
    doc = result.metrics_document()
    return json.dumps(doc if timings else without_timings(doc), indent=2) + "\n"


def write_metrics(result: ScenarioResult, path: Path) -> Path:
    """``metrics.json``: the metrics and settings of every method, as JSON."""
    path = Path(path)
    path.write_text(metrics_json(result))
    return path


def timeseries_arrays(result: ScenarioResult) -> dict[str, np.ndarray]:
    """Every method's time series (``RunLog.arrays()``), keyed ``METHOD/signal``."""
    return {
        f"{name}/{key}": value
        for name, method in result.methods.items()
        for key, value in method.log.arrays().items()
    }


def write_timeseries(result: ScenarioResult, path: Path) -> Path:
    """``timeseries.npz``: ``timeseries_arrays(result)``, compressed."""
    path = Path(path)
    np.savez_compressed(path, **timeseries_arrays(result))
    return path


def write_robot(result: ScenarioResult, path: Path) -> Path:
    """``robot.json``: ``robot_description(result.robot)``."""
    path = Path(path)
    path.write_text(json.dumps(robot_description(result.robot), indent=2) + "\n")
    return path


def write_run(result: ScenarioResult, out_dir: Path) -> dict[str, Path]:
    """``metrics.json``, ``timeseries.npz``, ``robot.json``, ``report.md`` and the figures in
    ``out_dir``.

    Returns ``{"metrics": ..., "timeseries": ..., "robot": ..., "report": ..., FIGURE: ...}`` in
    that order (the figures that apply, as ``write_report`` returns them).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {
        "metrics": write_metrics(result, out_dir / "metrics.json"),
        "timeseries": write_timeseries(result, out_dir / "timeseries.npz"),
        "robot": write_robot(result, out_dir / ROBOT_FILE),
    }
    files.update(write_report(result, out_dir))
    return files
