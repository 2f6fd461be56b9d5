"""Reader for NMEA 0183 GPS logs (via ``pynmea2``): GGA altitude as heave, position east/north."""

from __future__ import annotations

import datetime as _dt
from collections import Counter
from pathlib import Path
from typing import Literal

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError
from swell.motion.io._common import check_time_order, fill_gaps
from swell.motion.trajectory import BaseTrajectory
from swell.motion.validation import DuplicatePolicy, GapPolicy

__all__ = ["EARTH_RADIUS", "read_nmea"]

EARTH_RADIUS = 6378137.0  # m, WGS84 equatorial radius (local tangent-plane approximation)


def read_nmea(
    path: str | Path,
    *,
    min_quality: int = 1,
    heave_reference: Literal["mean", "none"] = "mean",
    horizontal: bool = True,
    gaps: GapPolicy = "error",
    max_gap: float | None = None,
    duplicates: DuplicatePolicy = "drop",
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
    if heave_reference not in ("mean", "none"):
        raise InvalidArgumentError(
            f"heave_reference must be 'mean' or 'none', got {heave_reference!r}",
            name="heave_reference",
        )
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    source = str(path)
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
        raise MotionDataError(f"{path}: file is empty", source=source)
    if len(epochs) < 4:
        raise MotionDataError(
            f"{path}: only {len(epochs)} usable GGA fix(es) in {n_lines} line(s); skipped "
            f"{dict(skipped)}, other sentences {dict(other)}",
            source=source,
        )
    arr = np.asarray(epochs, dtype=float)
    tod, lat, lon, alt, rows = arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4].astype(int)
    # midnight rollover: a drop of more than 12 h in time of day is the next day
    day = np.concatenate([[0], np.cumsum(np.diff(tod) < -43200.0)])
    t_abs = tod + 86400.0 * day
    t = t_abs - t_abs[0]
    policies: list[dict] = []
    t, rows, lat, lon, alt = check_time_order(t, rows, duplicates, source, policies, lat, lon, alt)
    n_used = int(t.size)
    mean_alt = float(alt.mean())
    z = alt - mean_alt if heave_reference == "mean" else alt.copy()
    lat0, lon0 = np.radians(lat[0]), np.radians(lon[0])
    if horizontal:
        x = EARTH_RADIUS * np.cos(lat0) * (np.radians(lon) - lon0)
        y = EARTH_RADIUS * (np.radians(lat) - lat0)
    else:
        x = y = np.zeros_like(z)
    pos = np.column_stack([x, y, z])
    t, pos = fill_gaps(t, pos, max_gap, gaps, rows, source, policies)
    start = None
    if date is not None:
        start = (
            _dt.datetime.combine(date, _dt.time(0), tzinfo=_dt.UTC)
            + _dt.timedelta(seconds=float(t_abs[0]))
        ).isoformat()
    meta = {
        "source": source,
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
