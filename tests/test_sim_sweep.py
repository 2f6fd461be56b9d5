"""Parameter sweeps (swell.sim.sweep, swell.report.sweep, `swell sweep`): key paths, grids,
failures, Dask, and the sweep's files."""

from __future__ import annotations

import csv
import json

import pytest

from swell.errors import ScenarioError
from swell.report.sweep import (
    KNOWN_METRICS,
    check_metric,
    metric_value,
    scenario_metric,
    sweep_console_table,
    sweep_rows,
    write_sweep,
)
from swell.sim.sweep import (
    TIMING_METRICS,
    SweepError,
    SweepParameter,
    SweepResult,
    VariantResult,
    build_variants,
    parse_set,
    run_sweep,
    scenario_data,
)

# A small Chapter 4 scenario: ch4_unconstrained without the tuned baselines (their grid search
# would dominate the run time), PID and PEEC L=5 only.
MINI_TOML = """
name = "mini_sweep"
description = "test scenario"
robot = "sawyer"
rate = 100.0
duration = 60.0
warmup = 2.0
skip = 0.2
baseline = "pid"

[base]
kind = "preset"
preset = "antarctic_auv"
seed = 1

[reference]
kind = "shuttle"
start = [0.6, -0.2, 0.3]
end = [0.6, 0.2, 0.3]
t_start = 0.2
leg = 4.0
pause = 1.0
legs = 3
rpy = [3.14159265, 0.0, 0.0]

[[methods]]
name = "pid"
controller = "pid"

[[methods]]
name = "peec_L5"
controller = "peec"
horizon = 5
"""


@pytest.fixture
def mini() -> dict:
    import tomllib

    return tomllib.loads(MINI_TOML)


def _plain_metrics(result) -> list[dict]:
    """Every variant's metrics without the wall-clock timings, for exact comparison."""
    return [
        {
            "params": v.params,
            "status": v.status,
            "methods": {
                name: {k: x for k, x in m["metrics"].items() if k not in TIMING_METRICS}
                for name, m in v.methods.items()
            },
            "settings": {name: m["settings"] for name, m in v.methods.items()},
        }
        for v in result.variants
    ]


# ---------------------------------------------------------------- --set syntax and grids
def test_parse_set_reads_toml_values():
    assert parse_set("base.hs=1,2.5").values == (1, 2.5)
    assert parse_set("methods[1].constrained=true,false").values == (True, False)
    p = parse_set('forecast.model="arma:5,0",arma:2,0,gp')
    assert p.values == ("arma:5,0", "arma:2", 0, "gp")  # quote a value holding a comma
    assert parse_set("reference.end=[0.6, 0.2, 0.3],[0.6,0.1,0.3]").values == (
        [0.6, 0.2, 0.3],
        [0.6, 0.1, 0.3],
    )
    assert parse_set("base.preset=antarctic_auv,spir").values == ("antarctic_auv", "spir")


@pytest.mark.parametrize(
    "text, words",
    [
        ("base.hs", "KEY=V1,V2"),
        ("=1,2", "no key"),
        ("base.hs=", "no values"),
        ("base.hs=1,,2", "empty value"),
        ("methods[.horizon=1", "bad parameter key"),
        ("base.hs=[1,2", "unbalanced"),
        ("base.hs=1 2", "cannot read value"),
    ],
)
def test_parse_set_errors_name_the_problem(text, words):
    with pytest.raises(SweepError, match=words):
        parse_set(text)


def test_grid_is_the_cartesian_product_and_zip_pairs(mini):
    a = SweepParameter("methods[1].horizon", (3, 5, 8))
    b = SweepParameter("base.hs", (1.0, 2.0))
    grid = build_variants(mini, [a, b])
    assert [tuple(v.params.values()) for v in grid] == [
        (3, 1.0),
        (3, 2.0),
        (5, 1.0),
        (5, 2.0),
        (8, 1.0),
        (8, 2.0),
    ]
    assert grid[3].data["methods"][1]["horizon"] == 5 and grid[3].data["base"]["hs"] == 2.0
    assert "hs" not in mini["base"]  # the scenario's data is not edited
    zipped = build_variants(mini, [a, SweepParameter("base.hs", (1.0, 2.0, 3.0))], mode="zip")
    assert [tuple(v.params.values()) for v in zipped] == [(3, 1.0), (5, 2.0), (8, 3.0)]
    with pytest.raises(SweepError, match="one length"):
        build_variants(mini, [a, b], mode="zip")
    with pytest.raises(SweepError, match="more than once"):
        build_variants(mini, [a, a])
    by_name = build_variants(mini, [SweepParameter("methods[peec_L5].horizon", (7,))])
    assert by_name[0].data["methods"][1]["horizon"] == 7


