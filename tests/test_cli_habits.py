"""CLI habits (issue 13): list options take space-separated values unquoted or quoted; the
reader options of a log on the command line; output folders that are files or hold an earlier
run are refused before anything runs (``--force`` clears an earlier run's first; ``swell demo``
replaces its own); markup in user text prints literally; the forecast summary shows only the
leads it computed."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import swell.forecast.evaluate
import swell.sim.study
import swell.sim.sweep
from swell.cli import app
from swell.cli.common import OUTPUT_MARKER, join_list_values
from swell.cli.forecast import _summary_leads
from swell.errors import SwellError
from swell.motion import generate, write_pose_csv

STOP = "stopped here by the test"
EVALUATE = ["forecast", "evaluate", "--preset", "antarctic_auv", "--duration", "20"]


class Captured(SwellError):
    """Raised by a patched library call once it has recorded its arguments."""


def _capture(monkeypatch, module, name: str) -> dict:
    """Patch ``module.name`` to record its arguments and stop the command (exit 2)."""
    seen: dict = {}

    def record(*args, **kwargs):
        seen.update(args=args, kwargs=kwargs)
        raise Captured(STOP)

    monkeypatch.setattr(module, name, record)
    return seen


def _invoke(args: list[str]):
    return CliRunner().invoke(app, [str(a) for a in args])


# ------------------------------------------------------------------------------ list options
@pytest.mark.parametrize(
    "models",
    [["arma:10,0", "last"], ["arma:10,0 last"], ["arma:10,0", "--models", "last"]],
    ids=["unquoted", "quoted", "repeated"],
)
def test_models_and_leads_take_space_separated_values(monkeypatch, tmp_path, models):
    seen = _capture(monkeypatch, swell.forecast.evaluate, "evaluate_trajectory")
    args = [*EVALUATE, "--models", *models, "--leads", "0.2", "1", "--dofs", "z", "roll"]
    result = _invoke([*args, "--out", tmp_path / "o"])
    assert result.exit_code == 2 and STOP in result.stderr, result.output
    specs, leads = seen["args"][1], seen["args"][2]
    assert specs == ["arma:10,0", "last"] and leads == [0.2, 1.0]
    assert seen["kwargs"]["dofs"] == ["z", "roll"]


def test_sweep_methods_take_space_separated_values(monkeypatch, tmp_path):
    seen = _capture(monkeypatch, swell.sim.sweep, "select_methods")
    args = ["sweep", "ch4_unconstrained", "--set", "sensor.latency=0.0,0.02"]
    for methods in (["pid", "peec_L10"], ["pid peec_L10"], ["pid,peec_L10"]):
        result = _invoke([*args, "--methods", *methods, "--out", tmp_path / "o"])
        assert result.exit_code == 2 and STOP in result.stderr, result.output
        assert seen["args"][1] == ["pid", "peec_L10"]


def test_join_list_values_stops_at_the_next_option_and_at_a_double_dash():
    names = {"--models", "--leads"}
    assert join_list_values(["--models", "a", "b", "--out", "x"], names) == [
        "--models", "a b", "--out", "x"]  # fmt: skip
    assert join_list_values(["--leads=1", "2", "--", "3"], names) == ["--leads", "1 2", "--", "3"]
    assert join_list_values(["--models"], names) == ["--models"]  # click says it needs a value
    assert join_list_values(["--out", "a", "b"], names) == ["--out", "a", "b"]


# ------------------------------------------------------------------------------ reader options
@pytest.fixture(scope="module")
def semicolon_log(tmp_path_factory):
    """A ';'-delimited pose CSV with its time column named 'time', one NaN cell, one repeated
    timestamp: readable only with --delimiter, --columns, --invalid and --duplicates."""
    folder = tmp_path_factory.mktemp("logs")
    text = write_pose_csv(generate("spir", duration=20.0, rate=20.0, seed=2), folder / "a.csv")
    lines = text.read_text().replace(",", ";").replace("t;", "time;", 1).splitlines()
    lines[5] = ";".join(lines[5].split(";")[:3] + [""] + lines[5].split(";")[4:])
    lines.insert(9, lines[8])
    path = folder / "semicolon.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_motion_import_and_show_read_a_semicolon_log_with_policies(tmp_path, semicolon_log):
    options = ["--format", "pose-csv", "--delimiter", ";", "--columns", "t=time"]
    options += ["--invalid", "drop", "--duplicates", "drop"]
    out = tmp_path / "a.npz"
    imported = _invoke(["motion", "import", semicolon_log, *options, "--out", out])
    assert imported.exit_code == 0, imported.output
    assert "dropped" in imported.output  # the policies applied are printed
    shown = _invoke(["motion", "show", semicolon_log, *options, "--recentre", "mean"])
    assert shown.exit_code == 0, shown.output
    assert "recentred" in shown.output
    missing_delimiter = _invoke(["motion", "import", semicolon_log, "--format", "pose-csv",
                                 "--out", tmp_path / "b.npz"])  # fmt: skip
    assert missing_delimiter.exit_code == 2 and "--delimiter ';'" in missing_delimiter.stderr
    without_policy = _invoke(["motion", "show", semicolon_log, *options[:6]])
    assert without_policy.exit_code == 2 and "invalid" in without_policy.stderr


def test_forecast_evaluate_reads_a_log_with_reader_options(monkeypatch, tmp_path, semicolon_log):
    seen = _capture(monkeypatch, swell.forecast.evaluate, "evaluate_trajectory")
    args = ["forecast", "evaluate", "--data", semicolon_log, "--format", "pose-csv", "--models",
            "last", "--delimiter", ";", "--columns", "t=time", "--invalid", "drop",
            "--duplicates", "drop", "--out", tmp_path / "o"]  # fmt: skip
    result = _invoke(args)
    assert result.exit_code == 2 and STOP in result.stderr, result.output
    trajectory = seen["args"][0]
    assert trajectory.metadata["columns"]["t"] == "time" and len(trajectory) > 300


@pytest.mark.parametrize(
    "args, words",
    [
        (["--delimiter", ";"], "--delimiter does not apply to --format nmea (only"),
        (["--columns", "t=time"], "--columns does not apply to --format nmea"),
        (["--invalid", "drop"], "--invalid does not apply to --format nmea"),
    ],
)
def test_a_reader_option_the_format_does_not_take_is_refused(tmp_path, args, words):
    log = tmp_path / "gps.nmea"
    log.write_text("$GPGGA,...\n")
    result = _invoke(["motion", "import", log, "--format", "nmea", *args, "--out", tmp_path / "x"])
    assert result.exit_code == 2 and words in result.stderr, result.stderr


def test_bad_column_mappings_are_refused_naming_the_option(tmp_path, semicolon_log):
    base = ["motion", "show", semicolon_log, "--format", "pose-csv", "--delimiter", ";"]
    bad = _invoke([*base, "--columns", "t"])
    assert bad.exit_code == 2 and "--columns 't': expected NAME=COLUMN" in bad.stderr
    unknown = _invoke([*base, "--columns", "t=time,speed=v"])
    assert unknown.exit_code == 2 and "speed" in unknown.stderr


# ------------------------------------------------------------------------------ output folders
def _no_run(monkeypatch) -> list:
    """Record whether the scenario ran: it must not, when the output folder is refused."""
    calls: list = []
    monkeypatch.setattr(swell.sim.study, "run_scenario", lambda *a, **k: calls.append(a))
    return calls


def test_run_refuses_a_file_and_an_earlier_run_before_running(monkeypatch, tmp_path):
    calls = _no_run(monkeypatch)
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    refused = _invoke(["run", "ch4_unconstrained", "--out", a_file])
    assert refused.exit_code == 2 and "is a file" in refused.stderr and "--out" in refused.stderr
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "metrics.json").write_text("{}")
    refused = _invoke(["run", "ch4_unconstrained", "--out", earlier])
    assert refused.exit_code == 2 and "--force" in refused.stderr
    assert calls == [] and a_file.read_text() == "mine" and (earlier / "metrics.json").exists()


def test_force_clears_only_a_results_folder(monkeypatch, tmp_path):
    calls = _no_run(monkeypatch)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    refused = _invoke(["run", "ch4_unconstrained", "--out", mine, "--force"])
    assert refused.exit_code == 2 and OUTPUT_MARKER in refused.stderr
    monkeypatch.chdir(mine)
    here = _invoke(["run", "ch4_unconstrained", "--out", ".", "--force"])
    assert here.exit_code == 2 and "current folder" in here.stderr
    assert calls == [] and (mine / "thesis.tex").read_text() == "keep me"


SMALL = """
name = "small"
robot = "sawyer"
rate = 50.0
duration = 1.0
warmup = 0.0
skip = 0.2

