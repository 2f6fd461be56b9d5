"""Replay: re-run the controller of a recording (``swell.runtime.recording``) on its recorded
inputs and compare what it commands with what was sent (``swell replay DIR``).

Rebuilding the controller. ``swell.json`` holds, under ``controller``, what built it: for a
scenario (``scenario_metadata``, what ``swell serve`` stores) the scenario's TOML text, the
method, the rate and the run's duration, from which ``build_controller`` builds it as
``swell.runtime.sim.build_sim`` does (the rate and duration applied to the scenario, the
method's controller on the scenario's robot). A fresh controller, as the recorded one was.

Re-running it. The recorded steps are replayed in order, each ``reset`` the recorded
controller had before a step repeated before it (the runtime's priming step, then its reset,
are the first two calls): the controller goes through the very calls it went through, on the
very inputs (``/swell/controller/input``: arm state, base measurement, forecast and reference,
bit for bit). Each step's output is compared with the recorded one
(``max_controller_output_difference``, over ``joint_velocity`` and ``joint_torque``).

Comparing the commands. Each command sent that came from a step (``/swell/status`` names the
step) is recomputed from the replayed step's output through a safety stage
(``swell.runtime.safety.SafetyStage.output``, the limits, at the step's arm state and base
measurement, which are the ones the recorded tick's stage had accepted) and compared with the
command recorded on the command topic: ``max_command_difference`` is the largest absolute
difference over those ticks and joints, 0.0 when every command is reproduced bit for bit; a
shape or NaN mismatch counts as infinite (``"inf"`` in JSON). Commands the controller did not
compute (the controlled stop, before the first data) are counted, not compared.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swell.control.base import ArmState, Command
from swell.errors import RecordingError
from swell.runtime import bag_format as fmt
from swell.runtime.interfaces import BaseSample, JointState
from swell.runtime.recording import FORMAT, METADATA_FILE, VERSION


# ---------------------------------------------------------------- the controller's metadata
def scenario_metadata(name_or_path: str | Path, method: str, rate: float, seconds: float) -> dict:
    """What rebuilds the controller of ``swell serve SCENARIO`` (its ``method`` at ``rate`` Hz
    for ``seconds``): the scenario's TOML text and where it came from."""
    from swell.sim.scenario import load_scenario_data, shipped_scenario_text

    _, source = load_scenario_data(name_or_path)  # checks the name or path
    path = Path(name_or_path)
    text = path.read_text() if path.is_file() else shipped_scenario_text(str(name_or_path))
    return {
        "kind": "scenario",
        "scenario": {"name": str(name_or_path), "source": source, "toml": text},
        "method": method,
        "rate_hz": float(rate),
        "seconds": float(seconds),
    }


def build_controller(meta: dict, where: str = ""):
    """(controller, robot, scenario) from ``swell.json``'s ``controller`` entry."""
    from swell.robots import load
    from swell.runtime.scenario_method import runtime_scenario
    from swell.sim.controllers import make_controller
    from swell.sim.scenario import parse_scenario

    if meta.get("kind") != "scenario":
        raise RecordingError(
            f"{where}: the recording does not say how to rebuild its controller "
            f"(controller.kind is {meta.get('kind')!r}, not 'scenario')"
        )
    try:
        info = meta["scenario"]
        data = tomllib.loads(info["toml"])
        rate, seconds, method = float(meta["rate_hz"]), float(meta["seconds"]), meta["method"]
    except (KeyError, TypeError, ValueError, tomllib.TOMLDecodeError) as exc:
        raise RecordingError(
            f"{where}: swell.json's controller entry is incomplete or wrong "
            f"({type(exc).__name__}: {exc})"
        ) from None
    scenario = parse_scenario(data, info.get("source", ""))
    scenario, spec = runtime_scenario(scenario, method, rate, seconds)  # as build_sim does
    robot = load(scenario.robot)
    return make_controller(robot, scenario, spec), robot, scenario


