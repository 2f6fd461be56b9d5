"""Argument checks shared by the robot layer: clear errors that name the argument and the robot."""

from __future__ import annotations

import math

import numpy as np


def check_vector(value: object, length: int, name: str, owner: str = "") -> np.ndarray:
    """``value`` as a float64 vector of ``length``; ``ValueError`` naming ``name`` otherwise.

    Rejects the wrong shape and any NaN or inf, reporting the first bad index.
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (length,):
        arr = value  # fast path for the control loop
    else:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be a numeric vector, got {value!r}") from exc
    where = f" for robot {owner!r}" if owner else ""
    if arr.shape != (length,):
        raise ValueError(f"{name} must have shape ({length},){where}, got shape {arr.shape}")
    if not math.isfinite(arr @ arr) and not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f"{name}[{bad}] is {arr[bad]}{where}: every value must be finite")
    return arr


def check_matrix(value: object, shape: tuple[int, int], name: str) -> np.ndarray:
    """``value`` as a finite float64 array of ``shape``; else ``ValueError`` naming ``name``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr
