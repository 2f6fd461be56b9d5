"""The variants of a parameter sweep: each a deep copy of the scenario's TOML data with one
combination of the swept values set (``mode="grid"``: the Cartesian product, ``"zip"``: the
lists side by side), checked by the scenario loader (``build_variants``, ``SweepVariant``), and
the scenario data a sweep starts from (``scenario_data``).

Run by :func:`swell.sim.sweep.run_sweep` (re-exported from ``swell.sim.sweep``).
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swell.errors import SweepError
from swell.sim.scenario import load_scenario_data, parse_scenario
from swell.sim.sweep_methods import select_methods, selected_key
from swell.sim.sweep_params import SweepParameter, check_key, set_key

__all__ = ["MODES", "SweepVariant", "build_variants", "scenario_data"]

MODES = ("grid", "zip")


@dataclass
class SweepVariant:
    """One point of the sweep: its parameter values, its edited TOML data, or why the loader
    rejected it."""

    index: int
    params: dict[str, Any]
    data: dict | None
    error: str = ""

    def describe(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.params.items())


def scenario_data(scenario: str | Path | dict) -> tuple[dict, str]:
    """The TOML data and source of a shipped scenario name, a .toml path or a data dict."""
    if isinstance(scenario, dict):
        return copy.deepcopy(scenario), str(scenario.get("name", "scenario data"))
    return load_scenario_data(scenario)


def build_variants(
    data: dict,
    parameters: Sequence[SweepParameter],
    mode: str = "grid",
    source: str = "",
    methods: Sequence[str] | None = None,
) -> list[SweepVariant]:
    """The variants of a sweep, each parsed by the scenario loader.

    ``SweepError`` (before anything runs) for no parameters, a repeated key, an unknown key
    path, an unknown mode or zip lists of different lengths; ``ScenarioError`` if the scenario
    itself is invalid. A value the loader rejects makes that variant's ``error``. ``methods``:
    run only these (``select_methods``; each variant's data holds only them, and a key is
    resolved against the full scenario, ``methods[2]`` being its third method).
    """
    if mode not in MODES:
        raise SweepError(f"unknown sweep mode {mode!r}; modes: {MODES}")
    if not parameters:
        raise SweepError("a sweep needs at least one parameter (--set KEY=V1,V2,...)")
    keys = [p.key for p in parameters]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        raise SweepError(f"parameter(s) {repeated} given more than once")
    parse_scenario(copy.deepcopy(data), source)  # the scenario itself must be valid
    if methods is not None:
        selection = select_methods(data, methods, source)
        set_keys = [selected_key(data, selection, p.key, source) for p in parameters]
        data = selection.data
    else:
        for p in parameters:
            check_key(data, p.key, source)
        set_keys = keys
    if mode == "zip":
        lengths = {p.key: len(p.values) for p in parameters}
        if len(set(lengths.values())) > 1:
            raise SweepError(f"--zip needs value lists of one length, got {lengths}")
        combos = list(zip(*(p.values for p in parameters), strict=True))
    else:
        combos = list(itertools.product(*(p.values for p in parameters)))
    variants = []
    for i, combo in enumerate(combos):
        params = dict(zip(keys, combo, strict=True))
        edited = copy.deepcopy(data)
        for key, value in zip(set_keys, combo, strict=True):
            set_key(edited, key, value)
        variant = SweepVariant(i, params, edited)
        try:
            parse_scenario(copy.deepcopy(edited), source)
        except Exception as exc:  # noqa: BLE001 - reported with the variant, not raised
            variant.error = f"{type(exc).__name__}: {exc}"
            variant.data = None
        variants.append(variant)
    return variants
