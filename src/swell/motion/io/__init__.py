"""Readers that turn real base-motion logs into :class:`BaseTrajectory` or :class:`ImuSeries`.

Formats (``read(path, format, **options)``):

- ``"pose-csv"``: poses in a CSV with a column mapping (:func:`read_pose_csv`).
- ``"tank-pose-csv"``: the wave-tank motion-capture file of the Ocean-Disturbance-Data
  collection (``timeStamp`` ms since epoch, ``xPosition``/``yPosition`` m, ``roll``/``pitch``/
  ``yaw`` degrees, yaw wrapping at +/-180): :data:`TANK_POSE_CSV` options for
  :func:`read_pose_csv`, resampled to 10 Hz.
- ``"imu-csv"``: gyro + accelerometer samples (:func:`read_imu_csv`) -> :class:`ImuSeries`
  (``ImuSeries.to_trajectory()`` gives attitude and band-limited position).
- ``"nmea"``: GGA altitude as heave, plus local east/north from latitude/longitude, via
  ``pynmea2`` (:func:`read_nmea`).
- ``"rosbag"``: ``sensor_msgs/Imu`` or ``geometry_msgs/PoseStamped`` topics from ROS 1 or
  ROS 2 bags via ``rosbags`` (:func:`read_rosbag`).
- ``"npz"``: files written by ``BaseTrajectory.save`` / ``ImuSeries.save``.

The CSV readers take a ``delimiter`` (``";"`` for a semicolon-separated file);
:mod:`~swell.motion.io.reader_options` says which reader takes which option and merges a partial
column mapping over a format's own (what the CLI's ``--columns`` and a scenario's
``base.columns`` give).

One module per format (:mod:`~swell.motion.io.pose_csv`, :mod:`~swell.motion.io.imu_csv`,
:mod:`~swell.motion.io.nmea`, :mod:`~swell.motion.io.rosbag`), the parts they share in
``_common``; this package dispatches by format and re-exports every reader.

Conventions: all outputs are SI and radians; every conversion (units, unwrapping, time origin),
every policy applied (``invalid``, ``duplicates``, ``gaps``, resampling) and everything skipped is
recorded in ``metadata`` (``metadata["policies"]``, ``metadata["conversions"]``). Bad input
raises :class:`~swell.errors.MotionDataError` naming the problem and the file row
(1-based line number, header = line 1) unless the caller picked a policy.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError, SwellError
from swell.motion.imu import ImuSeries
from swell.motion.io.imu_csv import DEFAULT_IMU_COLUMNS, read_imu_csv, write_imu_csv
from swell.motion.io.nmea import read_nmea
from swell.motion.io.pose_csv import (
    DEFAULT_POSE_COLUMNS,
    TANK_POSE_CSV,
    read_pose_csv,
    write_pose_csv,
)
from swell.motion.io.reader_options import (
    READERS,
    check_reader_options,
    column_mapping,
    formats_taking,
    parse_columns,
)
from swell.motion.io.rosbag import read_rosbag
from swell.motion.trajectory import BaseTrajectory

__all__ = [
    "DEFAULT_IMU_COLUMNS",
    "DEFAULT_POSE_COLUMNS",
    "FORMATS",
    "READERS",
    "TANK_POSE_CSV",
    "check_reader_options",
    "column_mapping",
    "formats_taking",
    "load",
    "parse_columns",
    "read",
    "read_imu_csv",
    "read_nmea",
    "read_pose_csv",
    "read_rosbag",
    "write_imu_csv",
    "write_pose_csv",
]

FORMATS: tuple[str, ...] = ("tank-pose-csv", "pose-csv", "imu-csv", "nmea", "rosbag", "npz")


def read(path: str | Path, format: str, **options: Any) -> BaseTrajectory | ImuSeries:
    """Read a base-motion file. ``format`` is one of :data:`FORMATS`; ``options`` go to the
    format's reader (:func:`read_pose_csv`, :func:`read_imu_csv`, :func:`read_nmea`,
    :func:`read_rosbag`). ``"tank-pose-csv"`` is :func:`read_pose_csv` with
    :data:`TANK_POSE_CSV` (options override it)."""
    if format == "tank-pose-csv":
        return read_pose_csv(path, **{**TANK_POSE_CSV, **options})
    if format == "pose-csv":
        return read_pose_csv(path, **options)
    if format == "imu-csv":
        return read_imu_csv(path, **options)
    if format == "nmea":
        return read_nmea(path, **options)
    if format == "rosbag":
        return read_rosbag(path, **options)
    if format == "npz":
        if options:
            raise TypeError(f"format 'npz' takes no options, got {sorted(options)}")
        return load(path)
    raise InvalidArgumentError(
        f"unknown format {format!r}; supported: {', '.join(FORMATS)}", name="format"
    )


def load(path: str | Path) -> BaseTrajectory | ImuSeries:
    """Load a swell ``.npz`` file, whichever type it holds. A file that is not one, or a
    corrupted one, raises :class:`~swell.errors.MotionDataError` naming it."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as data:
            fmt = str(data["format"]) if "format" in data else None
        if fmt == "swell.BaseTrajectory":
            return BaseTrajectory.load(path)
        if fmt == "swell.ImuSeries":
            return ImuSeries.load(path)
    except SwellError:
        raise
    except Exception as exc:  # noqa: BLE001
        # numpy's .npz reader (zipfile, zlib, the .npy header parser, json) raises whatever a
        # corrupted or foreign file provokes (BadZipFile, ValueError, EOFError, KeyError...):
        # each becomes a MotionDataError naming the file.
        raise MotionDataError(
            f"{path}: not a readable swell .npz motion file ({type(exc).__name__}: {exc})",
            source=str(path),
        ) from None
    raise MotionDataError(f"{path}: not a swell motion file (format = {fmt!r})", source=str(path))