[base]
kind = "still"

[reference]
kind = "fixed"
position = [0.6, 0.0, 0.3]
rpy = [3.14159265, 0.0, 0.0]

[[methods]]
name = "pid"
controller = "pid"
"""


def test_force_replaces_an_earlier_run_without_stale_files(tmp_path):
    scenario = tmp_path / "small.toml"
    scenario.write_text(SMALL)
    out = tmp_path / "run"
    first = _invoke(["run", scenario, "--out", out])
    assert first.exit_code == 0, first.output
    (out / "stale_ch4_report.md").write_text("from another scenario")
    again = _invoke(["run", scenario, "--out", out])
    assert again.exit_code == 2 and "--force" in again.stderr
    forced = _invoke(["run", scenario, "--out", out, "--force"])
    assert forced.exit_code == 0, forced.output
    assert not (out / "stale_ch4_report.md").exists()
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "small"


def test_sweep_and_evaluate_refuse_a_file_and_an_earlier_folder(monkeypatch, tmp_path):
    seen = _capture(monkeypatch, swell.sim.sweep, "run_sweep")
    a_file = tmp_path / "f"
    a_file.write_text("")
    sweep = ["sweep", "ch4_unconstrained", "--set", "sensor.latency=0.0,0.02"]
    result = _invoke([*sweep, "--out", a_file])
    assert result.exit_code == 2 and "is a file" in result.stderr and not seen
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "sweep.json").write_text("{}")
    result = _invoke([*sweep, "--out", earlier])
    assert result.exit_code == 2 and "--force" in result.stderr and not seen
    evaluated = _capture(monkeypatch, swell.forecast.evaluate, "evaluate_trajectory")
    result = _invoke([*EVALUATE, "--models", "last", "--out", a_file])
    assert result.exit_code == 2 and "is a file" in result.stderr and not evaluated


def test_forecast_evaluate_force_clears_the_earlier_evaluation(tmp_path):
    out = tmp_path / "eval"
    args = [*EVALUATE, "--models", "last", "--leads", "0.2", "--dofs", "z", "--out", out]
    assert _invoke(args).exit_code == 0
    (out / "stale.csv").write_text("")
    assert _invoke(args).exit_code == 2
    forced = _invoke([*args, "--force"])
    assert forced.exit_code == 0, forced.output
    assert not (out / "stale.csv").exists() and (out / "summary.json").exists()


def test_demo_replaces_its_own_folder_with_a_note(monkeypatch, tmp_path):
    import swell.cli.run

    seen: list = []
    monkeypatch.setattr(swell.cli.run, "run_and_report", lambda *a: seen.append(a) or 0)
    monkeypatch.chdir(tmp_path)
    first = _invoke(["demo"])
    assert first.exit_code == 0 and "replacing" not in first.output and seen[-1][3] is False
    (tmp_path / "runs" / "demo").mkdir(parents=True)
    (tmp_path / "runs" / "demo" / "metrics.json").write_text("{}")
    rerun = _invoke(["demo"])
    assert rerun.exit_code == 0 and "note: replacing runs/demo/" in rerun.output
    assert seen[-1][3] is True  # cleared before the files are written
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "metrics.json").write_text("{}")
    assert _invoke(["demo", "--out", elsewhere]).exit_code == 0 and seen[-1][3] is False


# ------------------------------------------------------------------------------ printing
def test_markup_in_table_names_and_user_text_prints_literally(monkeypatch, tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(SMALL + "\n[sensor]\nlagg = 1\n")
    result = _invoke(["run", scenario, "--out", tmp_path / "o"])
    assert result.exit_code == 2
    assert "unknown key(s) ['lagg'] in [sensor]" in result.stderr
    _no_run(monkeypatch)
    named = tmp_path / "named.toml"
    named.write_text(SMALL.replace('name = "small"', 'name = "s[bold]x[/bold]"\ndescription = '
                                   '"[red]mine[/red] [v2]"'))  # fmt: skip
    printed = _invoke(["run", named, "--out", tmp_path / "p"])
    assert "s[bold]x[/bold]: [red]mine[/red] [v2]" in printed.output


def test_the_forecast_summary_shows_only_the_leads_it_computed(tmp_path):
    assert _summary_leads([5.0]) == [5.0]
    assert _summary_leads(np.array([0.02, 0.2, 1.0])) == [0.02, 0.2, 1.0]
    assert _summary_leads([0.02, 0.2, 0.6, 1.0, 2.0, 5.0]) == [0.02, 0.6, 1.0, 5.0]
    args = [*EVALUATE, "--models", "last", "--leads", "5", "--dofs", "z", "--out", tmp_path / "o"]
    result = _invoke(args)
    assert result.exit_code == 0, result.output
    summary = [line for line in result.stderr.splitlines() if line.startswith("Last value")]
    assert summary and all(" 5s U=" in line and "2s" not in line for line in summary)
