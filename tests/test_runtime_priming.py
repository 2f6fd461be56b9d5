"""The runtime compiles, before its clock starts, every kernel its ticks may need.

A first call of a numba kernel compiles it, or loads it from the disk cache: seconds, or
hundreds of milliseconds. ``swell serve --sim`` with a cold cache once stalled 10-15 s on the
clock: the runtime's quaternions are read-only (``pin.Quaternion.coeffs()``), a kernel version
the priming had not made, and the stall got a forecast rejected, whose tick ran PEEC's general
path, compiled there too.

The check runs in a fresh interpreter, where no kernel has been called yet (the suite's other
tests would have compiled them here). There the runtime primes (``Runtime.run``), then numba's
dispatchers are closed to compilation and cache loading, and the run goes on: 0.5 s of ticks
(their quaternions read-only), then a controller tick whose forecast is rejected. Any kernel that
priming missed raises.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src"

SCRIPT = textwrap.dedent(
    """
    import sys

    from numba.core.dispatcher import Dispatcher

    from swell.control.base import ArmState, StaticForecast
    from swell.runtime import FakeClock
    from swell.runtime.sim import build_sim
    from swell.sim.scenario import load_scenario

    scenario, method = sys.argv[1], sys.argv[2]
    rig = build_sim(load_scenario(scenario), FakeClock(), method=method, seconds=2.0)
    runtime = rig.runtime()

    def refuse(self, sig):  # every compilation and cache load goes through Dispatcher.compile
        raise RuntimeError(f"{self.py_func.__module__}.{self.py_func.__qualname__} compiled "
                           f"for {sig} on the clock")

    prime = runtime._prime

    def prime_then_close():
        prime()
        Dispatcher.compile = refuse

    runtime._prime = prime_then_close
    summary = runtime.run(0.5)  # primes, then 0.5 s of ticks: nothing may compile in them
    assert summary.ended == "completed", summary.ended
    assert summary.safety["counts"]["controller_error"] == 0, summary.safety
    assert summary.stats["ticks"] == round(0.5 / rig.scenario.dt), summary.stats["ticks"]

    controller = runtime.controller
    if hasattr(controller, "prime"):  # PEEC: a rejected forecast's tick takes the general path
        base, arm = rig.base.read(), rig.arm.read()
        forecast = runtime.forecaster.forecast(base, rig.clock.now(), controller.horizon)
        far = StaticForecast(forecast.positions + 5.0, forecast.rotations)  # 5 m off: rejected
        reference = runtime.reference.reference(0.0, controller.horizon, controller.dt)
        rejected = controller.diagnostics.forecast_rejections
        controller.step(ArmState(arm.q, arm.dq), base.measurement, far, reference)
        assert controller.diagnostics.forecast_rejections == rejected + 1
    print("ok")
    """
)


@pytest.mark.parametrize(
    ("scenario", "method"), [("ch4_unconstrained", "peec_L10"), ("ch5_pjtm", "pjtm_L30")]
)
def test_nothing_compiles_once_the_runtime_is_primed(scenario, method):
    env = {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, scenario, method],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().endswith("ok")
