"""Faults and interruptions lose nothing and pass nothing silently (``swell.sim.study``,
``swell.sim.sweep``, ``swell run``, ``swell sweep``).

Ctrl-C is simulated by raising ``KeyboardInterrupt`` where Python delivers it, inside a run: from
a progress callback or a controller's ``step`` (wrapped around the real controller, so the
rest of the run is the real one); one test sends a real SIGINT to a ``swell run`` subprocess. A
method failure is a controller whose ``step`` raises part-way. Each check reads what was written
(metrics.json, timeseries.npz, report.md, sweep.json), not only the objects returned.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from typer.testing import CliRunner

import swell.sim.study as study
from swell.cli import app
from swell.errors import DivergedError, RunInterrupted, ScenarioError
from swell.report import write_run
from swell.report.sweep import write_sweep
from swell.sim.result import METRICS_SCHEMA, without_timings
from swell.sim.scenario import load_scenario_data, parse_scenario
from swell.sim.sweep import SweepParameter, run_sweep, select_methods

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
SHORT = 0.3  # s of controlled time: enough ticks to stop part-way


def _scenario(name: str, methods: list[str], edit=None, duration: float = SHORT):
    data, source = load_scenario_data(name)
    data = select_methods(data, methods, source).data
    if edit is not None:
        edit(data)
    return parse_scenario(data, source).shortened(duration)


def _stop_at(label: str, tick: int = 3):
    """A progress callback that presses Ctrl-C at ``tick`` of the run labelled ``label``."""

    def progress(name: str, done: int, total: int) -> None:
        if name == label and done == tick:
            raise KeyboardInterrupt

    return progress


class _Breaking:
    """A real controller whose ``step`` raises ``error`` from tick ``at`` on."""

    def __init__(self, controller, error: BaseException, at: int) -> None:
        self._controller, self._error, self._at, self._ticks = controller, error, at, 0

    def __getattr__(self, name):
        return getattr(self._controller, name)

    def reset(self) -> None:
        self._ticks = 0
        self._controller.reset()

    def step(self, *args, **kwargs):
        self._ticks += 1
        if self._ticks > self._at:
            raise self._error
        return self._controller.step(*args, **kwargs)


def _break(monkeypatch, method: str, error: BaseException, at: int = 5, after_calls: int = 0):
    """Make ``method``'s controllers raise ``error`` at tick ``at`` (from the controller built
    for it after ``after_calls`` others: a sweep's later variant, say)."""
    real = study.make_controller
    calls = []

    def make_controller(robot, scenario, spec, gains=None):
        controller = real(robot, scenario, spec, gains)
        if spec.name != method:
            return controller
        calls.append(spec.name)
        return _Breaking(controller, error, at) if len(calls) == after_calls + 1 else controller

    monkeypatch.setattr(study, "make_controller", make_controller)


def _metrics(out: Path) -> dict:
    doc = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(doc, METRICS_SCHEMA)
    return doc


# ---------------------------------------------------------------- run_scenario + write_run
def test_ctrl_c_keeps_the_finished_methods_and_marks_the_run(tmp_path):
    scenario = _scenario("ch4_unconstrained", ["pid", "peec_L5", "peec_L10"])
    with pytest.raises(RunInterrupted) as stop:
        study.run_scenario(scenario, _stop_at("peec_L5"))
    assert isinstance(stop.value, KeyboardInterrupt)  # a caller that does not know it stops
    result = stop.value.result
    assert list(result.methods) == ["pid"] and not result.complete
    write_run(result, tmp_path)
    doc = _metrics(tmp_path)
    assert doc["interrupted"] is True
    assert doc["interrupted_during"] == "peec_L5" and doc["not_run"] == ["peec_L10"]
    assert list(doc["methods"]) == ["pid"] and list(doc["settings"]) == ["pid"]
    assert any(n.startswith("INTERRUPTED (Ctrl-C) during peec_L5") for n in doc["notes"])
    assert "INTERRUPTED (Ctrl-C) during peec_L5" in (tmp_path / "report.md").read_text()
    with np.load(tmp_path / "timeseries.npz") as series:
        assert {key.split("/")[0] for key in series.files} == {"pid"}
    # what was kept is the whole of pid's run, not a fragment of it
    alone = study.run_scenario(_scenario("ch4_unconstrained", ["pid"])).metrics_document()
    assert without_timings(doc)["methods"]["pid"] == without_timings(alone)["methods"]["pid"]


