"""The runtime compiles, before its clock starts, every kernel its ticks may need.

A first call of a numba kernel compiles it, or loads it from the disk cache: seconds, or
hundreds of milliseconds. ``swell serve --sim`` with a cold cache once stalled 10-15 s on the
clock: the runtime's quaternions are read-only (``pin.Quaternion.coeffs()``), a kernel version
the priming had not made, and the stall got a forecast rejected, whose tick ran PEEC's general
path, compiled there too.

The check runs in a fresh interpreter, where no kernel has been called yet (the suite's other
tests would have compiled them here). There the runtime primes (``Runtime.run``), then numba's
dispatchers are closed to compilation and cache loading, and the run goes on: fifty ticks
(their quaternions read-only), then a controller tick whose forecast is rejected. Any kernel that
priming missed raises.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"

SCRIPT = textwrap.dedent(
    """
    from numba.core.dispatcher import Dispatcher

    from swell.control.base import StaticForecast
    from swell.runtime import FakeClock
    from swell.runtime.sim import build_sim
    from swell.sim.scenario import load_scenario

    rig = build_sim(load_scenario("ch4_unconstrained"), FakeClock(), method="peec_L10",
                    rate=100.0, seconds=2.0)
    runtime = rig.runtime()

    def refuse(self, sig):  # every compilation and cache load goes through Dispatcher.compile
        raise RuntimeError(f"{self.py_func.__module__}.{self.py_func.__qualname__} compiled "
                           f"for {sig} on the clock")

    prime = runtime._prime

    def prime_then_close():
        prime()
        Dispatcher.compile = refuse

    runtime._prime = prime_then_close
    summary = runtime.run(0.5)  # primes, then fifty ticks: nothing may compile in them
    assert summary.ended == "completed", summary.ended
    assert summary.safety["counts"]["controller_error"] == 0, summary.safety
    assert summary.stats["ticks"] == 50, summary.stats["ticks"]

    peec = runtime.controller
    base = rig.base.read()
    arm = rig.arm.read()
    forecast = runtime.forecaster.forecast(base, rig.clock.now(), peec.horizon)
    far = StaticForecast(forecast.positions + 5.0, forecast.rotations)  # 5 m off: rejected
    reference = runtime.reference.reference(0.0, peec.horizon, peec.dt)
    from swell.control.base import ArmState
    rejected = peec.diagnostics.forecast_rejections
    peec.step(ArmState(arm.q, arm.dq), base.measurement, far, reference)
    assert peec.diagnostics.forecast_rejections == rejected + 1
    print("ok")
    """
)


def test_nothing_compiles_once_the_runtime_is_primed():
    env = {**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().endswith("ok")
