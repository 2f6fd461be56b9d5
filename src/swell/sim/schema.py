"""The scenario file's schema, declared once: every table, every key, its type, default, bounds
and meaning.

Three readers use it: the scenario loader (``swell.sim.scenario``, which reads each table with
``read_table`` so that an unknown key, a missing one, a wrong type or a bad value is a
``ScenarioError`` naming the key), the sweep's key check (``swell.sim.sweep.check_key``: a swept
key must be one the loader reads) and the documentation (``schema_markdown``, written to
``docs/scenario-keys.md`` by ``scripts/scenario_keys_doc.py``; a test keeps that file current).

Tables whose keys depend on a kind (``[base]`` on ``kind``, ``[reference]`` on ``kind``, each
``[[methods]]`` entry on ``controller``) declare their common keys and one key list per kind. The
method keys of each controller are declared by the controller registry
(``swell.sim.controllers``), next to how each controller is built.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swell.errors import ScenarioError


class _Required:
    """The default of a key that has none: the file must give it."""

    def __repr__(self) -> str:
        return "required"


REQUIRED = _Required()

# value kinds: the TOML types they accept
KINDS = {
    "str": (str,),
    "int": (int,),
    "float": (float,),
    "bool": (bool,),
    "vector": (list,),  # ``length`` finite numbers
    "list": (list,),  # a list of numbers, or of number lists (waypoints)
    "numbers": (float, list),  # one number, or one per joint
    "table": (dict,),  # free-form (passed on to a function that checks it)
    "str or table": (str, dict),  # a name, or a table read with its own schema (``robot``)
    "joint values": (dict, list),  # joint name = value, or one value per joint in order
}


@dataclass(frozen=True)
class Key:
    """One key of a table.

    Attributes:
        name: the key.
        kind: one of ``KINDS`` (``vector``: ``length`` finite numbers).
        default: its value when absent (``REQUIRED``: it must be given; None: "not set").
        doc: what it means, with its unit.
        minimum: smallest allowed value (numbers), None for no bound.
        strict: the minimum itself is not allowed.
        choices: the allowed values, () for any.
        length: a vector's length.
        check: a further check of the value, ``check(value, where)``, raising ``ScenarioError``
            (for choices known only at run time, such as the built-in robots), or None.
        level: ``"kinematic"`` or ``"torque"`` if only that level's loop reads it ("" for
            both); a scenario whose methods are all of the other level refuses it.
    """

    name: str
    kind: str
    default: Any = REQUIRED
    doc: str = ""
    minimum: float | None = None
    strict: bool = False
    choices: tuple = ()
    length: int | None = None
    check: Callable[[Any, str], None] | None = field(default=None, compare=False, repr=False)
    level: str = ""

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class TableSchema:
    """The keys of one table (``path``: its dotted name, "" for the top level).

    ``by_kind`` maps the value of the key ``selector`` (``kind``, ``controller``) to the extra
    keys of that kind; ``tables`` names the sub-tables it may hold (read by the loader with
    their own schema); ``level`` is the level of every key that does not give its own.
    """

    path: str
    keys: tuple[Key, ...]
    doc: str = ""
    selector: str = ""
    by_kind: Mapping[str, tuple[Key, ...]] = field(default_factory=dict)
    tables: tuple[str, ...] = ()
    level: str = ""

    def level_of(self, key: Key) -> str:
        """``"kinematic"``, ``"torque"`` or "" (both): which loops read ``key``."""
        return key.level or self.level

    def keys_for(self, data: Mapping[str, Any] | None = None) -> tuple[Key, ...]:
        """The keys read for this table's data: the common ones and those of its kind."""
        if not self.selector or data is None:
            return self.keys
        selector = next((k for k in self.keys if k.name == self.selector), None)
        kind = data.get(self.selector, None if selector is None else selector.default)
        if not isinstance(kind, str):  # missing or wrong: read_table reports it
            return self.keys
        return self.keys + tuple(self.by_kind.get(kind, ()))

    def all_keys(self) -> tuple[Key, ...]:
        """Every key any kind of this table reads (each name once)."""
        seen: dict[str, Key] = {k.name: k for k in self.keys}
        for keys in self.by_kind.values():
            for k in keys:
                seen.setdefault(k.name, k)
        return tuple(seen.values())


