"""Which reader takes which option, and column mappings written as overrides of a format's own.

The command line (``swell motion import --invalid drop``) and a scenario's ``[base]``
(``invalid = "drop"``) give reader options by name for any format; these functions say whether
the format's reader takes the option (read from the reader's signature, so it cannot drift from
the readers) and turn a partial column mapping (``t=time,x=pos_x``) into the reader's whole one.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

from swell.errors import InvalidArgumentError
from swell.motion.io.imu_csv import DEFAULT_IMU_COLUMNS, read_imu_csv
from swell.motion.io.nmea import read_nmea
from swell.motion.io.pose_csv import DEFAULT_POSE_COLUMNS, TANK_POSE_CSV, read_pose_csv
from swell.motion.io.rosbag import read_rosbag

__all__ = ["READERS", "check_reader_options", "column_mapping", "formats_taking", "parse_columns"]

READERS: dict[str, Callable[..., Any]] = {
    "tank-pose-csv": read_pose_csv,
    "pose-csv": read_pose_csv,
    "imu-csv": read_imu_csv,
    "nmea": read_nmea,
    "rosbag": read_rosbag,
}
"""The reader of each log format (``"npz"`` files are loaded, not read, and take no option)."""

_DEFAULT_COLUMNS: dict[str, Mapping[str, str | None]] = {
    "tank-pose-csv": TANK_POSE_CSV["columns"],
    "pose-csv": DEFAULT_POSE_COLUMNS,
    "imu-csv": DEFAULT_IMU_COLUMNS,
}
_QUATERNION = ("qx", "qy", "qz", "qw")
_RPY = ("roll", "pitch", "yaw")


def reader_parameters(format: str) -> tuple[str, ...]:
    """The keyword options of ``format``'s reader (every parameter but the path)."""
    if format not in READERS:
        return ()
    return tuple(list(inspect.signature(READERS[format]).parameters)[1:])


def formats_taking(option: str) -> list[str]:
    """The formats whose reader takes ``option``."""
    return [f for f in READERS if option in reader_parameters(f)]


def check_reader_options(
    format: str,
    options: Mapping[str, Any],
    names: Mapping[str, str],
    format_label: str | None = None,
) -> None:
    """Every option must be one ``format``'s reader takes: ``InvalidArgumentError`` naming the
    option as the user wrote it (``names[option]``: ``--invalid``, ``base.invalid``), the format
    (as ``format_label``, e.g. ``--format nmea``) and the formats that take it."""
    takes = reader_parameters(format)
    label = format_label or f"format {format!r}"
    for option in options:
        if option not in takes:
            shown = names.get(option, option)
            others = formats_taking(option)
            where = f"only {', '.join(others)}" if others else "no format"
            raise InvalidArgumentError(f"{shown} does not apply to {label} ({where})", shown)


def parse_columns(text: str, option: str = "--columns") -> dict[str, str | None]:
    """``"t=time,x=pos_x,z="`` -> ``{"t": "time", "x": "pos_x", "z": None}`` (an empty column:
    the file lacks that DOF); ``InvalidArgumentError`` naming ``option`` for bad syntax."""
    mapping: dict[str, str | None] = {}
    for item in (part.strip() for part in text.split(",")):
        name, sep, column = item.partition("=")
        if not item or not sep or not name.strip():
            raise InvalidArgumentError(
                f"{option} {text!r}: expected NAME=COLUMN,... (e.g. t=time,x=pos_x; z= for a DOF "
                "the file lacks)",
                option,
            )
        mapping[name.strip()] = column.strip() or None
    return mapping


def column_mapping(format: str, overrides: Mapping[str, str | None]) -> dict[str, str | None]:
    """``format``'s own column mapping with ``overrides`` (swell name -> the file's column,
    ``None`` or ``""`` for a DOF the file lacks) put over it. Quaternion columns (``qx``...)
    replace the default roll/pitch/yaw ones. The readers check the names."""
    if format not in _DEFAULT_COLUMNS:
        raise InvalidArgumentError(
            f"a column mapping applies to {', '.join(_DEFAULT_COLUMNS)}, not format {format!r}",
            "columns",
        )
    mapping = dict(_DEFAULT_COLUMNS[format])
    given = {k: (v or None) for k, v in overrides.items()}
    if any(k in given for k in _QUATERNION):
        for k in _RPY:
            if k not in given:
                mapping.pop(k, None)
    mapping.update(given)
    return mapping
