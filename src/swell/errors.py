"""Every error swell raises on purpose, under one base class: ``SwellError``.

A caller that wants to handle "swell refused this input" catches ``SwellError`` (the CLI maps it
to a one-line message and exit status 2); anything else that escapes is a bug and surfaces as a
traceback. Each subclass keeps the offending data as attributes (the key, the file and row, the
target and residual...), so a caller can act on them without reading the message.

The subclasses that report bad input also derive from ``ValueError`` (and ``NotReadyError`` from
``RuntimeError``), so code written against the standard exceptions keeps working.

    SwellError
    ├── InvalidArgumentError   a value given to a swell function or class is wrong
    ├── ScenarioError          a scenario file or one of its keys is wrong        (.key)
    ├── SweepError             a sweep's parameters are wrong                      (.key)
    ├── MotionDataError        base-motion data cannot be used as given    (.source, .row, .time)
    ├── RobotModelError        a robot model cannot be loaded or used               (.robot)
    ├── UnreachableError       an end-effector pose is out of reach      (.what, .residual)
    ├── NotReadyError          an online model was asked before it has enough data
    ├── DivergedError          a closed loop or a tuning search went unstable
    └── RecordingError         a runtime recording cannot be written or replayed     (.path)

    KeyboardInterrupt
    └── RunInterrupted         Ctrl-C during a scenario run or a sweep          (.result)

``RunInterrupted`` is not a ``SwellError``: it is the user stopping a run, not swell refusing
input. It derives from ``KeyboardInterrupt`` so a caller that does not know it still stops (and
an ``except Exception`` does not swallow it); a caller that does can keep ``.result``, the part
that finished, marked interrupted.
"""

from __future__ import annotations

__all__ = [
    "DivergedError",
    "InvalidArgumentError",
    "MotionDataError",
    "NotReadyError",
    "RecordingError",
    "RobotModelError",
    "RunInterrupted",
    "ScenarioError",
    "SwellError",
    "SweepError",
    "UnreachableError",
]


class SwellError(Exception):
    """Base of every error swell raises on purpose; the message says what is wrong and where."""


class InvalidArgumentError(SwellError, ValueError):
    """A value given to a swell function or class is wrong (shape, range, not finite, type).

    Attributes:
        name: the argument's name, when the raiser knows it ("" otherwise).
    """

    def __init__(self, message: str, name: str = "") -> None:
        super().__init__(message)
        self.name = name


class ScenarioError(SwellError, ValueError):
    """A scenario file is wrong; the message names the key.

    Attributes:
        key: the dotted key path that is wrong (``methods[2].horizon``), "" if not one key.
    """

    def __init__(self, message: str, key: str = "") -> None:
        super().__init__(message)
        self.key = key


class SweepError(SwellError, ValueError):
    """A sweep is wrong: bad key path, bad ``--set`` syntax, mismatched zip lengths...

    Attributes:
        key: the parameter key concerned, "" if none.
    """

    def __init__(self, message: str, key: str = "") -> None:
        super().__init__(message)
        self.key = key


class MotionDataError(SwellError, ValueError):
    """Motion samples that cannot be used as given (message names problem and location).

    Attributes:
        source: the file (or other source) the samples came from, "" if not known.
        row: the first offending row or sample index, None if not one row.
        time: its timestamp (s), None if not known.
    """

    def __init__(
        self, message: str, source: str = "", row: int | None = None, time: float | None = None
    ) -> None:
        super().__init__(message)
        self.source = source
        self.row = row
        self.time = time


class RobotModelError(SwellError, ValueError):
    """A robot model cannot be loaded or used as asked (unknown name, bad file, bad frame).

    Attributes:
        robot: the robot's name or model file, "" if not known.
    """

    def __init__(self, message: str, robot: str = "") -> None:
        super().__init__(message)
        self.robot = robot


class UnreachableError(SwellError, ValueError):
    """The requested end-effector pose cannot be reached within the joint limits.

    Attributes:
        what: which pose was asked for ("reference pose at t = 0", "'reference.end'"...).
        residual: the best position residual found (m), NaN if not known.
    """

    def __init__(self, message: str, what: str = "", residual: float = float("nan")) -> None:
        super().__init__(message)
        self.what = what
        self.residual = residual


class NotReadyError(SwellError, RuntimeError):
    """An online model (forecaster, estimator) was asked for output before it had enough data."""


class DivergedError(SwellError, RuntimeError):
    """A closed loop or a tuning search went unstable (every candidate diverged, say)."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C (``KeyboardInterrupt``) stopped a scenario run or a sweep part-way.

    Attributes:
        result: what finished before it, marked interrupted: a ``ScenarioResult``
            (``interrupted_during``, ``not_run``) from ``run_scenario``, or a ``SweepResult``
            (unfinished variants ``not run``) from ``run_sweep``.
    """

    def __init__(self, message: str, result: object = None) -> None:
        super().__init__(message)
        self.result = result  # not in ``args``: a pickled copy (from a worker) carries no result


class RecordingError(SwellError, ValueError):
    """A runtime recording (``swell serve --record``) cannot be written, read or replayed.

    Attributes:
        path: the recording's directory, "" if not known.
    """

    def __init__(self, message: str, path: str = "") -> None:
        super().__init__(message)
        self.path = path