def test_ctrl_c_in_the_first_method_still_writes_what_never_ran(tmp_path):
    scenario = _scenario("ch4_unconstrained", ["pid", "peec_L5"])
    with pytest.raises(RunInterrupted) as stop:
        study.run_scenario(scenario, _stop_at("pid"))
    write_run(stop.value.result, tmp_path)
    doc = _metrics(tmp_path)
    assert doc["interrupted"] and doc["methods"] == {}
    assert doc["interrupted_during"] == "pid" and doc["not_run"] == ["peec_L5"]
    assert (tmp_path / "report.md").exists()


def test_a_method_that_raises_is_recorded_and_the_others_still_run(monkeypatch, tmp_path):
    _break(monkeypatch, "peec_L5", RuntimeError("the solver returned garbage"))
    scenario = _scenario("ch4_unconstrained", ["pid", "peec_L5", "peec_L10"])
    result = study.run_scenario(scenario)
    assert list(result.methods) == ["pid", "peec_L10"] and not result.complete
    failure = result.failures["peec_L5"]
    assert (failure.error_type, failure.message, failure.stage) == (
        "RuntimeError",
        "the solver returned garbage",
        "run",
    )
    write_run(result, tmp_path)
    doc = _metrics(tmp_path)
    assert doc["failed"] == {
        "peec_L5": {
            "error_type": "RuntimeError",
            "message": "the solver returned garbage",
            "stage": "run",
        }
    }
    assert "interrupted" not in doc and "not_run" not in doc
    assert "peec_L5 FAILED: RuntimeError: the solver returned garbage (in run)" in doc["notes"]
    assert "peec_L5 FAILED" in (tmp_path / "report.md").read_text()


def test_a_failed_tuning_is_recorded_with_its_stage(monkeypatch):
    def tune(self, method):
        raise DivergedError(f"every gain set on the tuning grid diverged for {method.name!r}")

    monkeypatch.setattr(study.ScenarioRunner, "tune", tune)
    result = study.run_scenario(_scenario("ch4_unconstrained", ["pid", "pid_tuned", "peec_L5"]))
    assert list(result.methods) == ["pid", "peec_L5"]
    failure = result.failures["pid_tuned"]
    assert failure.error_type == "DivergedError" and failure.stage == "tuning"
    assert "'pid_tuned'" in failure.message


def test_a_numerical_failure_is_still_a_diverged_run_not_a_failure(monkeypatch):
    _break(monkeypatch, "peec_L5", np.linalg.LinAlgError("Singular matrix"))
    result = study.run_scenario(_scenario("ch4_unconstrained", ["pid", "peec_L5"]))
    assert result.complete and list(result.methods) == ["pid", "peec_L5"]
    metrics = result.methods["peec_L5"].metrics
    assert metrics["diverged"] and "LinAlgError: Singular matrix" in metrics["divergence"]


def test_a_wrong_scenario_still_stops_the_run_as_input_error():
    def edit(data):
        data["initial"] = {"q": [0.0, 0.0, 0.0]}

    with pytest.raises(ScenarioError, match="'initial.q' must give 7 joint positions"):
        study.run_scenario(_scenario("ch4_unconstrained", ["pid", "peec_L5"], edit))


def test_a_failed_method_skips_its_mismatch_run_and_says_so(monkeypatch, tmp_path):
    _break(monkeypatch, "ejtm", RuntimeError("boom"), at=2)
    result = study.run_scenario(_scenario("ch6_blasting", ["wln", "ejtm"]))
    assert list(result.methods) == ["wln", "wln@mismatch"]
    assert set(result.failures) == {"ejtm"} and result.not_run == ["ejtm@mismatch"]
    assert "ejtm@mismatch not run: ejtm failed" in result.notes
    write_run(result, tmp_path)
    doc = _metrics(tmp_path)
    assert doc["not_run"] == ["ejtm@mismatch"] and "interrupted" not in doc


