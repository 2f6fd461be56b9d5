"""Reader and writer for base poses in CSV files, and the options for the wave-tank file."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError
from swell.motion.io._common import (
    LENGTH_UNITS,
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
    check_angles,
    check_magnitude,
    check_quaternions,
    check_sampling,
    resolve_limits,
)
from swell.motion.trajectory import DOF_NAMES, BaseTrajectory
from swell.motion.validation import DuplicatePolicy, GapPolicy, InvalidPolicy, location
from swell.spatial import quaternion_to_rpy

__all__ = ["DEFAULT_POSE_COLUMNS", "TANK_POSE_CSV", "read_pose_csv", "write_pose_csv"]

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


def read_pose_csv(
    path: str | Path,
    columns: Mapping[str, str | None] | None = None,
    *,
    time_unit: TimeUnit = "s",
    length_unit: Literal["m", "cm", "mm"] = "m",
    angle_unit: Literal["rad", "deg"] = "rad",
    time_origin: TimeOrigin = "first",
    invalid: InvalidPolicy = "error",
    duplicates: DuplicatePolicy = "error",
    gaps: GapPolicy = "error",
    max_gap: float | None = None,
    rate: float | None = None,
    derivatives: Literal["cubic", "smoothing"] = "cubic",
    cutoff_hz: float | None = None,
    delimiter: str = ",",
    limits: Limits | Mapping[str, float] | None = None,
) -> BaseTrajectory:
    """Read base poses from a CSV file into a :class:`BaseTrajectory`.

    ``columns`` maps swell names (``t``, ``x, y, z``, and ``roll, pitch, yaw`` or ``qx, qy, qz,
    qw``) to CSV column names (default :data:`DEFAULT_POSE_COLUMNS`); ``None`` marks a DOF the file
    lacks. Angles are unwrapped (wraps counted in metadata) and converted to radians. Derivatives
    are estimated with :meth:`BaseTrajectory.from_poses`; ``rate`` resamples uniformly.
    ``max_gap=None`` flags intervals over 5x the median interval as gaps.
    ``delimiter`` separates the cells (``";"`` for a semicolon-separated file).

    The log is checked for plausibility (:mod:`~swell.motion.io.plausibility`: sampling rate
    and span for the time unit, |position|, angle magnitudes, spread and rates for the angle
    unit; unit quaternions); ``limits={"name": value}`` overrides any limit. A pitch within
    5 deg of +/-90 deg (gimbal lock of roll-pitch-yaw) is refused, naming the row.
    """
    path = Path(path)
    mapping = dict(DEFAULT_POSE_COLUMNS if columns is None else columns)
    if "t" not in mapping or mapping["t"] is None:
        raise InvalidArgumentError("the column mapping needs a time column 't'", name="columns")
    quat_keys = ("qx", "qy", "qz", "qw")
    use_quat = any(k in mapping for k in quat_keys)
    if use_quat and not all(mapping.get(k) for k in quat_keys):
        raise InvalidArgumentError(
            "quaternion orientation needs all of qx, qy, qz, qw in the mapping", name="columns"
        )
    if use_quat and any(mapping.get(k) for k in ("roll", "pitch", "yaw")):
        raise InvalidArgumentError(
            "give orientation either as roll/pitch/yaw or as qx/qy/qz/qw, not both",
            name="columns",
        )
    unknown = set(mapping) - {"t", *DOF_NAMES, *quat_keys}
    if unknown:
        raise InvalidArgumentError(
            f"unknown keys in column mapping: {sorted(unknown)}", name="columns"
        )
    if length_unit not in LENGTH_UNITS:
        raise InvalidArgumentError(
            f"length_unit must be one of {sorted(LENGTH_UNITS)}, got {length_unit!r}",
            name="length_unit",
        )
    if angle_unit not in ("rad", "deg"):
        raise InvalidArgumentError(
            f"angle_unit must be 'rad' or 'deg', got {angle_unit!r}", name="angle_unit"
        )
    lim = resolve_limits(limits)
    wanted = {k: v for k, v in mapping.items() if v is not None}
    data, rows, blank = read_table(path, wanted, delimiter)
    source = str(path)

    t, conv = time_seconds(data["t"], time_unit, time_origin)
    value_names = [k for k in wanted if k != "t"]
    values = (
        np.column_stack([data[k] for k in value_names]) if value_names else np.zeros((t.size, 0))
    )
    policies: list[dict] = []
    names = [wanted[k] for k in value_names]
    t, values, rows = clean_samples(t, values, names, rows, source, policies, invalid, duplicates)
    cols = {k: values[:, j] for j, k in enumerate(value_names)}
    n = t.size
    if n < 4:
        raise MotionDataError(f"{path}: only {n} usable sample(s); need at least 4", source=source)
    check_sampling(t, lim, source, rows, time_unit, TIME_UNITS)
    pos_keys = [k for k in ("x", "y", "z") if k in cols]
    if pos_keys:
        check_magnitude(
            np.column_stack([cols[k] for k in pos_keys]),
            [wanted[k] for k in pos_keys],
            "max_abs_position_m",
            lim,
            source,
            t,
            rows,
            unit=length_unit,
            scale=LENGTH_UNITS[length_unit],
        )
    angle_keys = [k for k in ("roll", "pitch", "yaw") if k in cols]
    warnings_list: list[str] = []
    if angle_keys:
        check_angles(
            {k: cols[k] for k in angle_keys},
            wanted,
            angle_unit,
            t,
            lim,
            source,
            rows,
            warnings_list,
        )
    if use_quat:
        check_quaternions(
            np.column_stack([cols[k] for k in quat_keys]),
            [str(wanted[k]) for k in quat_keys],
            lim,
            source,
            t,
            rows,
        )

    conversions: dict[str, Any] = {**conv, "length": f"{length_unit} -> m"}
    unwrapped: dict[str, int] = {}
    for k in ("roll", "pitch", "yaw"):
        if k in cols:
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

    _check_gimbal(cols, use_quat, wanted, t, rows, source)
    stack_names = [k for k in (*DOF_NAMES, *quat_keys) if k in cols]
    stacked = np.column_stack([cols[k] for k in stack_names])
    t, stacked = fill_gaps(t, stacked, max_gap, gaps, rows, source, policies)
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
        "warnings": warnings_list,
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


GIMBAL_MARGIN_DEG = 5.0
"""Pitch within this of +/-90 deg is refused: roll-pitch-yaw derivatives are ill-conditioned
there (the check of :meth:`BaseTrajectory.from_poses`, made here so the message names the row)."""


def _check_gimbal(
    cols: Mapping[str, np.ndarray],
    use_quat: bool,
    columns: Mapping[str, str | None],
    t: np.ndarray,
    rows: np.ndarray,
    source: str,
) -> None:
    if use_quat:
        pitch = quaternion_to_rpy(np.column_stack([cols[k] for k in ("qx", "qy", "qz", "qw")]))
        pitch = pitch[:, 1]
        name = "the quaternion's pitch"
    elif "pitch" in cols:
        pitch, name = cols["pitch"], f"column '{columns['pitch']}' (pitch)"
    else:
        return
    near = np.flatnonzero(np.abs(pitch) > np.radians(90.0 - GIMBAL_MARGIN_DEG))
    if near.size:
        i = near[0]
        raise MotionDataError(
            f"{source}: {name} is {np.degrees(pitch[i]):.1f} deg at row {rows[i]}, within "
            f"{GIMBAL_MARGIN_DEG:g} deg of gimbal lock (+/-90 deg), where roll-pitch-yaw "
            f"derivatives are ill-conditioned; {near.size} such row(s). If the angles are in "
            "degrees, say so (angle_unit='deg').",
            **location(i, t, rows, source),
        )


def write_pose_csv(
    trajectory: BaseTrajectory, path: str | Path, angle_unit: Literal["rad", "deg"] = "rad"
) -> Path:
    """Write t, x, y, z, roll, pitch, yaw (SI, angles in ``angle_unit``) as CSV."""
    path = Path(path)
    e = trajectory.euler if angle_unit == "rad" else np.degrees(trajectory.euler)
    data = np.column_stack([trajectory.t, trajectory.position, e])
    np.savetxt(path, data, delimiter=",", header="t,x,y,z,roll,pitch,yaw", comments="", fmt="%.10g")
    return path
