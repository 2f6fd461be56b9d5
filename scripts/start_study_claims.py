"""What a start study (``scripts/start_study.py``) reads: its claims (``parse_claim``: ``A < B on
METRIC`` or ``fraction PROPERTY of M``, optionally ``in SCENARIO``), the sweeps they are judged on
(``load_sweep``: a ``sweep.json``), and the properties of one run read from its metrics
(``run_properties``: valid, diverged, torque violations, at a joint limit from the start).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

AT_START_S = 0.01  # a first joint-limit tick this early: the start itself is at a limit
PROPERTIES = ("valid", "invalid", "diverged", "torque_violations", "no_torque_violations")


class StudyError(ValueError):
    """A usage error: a claim that does not parse, a method or metric no sweep has."""


# ---------------------------------------------------------------------------- claims
_NAME = r"[A-Za-z0-9_][A-Za-z0-9_\-@+.]*"
_COMPARE = re.compile(
    rf"^(?P<a>{_NAME})\s*(?P<op><|>)\s*(?P<b>{_NAME})\s+on\s+(?P<metric>[A-Za-z0-9_.]+)"
    rf"(?:\s+in\s+(?P<scenario>{_NAME}))?$"
)
_FRACTION = re.compile(
    rf"^fraction\s+(?P<prop>[a-z_]+)\s+of\s+(?P<m>{_NAME})(?:\s+in\s+(?P<scenario>{_NAME}))?$"
)


@dataclass
class Claim:
    label: str
    text: str  # the body as given
    kind: str  # "compare" or "fraction"
    methods: tuple[str, ...]  # (A, B) or (M,)
    metric: str = ""
    op: str = "<"
    prop: str = ""
    scenario: str = ""


def parse_claim(text: str) -> Claim:
    """``[LABEL:] A < B on METRIC [in SCENARIO]`` or ``[LABEL:] fraction PROP of M [in S]``."""
    raw = " ".join(text.split())
    label, body = "", raw
    if ":" in raw:
        head, _, tail = raw.rpartition(":")
        if _COMPARE.match(tail.strip()) or _FRACTION.match(tail.strip()):
            label, body = head.strip(), tail.strip()
    if m := _COMPARE.match(body):
        if m["a"] == m["b"]:
            raise StudyError(f"claim {text!r}: compares {m['a']!r} with itself")
        return Claim(
            label or body,
            body,
            "compare",
            (m["a"], m["b"]),
            metric=m["metric"],
            op=m["op"],
            scenario=m["scenario"] or "",
        )
    if m := _FRACTION.match(body):
        if m["prop"] not in PROPERTIES:
            raise StudyError(f"claim {text!r}: property {m['prop']!r} is not one of {PROPERTIES}")
        return Claim(
            label or body, body, "fraction", (m["m"],), prop=m["prop"], scenario=m["scenario"] or ""
        )
    raise StudyError(
        f"cannot read claim {text!r}: expected '[LABEL:] A < B on METRIC [in SCENARIO]' "
        "(or A > B) or '[LABEL:] fraction PROPERTY of METHOD [in SCENARIO]' with PROPERTY one of "
        f"{', '.join(PROPERTIES)}"
    )


# ---------------------------------------------------------------------------- sweeps
@dataclass
class Sweep:
    path: str
    doc: dict

    @property
    def scenario(self) -> str:
        return str(self.doc.get("scenario", ""))

    @property
    def methods(self) -> list[str]:
        seen: list[str] = []
        for v in self.doc.get("variants", []):
            seen += [m for m in v.get("methods", {}) if m not in seen]
        return seen

    @property
    def keys(self) -> list[str]:
        return [p["key"] for p in self.doc.get("parameters", [])]


def load_sweep(path: str | Path) -> Sweep:
    path = Path(path)
    if path.is_dir():
        path = path / "sweep.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise StudyError(f"cannot read sweep {path}: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("variants"), list):
        raise StudyError(f"{path} is not a sweep.json (no 'variants' list)")
    return Sweep(str(path), doc)


def number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def run_properties(metrics: dict) -> dict[str, bool]:
    diverged = bool(metrics.get("diverged", False))
    valid = bool(metrics.get("valid", not diverged))
    torque = (number(metrics.get("torque_limit_violations")) or 0.0) > 0
    first = number(metrics.get("first_joint_limit_s"))
    return {
        "limit_at_start": first is not None and first <= AT_START_S,
        "valid": valid,
        "invalid": not valid,
        "diverged": diverged,
        "torque_violations": torque,
        "no_torque_violations": not torque,
    }
