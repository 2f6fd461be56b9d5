"""The ``[base]`` table of a scenario: its keys, and its reading into a ``BaseSpec``.

Where the base motion comes from: a sea-state preset, a scripted motion, rest, or a motion log
(``kind = "file"``). A log's path is read from the scenario file's folder; the reader's options
(policies, a column mapping over the format's own, the delimiter, any other keyword of the
format's reader) are checked against the reader of its format when the scenario loads, and the
log is recentred on its mean pose unless ``recentre`` says otherwise (``swell.motion.recentre``).
``swell.sim.setup.build_base`` reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from swell.errors import InvalidArgumentError, ScenarioError
from swell.sim.schema import Key, TableSchema, read_table

if TYPE_CHECKING:
    from swell.motion.recentre import Origin

BASE_KINDS = ("preset", "file", "hand_moved_board", "relative_target", "still")


def _sea_preset(value: str, where: str) -> None:
    from swell.motion import PRESETS

    if value not in PRESETS:
        raise ScenarioError(
            f"{where!r}: unknown preset {value!r}; presets: {sorted(PRESETS)}", where
        )


def _log_format(value: str, where: str) -> None:
    from swell.motion.io import FORMATS

    if value not in FORMATS:
        raise ScenarioError(f"{where!r}: unknown format {value!r}; formats: {list(FORMATS)}", where)


def _origin(value: dict, where: str) -> None:
    for name in set(value) - {"position", "rpy"}:
        raise ScenarioError(f"{where!r}: unknown key {name!r} (position, rpy)", f"{where}.{name}")
    for name in ("position", "rpy"):
        v = value.get(name, [0.0, 0.0, 0.0])
        numbers = isinstance(v, list) and len(v) == 3
        if not numbers or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in v
        ):
            raise ScenarioError(f"'{where}.{name}' must be 3 numbers, got {v!r}", f"{where}.{name}")


def _columns(value: dict, where: str) -> None:
    for name, column in value.items():
        if not isinstance(column, str):
            message = f"'{where}.{name}' must be a column name (\"\" for none), got {column!r}"
            raise ScenarioError(message, f"{where}.{name}")


BASE = TableSchema(
    "base",
    (Key("kind", "str", doc="where the base motion comes from", choices=BASE_KINDS),),
    "The base motion.",
    selector="kind",
    by_kind={
        "preset": (
            Key("preset", "str", doc="a sea-state preset of swell.motion (`antarctic_auv`, `spir`)",
                check=_sea_preset),
            Key("seed", "int", 0, "random phases of the sea state"),
            Key("hs", "float", None, "significant wave height override (m)", minimum=0.0,
                strict=True),
        ),
        "file": (
            Key("file", "str", doc="a motion log (any format of `swell motion import`), its path "
                "relative to the scenario file's folder"),
            Key("format", "str", doc="its format, as `swell motion import --format`",
                check=_log_format),
            Key("recentre", "str", "mean", "the world frame the log is re-expressed in: `mean` "
                "(its mean position and mean heading, swell.motion.recentre), `none` (the log's "
                "own frame) or `origin` (`base.origin`)", choices=("mean", "none", "origin")),
            Key("origin", "table", None, "with recentre = \"origin\": `{position = [x, y, z], "
                "rpy = [roll, pitch, yaw]}` (m, rad), the new world frame in the log's frame",
                check=_origin),
            Key("invalid", "str", None, "reader policy for NaN or empty cells (CSV formats)",
                choices=("error", "drop")),
            Key("duplicates", "str", None, "reader policy for repeated timestamps",
                choices=("error", "drop")),
            Key("gaps", "str", None, "reader policy for gaps in time",
                choices=("error", "interpolate", "keep")),
            Key("columns", "table", None, "CSV column mapping over the format's own: swell name "
                "(t, x, y, z, roll, pitch, yaw or qx..qw; wx.. fz for imu-csv) = the file's "
                "column, \"\" for a DOF the file lacks", check=_columns),
            Key("delimiter", "str", None, "the CSV cell separator (default \",\"; \";\", "
                "\"\\t\"...)"),
            Key("reader", "table", {}, "further keyword arguments of the format's reader "
                "(time_unit, angle_unit, length_unit, topic, limits, ...; swell.motion.io)"),
        ),
        "hand_moved_board": (
            Key("options", "table", {}, "keyword arguments of "
                "swell.motion.scripted.hand_moved_board"),
        ),
        "relative_target": (
            Key("options", "table", {}, "keyword arguments of "
                "swell.motion.scripted.relative_target"),
        ),
        "still": (),
    },
)  # fmt: skip


@dataclass
class BaseSpec:
    kind: str
    preset: str = ""
    seed: int = 0
    hs: float | None = None  # significant wave height override (m), preset only
    file: str = ""  # kind = "file": resolved against the scenario file's folder
    format: str = ""
    options: dict = field(default_factory=dict)
    # kind = "file": "mean", "none" or a swell.motion.recentre.Origin (swell.motion.recentre)
    recentre: str | Origin = "mean"
    reader: dict = field(default_factory=dict)  # keyword arguments of the format's reader


def read_base(data: object, source: str = "") -> BaseSpec:
    """The ``[base]`` table, checked, as a ``BaseSpec``; ``source`` is the scenario file's path
    (or name), which a relative ``base.file`` is read from."""
    values = read_table(data, BASE)
    spec = BaseSpec(values["kind"])
    if spec.kind == "preset":
        spec.preset, spec.seed, spec.hs = values["preset"], values["seed"], values["hs"]
    elif spec.kind == "file":
        spec.file, spec.format = _base_file(values["file"], source), values["format"]
        spec.recentre = _recentre(values)
        spec.reader = _base_reader(values, spec.format)
    elif "options" in values:
        spec.options = dict(values["options"])
    return spec


def _base_file(file: str, source: str) -> str:
    """``base.file`` resolved against the folder of the scenario file ``source`` (when the
    scenario came from a file; else against the current directory), which must hold it."""
    path = Path(file).expanduser()
    scenario_file = Path(source) if source else None
    if scenario_file is None or not scenario_file.is_file():
        return str(path)
    resolved = path if path.is_absolute() else scenario_file.resolve().parent / path
    if not resolved.exists():
        raise ScenarioError(
            f"'base.file' {file!r}: no such file {str(resolved)!r} (a relative path is read from "
            f"the scenario file's folder, {str(scenario_file.resolve().parent)!r})",
            "base.file",
        )
    return str(resolved)


def _recentre(values: dict) -> str | Origin:
    """``base.recentre`` and ``base.origin``: "mean", "none" or an ``Origin``."""
    from swell.motion.recentre import Origin

    if values["recentre"] != "origin":
        if values["origin"] is not None:
            raise ScenarioError(
                f"'base.origin' is read only with recentre = \"origin\" (it is "
                f"{values['recentre']!r})",
                "base.origin",
            )
        return values["recentre"]
    if values["origin"] is None:
        raise ScenarioError(
            "recentre = \"origin\" needs 'base.origin' = {position = [x, y, z], rpy = [r, p, y]}",
            "base.origin",
        )
    return Origin(**values["origin"])


_READER_KEYS = ("invalid", "duplicates", "gaps", "delimiter")


def _base_reader(values: dict, format: str) -> dict:
    """The reader's keyword arguments from ``[base]``: the policy keys, the column mapping over
    the format's own and ``base.reader``; each must be one the format's reader takes."""
    from swell.motion.io import check_reader_options, column_mapping
    from swell.motion.io._common import check_delimiter

    options = dict(values["reader"])
    for name in _READER_KEYS:
        if values[name] is not None:
            if name in options:
                raise ScenarioError(
                    f"'base.reader.{name}' repeats 'base.{name}'; give it once", f"base.{name}"
                )
            options[name] = values[name]
    if values["columns"] is not None:
        options["columns"] = values["columns"]
    names = {k: f"base.{k}" if k in (*_READER_KEYS, "columns") else f"base.reader.{k}"
             for k in options}  # fmt: skip
    try:
        check_reader_options(format, options, names)
        if "delimiter" in options:
            check_delimiter(options["delimiter"])
        if "columns" in options:
            options["columns"] = column_mapping(format, options["columns"])
    except InvalidArgumentError as exc:
        key = exc.name if exc.name.startswith("base.") else f"base.{exc.name}"
        raise ScenarioError(f"'{key}': {exc}", key) from None
    return options
