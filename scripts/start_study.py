"""How robust is a thesis claim to the start configuration (and the sea state)? Read sweeps.

Reads one or more ``sweep.json`` files (``swell sweep ... --out DIR``; a variant per start
``initial.seed`` and, say, sea state ``base.seed``) and, for each claim, writes the distribution
over the variants to Markdown and JSON.

A claim is ``[LABEL:] BODY``, BODY one of

- ``A < B on METRIC [in SCENARIO]``: the thesis says method A's METRIC (a dotted metric path,
  ``sum_abs_torque_Nm.mean``) is lower than method B's (lower is better); ``A > B``: higher.
  Per variant where both runs exist, the relative difference d = 1 - A/B (> 0: A lower); its
  mean, median, 95% interval (2.5-97.5 percentiles), a seeded bootstrap 95% CI of the mean, and
  the fraction of variants where the ordering holds (A < B strictly; A > B for ``>``).
- ``fraction PROPERTY of M [in SCENARIO]``: the thesis says method M's runs have PROPERTY, one
  of ``valid`` (no joint reached or passed a limit, no divergence), ``invalid``, ``diverged``,
  ``torque_violations`` (a torque limit exceeded on some tick), ``no_torque_violations``; the
  fraction of variants where it does, with a Wilson 95% interval.

``in SCENARIO`` restricts the claim to the sweeps of that scenario; otherwise a claim uses every
sweep holding one of its methods. Only variants that ran (status ok) with both methods, neither
run diverged (a diverged run stops early: its mean covers another time span; ``--keep-diverged``
pairs them anyway), a finite metric and B != 0 are paired; the others are counted by reason.
For every claim, the fraction of runs of each method that are invalid, diverged, exceeded a
torque limit or were at a joint limit from t = 0 (the start itself) is listed, and the results
are broken down by ``--by KEY`` (default: ``base.seed`` when a sweep varies it).

Verdicts (stated in the output): a comparison "holds" if the ordering holds on >= 90% of the
paired variants and the bootstrap CI of the mean of d excludes 0 on the thesis's side, "holds from
some starts (X%)" if it holds on 10-90% (or on >= 90% while the CI does not exclude 0), "does not
hold" below 10%; a fraction claim "holds" at >= 90%, "holds from some starts (X%)" at 10-90%,
"does not hold" below 10%. With ``--valid-only`` the comparison pairs only variants where both
runs are valid (otherwise both the all-runs and the both-valid rows are shown and the verdict uses
all runs, as the thesis's simulations did not stop at joint limits).

    python scripts/start_study.py --sweep runs/hl/sweep.json \\
        --claim "EJTM below WLN: ejtm < wln_g05 on sum_abs_torque_Nm.mean" \\
        --claim "wln_g05 crosses a joint limit: fraction invalid of wln_g05" \\
        --claim "ejtm keeps limits: fraction valid of ejtm" --out runs/hl/claims.md

Writes FILE.md and FILE.json (``--json`` to put it elsewhere). Exit status 2 for a usage error
(a claim that does not parse, a method or metric no sweep has).

This file is the command line; the claims and sweeps it reads are in ``start_study_claims.py``,
the statistics and verdicts in ``start_study_verdicts.py`` and the Markdown and JSON it writes
in ``start_study_report.py`` (beside it; their public names re-exported here).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # its modules, beside it

from start_study_claims import (  # noqa: E402
    AT_START_S,
    PROPERTIES,
    Claim,
    StudyError,
    Sweep,
    load_sweep,
    parse_claim,
    run_properties,
)
from start_study_report import claim_markdown, study_document, study_markdown  # noqa: E402
from start_study_verdicts import (  # noqa: E402
    HOLDS,
    RESAMPLES,
    RULES,
    SEED,
    SOME,
    Evaluation,
    bootstrap_mean_ci,
    compare_verdict,
    describe,
    evaluate,
    fraction_verdict,
    wilson,
)

__all__ = [
    "AT_START_S",
    "HOLDS",
    "PROPERTIES",
    "RESAMPLES",
    "RULES",
    "SEED",
    "SOME",
    "Claim",
    "Evaluation",
    "StudyError",
    "Sweep",
    "bootstrap_mean_ci",
    "claim_markdown",
    "compare_verdict",
    "describe",
    "evaluate",
    "fraction_verdict",
    "load_sweep",
    "main",
    "parse_claim",
    "read_claims_file",
    "run_properties",
    "study_document",
    "study_markdown",
    "wilson",
]


def _jsonable(value: Any) -> Any:
    return json.loads(json.dumps(value), parse_constant=lambda _: None)


def read_claims_file(path: Path) -> list[str]:
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    return [ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--sweep", action="append", required=True, help="sweep.json (or its folder)"
    )
    parser.add_argument("--claim", action="append", default=[], help="a claim (see the docstring)")
    parser.add_argument(
        "--claims", type=Path, action="append", default=[], help="file of claims, one a line"
    )
    parser.add_argument("--out", type=Path, required=True, help="Markdown file to write")
    parser.add_argument("--json", type=Path, help="JSON file (default: --out with .json)")
    parser.add_argument("--by", action="append", help="break down by this parameter key")
    parser.add_argument("--valid-only", action="store_true", help="pair only valid runs")
    parser.add_argument(
        "--keep-diverged", action="store_true", help="pair diverged (stopped early) runs too"
    )
    parser.add_argument("--resamples", type=int, default=RESAMPLES)
    parser.add_argument("--seed", type=int, default=SEED, help="bootstrap seed")
    args = parser.parse_args(argv)
    try:
        texts = list(args.claim) + [t for f in args.claims for t in read_claims_file(f)]
        if not texts:
            raise StudyError("give at least one --claim (or --claims FILE)")
        if args.resamples < 100:
            raise StudyError(f"--resamples must be >= 100, got {args.resamples}")
        claims = [parse_claim(t) for t in texts]
        sweeps = [load_sweep(p) for p in args.sweep]
        evaluations = [
            evaluate(
                c, sweeps, args.by, args.valid_only, args.resamples, args.seed, args.keep_diverged
            )
            for c in claims
        ]
    except (StudyError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    settings = {
        "resamples": args.resamples,
        "seed": args.seed,
        "valid_only": args.valid_only,
        "keep_diverged": args.keep_diverged,
    }
    md = study_markdown(evaluations, sweeps)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(md, encoding="utf-8")
    json_path = args.json or args.out.with_suffix(".json")
    doc = _jsonable(study_document(evaluations, sweeps, settings))
    json_path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    for ev in evaluations:
        print(f"{ev.claim.label}: {ev.result['verdict']} ({ev.result['why']})")
    print(f"wrote {args.out} and {json_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
