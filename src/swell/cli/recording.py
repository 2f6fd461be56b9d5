"""``swell serve --record DIR``: the few steps ``serve`` takes to record a run
(``swell.runtime.recording``), kept here so ``serve`` stays a few lines longer, not a screen.

1. ``new_recorder(DIR)`` before anything is built: a DIR that exists is refused at once (a
   recording is never overwritten), not after the simulator has been built;
2. ``start_recording`` once the runtime exists: the decorators go around its parts, with what
   replay needs to rebuild the controller (``swell.runtime.replay.scenario_metadata``);
3. ``run_recorded``: the run; if it raises, the bag is still closed (and valid);
4. ``finish_recording`` after the summary: the rest is written, the bag closed, the run's
   summary stored in ``DIR/swell.json``, and what recording cost printed.
"""

from __future__ import annotations

from pathlib import Path

from rich.console import Console


def new_recorder(directory: Path | None):
    """A ``Recorder`` into ``directory`` (None: no recording)."""
    if directory is None:
        return None
    from swell.runtime.recording import Recorder

    return Recorder(directory)


def start_recording(recorder, runtime, scenario: str, rig, seconds: float) -> None:
    """Attach ``recorder`` (if any) to ``runtime``, the runtime of ``rig`` serving
    ``scenario`` for ``seconds``."""
    if recorder is None:
        return
    from swell.runtime.replay import scenario_metadata

    meta = scenario_metadata(scenario, rig.method.name, rig.scenario.rate, seconds)
    recorder.attach(runtime, meta)


def run_recorded(runtime, seconds: float, recorder):
    """``runtime.run(seconds)``; the recording closed if it raises."""
    if recorder is None:
        return runtime.run(seconds)
    try:
        return runtime.run(seconds)
    except BaseException:
        recorder.close_after_error()
        raise


def finish_recording(recorder, result: dict, out: Console) -> None:
    """Close the recording with the run's summary ``result``, print what it cost."""
    if recorder is None:
        return
    figures = recorder.close(result)
    n = sum(figures["messages"].values())
    size = sum(p.stat().st_size for p in recorder.directory.iterdir()) / 1e6
    hot, ctrl = figures["hot_path_us"], figures["controller_us"]
    out.print(f"recorded: {n} messages, {size:.1f} MB in {recorder.directory}", markup=False)
    if hot["p50"] is not None and ctrl["p50"] is not None:
        out.print(
            f"  recording cost on the loop: p50 {hot['p50']:.1f} us, p99 {hot['p99']:.1f} us a "
            f"tick ({figures['hot_path_over_controller_p50']:.2f} x the controller's p50 "
            f"{ctrl['p50']:.1f} us); backlog max {figures['backlog_max']}",
            markup=False,
        )
    out.print(f"  replay it: swell replay {recorder.directory}", markup=False)
