"""Sweep parameters: a dotted key into a scenario's TOML data and the values it takes.

``parse_set`` reads the ``--set KEY=V1,V2,...`` syntax; ``set_key`` edits a key in the TOML data;
``check_key`` decides, from the declared scenario schema (``swell.sim.scenario_keys``), whether
the scenario loader reads a key, so that a swept key is never silently ignored.
"""

from __future__ import annotations

import copy
import re
import tomllib
from dataclasses import dataclass
from typing import Any

from swell.errors import SweepError


@dataclass(frozen=True)
class SweepParameter:
    """One swept key (``methods[2].horizon``) and the values it takes."""

    key: str
    values: tuple

    def __post_init__(self) -> None:
        parse_key(self.key)
        if not self.values:
            raise SweepError(f"parameter {self.key!r} has no values")


_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_\-]*)((?:\[[^\[\]]+\])*)$")
_INDEX = re.compile(r"\[([^\[\]]+)\]")


def parse_key(key: str) -> list[str | int]:
    """``methods[2].horizon`` -> ``["methods", 2, "horizon"]``.

    An index may also be a method name: ``methods[peec_L10].horizon`` selects the element of
    the ``methods`` array whose ``name`` is ``peec_L10`` (kept as the string ``"=peec_L10"``).
    """
    if not isinstance(key, str) or not key.strip():
        raise SweepError("empty parameter key")
    path: list[str | int] = []
    for part in key.strip().split("."):
        match = _SEGMENT.fullmatch(part)
        if match is None:
            raise SweepError(
                f"bad parameter key {key!r}: expected dotted names with optional [index], "
                "e.g. 'base.hs' or 'methods[2].horizon'"
            )
        path.append(match.group(1))
        for index in _INDEX.findall(match.group(2)):
            index = index.strip()
            path.append(int(index) if index.isdigit() else f"={index}")
    return path


def _split_values(text: str) -> list[str]:
    """Split ``1,2,"a,b",[1,2]`` on the commas outside quotes and brackets."""
    parts, current, depth, quote = [], [], 0, ""
    for ch in text:
        if quote:
            current.append(ch)
            if ch == quote:
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(current))
            current = []
            continue
        current.append(ch)
    if quote or depth:
        raise SweepError(f"unbalanced quotes or brackets in {text!r}")
    parts.append("".join(current))
    return [p.strip() for p in parts]


_BARE = re.compile(r"[A-Za-z_][A-Za-z0-9_\-.:/]*")


def parse_value(text: str) -> Any:
    """A value written as a TOML value (``5``, ``0.5``, ``true``, ``"arma:5,0"``, ``[1, 2]``); a
    bare word that is not TOML (``antarctic_auv``) is taken as a string."""
    text = text.strip()
    if not text:
        raise SweepError("empty value")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE.fullmatch(text):
            return text
        raise SweepError(f"cannot read value {text!r} (write it as in a TOML file)") from None


def parse_set(text: str) -> SweepParameter:
    """``KEY=V1,V2,...`` (the ``--set`` syntax) -> a ``SweepParameter``."""
    if "=" not in text:
        raise SweepError(f"--set {text!r}: expected KEY=V1,V2,... (e.g. base.hs=1.0,2.0)")
    key, _, values = text.partition("=")
    key = key.strip()
    if not key:
        raise SweepError(f"--set {text!r}: no key before '='")
    parse_key(key)
    if not values.strip():
        raise SweepError(f"--set {text!r}: no values after '='")
    try:
        parsed = tuple(parse_value(v) for v in _split_values(values))
    except SweepError as exc:
        raise SweepError(f"--set {text!r}: {exc}") from None
    return SweepParameter(key, parsed)


# ---------------------------------------------------------------------------- editing TOML data
def _describe(value: Any) -> str:
    return {dict: "a table", list: "an array"}.get(type(value), f"the value {value!r}")


