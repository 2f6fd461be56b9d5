"""Which keys of a scenario file its loops would not read, and why: a key of one control level
without methods of that level, forecaster keys where no method forecasts, the warm-up where no
run has one (``unused_reason``, ``unused_keys``). The loader refuses such a key
(``refuse_unused``); ``swell sweep`` asks before it sweeps one.
"""

from __future__ import annotations

from swell.errors import ScenarioError
from swell.sim import scenario_keys as keys
from swell.sim.scenario_spec import MethodSpec, online_forecast

__all__ = ["refuse_unused", "unused_keys", "unused_reason"]

_LEVEL_NAMES = {"kinematic": "velocity-level", "torque": "torque-level"}


def unused_reason(
    path: str,
    name: str,
    methods: list[MethodSpec],
    forecast_model: str,
    sensor_kind: str = "pose",
) -> str:
    """Why key ``name`` of table ``path`` ("" for the top level) would not be read by this
    scenario's loops ("" if it would): a key of one control level (``plant.lag``, ``[pd]``...)
    without methods of that level, forecaster keys where no method forecasts (or the forecast is
    the true motion), the warm-up where no run has one."""
    levels = {"torque" if m.torque_level else "kinematic" for m in methods}
    table = keys.BY_PATH.get(path)
    if table is not None:
        declared = {k.name: k for k in table.all_keys()}
        level = table.level_of(declared[name]) if name in declared else table.level
        if level and level not in levels:
            return f"only {_LEVEL_NAMES[level]} methods read it, and it has none"
    if path == "forecast":
        if not any(m.horizon > 0 for m in methods):
            return "no method forecasts the base (horizon 0)"
        if forecast_model == "perfect" and name in ("window", "kalman"):
            return "the forecast is the true motion ('perfect')"
    if path == "" and name == "warmup" and levels == {"torque"} and sensor_kind == "pose":
        if not online_forecast(methods, forecast_model):
            return (
                "torque-level runs without an online forecaster or a base state estimator "
                "start at once"
            )
    return ""


def unused_keys(
    data: dict, methods: list[MethodSpec], forecast_model: str
) -> list[tuple[str, dict, str, str]]:
    """Every key the file gives that the scenario's loops would not read: (table path, the
    table's dict in ``data``, key, why), in schema order (``unused_reason``)."""
    sensor = data.get("sensor")
    kind = sensor.get("kind", "pose") if isinstance(sensor, dict) else "pose"
    out = []
    for table in keys.TABLES:
        if table.path == keys.METHOD.path:
            continue
        head, _, sub = table.path.partition(".")
        node = data if not head else data.get(head)
        node = node.get(sub) if sub and isinstance(node, dict) else node
        if not isinstance(node, dict):
            continue
        for name in [k.name for k in table.keys_for(node) if k.name in node]:
            why = unused_reason(table.path, name, methods, forecast_model, kind)
            if why:
                out.append((table.path, node, name, why))
    return out


def refuse_unused(data: dict, methods: list[MethodSpec], forecast_model: str) -> None:
    """Every key the file gives must be read: ``ScenarioError`` naming the first that is not."""
    for path, _, name, why in unused_keys(data, methods, forecast_model)[:1]:
        where = f"{path}.{name}" if path else name
        message = f"'{where}' is not used by this scenario: {why}; remove it"
        raise ScenarioError(message, where)