def _where(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def check_value(key: Key, value: Any, path: str) -> Any:
    """``value`` checked and converted for ``key`` (ints become floats for float keys, vectors
    become arrays); ``ScenarioError`` naming the key otherwise."""
    where = _where(path, key.name)
    if value is None and key.default is None:
        return None
    kinds = KINDS[key.kind]
    if key.kind in ("float", "numbers") and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kinds) or (isinstance(value, bool) and key.kind != "bool"):
        raise ScenarioError(f"{where!r} must be {key.kind}, got {value!r}", where)
    if key.kind == "vector":
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        arr = np.asarray(value, dtype=float) if numeric else None
        if arr is None or arr.shape != (key.length,) or not np.all(np.isfinite(arr)):
            raise ScenarioError(f"{where!r} must be {key.length} numbers, got {value!r}", where)
        if key.check is not None:
            key.check(arr, where)
        return arr
    if key.kind == "numbers":
        values = value if isinstance(value, list) else [value]
        if not values or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v)
            for v in values
        ):
            raise ScenarioError(
                f"{where!r} must be a number or a list of numbers, got {value!r}", where
            )
        if key.minimum is not None and min(values) < key.minimum:
            raise ScenarioError(f"{where!r} must be >= {key.minimum}, got {value!r}", where)
        return tuple(float(v) for v in values) if isinstance(value, list) else float(value)
    if key.kind == "float":
        if not np.isfinite(value):
            raise ScenarioError(f"{where!r} must be finite, got {value}", where)
        value = float(value)
    if key.minimum is not None and key.kind in ("float", "int"):
        if value < key.minimum or (key.strict and value == key.minimum):
            sign = ">" if key.strict else ">="
            shown = key.minimum if key.kind == "float" else int(key.minimum)
            raise ScenarioError(f"{where!r} must be {sign} {shown}, got {value}", where)
    if key.choices and value not in key.choices:
        raise ScenarioError(f"{where!r} must be one of {list(key.choices)}, got {value!r}", where)
    if key.check is not None:
        key.check(value, where)
    return value


def read_table(data: Any, schema: TableSchema, path: str | None = None) -> dict[str, Any]:
    """The values of one table, every key checked against ``schema``: unknown keys, missing
    required keys, wrong types and bad values are ``ScenarioError``s naming the key. Absent
    optional keys get their default; sub-tables (``schema.tables``) are returned as given."""
    path = schema.path if path is None else path
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{path or 'scenario'} must be a table, got {type(data).__name__}", path
        )
    keys = schema.keys_for(data)
    if schema.selector:  # the selector first: the other keys depend on it
        selector = next(k for k in keys if k.name == schema.selector)
        if schema.selector not in data and selector.required:
            where = _where(path, selector.name)
            raise ScenarioError(f"missing key {where!r}", where)
        check_value(selector, data.get(selector.name, selector.default), path)
    unknown = sorted(set(data) - {k.name for k in keys} - set(schema.tables))
    if unknown:
        where = f"in [{path}]" if path else "at the top level"
        raise ScenarioError(f"unknown key(s) {unknown} {where}", _where(path, unknown[0]))
    out: dict[str, Any] = {}
    for key in keys:
        if key.name not in data:
            if key.required:
                where = _where(path, key.name)
                raise ScenarioError(f"missing key {where!r}", where)
            default = key.default
            out[key.name] = (
                np.asarray(default, dtype=float)
                if key.kind == "vector" and (default is not None)
                else default
            )
            continue
        out[key.name] = check_value(key, data[key.name], path)
    for name in schema.tables:
        if name in data:
            out[name] = data[name]
    return out


def schema_markdown(tables: Sequence[TableSchema]) -> str:
    """The scenario keys as Markdown: one section per table, one row per key."""
    lines = [
        "# Scenario file keys",
        "",
        "Generated from `swell.sim.schema` and `swell.sim.controllers` by "
        "`scripts/scenario_keys_doc.py`; do not edit by hand. Units are SI, angles in radians "
        "unless a key says otherwise.",
        "",
    ]

    def rows(keys: Sequence[Key]) -> list[str]:
        out = ["| key | type | default | meaning |", "|---|---|---|---|"]
        for k in keys:
            kind = f"{k.length} numbers" if k.kind == "vector" else k.kind
            bound = ""
            if k.minimum is not None:
                bound = f", {'>' if k.strict else '>='} {k.minimum:g}"
            choices = f"; one of {', '.join(f'`{c}`' for c in k.choices)}" if k.choices else ""
            default = (
                "required"
                if k.required
                else "not set"
                if k.default is None
                else (f"`{k.default!r}`")
            )
            out.append(f"| `{k.name}` | {kind}{bound} | {default} | {k.doc}{choices} |")
        return out

    for table in tables:
        title = f"[{table.path}]" if table.path else "top level"
        lines += [f"## {title}", ""]
        if table.doc:
            lines += [table.doc, ""]
        lines += rows(table.keys)
        for kind, keys in table.by_kind.items():
            if keys:
                lines += ["", f'With `{table.selector} = "{kind}"`:', ""] + rows(keys)
        lines.append("")
    return "\n".join(lines)
