"""Argument checks shared by the robot and control layers: clear errors that name the argument
(and the robot), all ``InvalidArgumentError``."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from swell.errors import InvalidArgumentError


def check_vector(value: object, length: int, name: str, owner: str = "") -> np.ndarray:
    """A float64 copy of ``value``, a vector of ``length``; ``InvalidArgumentError`` naming
    ``name`` otherwise.

    Rejects the wrong shape and any NaN or inf, reporting the first bad index. The result is
    always a new array: a caller that keeps it (a controller's gravity, a plant's state) does not
    share it with whoever passed it in.
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (length,):
        arr = value.copy()  # fast path for the control loop
    else:
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidArgumentError(
                f"{name} must be a numeric vector, got {value!r}", name=name
            ) from exc
    where = f" for robot {owner!r}" if owner else ""
    if arr.shape != (length,):
        raise InvalidArgumentError(
            f"{name} must have shape ({length},){where}, got shape {arr.shape}", name=name
        )
    if not math.isfinite(arr @ arr) and not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise InvalidArgumentError(
            f"{name}[{bad}] is {arr[bad]}{where}: every value must be finite", name=name
        )
    return arr


def check_matrix(value: object, shape: tuple[int, int], name: str) -> np.ndarray:
    """``value`` as a finite float64 array of ``shape``; else ``InvalidArgumentError``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise InvalidArgumentError(
            f"{name} must have shape {shape}, got shape {arr.shape}", name=name
        )
    if not np.isfinite(arr).all():
        raise InvalidArgumentError(f"{name} contains NaN or inf", name=name)
    return arr


def check_nonnegative(value: object, label: str, name: str = "") -> float:
    """``value`` as a float; ``InvalidArgumentError`` unless it is a finite number >= 0.

    ``label`` is how the message names it ("PD gain kp", "EJTM alpha"); ``name`` the argument
    (default: the last word of ``label``).
    """
    name = name or label.split()[-1]
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(f"{label} must be a number, got {value!r}", name=name) from exc
    if not (math.isfinite(out) and out >= 0):
        raise InvalidArgumentError(f"{label} must be finite and >= 0, got {value!r}", name=name)
    return out


def check_nonnegative_fields(instance: object, label: str) -> None:
    """``check_nonnegative`` on every field of the dataclass ``instance``, each named
    ``"{label} {field}"`` ("PD gain kp"): the check of a dataclass of gains or noise levels."""
    for f in fields(instance):
        check_nonnegative(getattr(instance, f.name), f"{label} {f.name}", f.name)


def check_period(dt: object, label: str = "control period dt") -> float:
    """A time step ``dt`` (s) as a float; ``InvalidArgumentError`` unless finite and > 0."""
    try:
        out = float(dt)
    except (TypeError, ValueError):
        out = math.nan
    if isinstance(dt, bool) or not (math.isfinite(out) and out > 0):
        raise InvalidArgumentError(f"{label} must be > 0 s, got {dt!r}", name="dt")
    return out