# ---------------------------------------------------------------- reading a recording
@dataclass
class Recording:
    """A recording as replay reads it.

    Attributes:
        directory: the bag's directory.
        meta: ``swell.json``.
        steps: per controller step (by index), its decoded input fields.
        outputs: per step, its decoded output fields (``command`` or ``raised``).
        commands: the commands sent, in order (the command topic's arrays).
        statuses: the status of each, in the same order (``/swell/status`` key-values plus
            ``message``).
    """

    directory: Path
    meta: dict
    steps: list[dict]
    outputs: list[dict]
    commands: list[np.ndarray]
    statuses: list[dict]


def read_recording(directory: str | Path) -> Recording:
    """Read a recording's ``swell.json`` and the topics replay needs (``RecordingError`` for a
    directory that is not a readable swell recording)."""
    directory = Path(directory)
    where = str(directory)
    meta = _read_metadata(directory)
    store = fmt.typestore()  # first: a clear error if rosbags is missing
    from rosbags.rosbag2 import Reader

    topics = meta["topics"]
    by_topic: dict[str, list] = {topics[k]: [] for k in ("input", "output", "command", "status")}
    try:
        with Reader(directory) as reader:
            conns = [c for c in reader.connections if c.topic in by_topic]
            for number, (conn, _, raw) in enumerate(reader.messages(connections=conns), 1):
                try:
                    msg = store.deserialize_cdr(raw, conn.msgtype)
                except Exception as exc:  # noqa: BLE001 - rosbags raises what corrupt bytes
                    # provoke (struct.error, IndexError, its own errors): named with the place
                    raise RecordingError(
                        f"{where}: message {number} on {conn.topic} cannot be "
                        f"read ({type(exc).__name__}: {exc})",
                        where,
                    ) from None
                by_topic[conn.topic].append(msg)
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags' reader raises whatever a missing or
        # corrupt metadata.yaml or MCAP file provokes: each becomes one RecordingError
        raise RecordingError(
            f"{where}: not a readable ROS 2 bag ({type(exc).__name__}: {exc})", where
        ) from None
    steps = _indexed(by_topic[topics["input"]], where, "input")
    outputs = _indexed(by_topic[topics["output"]], where, "output")
    if len(outputs) != len(steps):
        raise RecordingError(
            f"{where}: {len(steps)} controller inputs but {len(outputs)} outputs", where
        )
    commands = [np.asarray(m.data, dtype=float) for m in by_topic[topics["command"]]]
    statuses = [{**fmt.status_values(m), "message": m.message} for m in by_topic[topics["status"]]]
    if len(commands) != len(statuses):
        raise RecordingError(
            f"{where}: {len(commands)} commands but {len(statuses)} statuses", where
        )
    return Recording(directory, meta, steps, outputs, commands, statuses)


def _read_metadata(directory: Path) -> dict:
    where = str(directory)
    if not directory.is_dir():
        raise RecordingError(f"{where}: no such recording directory", where)
    path = directory / METADATA_FILE
    if not path.is_file():
        raise RecordingError(
            f"{where}: no {METADATA_FILE}: not a swell recording (made by `swell serve --record`)",
            where,
        )
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise RecordingError(f"{path}: not valid JSON ({exc})", where) from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise RecordingError(
            f"{path}: format {meta.get('format')!r} version "
            f"{meta.get('version')!r}; this swell reads {FORMAT!r} version "
            f"{VERSION}",
            where,
        )
    return meta


def _indexed(messages: list, where: str, what: str) -> list[dict]:
    """Decoded field messages, checked to be steps 0, 1, 2, ... in order."""
    out = []
    for i, msg in enumerate(messages):
        fields = fmt.decode(fmt.array_dims(msg), msg.data, f"{where}: controller {what} {i}")
        if fields.get("step") != i:
            raise RecordingError(
                f"{where}: controller {what} {i} is step {fields.get('step')!r}"
                ": steps are missing from the recording",
                where,
            )
        out.append(fields)
    return out