@pytest.mark.parametrize(
    "key, words",
    [
        ("base.hss", "unknown parameter key 'base.hss'"),
        ("sensr.latency", "unknown parameter key 'sensr.latency'"),
        ("methods[0].horizon", "unknown parameter key 'methods\\[0\\].horizon'"),  # PID: no L
        ("methods[7].horizon", "'methods' has 2 entries"),
        ("methods[peec_L9].horizon", "no entry of 'methods' is named 'peec_L9'"),
        ("base.hs.x", "unknown parameter key 'base.hs.x'"),
        ("duration.x", "is the value 60.0"),
    ],
)
def test_unknown_key_path_is_an_error_before_running(mini, key, words):
    with pytest.raises(SweepError, match=words):
        build_variants(mini, [SweepParameter(key, (1.0,))])


def test_optional_keys_absent_from_the_file_are_known(mini):
    # [sensor], base.hs and limits.joint_speed_rpm are not in the file but the loader reads them
    params = [
        SweepParameter("sensor.latency", (0.02,)),
        SweepParameter("base.hs", (1.5,)),
        SweepParameter("limits.joint_speed_rpm", (10.0,)),
        SweepParameter("duration", (5.0,)),
    ]
    (variant,) = build_variants(mini, params)
    assert variant.error == "" and variant.data["sensor"] == {"latency": 0.02}


def test_metric_names_are_checked():
    check_metric("position_error_mm.mean")
    check_metric("sum_abs_torque_Nm.mean")
    check_metric("max_joint_speed_ratio")
    for bad in ("position_error.mean", "position_error_mm.avg", "nope"):
        with pytest.raises(SweepError, match="unknown metric"):
            check_metric(bad)


# ---------------------------------------------------------------- running
@pytest.mark.slow
def test_rejected_and_failing_variants_are_reported_and_the_others_run(mini, tmp_path):
    params = [
        SweepParameter("methods[peec_L5].horizon", (0, 3)),  # 0: the loader rejects it
        SweepParameter("reference.end", ([0.6, 0.2, 0.3], [3.0, 0.0, 0.3])),  # unreachable
    ]
    result = run_sweep(mini, params, workers=1, duration=0.5)
    status = [(v.params["methods[peec_L5].horizon"], v.status) for v in result.variants]
    assert status == [(0, "invalid"), (0, "invalid"), (3, "ok"), (3, "failed")]
    rejected = result.variants[0]
    assert "'methods[1].horizon' must be >= 1, got 0" in rejected.error
    assert rejected.params == {"methods[peec_L5].horizon": 0, "reference.end": [0.6, 0.2, 0.3]}
    assert "reference.end" in result.variants[3].error  # the IK error names the key
    ok = result.variants[2]
    assert (
        set(ok.methods) == {"pid", "peec_L5"} and ok.methods["peec_L5"]["settings"]["horizon"] == 3
    )
    # every numeric metric a run produces is known to --metric
    names = {k for k, v in ok.methods["pid"]["metrics"].items() if not isinstance(v, str | list)}
    assert names <= set(KNOWN_METRICS)

    files = write_sweep(result, tmp_path)
    rows = list(csv.DictReader(files["csv"].open()))
    assert len(rows) == 3 + 2  # the failures have a row each, the good variant one per method
    assert [r["status"] for r in rows].count("invalid") == 2
    failed = [r for r in rows if r["status"] == "failed"]
    assert failed and failed[0]["reference.end"] == "[3.0, 0.0, 0.3]" and failed[0]["error"]
    md = files["markdown"].read_text()
    assert "## Failed variants" in md and "must be >= 1, got 0" in md
    doc = json.loads(files["json"].read_text())
    assert doc["failures"] == 3 and doc["variants"][2]["methods"]["pid"]["metrics"]
    assert files["plot"].stat().st_size > 5000


