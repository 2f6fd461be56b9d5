"""Record the controllers' steps on short closed loops: tests/data/speed_reference.npz.

    PYTHONPATH=src python tests/data/make_speed_reference.py

Each case runs one controller in a short closed loop (``swell.sim.run_closed_loop``) and keeps
every tick's inputs (arm state, base measurement, forecast, reference) and the command it
returned, with the controller's counters at the end. ``tests/test_speed_equivalence.py``
replays the inputs through a fresh controller built the same way and checks the commands
against the recorded ones: the recording was made with the code as it was before issue 15's
speed work (commit e7b7a56), so the test says the faster code computes what the old one did.
Rerun this script only on purpose (a change of results that is meant), and say so in the
commit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from swell.control import PEEC, JointResolver
from swell.control.ejtm import EJTM
from swell.control.pjtm import PJTM
from swell.control.redundancy import JointLimitWeighting
from swell.control.wln import WLN
from swell.motion import generate
from swell.robots import ExternalWrench, load
from swell.sim import LoopConfig, run_closed_loop, straight_line
from swell.sim.torque_plant import TorquePlantConfig

OUT = Path(__file__).resolve().parent / "speed_reference.npz"
DT = 0.01
DOWN = np.diag([1.0, -1.0, -1.0])
RPM10 = 10 * 2 * np.pi / 60
PAYLOAD = ExternalWrench.payload(3.0)


def _peec(constrained: bool, q_weight: float, limit, weighting: bool):
    def make(robot):
        resolver = JointResolver(
            robot,
            DT,
            velocity_limit=limit,
            weighting=JointLimitWeighting(robot.lower, robot.upper) if weighting else None,
        )
        return PEEC(robot, resolver, 10, 1.0, q_weight, constrained=constrained)

    return make


CASES = {
    # name: (factory, kinematic?, ticks, sea, forecaster)
    "peec_constrained": (_peec(True, 0.1, np.full(7, RPM10 / 2), False), True, 300, "spir", "arma"),
    "peec_unconstrained": (_peec(False, 1e-3, np.full(7, RPM10), False), True, 200, "spir", "arma"),
    "peec_weighted": (_peec(True, 0.1, np.full(7, RPM10), True), True, 150, "spir", "perfect"),
    "wln": (lambda r: WLN(r, DT, gamma=0.5), False, 150, "spir", "perfect"),
    "pjtm_L30": (lambda r: PJTM(r, DT, horizon=30, gamma=0.5), False, 100, "spir", "perfect"),
    "ejtm": (lambda r: EJTM(r, DT, PAYLOAD, 0.8, 1.0, 0.2), False, 150, "spir", "perfect"),
    "ejtm_L30": (
        lambda r: EJTM(r, DT, PAYLOAD, 0.8, 1.0, 0.2, horizon=30),
        False,
        60,
        "spir",
        "perfect",
    ),
}


class Recorder:
    """A controller that keeps every step's inputs and command (and is otherwise the one it
    wraps: the loop reads its horizon, limits and diagnostics)."""

    def __init__(self, controller) -> None:
        self.inner = controller
        self.ticks: list[tuple] = []

    def __getattr__(self, name: str):
        return getattr(self.inner, name)

    def step(self, arm, base, forecast, reference):
        command = self.inner.step(arm, base, forecast, reference)
        self.ticks.append((arm, base, forecast, reference, command))
        return command


def _optional(values: list, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Stack values that may be None: (array with zeros where None, mask of the given ones)."""
    given = np.array([v is not None for v in values])
    out = np.zeros((len(values), *shape))
    for i, v in enumerate(values):
        if v is not None:
            out[i] = v
    return out, given


def flatten(name: str, ticks: list[tuple], controller) -> dict[str, np.ndarray]:
    """The arrays of one case, keys prefixed ``name/``."""
    arms, bases, forecasts, refs, commands = zip(*ticks, strict=True)
    n = len(arms)
    nv = arms[0].q.size
    out = {
        "q": np.array([a.q for a in arms]),
        "dq": np.array([a.dq for a in arms]),
        "base_R": np.array([b.T_world_base.rotation for b in bases]),
        "base_p": np.array([b.T_world_base.translation for b in bases]),
        "ref_positions": np.array([r.positions for r in refs]),
        "ref_rotations": np.array([r.rotations for r in refs]),
        "ref_twist": np.array([r.twist_world for r in refs]),
        "ref_acc": np.array([r.acceleration_world for r in refs]),
    }
    out["base_twist"], out["base_twist_given"] = _optional([b.twist_world for b in bases], (6,))
    out["base_acc"], out["base_acc_given"] = _optional(
        [getattr(b, "acceleration_world", None) for b in bases], (6,)
    )
    if forecasts[0] is not None:
        out["fc_positions"] = np.array([f.positions for f in forecasts])
        out["fc_rotations"] = np.array([f.rotations for f in forecasts])
        variances = [getattr(f, "variance", None) for f in forecasts]
        if any(v is not None for v in variances):
            out["fc_variance"], out["fc_variance_given"] = _optional(
                variances, np.shape(next(v for v in variances if v is not None))
            )
    out["joint_velocity"] = np.array([c.joint_velocity for c in commands])
    for field in ("joint_torque", "joint_acceleration"):
        out[field], out[field + "_given"] = _optional([getattr(c, field) for c in commands], (nv,))
    out["ee_twist_base"], out["ee_twist_base_given"] = _optional(
        [c.ee_twist_base for c in commands], (6,)
    )
    out["saturated"] = np.array([c.saturated for c in commands])
    out["scale"] = np.array([c.scale for c in commands])
    out["fallback"] = np.array([c.fallback for c in commands])
    out["status"] = np.array([c.status for c in commands])
    d = controller.diagnostics
    counters = ("qp_solves", "qp_failures", "forecast_rejections", "torque_clips", "damped_steps")
    out["counters"] = np.array([getattr(d, c) for c in counters])
    assert len(out["q"]) == n
    return {f"{name}/{k}": v for k, v in out.items()}


def record(name: str) -> dict[str, np.ndarray]:
    make, kinematic, ticks, sea, forecast = CASES[name]
    robot = load("sawyer")
    duration = ticks * DT
    base = generate(sea, duration=duration + 3.0, rate=100, seed=1)
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 1.0, max(duration - 0.5, 0.5))
    wrench = PAYLOAD if name.startswith("ejtm") else None
    plant = {} if kinematic else {"plant": TorquePlantConfig(substeps=3, wrench=wrench)}
    config = LoopConfig(DT, duration, warmup=1.5, **plant)
    forecaster = "perfect" if forecast == "perfect" else _arma
    recorder = Recorder(make(robot))
    log = run_closed_loop(robot, recorder, base, line, config, forecaster, name=name)
    if log.n < ticks:
        raise RuntimeError(f"{name}: the loop stopped after {log.n} ticks: {log.divergence}")
    return flatten(name, recorder.ticks, recorder.inner)


def _arma():
    from swell.forecast.pose import PoseForecaster

    return PoseForecaster("arma:5,0", window=100)


def main() -> None:
    arrays: dict[str, np.ndarray] = {}
    for name in CASES:
        arrays.update(record(name))
        print(f"{name}: recorded", file=sys.stderr)
    np.savez_compressed(OUT, **arrays)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e3:.0f} kB)", file=sys.stderr)


if __name__ == "__main__":
    main()