def test_ctrl_c_in_a_latency_study_keeps_the_series_aligned(tmp_path):
    def edit(data):
        data["sweep"]["latency_ms"] = [0.0, 20.0]

    scenario = _scenario("ch4_latency", ["peec_L10"], edit, duration=0.2)
    with pytest.raises(RunInterrupted) as stop:
        study.run_scenario(scenario, _stop_at("peec_L10@0ms+noise"))
    result = stop.value.result
    assert list(result.methods) == ["peec_L10@0ms", "peec_L10@20ms"]
    assert result.interrupted_during == "peec_L10@0ms+noise"
    assert result.not_run == ["peec_L10@20ms+noise"]
    series = result.sweep.series["peec_L10"]
    assert all(np.isfinite(series["no noise"])) and np.isnan(series["noise"]).all()
    write_run(result, tmp_path)
    doc = _metrics(tmp_path)
    assert doc["sweep"]["mean_position_error_mm"]["peec_L10"]["noise"] == [None, None]
    assert doc["interrupted"] and doc["not_run"] == ["peec_L10@20ms+noise"]


# ---------------------------------------------------------------- swell run
def test_cli_run_ctrl_c_writes_the_finished_methods_and_exits_130(monkeypatch, tmp_path):
    _break(monkeypatch, "pid_tuned", KeyboardInterrupt(), at=3)
    out = tmp_path / "out"
    args = ["run", "ch4_unconstrained", "--duration", str(SHORT), "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 130, result.output
    assert "INTERRUPTED (Ctrl-C) during pid_tuned: wrote the 1 finished method(s)" in " ".join(
        result.stdout.split()
    )
    doc = _metrics(out)
    assert doc["interrupted"] and doc["interrupted_during"] == "pid_tuned"
    assert list(doc["methods"]) == ["pid"]
    assert doc["not_run"] == ["pid_feedforward", "pid_feedforward_tuned", "peec_L5", "peec_L10"]


def test_cli_run_a_failed_method_is_printed_and_exits_1(monkeypatch, tmp_path):
    _break(monkeypatch, "peec_L5", ZeroDivisionError("a genuine bug"))
    out = tmp_path / "out"
    args = ["run", "ch4_unconstrained", "--duration", str(SHORT), "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 1, result.output
    assert "FAILED peec_L5: ZeroDivisionError: a genuine bug (in run)" in result.stdout
    doc = _metrics(out)
    assert doc["failed"]["peec_L5"]["error_type"] == "ZeroDivisionError"
    assert "peec_L5" not in doc["methods"] and "peec_L10" in doc["methods"]


# A ``swell run`` that says (on stderr) when each method has started (inside its attempt, so the
# run already counts it as running), so SIGINT can be sent while the second method is tuning.
_SIGNALLED_RUN = """
import sys
import swell.sim.ledger as ledger
attempt = ledger.EntryLedger.attempt
def told(self, key, stage, work):
    def started():
        print(f"STARTED {key} {stage}", file=sys.stderr, flush=True)
        return work()
    return attempt(self, key, stage, started)
ledger.EntryLedger.attempt = told
from swell.cli import main
sys.argv = ["swell", *sys.argv[1:]]
main()
"""


def test_cli_run_real_sigint_while_the_second_method_tunes(tmp_path):
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "Agg"}
    args = ["ch4_unconstrained", "--duration", "1", "--out", str(out)]
    process = subprocess.Popen(
        [sys.executable, "-c", _SIGNALLED_RUN, "run", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + 60
        line = ""
        while "STARTED pid_tuned tuning" not in line:
            assert time.monotonic() < deadline, "the second method did not start in 60 s"
            ready, _, _ = select.select([process.stderr], [], [], 1.0)
            if ready:
                line = process.stderr.readline()
                assert line or process.poll() is None, "swell run ended before SIGINT"
        process.send_signal(signal.SIGINT)
        stdout, _ = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stdout
    assert "INTERRUPTED (Ctrl-C) during pid_tuned" in " ".join(stdout.split())
    doc = _metrics(out)
    assert doc["interrupted"] and doc["interrupted_during"] == "pid_tuned"
    assert list(doc["methods"]) == ["pid"]


# ---------------------------------------------------------------- sweeps
def _sweep_data() -> dict:
    data, source = load_scenario_data("ch4_unconstrained")
    return select_methods(data, ["pid", "peec_L5"], source).data


HORIZONS = [SweepParameter("methods[peec_L5].horizon", (3, 5, 8))]


def _stop_after_first(done: int, total: int, result) -> None:
    if done == 1:
        raise KeyboardInterrupt


def test_sweep_ctrl_c_keeps_the_finished_variants(tmp_path):
    with pytest.raises(RunInterrupted) as stop:
        run_sweep(_sweep_data(), HORIZONS, workers=1, duration=SHORT, progress=_stop_after_first)
    result = stop.value.result
    assert result.interrupted and result.runner["interrupted"] is True
    assert [v.status for v in result.variants] == ["ok", "not run", "not run"]
    assert set(result.variants[0].methods) == {"pid", "peec_L5"}
    files = write_sweep(result, tmp_path)
    doc = json.loads(files["json"].read_text())
    assert doc["runner"]["interrupted"] is True
    assert [v["status"] for v in doc["variants"]] == ["ok", "not run", "not run"]
    assert doc["variants"][0]["methods"]["peec_L5"]["metrics"]["position_error_mm"]["mean"] > 0
    assert "interrupted (Ctrl-C) before it finished" in files["markdown"].read_text()


def test_sweep_ctrl_c_inside_a_variant_keeps_its_finished_methods(monkeypatch):
    _break(monkeypatch, "peec_L5", KeyboardInterrupt(), at=3, after_calls=1)  # in variant 2
    with pytest.raises(RunInterrupted) as stop:
        run_sweep(_sweep_data(), HORIZONS, workers=1, duration=SHORT)
    variants = stop.value.result.variants
    assert [v.status for v in variants] == ["ok", "interrupted", "not run"]
    assert list(variants[1].methods) == ["pid"]
    assert "interrupted (Ctrl-C) during peec_L5; not run: " in variants[1].error


def test_sweep_a_method_failing_in_a_variant_fails_it_and_keeps_the_rest(monkeypatch):
    _break(monkeypatch, "peec_L5", RuntimeError("boom"), after_calls=1)  # in variant 2
    result = run_sweep(_sweep_data(), HORIZONS, workers=1, duration=SHORT)
    assert [v.status for v in result.variants] == ["ok", "failed", "ok"]
    assert list(result.variants[1].methods) == ["pid"]
    assert result.variants[1].error == "method peec_L5 failed: RuntimeError: boom (in run)"


def test_sweep_ctrl_c_on_dask_marks_the_unfinished_variants_not_run():
    start = time.monotonic()
    with pytest.raises(RunInterrupted) as stop:
        run_sweep(_sweep_data(), HORIZONS, workers=2, duration=SHORT, progress=_stop_after_first)
    result = stop.value.result
    assert "LocalCluster" in result.runner["scheduler"] and result.runner["interrupted"]
    statuses = [v.status for v in result.variants]
    assert statuses.count("ok") >= 1 and set(statuses) <= {"ok", "not run"}
    assert time.monotonic() - start < 60  # the cluster was shut down, not waited on


def test_cli_sweep_ctrl_c_writes_the_files_and_exits_130(monkeypatch, tmp_path):
    _break(monkeypatch, "peec_L5", KeyboardInterrupt(), at=3, after_calls=1)
    out = tmp_path / "out"
    args = ["sweep", "ch4_unconstrained", "--methods", "pid,peec_L5", "--workers", "1"]
    args += ["--set", "methods[peec_L5].horizon=3,5,8", "--duration", str(SHORT)]
    result = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert result.exit_code == 130, result.output
    assert "INTERRUPTED (Ctrl-C): wrote the 1 finished of 3 variant(s)" in result.stdout
    doc = json.loads((out / "sweep.json").read_text())
    assert [v["status"] for v in doc["variants"]] == ["ok", "interrupted", "not run"]