@pytest.mark.slow
def test_dask_local_processes_equal_in_process_exactly(mini):
    """A real LocalCluster of two worker processes gives bit-identical metrics."""
    params = [SweepParameter("methods[1].horizon", (3, 6))]
    sequential = run_sweep(mini, params, workers=1, duration=1.0)
    seen = []
    parallel = run_sweep(
        mini, params, workers=2, duration=1.0, progress=lambda d, t, r: seen.append((d, t))
    )
    assert parallel.runner["workers"] == 2 and "LocalCluster" in parallel.runner["scheduler"]
    assert sequential.runner["scheduler"] == "in-process"
    assert all(v.status == "ok" for v in parallel.variants)
    assert _plain_metrics(parallel) == _plain_metrics(sequential)
    assert sorted(seen) == [(1, 2), (2, 2)]
    # the horizon really changed the run
    a, b = (v.methods["peec_L5"]["metrics"]["position_error_mm"] for v in sequential.variants)
    assert a != b


# ---------------------------------------------------------------- CLI
@pytest.mark.slow
def test_cli_writes_the_files(tmp_path):
    from typer.testing import CliRunner

    from swell.cli import app

    scenario = tmp_path / "mini.toml"
    scenario.write_text(MINI_TOML)
    out = tmp_path / "out"
    r = CliRunner().invoke(
        app,
        [
            "sweep",
            str(scenario),
            "--set",
            "base.hs=0.5,1.0",
            "--workers",
            "1",
            "--duration",
            "0.5",
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    for name in ("sweep.csv", "sweep.md", "sweep.json", "sweep_position_error_mm.mean.png"):
        assert (out / name).is_file(), name
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [(r["base.hs"], r["method"]) for r in rows] == [
        ("0.5", "pid"),
        ("0.5", "peec_L5"),
        ("1.0", "pid"),
        ("1.0", "peec_L5"),
    ]
    assert float(rows[0]["position_error_mm.mean"]) > 0
    assert "variants" in r.output and "wrote 4 files" in r.output


@pytest.mark.parametrize(
    "args, words",
    [
        (["--set", "base.hs"], "expected KEY=V1,V2"),
        (["--set", "base.hss=1,2"], "unknown parameter key 'base.hss'"),
        (["--set", "base.hs=1", "--metric", "nope"], "unknown metric 'nope'"),
        ([], "at least one --set"),
    ],
)
def test_cli_usage_errors(tmp_path, args, words):
    from typer.testing import CliRunner

    from swell.cli import app

    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["sweep", "ch4_unconstrained", *args, "--out", str(out)])
    assert r.exit_code == 2
    assert words in " ".join(r.output.split())
    assert not out.exists()


def test_cli_reports_a_rejected_value_with_its_variant(tmp_path):
    from typer.testing import CliRunner

    from swell.cli import app

    scenario = tmp_path / "mini.toml"
    scenario.write_text(MINI_TOML)
    args = ["sweep", str(scenario), "--set", "methods[1].horizon=0", "--workers", "1"]
    r = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "out")])
    assert r.exit_code == 1
    text = " ".join(r.output.split())
    assert "rejected by the scenario loader: methods[1].horizon=0" in text
    assert "1 of 1 variant(s) failed" in text


def test_scenario_data_by_name_and_errors(tmp_path):
    data, source = scenario_data("ch4_unconstrained")
    assert data["name"] == "ch4_unconstrained" and source.endswith("ch4_unconstrained.toml")
    with pytest.raises((FileNotFoundError, ScenarioError)):
        scenario_data(tmp_path / "missing.toml")


# ---------------------------------------------------------------- the files, without running
def _made_up_sweep() -> SweepResult:
    """Two ok variants (one with a diverged torque-level run), one invalid; nothing runs."""

    def method(mean: float, torque: float, diverged: bool = False) -> dict:
        metrics = {
            "position_error_mm": {"mean": mean, "max": 2 * mean},
            "angle_error_deg": {"mean": 0.1},
            "max_joint_speed_ratio": 0.5,
            "max_joint_speed_ratio_actual": 0.7,
            "sum_abs_torque_Nm": {"mean": torque},
            "torque_limit_violations": 0,
            "diverged": diverged,
        }
        if diverged:
            metrics["divergence"] = "error 300 mm at t = 1.00 s"
        return {"metrics": metrics, "settings": {}, "label": "", "torque_level": True}

    p = SweepParameter("methods[1].gamma", (0.5, 1.0, float("nan")))
    variants = [
        VariantResult(0, {p.key: 0.5}, "ok", methods={"wln": method(1.0, 100.0)}),
        VariantResult(1, {p.key: 1.0}, "ok", methods={"wln": method(2.0, 90.0, True)}),
        VariantResult(2, {p.key: float("nan")}, "invalid", error="bad [methods] gamma"),
    ]
    return SweepResult("made_up", "made_up.toml", [p], "grid", None, variants, {"workers": 1})


def test_write_sweep_tables_json_and_plot_of_a_torque_sweep(tmp_path):
    result = _made_up_sweep()
    files = write_sweep(result, tmp_path)  # default metric: torque, a torque method ran
    assert files["plot"].name == "sweep_sum_abs_torque_Nm.mean.png"
    assert files["plot"].stat().st_size > 5000
    rows = list(csv.DictReader(files["csv"].open()))
    assert [(r["methods[1].gamma"], r["status"]) for r in rows] == [
        ("0.5", "ok"),
        ("1.0", "ok"),
        ("", "invalid"),  # non-finite: empty
    ]
    assert rows[1]["diverged"] == "True" and rows[1]["error"].startswith("error 300 mm")
    assert rows[0]["sum_abs_torque_Nm.mean"] == "100.0" and rows[2]["position_error_mm.mean"] == ""
    md = files["markdown"].read_text()
    assert "mean sum \\|tau\\| (N m)" in md and "DIVERGED" in md
    assert "- methods[1].gamma=nan (invalid): bad [methods] gamma" in md
    doc = json.loads(files["json"].read_text())  # strict JSON: NaN written as null
    assert doc["metric"] == "sum_abs_torque_Nm.mean" and doc["failures"] == 1
    assert doc["parameters"][0]["values"] == [0.5, 1.0, None]
    assert doc["variants"][2]["parameters"] == {"methods[1].gamma": None}
    assert [r["method"] for r in sweep_rows(result)] == ["wln", "wln", ""]
    assert metric_value(doc["variants"][0]["methods"]["wln"]["metrics"], "angle_error_deg.mean")
    assert metric_value({}, "position_error_mm.mean") is None


def test_sweep_console_table_prints_brackets_literally():
    from rich.console import Console

    result = _made_up_sweep()
    console = Console(record=True, width=120)
    console.print(sweep_console_table(result, "position_error_mm.mean"))
    text = console.export_text()
    assert "methods[1].gamma" in text and "2.000 DIVERGED" in text and "INVALID" in text


def test_default_metric_of_a_scenario(mini):
    assert scenario_metric(mini) == "position_error_mm.mean"
    data, _ = scenario_data("ch6_heavy_lifting")
    assert scenario_metric(data) == "sum_abs_torque_Nm.mean"


# ---------------------------------------------------------------- --methods
def test_select_methods_keeps_the_named_methods_in_order(mini):
    from swell.sim.sweep import select_methods

    data, source = scenario_data("ch6_heavy_lifting")
    sel = select_methods(data, ["ejtm", "wln_g05"], source)
    assert [m["name"] for m in sel.data["methods"]] == ["ejtm", "wln_g05"]
    assert sel.baseline == "wln_g05" and sel.data["baseline"] == "wln_g05"  # kept: unchanged
    assert "tuning" not in sel.data and "tuning" in sel.dropped  # no tuned method kept
    assert len(data["methods"]) == 5 and "tuning" in data  # the scenario's data is not edited
    tuned = select_methods(data, ["wln_tuned", "ejtm"], source)
    assert tuned.data["tuning"] == data["tuning"] and tuned.dropped == []
    # the baseline dropped: the first kept method, with a note
    sel = select_methods(mini, ["peec_L5"])
    assert sel.baseline == "peec_L5" and sel.data["baseline"] == "peec_L5"
    assert any("baseline 'pid' is not among --methods: 'peec_L5'" in n for n in sel.notes)


