"""What became of each planned entry of a scenario run (finished, failed, not run) and the
``ScenarioResult`` built from it: the bookkeeping behind "nothing lost" (``swell.sim.study``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from swell.control import PIDGains
from swell.errors import ScenarioError, SwellError
from swell.sim.result import MethodFailure, MethodResult, ScenarioResult

if TYPE_CHECKING:
    from swell.sim.study import ScenarioRunner

logger = logging.getLogger(__name__)

__all__ = ["EntryLedger", "gains_text", "scenario_result"]


@dataclass
class EntryLedger:
    """What became of each planned entry of a run: finished (``methods``), failed
    (``failures``) or not yet run (``pending``); ``running`` is the entry under way."""

    pending: list[str]
    methods: dict[str, MethodResult] = field(default_factory=dict)
    failures: dict[str, MethodFailure] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    running: str | None = None

    def attempt(self, key: str, stage: str, work: Callable[[], Any]) -> tuple[bool, Any]:
        """``(True, work())``, or ``(False, None)`` with the failure recorded against ``key``
        (and ``key`` no longer pending). ``ScenarioError`` and ``KeyboardInterrupt`` propagate."""
        self.running = key
        try:
            value = work()
        except ScenarioError:
            raise  # the scenario is wrong: every method would fail alike; the caller says so
        except Exception as exc:  # noqa: BLE001 - recorded (type, message, stage) and reported:
            # one method failing must not lose the others, nor pass unnoticed
            failure = MethodFailure.from_exception(exc, stage)
            bug = not isinstance(exc, SwellError)  # not refused input: keep its traceback
            logger.warning("%s failed: %s", key, failure.describe(), exc_info=bug)
            self.failures[key] = failure
            self.notes.append(f"{key} FAILED: {failure.describe()}")
            self.pending.remove(key)
            self.running = None
            return False, None
        return True, value

    def finish(self, key: str, result: MethodResult) -> None:
        self.methods[key] = result
        self.pending.remove(key)
        self.running = None
        if result.metrics["diverged"]:
            self.notes.append(f"{key} DIVERGED: {result.metrics['divergence']}")

    def mark(self, result: ScenarioResult, interrupted: bool = False) -> ScenarioResult:
        """``result`` with the failures and the entries not run (and, if ``interrupted``, the
        entry that was running) recorded on it and in its notes."""
        result.failures = dict(self.failures)
        result.not_run = [k for k in self.pending if not (interrupted and k == self.running)]
        if interrupted:
            result.interrupted, result.interrupted_during = True, self.running
            during = f" during {self.running}" if self.running else ""
            not_run = ", ".join(result.not_run) or "none"
            result.notes.append(
                f"INTERRUPTED (Ctrl-C){during}: {len(result.methods)} finished; not run: {not_run}"
            )
        return result


def gains_text(gains: PIDGains) -> str:
    return f"kp={gains.kp:g}, ki={gains.ki:g}, ko={gains.ko:g}"


def scenario_result(
    runner: ScenarioRunner, methods: dict, baseline: str, notes: list[str], settings: dict
) -> ScenarioResult:
    scenario = runner.scenario
    return ScenarioResult(
        scenario=scenario.name,
        description=scenario.description,
        robot=runner.robot,
        dt=scenario.dt,
        methods=methods,
        baseline=baseline,
        notes=notes,
        settings=settings,
    )