def set_key(data: dict, key: str, value: Any) -> None:
    """Set ``key`` (a dotted path) in the TOML ``data`` in place. Missing tables on the way are
    created (the loader then decides whether they are allowed); array indices must exist."""
    path = parse_key(key)
    node: Any = data
    shown = ""
    for i, step in enumerate(path):
        last = i == len(path) - 1
        if isinstance(step, str) and not step.startswith("="):
            shown = f"{shown}.{step}" if shown else step
            if not isinstance(node, dict):
                raise SweepError(f"{key!r}: {shown.rsplit('.', 1)[0]!r} is {_describe(node)}")
            if last:
                node[step] = copy.deepcopy(value)
                return
            node = node.setdefault(step, {})
            continue
        if not isinstance(node, list):
            raise SweepError(f"{key!r}: {shown!r} is {_describe(node)}, not an array")
        if isinstance(step, int):
            if step >= len(node):
                raise SweepError(
                    f"{key!r}: {shown!r} has {len(node)} entries (indices 0-{len(node) - 1})"
                )
            position = step
        else:
            name = step[1:]
            names = [e.get("name") if isinstance(e, dict) else None for e in node]
            if name not in names:
                raise SweepError(f"{key!r}: no entry of {shown!r} is named {name!r}; {names}")
            position = names.index(name)
        shown = f"{shown}[{step if isinstance(step, int) else step[1:]}]"
        if last:
            node[position] = copy.deepcopy(value)
            return
        node = node[position]


def _check_used(data: dict, path: str, name: str, key: str) -> None:
    """``SweepError`` if the scenario's loops would not read the key (its level, say)."""
    from swell.sim.scenario import parse_scenario, unused_reason

    scenario = parse_scenario(copy.deepcopy(data))
    if path == "methods[]":
        return
    why = unused_reason(path, name, scenario.methods, scenario.forecast_model)
    if why:
        raise SweepError(f"parameter key {key!r} is not used by this scenario: {why}", key)


def check_key(data: dict, key: str, source: str = "") -> None:
    """``SweepError`` unless the scenario loader reads ``key`` in this scenario (so a value set
    there is used, not ignored), decided from the declared schema (``swell.sim.scenario_keys``):
    the key must name a declared key of its table, for a ``[base]``, ``[reference]`` or
    ``[[methods]]`` entry of the kind or controller the scenario gives it; anything below a
    free-form table key (``base.options.amplitude``) is passed on as it is. Array indices and
    method names must exist (``set_key``'s errors)."""
    from swell.sim import scenario_keys as keys

    set_key(copy.deepcopy(data), key, 0)  # the path exists: indices, names, tables
    path = parse_key(key)
    unknown = SweepError(
        f"unknown parameter key {key!r}: the scenario loader does not read it here "
        "(see docs/scenario-keys.md)",
        key,
    )
    head, rest = path[0], path[1:]
    if head == "methods" and rest:
        index, rest = rest[0], rest[1:]
        methods = data.get("methods", [])
        names = [m.get("name") if isinstance(m, dict) else None for m in methods]
        entry = methods[index if isinstance(index, int) else names.index(index[1:])]
        table, node = keys.METHOD, entry
    elif not rest:
        if head not in {k.name for k in keys.TOP.keys}:
            raise unknown
        _check_used(data, "", head, key)
        return
    elif head in keys.TOP.tables:
        table, node = keys.BY_PATH[head], data.get(head, {})
    else:
        raise unknown
    while rest:
        leaf, rest = rest[0], rest[1:]
        declared = {k.name: k for k in table.keys_for(node if isinstance(node, dict) else None)}
        if isinstance(leaf, str) and leaf in declared:
            if rest and declared[leaf].kind != "table":
                raise unknown
            _check_used(data, table.path, leaf, key)
            return
        sub = f"{table.path}.{leaf}"
        if isinstance(leaf, str) and leaf in table.tables and sub in keys.BY_PATH and rest:
            table, node = keys.BY_PATH[sub], node.get(leaf, {})
            continue
        raise unknown
    raise unknown