def test_select_methods_drops_keys_the_kept_methods_do_not_read():
    from swell.sim.scenario import parse_scenario
    from swell.sim.sweep import select_methods

    data, source = scenario_data("ch6_moving_base")
    sel = select_methods(data, ["wln", "ejtm"], source)  # neither forecasts (horizon 0)
    assert "forecast" not in sel.data and "forecast.model" in sel.dropped
    assert any("'forecast.model' dropped" in n for n in sel.notes)
    parse_scenario(sel.data, source)  # the loader accepts it
    keep = select_methods(data, ["wln", "ejtm_pjtm"], source)
    assert keep.data["forecast"] == {"model": "perfect"}
    # a latency study keeps the kept methods of its [sweep] table
    data, source = scenario_data("ch4_latency")
    sel = select_methods(data, ["peec_L10"], source)
    assert sel.data["sweep"]["methods"] == ["peec_L10"]


@pytest.mark.parametrize(
    "names, words",
    [
        (["nope"], r"\['nope'\] not in the scenario 'ch6_heavy_lifting'; its methods: \['wln_g02'"),
        ([], "at least one method"),
        (["ejtm", ""], "at least one method"),
        (["ejtm", "ejtm"], "more than once"),
    ],
)
def test_select_methods_errors(names, words):
    from swell.sim.sweep import select_methods

    data, source = scenario_data("ch6_heavy_lifting")
    with pytest.raises(SweepError, match=words):
        select_methods(data, names, source)


def test_build_variants_with_methods_resolves_keys_against_the_scenario():
    data, source = scenario_data("ch6_heavy_lifting")
    params = [parse_set("initial.seed=0,1"), parse_set("methods[4].alpha=0.5")]  # [4]: ejtm
    variants = build_variants(data, params, "grid", source, methods=["ejtm", "wln_g05"])
    assert [v.error for v in variants] == ["", ""]
    assert [m["name"] for m in variants[1].data["methods"]] == ["ejtm", "wln_g05"]
    assert variants[1].data["methods"][0]["alpha"] == 0.5
    assert variants[1].data["initial"] == {"seed": 1}
    assert variants[1].params == {"initial.seed": 1, "methods[4].alpha": 0.5}  # as given
    for key, words in [
        ("methods[0].gamma=1", "sets method 'wln_g02', which --methods leaves out"),
        ("methods[wln_tuned].label=x", "sets method 'wln_tuned'"),
        ("tuning.duration=3", "drops 'tuning'"),
    ]:
        with pytest.raises(SweepError, match=words):
            build_variants(data, [parse_set(key)], methods=["ejtm", "wln_g05"])


@pytest.mark.slow
def test_run_sweep_and_cli_with_methods(mini, tmp_path):
    from typer.testing import CliRunner

    from swell.cli import app

    result = run_sweep(
        mini, [parse_set("base.hs=1.0")], workers=1, duration=0.3, methods=["peec_L5"]
    )
    (variant,) = result.variants
    assert variant.status == "ok" and set(variant.methods) == {"peec_L5"}
    assert variant.baseline == "peec_L5" and result.methods == ["peec_L5"]
    assert "is the baseline instead" in result.method_notes[0]

    scenario = tmp_path / "mini.toml"
    scenario.write_text(MINI_TOML)
    out = tmp_path / "out"
    args = ["sweep", str(scenario), "--set", "base.hs=0.5,1.0", "--methods", "peec_L5"]
    r = CliRunner().invoke(app, [*args, "--workers", "1", "--duration", "0.3", "--out", str(out)])
    assert r.exit_code == 0, r.output
    text = " ".join(r.output.split())
    assert "methods: peec_L5 (baseline peec_L5)" in text and "is the baseline instead" in text
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [r["method"] for r in rows] == ["peec_L5", "peec_L5"]
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["methods"] == ["peec_L5"] and doc["method_notes"]
    assert "- methods (--methods): peec_L5" in (out / "sweep.md").read_text()


def test_cli_unknown_method_is_a_usage_error(tmp_path):
    from typer.testing import CliRunner

    from swell.cli import app

    out = tmp_path / "out"
    args = ["sweep", "ch6_heavy_lifting", "--set", "initial.seed=0,1", "--methods", "ejtm,wln"]
    r = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert r.exit_code == 2
    text = " ".join(r.output.split())
    assert "['wln'] not in the scenario" in text and "'wln_g05'" in text
    assert not out.exists()
