"""scripts/start_study.py: claims over the variants of sweeps, on hand-made sweep.json files whose
answers are known."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
METRIC = "sum_abs_torque_Nm.mean"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("start_study", ROOT / "scripts/start_study.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["start_study"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def run(torque, valid=True, torque_violations=0, first_limit=None, diverged=False) -> dict:
    metrics = {
        "sum_abs_torque_Nm": {"mean": torque},
        "valid": valid,
        "diverged": diverged,
        "torque_limit_violations": torque_violations,
        "first_joint_limit_s": first_limit,
    }
    return {"metrics": metrics, "settings": {}, "label": "", "torque_level": True}


def variant(index, params, methods, status="ok") -> dict:
    return {"index": index, "parameters": params, "status": status, "methods": methods}


def sweep_doc(variants, scenario="made_up", keys=("initial.seed",)) -> dict:
    return {
        "scenario": scenario,
        "mode": "grid",
        "duration": None,
        "parameters": [{"key": k, "values": [0]} for k in keys],
        "failures": sum(v["status"] != "ok" for v in variants),
        "variants": variants,
    }


def pairs(study, a_values, b_values, **kw):
    """A sweep of one variant per (a, b) pair, loaded."""
    vs = [
        variant(i, {"initial.seed": i}, {"a": run(a), "b": run(b)})
        for i, (a, b) in enumerate(zip(a_values, b_values, strict=True))
    ]
    return study.Sweep("s.json", sweep_doc(vs, **kw))


# ---------------------------------------------------------------- claims
def test_parse_claim_forms(study):
    c = study.parse_claim("ch5 PJTM L=30 below WLN: pjtm_L30 < wln on sum_abs_torque_Nm.mean")
    assert (c.label, c.kind, c.methods, c.op, c.metric) == (
        "ch5 PJTM L=30 below WLN",
        "compare",
        ("pjtm_L30", "wln"),
        "<",
        METRIC,
    )
    c = study.parse_claim("a > b on position_error_mm.mean in ch4_unconstrained")
    assert c.label == c.text == "a > b on position_error_mm.mean in ch4_unconstrained"
    assert c.op == ">" and c.scenario == "ch4_unconstrained"
    c = study.parse_claim("wln_g05 crosses a joint limit: fraction invalid of wln_g05")
    assert (c.kind, c.prop, c.methods) == ("fraction", "invalid", ("wln_g05",))
    c = study.parse_claim("ejtm keeps limits: fraction valid of ejtm in ch6_blasting")
    assert c.scenario == "ch6_blasting" and c.label == "ejtm keeps limits"
    for bad, words in [
        ("pjtm is better", "cannot read claim"),
        ("a < a on x", "with itself"),
        ("fraction happy of a", "not one of"),
    ]:
        with pytest.raises(study.StudyError, match=words):
            study.parse_claim(bad)


# ---------------------------------------------------------------- statistics
def test_known_answer_constant_difference_holds(study):
    s = pairs(study, [90.0] * 10, [100.0] * 10)
    ev = study.evaluate(study.parse_claim(f"a < b on {METRIC}"), [s])
    r = ev.result["all"]
    assert r["n"] == 10 and r["mean"] == pytest.approx(0.1) and r["median"] == pytest.approx(0.1)
    assert r["interval_95"] == pytest.approx([0.1, 0.1]) and r["mean_ci_95"] == pytest.approx(
        [0.1, 0.1]
    )
    assert r["fraction_holds"] == 1.0 and r["mean_a"] == 90.0 and r["mean_b"] == 100.0
    assert ev.result["verdict"] == "holds" and ev.result["dropped"] == {}
    # the reverse claim: B lower than A does not hold anywhere
    ev = study.evaluate(study.parse_claim(f"b < a on {METRIC}"), [s])
    assert ev.result["all"]["mean"] == pytest.approx(1 - 100 / 90)
    assert ev.result["verdict"] == "does not hold"
    ev = study.evaluate(study.parse_claim(f"b > a on {METRIC}"), [s])
    assert ev.result["verdict"] == "holds"  # '>': higher, d < 0 on the thesis's side


def test_percentile_interval_and_bootstrap_are_numpy_and_seeded(study):
    d = np.arange(1.0, 101.0) / 1000  # 0.001 ... 0.1
    s = pairs(study, list(100 * (1 - d)), [100.0] * 100)
    ev = study.evaluate(study.parse_claim(f"a < b on {METRIC}"), [s], resamples=2000, seed=3)
    r = ev.result["all"]
    assert r["interval_95"] == pytest.approx(np.percentile(d, [2.5, 97.5]))
    rng = np.random.default_rng(3)
    means = d[rng.integers(0, 100, (2000, 100))].mean(axis=1)
    assert r["mean_ci_95"] == pytest.approx(np.percentile(means, [2.5, 97.5]))
    assert r["mean_ci_95"][0] < d.mean() < r["mean_ci_95"][1]
    again = study.evaluate(study.parse_claim(f"a < b on {METRIC}"), [s], resamples=2000, seed=3)
    assert again.result["all"]["mean_ci_95"] == r["mean_ci_95"]


def test_wilson_interval(study):
    lo, hi = study.wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert study.wilson(0, 10)[0] == 0.0 and study.wilson(10, 10)[1] == 1.0
    assert all(math.isnan(x) for x in study.wilson(0, 0))


# ---------------------------------------------------------------- verdict thresholds
@pytest.mark.parametrize(
    "d, verdict",
    [
        ([0.1] * 9 + [-0.05], "holds"),  # 90% and the CI of the mean > 0
        ([0.1] * 8 + [-0.05] * 2, "holds from some starts (80.0%)"),
        ([0.001] * 9 + [-0.9], "holds from some starts (90.0%)"),  # 90%, but the mean is < 0
        ([0.1] + [-0.05] * 9, "holds from some starts (10.0%)"),
        ([0.1] + [-0.05] * 10, "does not hold"),  # 1 of 11: 9.1%
        ([-0.05] * 10, "does not hold"),
        ([0.0] * 10, "does not hold"),  # a tie is not 'lower'
    ],
)
def test_comparison_verdict_thresholds(study, d, verdict):
    s = pairs(study, [100 * (1 - x) for x in d], [100.0] * len(d))
    ev = study.evaluate(study.parse_claim(f"a < b on {METRIC}"), [s])
    assert ev.result["verdict"] == verdict


def test_verdict_functions_at_the_boundaries(study):
    stats = {"n": 20, "fraction_holds": 0.9, "mean_ci_95": [0.01, 0.2]}
    assert study.compare_verdict(stats, "<")[0] == "holds"
    assert study.compare_verdict({**stats, "mean_ci_95": [0.0, 0.2]}, "<")[0].startswith(
        "holds from some starts"
    )  # the CI must exclude 0
    assert study.compare_verdict({**stats, "mean_ci_95": [-0.2, -0.01]}, ">")[0] == "holds"
    assert study.compare_verdict({**stats, "fraction_holds": 0.89}, "<")[0] == (
        "holds from some starts (89.0%)"
    )
    assert study.compare_verdict({"n": 0}, "<")[0] == "no data"
    assert study.fraction_verdict(9, 10)[0] == "holds"
    assert study.fraction_verdict(1, 10)[0] == "holds from some starts (10.0%)"
    assert study.fraction_verdict(0, 10)[0] == "does not hold"
    assert "indicative only" in study.fraction_verdict(9, 9)[1]
    assert "indicative only" not in study.fraction_verdict(10, 10)[1]


# ---------------------------------------------------------------- pairing and dropping
def test_only_variants_with_both_runs_are_paired_and_the_dropped_counted(study):
    vs = [
        variant(0, {"initial.seed": 0}, {"a": run(90.0), "b": run(100.0)}),
        variant(1, {"initial.seed": 1}, {"a": run(80.0), "b": run(100.0)}),
        variant(2, {"initial.seed": 2}, {}, status="failed"),
        variant(3, {"initial.seed": 3}, {}, status="invalid"),
        variant(4, {"initial.seed": 4}, {"a": run(90.0)}),  # b missing
        variant(5, {"initial.seed": 5}, {"a": run(None), "b": run(100.0)}),  # a: no value
        variant(6, {"initial.seed": 6}, {"a": run(90.0), "b": run(0.0)}),  # 1 - a/0
        variant(7, {"initial.seed": 7}, {"a": run(120.0), "b": run(100.0, valid=False)}),
    ]
    s = study.Sweep("s.json", sweep_doc(vs))
    ev = study.evaluate(study.parse_claim(f"a < b on {METRIC}"), [s])
    assert ev.considered == 8 and ev.result["paired"] == 3
    assert ev.result["dropped"] == {
        "variant failed (did not run)": 1,
        "variant invalid (did not run)": 1,
        "b not run in this variant": 1,
        f"{METRIC} missing or not finite for a": 1,
        f"{METRIC} of b is 0 (1 - A/B undefined)": 1,
    }
    assert [r["index"] for r in ev.rows] == [0, 1, 7]
    assert ev.result["all"]["mean"] == pytest.approx((0.1 + 0.2 - 0.2) / 3)
    assert ev.result["both_valid"]["n"] == 2  # variant 7's b run is invalid
    assert ev.result["both_valid"]["mean"] == pytest.approx(0.15)
    # runs of each method: every run that exists, paired or not
    runs = ev.result["runs"]
    assert runs["a"]["runs"] == 6 and runs["b"]["runs"] == 5 and runs["b"]["invalid"] == 1
    # --valid-only pairs only both-valid variants, and says why 7 went
    ev = study.evaluate(study.parse_claim(f"a < b on {METRIC}"), [s], valid_only=True)
    assert ev.result["paired"] == 2 and ev.result["dropped"]["a run is invalid (--valid-only)"] == 1


def test_fraction_claims_and_run_properties(study):
    vs = [
        variant(0, {"initial.seed": 0}, {"w": run(1.0, valid=False, first_limit=0.0)}),
        variant(1, {"initial.seed": 1}, {"w": run(1.0, valid=False, first_limit=3.2)}),
        variant(2, {"initial.seed": 2}, {"w": run(1.0, torque_violations=4)}),
        variant(3, {"initial.seed": 3}, {"w": run(1.0, valid=False, diverged=True)}),
        variant(4, {"initial.seed": 4}, {}, status="failed"),
    ]
    s = study.Sweep("s.json", sweep_doc(vs))
    ev = study.evaluate(study.parse_claim("fraction invalid of w"), [s])
    assert ev.result["all"]["n"] == 4 and ev.result["all"]["holds"] == 3
    assert ev.result["verdict"] == "holds from some starts (75.0%)"
    assert ev.result["dropped"] == {"variant failed (did not run)": 1}
    runs = ev.result["runs"]["w"]
    assert (runs["runs"], runs["invalid"], runs["diverged"], runs["torque_violations"]) == (
        4,
        3,
        1,
        1,
    )
    assert runs["limit_at_start"] == 1
    assert study.evaluate(study.parse_claim("fraction valid of w"), [s]).result["all"]["holds"] == 1
    ev = study.evaluate(study.parse_claim("fraction no_torque_violations of w"), [s])
    assert ev.result["all"]["holds"] == 3


def test_breakdown_by_base_seed_and_several_sweeps(study):
    def doc(scenario, offset):
        vs = []
        for i, (start, sea) in enumerate((s, b) for b in (1, 2) for s in (0, 1)):
            a = 90.0 if sea == 1 else 110.0  # holds on sea state 1 only
            vs.append(
                variant(
                    i,
                    {"initial.seed": start, "base.seed": sea},
                    {"a": run(a + offset), "b": run(100.0)},
                )
            )
        return sweep_doc(vs, scenario, keys=("initial.seed", "base.seed"))

    one = study.Sweep("one.json", doc("x", 0.0))
    two = study.Sweep("two.json", doc("y", 1.0))
    claim = study.parse_claim(f"a < b on {METRIC}")
    ev = study.evaluate(claim, [one, two])  # pooled: 8 variants
    assert ev.result["paired"] == 8 and ev.sweeps == ["one.json", "two.json"]
    assert ev.result["group_keys"] == ["base.seed"]
    by = ev.result["by"]["base.seed"]
    assert by["1"]["n"] == 4 and by["1"]["fraction_holds"] == 1.0
    assert by["2"]["fraction_holds"] == 0.0
    assert ev.result["verdict"] == "holds from some starts (50.0%)"
    only = study.evaluate(study.parse_claim(f"a < b on {METRIC} in y"), [one, two])
    assert only.sweeps == ["two.json"] and only.result["paired"] == 4
    by_start = study.evaluate(claim, [one], by=["initial.seed"]).result["by"]
    assert set(by_start) == {"initial.seed"} and by_start["initial.seed"]["0"]["n"] == 2


def test_claim_errors_name_what_is_missing(study):
    s = pairs(study, [90.0], [100.0])
    for text, words in [
        (f"a < c on {METRIC}", r"no sweep ran \['c'\]; methods: \['a', 'b'\]"),
        (f"x < y on {METRIC}", "no sweep ran"),
        (f"a < b on {METRIC} in other", "no sweep of scenario 'other'"),
        ("a < b on no_such.metric", "no run has the metric 'no_such.metric'"),
    ]:
        with pytest.raises(study.StudyError, match=words):
            study.evaluate(study.parse_claim(text), [s])


# ---------------------------------------------------------------- command line
def test_main_writes_markdown_and_json(study, tmp_path):
    vs = [
        variant(i, {"initial.seed": i}, {"pjtm": run(90.0 + i), "wln": run(100.0, valid=i != 0)})
        for i in range(12)
    ]
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "sweep.json").write_text(json.dumps(sweep_doc(vs)))
    out = tmp_path / "claims.md"
    code = study.main(
        [
            "--sweep",
            str(tmp_path / "s"),  # the folder is enough
            "--claim",
            f"PJTM below WLN: pjtm < wln on {METRIC}",
            "--claim",
            "wln crosses: fraction invalid of wln",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    md = out.read_text()
    assert (
        "## PJTM below WLN" in md
        and "| PJTM below WLN | 12 of 12 | holds from some starts (83.3%) |" in md
    )
    assert "Verdict rules:" in md and ">= 90%" in md and "10-90%" in md
    assert "| wln crosses | 12 of 12 | does not hold |" in md  # 1 of 12
    doc = json.loads(out.with_suffix(".json").read_text())
    first = doc["claims"][0]
    assert first["paired"] == 12 and len(first["rows"]) == 12 and first["all"]["holds"] == 10
    assert doc["thresholds"] == {"holds": 0.9, "some": 0.1}
    claims = tmp_path / "claims.txt"
    claims.write_text(f"# a comment\npjtm < wln on {METRIC}\n\n")
    assert (
        study.main(["--sweep", str(tmp_path / "s"), "--claims", str(claims), "--out", str(out)])
        == 0
    )


@pytest.mark.parametrize(
    "claim",
    ["nonsense", f"pjtm < nope on {METRIC}", "pjtm < wln on not_a_metric"],
)
def test_main_usage_errors_exit_2(study, tmp_path, claim, capsys):
    path = tmp_path / "sweep.json"
    vs = [variant(0, {"initial.seed": 0}, {"pjtm": run(90.0), "wln": run(100.0)})]
    path.write_text(json.dumps(sweep_doc(vs)))
    code = study.main(["--sweep", str(path), "--claim", claim, "--out", str(tmp_path / "c.md")])
    assert code == 2 and "error:" in capsys.readouterr().err
    assert not (tmp_path / "c.md").exists()


def test_diverged_runs_are_not_paired_unless_asked(study):
    vs = [
        variant(0, {"initial.seed": 0}, {"a": run(90.0), "b": run(100.0)}),
        variant(
            1, {"initial.seed": 1}, {"a": run(0.0, valid=False, diverged=True), "b": run(100.0)}
        ),
    ]
    s = study.Sweep("s.json", sweep_doc(vs))
    claim = study.parse_claim(f"a < b on {METRIC}")
    ev = study.evaluate(claim, [s])
    assert ev.result["paired"] == 1
    assert ev.result["dropped"] == {"a diverged (the run stopped early)": 1}
    assert ev.result["runs"]["a"]["diverged"] == 1  # still counted among a's runs
    ev = study.evaluate(claim, [s], keep_diverged=True)
    assert ev.result["paired"] == 2 and ev.result["all"]["fraction_holds"] == 1.0
