"""Record torque-plant ticks: tests/data/torque_plant_ticks.npz.

    PYTHONPATH=src python tests/data/make_torque_plant_ticks.py

Each case runs a short closed loop (or, for the limit cases, a few hand-made ticks) and keeps
every ``TorquePlant.step``'s inputs (state, torque, base samples) and what it gave (the next
state, the applied torque, whether it clipped or hit a limit).
``tests/test_sim_torque_plant_ticks.py`` replays the inputs through a plant built the same way
and checks the outputs to 1e-12: the recording was made with the plant as it was before issue
15's work on it (main at dce16ac), so the test says the faster plant computes what the old one
did. Rerun this script only on purpose (a change of results that is meant), and say so in the
commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swell.control.ejtm import EJTM
from swell.control.pjtm import PJTM
from swell.motion import generate
from swell.robots import ExternalWrench, load
from swell.sim import LoopConfig, run_closed_loop, straight_line
from swell.sim.plant import PlantSetup
from swell.sim.plant_model import PlantModel
from swell.sim.torque_plant import BaseSamples, TorquePlant, TorquePlantConfig

OUT = Path(__file__).resolve().parent / "torque_plant_ticks.npz"
DT = 0.01
DOWN = np.diag([1.0, -1.0, -1.0])
PAYLOAD = ExternalWrench.payload(3.0)
MISMATCH = PlantModel(
    payload_mass_scale=1.2, link_mass_scale=1.1, viscous_friction=0.05, coulomb_friction=0.3
)
# name: (plant configuration, controller, sea, ticks); the limit cases have no controller
CASES = {
    "pjtm_rk4x3": (TorquePlantConfig(substeps=3), "pjtm", "antarctic_auv", 20),
    "pjtm_rk4x10": (TorquePlantConfig(substeps=10), "pjtm", "spir", 8),
    "ejtm_payload_mismatch": (
        TorquePlantConfig(substeps=3, wrench=PAYLOAD, model=MISMATCH),
        "ejtm",
        "spir",
        15,
    ),
    "limits_end_stops": (TorquePlantConfig(substeps=2), None, None, 6),
    "limits_free": (TorquePlantConfig(substeps=2, end_stops=False), None, None, 6),
}
FIELDS = ("q", "dq", "tau", "rotations", "twists", "accelerations", "quaternions")
OUTPUTS = ("q_next", "dq_next", "applied", "clipped", "hit")


def build_plant(config: TorquePlantConfig, q0: np.ndarray) -> TorquePlant:
    """The case's plant on Sawyer (its base motion is never used: ``step`` gets samples)."""
    robot = load("sawyer")
    base = generate("spir", duration=1.0, rate=100, seed=1)
    return config.build(PlantSetup(robot, DT, q0, base, base.t[0], 10))


def _loop_ticks(config: TorquePlantConfig, controller: str, sea: str, ticks: int) -> list[dict]:
    robot = load("sawyer")
    base = generate(sea, duration=ticks * DT + 2.0, rate=100, seed=1)
    line = straight_line([0.6, -0.2, 0.3], [0.6, 0.2, 0.3], DOWN, 1.0, 0.5)
    if controller == "pjtm":
        ctrl = PJTM(robot, DT, horizon=30, gamma=0.5)
    else:
        ctrl = EJTM(robot, DT, PAYLOAD, 0.8, 1.0, 0.2)
    loop = LoopConfig(DT, ticks * DT, warmup=0.0, plant=config)
    rows: list[dict] = []
    untimed = TorquePlant.step

    def recording(self, tau, samples, virtual_acceleration=None):
        row = {"q": self.q.copy(), "dq": self.dq.copy(), "tau": np.array(tau, dtype=float)}
        row.update(_samples(samples))
        report = untimed(self, tau, samples, virtual_acceleration)
        row.update(_outputs(self, report))
        rows.append(row)
        return report

    TorquePlant.step = recording
    try:
        run_closed_loop(robot, ctrl, base, line, loop, name=controller)
    finally:
        TorquePlant.step = untimed
    return rows


def limit_inputs(robot, substeps: int, ticks: int):
    """Hand-made ticks near the upper limits with torques beyond the effort limits, on a
    rolling base whose samples carry no quaternions (``BaseSamples.free_flyer`` converts)."""
    rng = np.random.default_rng(7)
    k = 2 * substeps + 1
    for i in range(ticks):
        q = np.clip(robot.upper - 0.002 * i, robot.lower, robot.upper)
        dq = np.full(robot.nv, 0.8) * (1 if i % 2 == 0 else -1)
        tau = robot.effort_limit * rng.uniform(-1.6, 1.6, robot.nv)
        angles = 0.1 * np.sin(np.linspace(0, 1, k) + i)
        rotations = np.array([_roll(a) for a in angles])
        twists = rng.normal(size=(k, 6))
        accelerations = rng.normal(size=(k, 6)) * 3
        yield q, dq, tau, BaseSamples(rotations, twists, accelerations)


def _roll(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _limit_ticks(config: TorquePlantConfig, ticks: int) -> list[dict]:
    robot = load("sawyer")
    plant = build_plant(config, robot.home)
    rows = []
    for q, dq, tau, samples in limit_inputs(robot, config.substeps, ticks):
        plant.q, plant.dq = q.copy(), dq.copy()
        row = {"q": q, "dq": dq, "tau": tau}
        row.update(_samples(samples))
        row.update(_outputs(plant, plant.step(tau, samples)))
        rows.append(row)
    return rows


def _samples(samples: BaseSamples) -> dict:
    quats = samples.quaternions
    return {
        "rotations": np.array(samples.rotations),
        "twists": np.array(samples.twists),
        "accelerations": np.array(samples.accelerations),
        "quaternions": np.full((samples.rotations.shape[0], 4), np.nan)
        if quats is None
        else np.array(quats),
    }


def _outputs(plant: TorquePlant, report) -> dict:
    return {
        "q_next": plant.q.copy(),
        "dq_next": plant.dq.copy(),
        "applied": np.array(report.applied_torque),
        "clipped": bool(report.clipped),
        "hit": bool(report.limit_hit),
    }


def main() -> None:
    arrays = {}
    for name, (config, controller, sea, ticks) in CASES.items():
        if controller is None:
            rows = _limit_ticks(config, ticks)
        else:
            rows = _loop_ticks(config, controller, sea, ticks)
        for key in FIELDS + OUTPUTS:
            arrays[f"{name}/{key}"] = np.array([row[key] for row in rows])
        arrays[f"{name}/q0"] = rows[0]["q"]
        print(name, len(rows), "ticks", sum(r["clipped"] for r in rows), "clipped",
              sum(r["hit"] for r in rows), "hit")  # fmt: skip
    np.savez_compressed(OUT, **arrays)
    print(OUT, OUT.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
