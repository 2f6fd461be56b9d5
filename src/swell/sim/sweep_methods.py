"""A sweep's ``--methods``: a scenario's TOML data cut down to some of its methods
(``select_methods``: the kept ``[[methods]]``, the baseline, and every table or key the kept
methods do not read dropped), and a swept key of the full scenario resolved against the cut
data (``selected_key``: a method index becomes the method's name).

Used by :func:`swell.sim.sweep_variants.build_variants` and ``run_sweep`` (re-exported from
``swell.sim.sweep``).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from dataclasses import dataclass

from swell.errors import SweepError
from swell.sim.scenario import parse_scenario, unused_keys
from swell.sim.sweep_params import check_key, parse_key

__all__ = ["MethodSelection", "select_methods", "selected_key"]


@dataclass
class MethodSelection:
    """The scenario data cut down to some of its methods (``select_methods``)."""

    data: dict  # the edited TOML data
    methods: list[str]  # the kept methods, in the order given
    baseline: str  # the baseline of the kept methods
    notes: list[str]  # what changed besides the methods (baseline, dropped tables or keys)
    dropped: list[str]  # dotted paths of the tables and keys removed


def _method_names(data: dict) -> list[str]:
    methods = data.get("methods", [])
    return [m.get("name") if isinstance(m, dict) else None for m in methods]


def select_methods(data: dict, methods: Sequence[str], source: str = "") -> MethodSelection:
    """``data`` (a valid scenario's TOML data, not edited) with only ``methods`` kept.

    ``SweepError`` for an empty list, a repeated name or a name the scenario does not have (the
    message lists its methods). The kept ``[[methods]]`` tables come in the order given; the
    scenario's baseline stays if kept, else the first kept method is the baseline; ``[tuning]``
    stays only if a kept method is tuned; ``sweep.methods`` (a latency study) keeps the kept
    ones (the ``[sweep]`` table goes if none is left); any other key the kept methods do not
    read (``unused_reason``: ``[forecast]`` without a forecasting method, a kinematic-level key
    without kinematic methods...) is removed, so the loader accepts the result.
    """

    names = [str(m).strip() for m in methods]
    if not names or not all(names):
        raise SweepError("--methods needs at least one method name (NAME,NAME,...)")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise SweepError(f"--methods: {repeated} given more than once")
    scenario = parse_scenario(copy.deepcopy(data), source)
    available = [m.name for m in scenario.methods]
    unknown = [n for n in names if n not in available]
    if unknown:
        raise SweepError(
            f"--methods: {unknown} not in the scenario {scenario.name!r}; its methods: {available}"
        )
    edited = copy.deepcopy(data)
    by_name = dict(zip(_method_names(edited), edited["methods"], strict=True))
    edited["methods"] = [by_name[n] for n in names]
    notes: list[str] = []
    dropped: list[str] = []
    baseline = scenario.baseline
    if baseline not in names:
        notes.append(
            f"the scenario's baseline {baseline!r} is not among --methods: {names[0]!r} is the "
            "baseline instead"
        )
        baseline = names[0]
    edited["baseline"] = baseline  # explicit: the first method may have changed
    specs = [m for m in scenario.methods if m.name in names]
    if "tuning" in edited and not any(m.tuned for m in specs):
        del edited["tuning"]
        dropped.append("tuning")
        notes.append("no kept method is tuned: [tuning] dropped")
    _keep_listed(edited, "sweep", names, "the [sweep] latency study", notes, dropped)
    _keep_listed(edited, "mismatch", names, "the [mismatch] runs", notes, dropped)
    emptied = set()
    for path, node, key, why in unused_keys(edited, specs, scenario.forecast_model):
        del node[key]
        where = f"{path}.{key}" if path else key
        dropped.append(where)
        notes.append(f"'{where}' dropped: {why}")
        emptied.add(path)
    for path in sorted(emptied, key=len, reverse=True):  # an emptied table goes too
        head, _, sub = path.partition(".")
        container, name = (edited.get(head), sub) if sub else (edited, head)
        if path and isinstance(container, dict) and container.get(name) == {}:
            del container[name]
    parse_scenario(copy.deepcopy(edited), source)  # the loader accepts the result
    return MethodSelection(edited, names, baseline, notes, dropped)


def _keep_listed(
    edited: dict, table: str, names: list[str], what: str, notes: list[str], dropped: list[str]
) -> None:
    """Keep only the kept methods in ``[table] methods``; drop the table if none is left."""
    node = edited.get(table)
    if not (isinstance(node, dict) and isinstance(node.get("methods"), list)):
        return
    kept = [m for m in node["methods"] if m in names]
    if kept:
        node["methods"] = kept
        return
    del edited[table]
    dropped.append(table)
    notes.append(f"no method of {what} is kept: [{table}] dropped")


_BY_INDEX = re.compile(r"^\s*methods\[\s*(\d+)\s*\]")


def selected_key(data: dict, selection: MethodSelection, key: str, source: str) -> str:
    """``key`` of the full scenario ``data`` as a key of ``selection.data``: a method index
    becomes the method's name; ``SweepError`` if it addresses a method or key ``--methods``
    dropped (its value would be ignored)."""
    check_key(data, key, source)  # exists in the scenario itself
    path = parse_key(key)
    if path[0] == "methods" and len(path) > 1:
        index = path[1]
        name = _method_names(data)[index] if isinstance(index, int) else index[1:]
        if name not in selection.methods:
            raise SweepError(
                f"parameter key {key!r} sets method {name!r}, which --methods leaves out "
                f"(kept: {selection.methods})",
                key,
            )
        key = _BY_INDEX.sub(f"methods[{name}]", key)
    for gone in selection.dropped:
        if key == gone or key.startswith(gone + "."):
            raise SweepError(
                f"parameter key {key!r}: --methods {','.join(selection.methods)} drops "
                f"{gone!r} (the kept methods do not read it)",
                key,
            )
    check_key(selection.data, key, source)
    return key
