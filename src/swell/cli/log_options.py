"""Reading a base-motion log from the command line: the reader options every command that reads
one shares (``swell motion import``, ``swell motion show``, ``swell forecast evaluate --data``),
their help, and the format guessed from a file's name.

An option is passed to the format's reader only if the reader takes it
(``swell.motion.io.reader_options``): ``--delimiter`` with ``--format nmea`` is an error naming
both, not an option silently ignored.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import typer

from swell.errors import InvalidArgumentError

FORMAT_HELP = (
    "Reader format (tank-pose-csv, pose-csv, imu-csv, nmea, rosbag, npz); default from the file "
    "extension."
)
INVALID_HELP = "NaN or empty cells (CSV): error (default) | drop the row."
DUPLICATES_HELP = "Repeated timestamps: error | drop (keep the first). Default: the reader's."
GAPS_HELP = "Gaps in time: error | interpolate | keep. Default: error."
COLUMNS_HELP = (
    "CSV column mapping over the format's own: NAME=COLUMN,... with NAME one of t, x, y, z, "
    "roll, pitch, yaw (or qx, qy, qz, qw; wx..wz, fx..fz for imu-csv), e.g. t=time,x=pos_x; "
    "z= for a DOF the file lacks."
)
DELIMITER_HELP = "CSV cell separator, one character: ',' (default), ';', tab ('\\t' or 'tab')..."
LIMIT_HELP = (
    "Override a plausibility limit, NAME=VALUE (repeatable; inf disables an upper limit), e.g. "
    "--limit min_rate_hz=0.1. Names: swell.motion.io.plausibility.Limits."
)


def delimiter_value(text: str) -> str:
    """The delimiter a user typed: ``\\t`` or ``tab`` is a tab; anything else as typed (the
    reader checks it)."""
    return "\t" if text in ("\\t", "tab", "TAB") else text


def parse_limits(items: list[str]) -> dict[str, float]:
    """``["name=value", ...]`` -> ``{name: value}``; bad syntax is an ``InvalidArgumentError``
    naming ``--limit`` (names and values are checked by the reader's ``resolve_limits``)."""
    limits: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not name.strip() or math.isnan(value):
            raise InvalidArgumentError(
                f"--limit {item!r}: expected NAME=VALUE with a number, e.g. min_rate_hz=0.1",
                "--limit",
            )
        limits[name.strip()] = value
    return limits


def reader_options(format: str, given: dict[str, tuple[str, Any]]) -> dict[str, Any]:
    """The reader's keyword arguments from the options given, ``{flag: (parameter, value)}``
    (a value of None: not given). Each must be one the reader of ``format`` takes
    (``InvalidArgumentError`` naming the flag); ``columns`` is parsed and put over the format's
    own mapping, ``delimiter`` read as :func:`delimiter_value`."""
    from swell.motion.io import check_reader_options, column_mapping, parse_columns

    options: dict[str, Any] = {}
    names: dict[str, str] = {}
    for flag, (parameter, value) in given.items():
        if value is None:
            continue
        if parameter == "columns":
            value = parse_columns(value, flag)
        elif parameter == "delimiter":
            value = delimiter_value(value)
        options[parameter], names[parameter] = value, flag
    check_reader_options(format, options, names, f"--format {format}")
    if "columns" in options:
        options["columns"] = column_mapping(format, options["columns"])
    return options


def guess_format(path: Path) -> str:
    """The format of ``path`` from its name (and, for a CSV, its header); an
    ``InvalidArgumentError`` naming ``--format`` if there is no telling."""
    name = path.name.lower()
    if name.endswith(".nmea") or name.endswith(".nmea.txt"):
        return "nmea"
    if name.endswith(".npz"):
        return "npz"
    if name.endswith(".bag") or path.is_dir():
        return "rosbag"
    if name.endswith(".csv"):
        with path.open(encoding="utf-8", errors="replace") as f:
            head = f.readline()
        if "timeStamp" in head and "roll" in head:
            return "tank-pose-csv"
        if any(k in head.lower() for k in ("gyro", "acc", "wx", "ax")):
            return "imu-csv"
        return "pose-csv"
    raise InvalidArgumentError(f"cannot guess the format of {path.name}; pass --format", "--format")


# the options as typer declares them (one instance serves every command that takes it)
INVALID_OPTION = typer.Option(None, "--invalid", help=INVALID_HELP)
DUPLICATES_OPTION = typer.Option(None, "--duplicates", help=DUPLICATES_HELP)
GAPS_OPTION = typer.Option(None, "--gaps", help=GAPS_HELP)
COLUMNS_OPTION = typer.Option(None, "--columns", help=COLUMNS_HELP)
DELIMITER_OPTION = typer.Option(None, "--delimiter", help=DELIMITER_HELP)
RECENTRE_OPTION = typer.Option(
    "none",
    "--recentre",
    help="none (the log's own frame, default) | mean: re-express it about its mean position "
    "and heading, as a scenario's base does (swell.motion.recentre).",
)


def policy_options(
    invalid: str | None, duplicates: str | None, gaps: str | None, columns: str | None,
    delimiter: str | None,
) -> dict[str, tuple[str, Any]]:  # fmt: skip
    """The shared options as :func:`reader_options` takes them."""
    return {
        "--invalid": ("invalid", invalid),
        "--duplicates": ("duplicates", duplicates),
        "--gaps": ("gaps", gaps),
        "--columns": ("columns", columns),
        "--delimiter": ("delimiter", delimiter),
    }


def check_recentre(value: str) -> str:
    """``--recentre`` must be ``none`` or ``mean``."""
    if value not in ("none", "mean"):
        raise InvalidArgumentError(f"--recentre must be none or mean, got {value!r}", "--recentre")
    return value
