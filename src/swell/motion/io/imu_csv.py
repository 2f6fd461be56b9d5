"""Reader and writer for IMU samples (gyro and accelerometer) in CSV files."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Literal

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError
from swell.motion.imu import ImuSeries
from swell.motion.io._common import (
    TIME_UNITS,
    TimeOrigin,
    TimeUnit,
    clean_samples,
    fill_gaps,
    read_table,
    time_seconds,
)
from swell.motion.io.plausibility import (
    Limits,
    check_accel_units,
    check_magnitude,
    check_rates,
    check_sampling,
    resolve_limits,
)
from swell.motion.trajectory import GRAVITY
from swell.motion.validation import DuplicatePolicy, GapPolicy, InvalidPolicy

__all__ = ["DEFAULT_IMU_COLUMNS", "read_imu_csv", "write_imu_csv"]

DEFAULT_IMU_COLUMNS: dict[str, str] = {
    "t": "t",
    "wx": "gyro_x",
    "wy": "gyro_y",
    "wz": "gyro_z",
    "fx": "accel_x",
    "fy": "accel_y",
    "fz": "accel_z",
}
"""IMU CSV mapping: ``t``, gyro ``wx, wy, wz`` and accelerometer (specific force) ``fx, fy, fz``."""


def read_imu_csv(
    path: str | Path,
    columns: Mapping[str, str] | None = None,
    *,
    time_unit: TimeUnit = "s",
    gyro_unit: Literal["rad/s", "deg/s"] = "rad/s",
    accel_unit: Literal["m/s^2", "g"] = "m/s^2",
    time_origin: TimeOrigin = "first",
    invalid: InvalidPolicy = "error",
    duplicates: DuplicatePolicy = "error",
    gaps: GapPolicy = "error",
    max_gap: float | None = None,
    delimiter: str = ",",
    limits: Limits | Mapping[str, float] | None = None,
) -> ImuSeries:
    """Read gyro and accelerometer samples (sensor frame) from CSV into an :class:`ImuSeries`.

    Units are checked against the data where it is unambiguous: gyro values above
    ``max_angular_rate_rad_s`` (35 rad/s) cannot be rad/s; an accelerometer whose median
    magnitude is near 1 cannot be in m/s^2 and one near 9.8 cannot be in g. The sampling rate
    and span, and |specific force|, are checked against the named limits of
    :mod:`~swell.motion.io.plausibility` (override with ``limits={"name": value}``).
    ``delimiter`` separates the cells (``";"`` for a semicolon-separated file).
    """
    path = Path(path)
    mapping = dict(DEFAULT_IMU_COLUMNS if columns is None else columns)
    missing_keys = set(DEFAULT_IMU_COLUMNS) - set(mapping)
    if missing_keys:
        raise InvalidArgumentError(
            f"IMU column mapping lacks {sorted(missing_keys)}", name="columns"
        )
    if accel_unit not in ("m/s^2", "g"):
        raise InvalidArgumentError(
            f"accel_unit must be 'm/s^2' or 'g', got {accel_unit!r}", name="accel_unit"
        )
    if gyro_unit not in ("rad/s", "deg/s"):
        raise InvalidArgumentError(
            f"gyro_unit must be 'rad/s' or 'deg/s', got {gyro_unit!r}", name="gyro_unit"
        )
    lim = resolve_limits(limits)
    data, rows, blank = read_table(path, mapping, delimiter)
    source = str(path)
    t, conv = time_seconds(data["t"], time_unit, time_origin)
    names = ["wx", "wy", "wz", "fx", "fy", "fz"]
    values = np.column_stack([data[k] for k in names])
    policies: list[dict] = []
    columns_read = [mapping[k] for k in names]
    t, values, rows = clean_samples(
        t, values, columns_read, rows, source, policies, invalid, duplicates
    )
    if t.size < 2:
        raise MotionDataError(f"{path}: fewer than 2 usable IMU samples", source=source)
    check_sampling(t, lim, source, rows, time_unit, TIME_UNITS)
    check_rates(values[:, :3], columns_read[:3], gyro_unit, lim, source, t, rows)
    check_magnitude(
        values[:, 3:],
        columns_read[3:],
        "max_specific_force_m_s2",
        lim,
        source,
        t,
        rows,
        unit=accel_unit,
        scale=GRAVITY if accel_unit == "g" else 1.0,
    )
    check_accel_units(values[:, 3:], accel_unit, source)
    if gyro_unit == "deg/s":
        values[:, :3] = np.radians(values[:, :3])
    if accel_unit == "g":
        values[:, 3:] *= GRAVITY
    t, values = fill_gaps(t, values, max_gap, gaps, rows, source, policies)
    meta = {
        "source": source,
        "format": "imu-csv",
        "columns": mapping,
        "conversions": {**conv, "gyro": f"{gyro_unit} -> rad/s", "accel": f"{accel_unit} -> m/s^2"},
        "policies": policies,
        "blank_lines_skipped": blank,
    }
    return ImuSeries(
        t=t, angular_velocity=values[:, :3], specific_force=values[:, 3:], metadata=meta
    )


def write_imu_csv(imu: ImuSeries, path: str | Path) -> Path:
    """Write an :class:`ImuSeries` as CSV with the :data:`DEFAULT_IMU_COLUMNS` (SI units)."""
    path = Path(path)
    data = np.column_stack([imu.t, imu.angular_velocity, imu.specific_force])
    header = ",".join(DEFAULT_IMU_COLUMNS.values())
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.10g")
    return path
