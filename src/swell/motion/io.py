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

Conventions: all outputs are SI and radians; every conversion (units, unwrapping, time origin),
every policy applied (``invalid``, ``duplicates``, ``gaps``, resampling) and everything skipped is
recorded in ``metadata`` (``metadata["policies"]``, ``metadata["conversions"]``). Bad input
raises :class:`~swell.motion.validation.MotionDataError` naming the problem and the file row
(1-based line number, header = line 1) unless the caller picked a policy.
"""

from __future__ import annotations

import csv
import datetime as _dt
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from swell.motion.imu import ImuSeries
from swell.motion.trajectory import DOF_NAMES, GRAVITY, BaseTrajectory
from swell.motion.validation import (
    MotionDataError,
    check_angle_units,
    check_rate_units,
    handle_gaps,
    handle_invalid,
    require_increasing,
)

__all__ = [
    "DEFAULT_IMU_COLUMNS",
    "DEFAULT_POSE_COLUMNS",
    "FORMATS",
    "TANK_POSE_CSV",
    "read",
    "read_imu_csv",
    "read_nmea",
    "read_pose_csv",
    "read_rosbag",
    "write_imu_csv",
    "write_pose_csv",
]

FORMATS: tuple[str, ...] = ("tank-pose-csv", "pose-csv", "imu-csv", "nmea", "rosbag", "npz")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}

DEFAULT_POSE_COLUMNS: dict[str, str | None] = {
    "t": "t",
    "x": "x",
    "y": "y",
    "z": "z",
    "roll": "roll",
    "pitch": "pitch",
    "yaw": "yaw",
}
"""Pose CSV mapping: swell name -> CSV column. ``None`` marks a DOF the file does not have (it is
set to zero and left out of ``measured_dofs``). Orientation may instead be given as quaternion
columns with keys ``qx, qy, qz, qw`` (and no roll/pitch/yaw keys)."""

TANK_POSE_CSV: dict[str, Any] = {
    "columns": {
        "t": "timeStamp",
        "x": "xPosition",
        "y": "yPosition",
        "z": None,
        "roll": "roll",
        "pitch": "pitch",
        "yaw": "yaw",
    },
    "time_unit": "ms",
    "length_unit": "m",
    "angle_unit": "deg",
    "rate": 10.0,
}
"""Options for the wave-tank file: ms timestamps, metres, degrees, yaw wraps at +/-180 deg
(unwrapped), ~10.8 Hz with jitter resampled to a uniform 10 Hz by the cubic spline through the
samples: a rate just below the native one, so no content is invented above the data's Nyquist
frequency (motion-capture platform motion has no energy near 5 Hz to alias)."""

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


# ---------------------------------------------------------------------------- CSV core
def _read_table(
    path: Path, wanted: Mapping[str, str]
) -> tuple[dict[str, np.ndarray], np.ndarray, int]:
    """Parse the CSV columns in ``wanted`` (name -> column) to float arrays.

    Returns the arrays, the 1-based file line of each row and the count of blank lines skipped.
    Empty cells become NaN (handled by the ``invalid`` policy); non-numeric cells raise.
    """
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        header = None
        for header in reader:
            if any(cell.strip() for cell in header):
                break
        else:
            header = None
        if header is None:
            raise MotionDataError(f"{path}: file is empty (no header, no data)")
        header = [h.strip() for h in header]
        missing = [col for col in wanted.values() if col not in header]
        if missing:
            raise MotionDataError(
                f"{path}: missing column(s) {missing}; the file has {header}. Pass a column "
                "mapping (columns={...}) naming the file's columns."
            )
        index = {name: header.index(col) for name, col in wanted.items()}
        values: dict[str, list[float]] = {name: [] for name in wanted}
        rows: list[int] = []
        blank = 0
        for record in reader:
            line_no = reader.line_num
            if not any(cell.strip() for cell in record):
                blank += 1
                continue
            for name, j in index.items():
                cell = record[j].strip() if j < len(record) else ""
                if cell == "" or cell.lower() in ("nan", "na", "null"):
                    values[name].append(np.nan)
                    continue
                try:
                    values[name].append(float(cell))
                except ValueError:
                    raise MotionDataError(
                        f"{path}: row {line_no}, column '{wanted[name]}': cannot read "
                        f"{cell!r} as a number"
                    ) from None
            rows.append(line_no)
    if not rows:
        raise MotionDataError(f"{path}: no data rows after the header")
    return (
        {k: np.asarray(v, dtype=float) for k, v in values.items()},
        np.asarray(rows, dtype=int),
        blank,
    )


def _time_seconds(t_raw: np.ndarray, unit: str, origin: str) -> tuple[np.ndarray, dict]:
    if unit not in TIME_UNITS:
        raise ValueError(f"time_unit must be one of {sorted(TIME_UNITS)}, got {unit!r}")
    if origin not in ("first", "absolute"):
        raise ValueError(f"time_origin must be 'first' or 'absolute', got {origin!r}")
    finite = t_raw[np.isfinite(t_raw)]
    t0 = float(finite[0]) if (origin == "first" and finite.size) else 0.0
    t = (t_raw - t0) * TIME_UNITS[unit]
    return t, {
        "time": f"{unit} -> s, origin {'first sample' if origin == 'first' else 'as given'}",
        "t0_raw": t0,
    }


def _check_time_order(
    t: np.ndarray,
    rows: np.ndarray,
    duplicates: str,
    source: str,
    policies: list,
    *arrays: np.ndarray,
) -> tuple[np.ndarray, ...]:
    keep, report = require_increasing(t, rows=rows, duplicates=duplicates, source=source)
    if report is not None:
        policies.append(report)
    return tuple(a[keep] for a in (t, rows, *arrays))


# ---------------------------------------------------------------------------- pose CSV
def read_pose_csv(
    path: str | Path,
    columns: Mapping[str, str | None] | None = None,
    *,
    time_unit: Literal["s", "ms", "us", "ns"] = "s",
    length_unit: Literal["m", "cm", "mm"] = "m",
    angle_unit: Literal["rad", "deg"] = "rad",
    time_origin: Literal["first", "absolute"] = "first",
    invalid: Literal["error", "drop"] = "error",
    duplicates: Literal["error", "drop"] = "error",
    gaps: Literal["error", "interpolate", "keep"] = "error",
    max_gap: float | None = None,
    rate: float | None = None,
    derivatives: Literal["cubic", "smoothing"] = "cubic",
    cutoff_hz: float | None = None,
) -> BaseTrajectory:
    """Read base poses from a CSV file into a :class:`BaseTrajectory`.

    ``columns`` maps swell names (``t``, ``x, y, z``, and ``roll, pitch, yaw`` or ``qx, qy, qz,
    qw``) to CSV column names (default :data:`DEFAULT_POSE_COLUMNS`); ``None`` marks a DOF the file
    lacks. Angles are unwrapped (wraps counted in metadata) and converted to radians. Derivatives
    are estimated with :meth:`BaseTrajectory.from_poses`; ``rate`` resamples uniformly.
    ``max_gap=None`` flags intervals over 5x the median interval as gaps.
    """
    path = Path(path)
    mapping = dict(DEFAULT_POSE_COLUMNS if columns is None else columns)
    if "t" not in mapping or mapping["t"] is None:
        raise ValueError("the column mapping needs a time column 't'")
    quat_keys = ("qx", "qy", "qz", "qw")
    use_quat = any(k in mapping for k in quat_keys)
    if use_quat and not all(mapping.get(k) for k in quat_keys):
        raise ValueError("quaternion orientation needs all of qx, qy, qz, qw in the mapping")
    if use_quat and any(mapping.get(k) for k in ("roll", "pitch", "yaw")):
        raise ValueError("give orientation either as roll/pitch/yaw or as qx/qy/qz/qw, not both")
    unknown = set(mapping) - {"t", *DOF_NAMES, *quat_keys}
    if unknown:
        raise ValueError(f"unknown keys in column mapping: {sorted(unknown)}")
    if length_unit not in LENGTH_UNITS:
        raise ValueError(f"length_unit must be one of {sorted(LENGTH_UNITS)}, got {length_unit!r}")
    wanted = {k: v for k, v in mapping.items() if v is not None}
    data, rows, blank = _read_table(path, wanted)
    source = str(path)

    t, conv = _time_seconds(data["t"], time_unit, time_origin)
    value_names = [k for k in wanted if k != "t"]
    values = (
        np.column_stack([data[k] for k in value_names]) if value_names else np.zeros((t.size, 0))
    )
    policies: list[dict] = []
    t, values, rows, report = handle_invalid(
        t, values, [wanted[k] for k in value_names], invalid, rows, source
    )
    if report:
        policies.append(report)
    t, rows, values = _check_time_order(t, rows, duplicates, source, policies, values)
    cols = {k: values[:, j] for j, k in enumerate(value_names)}

    conversions: dict[str, Any] = {**conv, "length": f"{length_unit} -> m"}
    unwrapped: dict[str, int] = {}
    for k in ("roll", "pitch", "yaw"):
        if k in cols:
            check_angle_units(cols[k], angle_unit, wanted[k], rows, wraps=k in ("roll", "yaw"))
            rad = np.radians(cols[k]) if angle_unit == "deg" else cols[k].copy()
            unw = np.unwrap(rad)
            n_wraps = int(np.count_nonzero(np.abs(np.diff(unw - rad)) > np.pi))
            if n_wraps:
                unwrapped[k] = n_wraps
            cols[k] = unw
    if any(k in cols for k in ("roll", "pitch", "yaw")):
        conversions["angles"] = f"{angle_unit} -> rad"
    if unwrapped:
        conversions["unwrapped"] = unwrapped
    for k in ("x", "y", "z"):
        if k in cols:
            cols[k] = cols[k] * LENGTH_UNITS[length_unit]

    n = t.size
    if n < 4:
        raise MotionDataError(f"{path}: only {n} usable sample(s); need at least 4")
    stack_names = [k for k in (*DOF_NAMES, *quat_keys) if k in cols]
    stacked = np.column_stack([cols[k] for k in stack_names])
    t, stacked, gap_report = handle_gaps(t, stacked, max_gap, gaps, rows, source)
    if gap_report:
        policies.append(gap_report)
    cols = {k: stacked[:, j] for j, k in enumerate(stack_names)}
    zeros = np.zeros(t.size)
    position = np.column_stack([cols.get(k, zeros) for k in ("x", "y", "z")])
    if use_quat:
        orientation = np.column_stack([cols[k] for k in quat_keys])
        fmt = "quaternion"
        measured_rot = ["roll", "pitch", "yaw"]
    else:
        orientation = np.column_stack([cols.get(k, zeros) for k in ("roll", "pitch", "yaw")])
        fmt = "rpy"
        measured_rot = [k for k in ("roll", "pitch", "yaw") if k in cols]
    measured = [k for k in ("x", "y", "z") if k in cols] + measured_rot
    meta = {
        "source": source,
        "format": "pose-csv",
        "columns": {k: v for k, v in mapping.items()},
        "measured_dofs": measured,
        "conversions": conversions,
        "policies": policies,
        "blank_lines_skipped": blank,
        "native_rate": float(1.0 / np.median(np.diff(t))),
    }
    traj = BaseTrajectory.from_poses(
        t,
        position,
        orientation,
        orientation_format=fmt,
        derivatives=derivatives,
        cutoff_hz=cutoff_hz,
        metadata=meta,
    )
    return traj.resample(rate) if rate is not None else traj


def write_pose_csv(
    trajectory: BaseTrajectory, path: str | Path, angle_unit: Literal["rad", "deg"] = "rad"
) -> Path:
    """Write t, x, y, z, roll, pitch, yaw (SI, angles in ``angle_unit``) as CSV."""
    path = Path(path)
    e = trajectory.euler if angle_unit == "rad" else np.degrees(trajectory.euler)
    data = np.column_stack([trajectory.t, trajectory.position, e])
    np.savetxt(path, data, delimiter=",", header="t,x,y,z,roll,pitch,yaw", comments="", fmt="%.10g")
    return path


# ---------------------------------------------------------------------------- IMU CSV
def read_imu_csv(
    path: str | Path,
    columns: Mapping[str, str] | None = None,
    *,
    time_unit: Literal["s", "ms", "us", "ns"] = "s",
    gyro_unit: Literal["rad/s", "deg/s"] = "rad/s",
    accel_unit: Literal["m/s^2", "g"] = "m/s^2",
    time_origin: Literal["first", "absolute"] = "first",
    invalid: Literal["error", "drop"] = "error",
    duplicates: Literal["error", "drop"] = "error",
    gaps: Literal["error", "interpolate", "keep"] = "error",
    max_gap: float | None = None,
) -> ImuSeries:
    """Read gyro and accelerometer samples (sensor frame) from CSV into an :class:`ImuSeries`.

    Units are checked against the data where it is unambiguous: gyro values above 35 rad/s
    cannot be rad/s; an accelerometer whose median magnitude is near 1 cannot be in m/s^2 and one
    near 9.8 cannot be in g.
    """
    path = Path(path)
    mapping = dict(DEFAULT_IMU_COLUMNS if columns is None else columns)
    missing_keys = set(DEFAULT_IMU_COLUMNS) - set(mapping)
    if missing_keys:
        raise ValueError(f"IMU column mapping lacks {sorted(missing_keys)}")
    if accel_unit not in ("m/s^2", "g"):
        raise ValueError(f"accel_unit must be 'm/s^2' or 'g', got {accel_unit!r}")
    data, rows, blank = _read_table(path, mapping)
    source = str(path)
    t, conv = _time_seconds(data["t"], time_unit, time_origin)
    names = ["wx", "wy", "wz", "fx", "fy", "fz"]
    values = np.column_stack([data[k] for k in names])
    policies: list[dict] = []
    t, values, rows, report = handle_invalid(
        t, values, [mapping[k] for k in names], invalid, rows, source
    )
    if report:
        policies.append(report)
    t, rows, values = _check_time_order(t, rows, duplicates, source, policies, values)
    if t.size < 2:
        raise MotionDataError(f"{path}: fewer than 2 usable IMU samples")
    for j, k in enumerate(names[:3]):
        check_rate_units(values[:, j], gyro_unit, mapping[k], rows)
    f_norm = float(np.median(np.linalg.norm(values[:, 3:], axis=1)))
    if accel_unit == "m/s^2" and 0.5 < f_norm < 1.5:
        raise MotionDataError(
            f"{path}: accelerometer declared in m/s^2 but its median magnitude is {f_norm:.3g}: "
            "that is gravity in g. Declare accel_unit='g'."
        )
    if accel_unit == "g" and 5.0 < f_norm < 15.0:
        raise MotionDataError(
            f"{path}: accelerometer declared in g but its median magnitude is {f_norm:.3g}: "
            "that is gravity in m/s^2. Declare accel_unit='m/s^2'."
        )
    if gyro_unit == "deg/s":
        values[:, :3] = np.radians(values[:, :3])
    if accel_unit == "g":
        values[:, 3:] *= GRAVITY
    t, values, gap_report = handle_gaps(t, values, max_gap, gaps, rows, source)
    if gap_report:
        policies.append(gap_report)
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


# ---------------------------------------------------------------------------- NMEA
EARTH_RADIUS = 6378137.0  # m, WGS84 equatorial radius (local tangent-plane approximation)


def read_nmea(
    path: str | Path,
    *,
    min_quality: int = 1,
    heave_reference: Literal["mean", "none"] = "mean",
    horizontal: bool = True,
    gaps: Literal["error", "interpolate", "keep"] = "error",
    max_gap: float | None = None,
    duplicates: Literal["error", "drop"] = "drop",
    rate: float | None = None,
) -> BaseTrajectory:
    """Read an NMEA 0183 GPS log: GGA altitude -> heave ``z``, lat/lon -> local ``x`` (east),
    ``y`` (north) in metres.

    Every line is parsed with ``pynmea2`` (checksums enforced). Lines that cannot be used are
    counted by reason in ``metadata["nmea"]["skipped"]`` -- ``malformed`` (e.g. a log beginning
    mid-sentence), ``checksum``, ``no_fix`` (GGA without a fix or altitude), ``low_quality`` (fix
    quality below ``min_quality``: 1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float) -- and sentences of
    other types (RMC, VTG, HDT, ...) in ``metadata["nmea"]["other_sentences"]``; RMC supplies the
    date. GGA epochs repeating a time are duplicates (``duplicates="drop"`` keeps the first and
    reports them). Heave is the altitude minus its mean (``heave_reference="mean"``; the mean and
    the geoid separation are recorded). Roll, pitch and yaw are not measured (zero).
    """
    import pynmea2  # imported lazily

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    skipped: Counter[str] = Counter()
    other: Counter[str] = Counter()
    quality: Counter[int] = Counter()
    first_error: dict[str, int] = {}
    epochs: list[tuple[float, float, float, float, int]] = []  # tod, lat, lon, alt, line
    date: _dt.date | None = None
    geo_sep: float | None = None
    n_lines = 0
    with open(path, encoding="ascii", errors="replace") as fh:
        for line_no, raw in enumerate(fh, start=1):
            line = raw.strip()
            if not line:
                continue
            n_lines += 1
            try:
                msg = pynmea2.parse(line, check=True)
            except pynmea2.ChecksumError:
                skipped["checksum"] += 1
                first_error.setdefault("checksum", line_no)
                continue
            except (pynmea2.ParseError, ValueError, AttributeError, TypeError):
                skipped["malformed"] += 1
                first_error.setdefault("malformed", line_no)
                continue
            kind = getattr(msg, "sentence_type", type(msg).__name__)
            if kind == "RMC":
                if date is None and getattr(msg, "datestamp", None) is not None:
                    date = msg.datestamp
                other[kind] += 1
                continue
            if kind != "GGA":
                other[kind] += 1
                continue
            try:
                qual = int(msg.gps_qual) if msg.gps_qual not in (None, "") else 0
                alt = msg.altitude
                ts = msg.timestamp
                lat, lon = float(msg.latitude), float(msg.longitude)
            except (ValueError, TypeError, AttributeError):
                skipped["malformed"] += 1
                first_error.setdefault("malformed", line_no)
                continue
            if qual == 0 or alt is None or ts is None:
                skipped["no_fix"] += 1
                first_error.setdefault("no_fix", line_no)
                continue
            if qual < min_quality:
                skipped["low_quality"] += 1
                continue
            quality[qual] += 1
            if geo_sep is None and getattr(msg, "geo_sep", None) not in (None, ""):
                geo_sep = float(msg.geo_sep)
            tod = ts.hour * 3600 + ts.minute * 60 + ts.second + ts.microsecond * 1e-6
            epochs.append((tod, lat, lon, float(alt), line_no))
    if n_lines == 0:
        raise MotionDataError(f"{path}: file is empty")
    if len(epochs) < 4:
        raise MotionDataError(
            f"{path}: only {len(epochs)} usable GGA fix(es) in {n_lines} line(s); skipped "
            f"{dict(skipped)}, other sentences {dict(other)}"
        )
    arr = np.asarray(epochs, dtype=float)
    tod, lat, lon, alt, rows = arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4].astype(int)
    # midnight rollover: a drop of more than 12 h in time of day is the next day
    day = np.concatenate([[0], np.cumsum(np.diff(tod) < -43200.0)])
    t_abs = tod + 86400.0 * day
    t = t_abs - t_abs[0]
    policies: list[dict] = []
    t, rows, lat, lon, alt = _check_time_order(
        t, rows, duplicates, str(path), policies, lat, lon, alt
    )
    n_used = int(t.size)
    mean_alt = float(alt.mean())
    z = alt - mean_alt if heave_reference == "mean" else alt.copy()
    if heave_reference not in ("mean", "none"):
        raise ValueError(f"heave_reference must be 'mean' or 'none', got {heave_reference!r}")
    lat0, lon0 = np.radians(lat[0]), np.radians(lon[0])
    if horizontal:
        x = EARTH_RADIUS * np.cos(lat0) * (np.radians(lon) - lon0)
        y = EARTH_RADIUS * (np.radians(lat) - lat0)
    else:
        x = y = np.zeros_like(z)
    pos = np.column_stack([x, y, z])
    t, pos, gap_report = handle_gaps(t, pos, max_gap, gaps, rows, str(path))
    if gap_report:
        policies.append(gap_report)
    start = None
    if date is not None:
        start = (
            _dt.datetime.combine(date, _dt.time(0), tzinfo=_dt.UTC)
            + _dt.timedelta(seconds=float(t_abs[0]))
        ).isoformat()
    meta = {
        "source": str(path),
        "format": "nmea",
        "measured_dofs": ["x", "y", "z"] if horizontal else ["z"],
        "dof_notes": {
            "z": "heave = GGA altitude above mean sea level"
            + (" minus its mean" if heave_reference == "mean" else ""),
            "x,y": "east/north of the first fix, local tangent plane" if horizontal else "not used",
            "roll,pitch,yaw": "not measured (zero)",
        },
        "nmea": {
            "lines": n_lines,
            "gga_used": n_used,
            "skipped": dict(skipped),
            "first_skipped_line": first_error,
            "other_sentences": dict(other),
            "fix_quality_counts": {str(k): v for k, v in sorted(quality.items())},
            "min_quality": min_quality,
        },
        "conversions": {
            "heave_offset_m": mean_alt if heave_reference == "mean" else 0.0,
            "geoid_separation_m": geo_sep,
            "time": "UTC time of day -> s from first fix",
            "start_utc": start,
            "origin_lat_lon_deg": [lat[0], lon[0]],
        },
        "policies": policies,
    }
    traj = BaseTrajectory.from_poses(
        t, pos, np.zeros((t.size, 3)), orientation_format="rpy", metadata=meta
    )
    return traj.resample(rate) if rate is not None else traj


# ---------------------------------------------------------------------------- ROS bags
IMU_MSG = "sensor_msgs/msg/Imu"
POSE_MSG = "geometry_msgs/msg/PoseStamped"


def read_rosbag(
    path: str | Path,
    topic: str | None = None,
    *,
    stamp: Literal["header", "bag"] = "header",
    duplicates: Literal["error", "drop"] = "error",
    gaps: Literal["error", "interpolate", "keep"] = "error",
    max_gap: float | None = None,
    rate: float | None = None,
) -> ImuSeries | BaseTrajectory:
    """Read a ``sensor_msgs/Imu`` (-> :class:`ImuSeries`) or ``geometry_msgs/PoseStamped``
    (-> :class:`BaseTrajectory`) topic from a ROS 1 ``.bag`` or ROS 2 bag directory.

    ``topic=None`` picks the only Imu/PoseStamped topic and raises, listing them, if there are
    several or none. Times come from the message headers (``stamp="header"``) or the bag record
    times (``"bag"``), in seconds from the first message. An Imu whose
    ``orientation_covariance[0] == -1`` has no orientation (ROS convention).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if stamp not in ("header", "bag"):
        raise ValueError(f"stamp must be 'header' or 'bag', got {stamp!r}")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or directory")
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        usable = [c for c in reader.connections if c.msgtype in (IMU_MSG, POSE_MSG)]
        if topic is None:
            topics = sorted({c.topic for c in usable})
            if len(topics) != 1:
                listing = sorted({(c.topic, c.msgtype) for c in reader.connections})
                raise MotionDataError(
                    f"{path}: {'several' if topics else 'no'} Imu/PoseStamped topics; pass "
                    f"topic=... (topics in the bag: {listing})"
                )
            topic = topics[0]
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            listing = sorted({c.topic for c in reader.connections})
            raise MotionDataError(f"{path}: topic {topic!r} not in the bag; topics: {listing}")
        msgtype = conns[0].msgtype
        if msgtype not in (IMU_MSG, POSE_MSG):
            raise MotionDataError(
                f"{path}: topic {topic!r} has type {msgtype}; supported: {IMU_MSG}, {POSE_MSG}"
            )
        times, values, has_orientation = [], [], []
        for conn, bag_time, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            st = msg.header.stamp
            times.append(st.sec + st.nanosec * 1e-9 if stamp == "header" else bag_time * 1e-9)
            if msgtype == IMU_MSG:
                o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
                has_orientation.append(float(msg.orientation_covariance[0]) != -1.0)
                values.append([w.x, w.y, w.z, a.x, a.y, a.z, o.x, o.y, o.z, o.w])
            else:
                p, o = msg.pose.position, msg.pose.orientation
                values.append([p.x, p.y, p.z, o.x, o.y, o.z, o.w])
    if len(times) < 2:
        raise MotionDataError(f"{path}: topic {topic!r} has {len(times)} message(s); need >= 2")
    t_raw = np.asarray(times, dtype=float)
    vals = np.asarray(values, dtype=float)
    rows = np.arange(1, t_raw.size + 1)  # message numbers
    t = t_raw - t_raw[0]
    policies: list[dict] = []
    source = f"{path}:{topic}"
    names = (
        ["wx", "wy", "wz", "fx", "fy", "fz", "qx", "qy", "qz", "qw"]
        if msgtype == IMU_MSG
        else ["x", "y", "z", "qx", "qy", "qz", "qw"]
    )
    t, vals, rows, _ = handle_invalid(t, vals, names, "error", rows, source)
    t, rows, vals = _check_time_order(t, rows, duplicates, source, policies, vals)
    meta_base = {
        "source": source,
        "format": "rosbag",
        "topic": topic,
        "msgtype": msgtype,
        "stamp": stamp,
        "t0_epoch_s": float(t_raw[0]),
        "note": "locations in errors are message numbers on the topic",
    }
    if msgtype == IMU_MSG:
        check_rate_units(vals[:, 0:3].ravel(), "rad/s", "angular_velocity")
        t, vals, gap_report = handle_gaps(t, vals, max_gap, gaps, rows, source)
        if gap_report:
            policies.append(gap_report)
        orient = vals[:, 6:10] if all(has_orientation) else None
        return ImuSeries(
            t=t,
            angular_velocity=vals[:, :3],
            specific_force=vals[:, 3:6],
            orientation=orient,
            metadata={
                **meta_base,
                "policies": policies,
                "orientation": "from messages"
                if orient is not None
                else "absent (orientation_covariance[0] == -1)",
            },
        )
    t, vals, gap_report = handle_gaps(t, vals, max_gap, gaps, rows, source)
    if gap_report:
        policies.append(gap_report)
    traj = BaseTrajectory.from_poses(
        t, vals[:, :3], vals[:, 3:7], metadata={**meta_base, "policies": policies}
    )
    return traj.resample(rate) if rate is not None else traj


# ---------------------------------------------------------------------------- dispatch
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
    raise ValueError(f"unknown format {format!r}; supported: {', '.join(FORMATS)}")


def load(path: str | Path) -> BaseTrajectory | ImuSeries:
    """Load a swell ``.npz`` file, whichever type it holds."""
    with np.load(Path(path), allow_pickle=False) as data:
        fmt = str(data["format"]) if "format" in data else None
    if fmt == "swell.BaseTrajectory":
        return BaseTrajectory.load(path)
    if fmt == "swell.ImuSeries":
        return ImuSeries.load(path)
    raise ValueError(f"{path}: not a swell motion file (format = {fmt!r})")