# ---------------------------------------------------------------- replaying it
@dataclass
class ReplayReport:
    """What a replay found (module docstring)."""

    directory: str
    method: str
    rate_hz: float
    ticks_recorded: int
    ticks_compared: int
    steps_replayed: int
    max_command_difference: float
    max_controller_output_difference: float
    commands_differing: int
    first_difference: dict | None

    def as_dict(self) -> dict:
        out = dict(self.__dict__)
        for key in ("max_command_difference", "max_controller_output_difference"):
            if math.isinf(out[key]):
                out[key] = "inf"
        return out


def difference(a: np.ndarray | None, b: np.ndarray | None) -> float:
    """max |a - b| (0.0 when equal to the bit, NaN where both are NaN counting as equal); inf
    for a shape mismatch, a NaN against a number, or None against an array."""
    if a is None or b is None:
        return 0.0 if a is None and b is None else math.inf
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return math.inf
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    if np.any(nan_a != nan_b):
        return math.inf
    d = np.abs(a - b)[~nan_a]
    return float(d.max()) if d.size else 0.0


def _output_difference(recorded: dict, command: Command | None, raised: str | None) -> float:
    if "raised" in recorded or raised is not None:
        return 0.0 if recorded.get("raised") == raised else math.inf
    rec = recorded["command"]
    return max(
        difference(rec.joint_velocity, command.joint_velocity),
        difference(rec.joint_torque, command.joint_torque),
    )


def replay(directory: str | Path) -> ReplayReport:
    """Re-run the controller of the recording in ``directory`` on its inputs (module
    docstring)."""
    from swell.runtime.safety import SafetyStage

    rec = read_recording(directory)
    meta, where = rec.meta, str(rec.directory)
    controller, robot, _ = build_controller(meta["controller"], where)
    period, torque_level = float(meta["period_s"]), bool(meta["torque_level"])
    names = tuple(meta["joint_names"])
    if abs(float(controller.dt) - period) > 1e-12 * period:
        raise RecordingError(
            f"{where}: the rebuilt controller runs at {1 / controller.dt:g} Hz, "
            f"the recording at {1 / period:g} Hz",
            where,
        )
    results: list[tuple[Command | None, dict]] = []
    max_output = 0.0
    resets = 0
    for fields, recorded in zip(rec.steps, rec.outputs, strict=True):
        while resets < fields["resets"]:
            controller.reset()
            resets += 1
        command, raised = None, None
        try:
            command = controller.step(
                fields["arm"], fields["base"], fields["forecast"], fields["reference"]
            )
        except Exception as exc:  # noqa: BLE001 - compared with what the recorded step raised
            raised = f"{type(exc).__name__}: {exc}"
        max_output = max(max_output, _output_difference(recorded, command, raised))
        results.append((command, fields))
    stage = SafetyStage(robot, period, torque_level, joint_names=names)
    compared, differing, max_command, first = 0, 0, 0.0, None
    for tick, (sent, status) in enumerate(zip(rec.commands, rec.statuses, strict=True)):
        step = int(status["step"])
        if step < 0:
            continue
        if step >= len(results):
            raise RecordingError(
                f"{where}: command {tick} names step {step}, but the recording "
                f"has {len(results)} steps",
                where,
            )
        command, fields = results[step]
        arm: ArmState = fields["arm"]
        stage.reset()  # the recorded tick's stage was not stopped: its controller ran
        stage.accept_arm(JointState(float(step), names, arm.q, arm.dq))
        stage.accept_base(BaseSample(float(step), fields["base"]))
        out = stage.output(command)
        values = out.joint_torque if torque_level else out.joint_velocity
        d = difference(values, sent)
        compared += 1
        if d > 0:
            differing += 1
            if first is None:
                first = {"tick": tick, "step": step, "difference": d if math.isfinite(d) else "inf"}
        max_command = max(max_command, d)
    return ReplayReport(
        where,
        str(meta["controller"].get("method", "")),
        1.0 / period,
        len(rec.commands),
        compared,
        len(results),
        max_command,
        max_output,
        differing,
        first,
    )
