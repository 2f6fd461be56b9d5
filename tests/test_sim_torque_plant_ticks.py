"""The torque plant replays ticks recorded before its speed work (issue 15) to 1e-12.

``tests/data/torque_plant_ticks.npz`` (``tests/data/make_torque_plant_ticks.py``, main at
dce16ac) holds every ``TorquePlant.step`` of short closed loops (PJTM with 3 and 10 RK4
substeps; EJTM holding a payload on a plant whose links, payload and friction differ from the
controller's model) and hand-made ticks at the position limits with torques beyond the effort
limits (end stops on and off, base samples without quaternions). Each tick is replayed from its
recorded state on a plant built the same way.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from swell.sim.torque_plant import BaseSamples

DATA = Path(__file__).parent / "data"


def _maker():
    path = DATA / "make_torque_plant_ticks.py"
    spec = importlib.util.spec_from_file_location("make_torque_plant_ticks", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


maker = _maker()
RECORDED = np.load(DATA / "torque_plant_ticks.npz")


@pytest.mark.parametrize("name", sorted(maker.CASES))
def test_plant_ticks_match_the_recording(name):
    config = maker.CASES[name][0]
    rec = {key: RECORDED[f"{name}/{key}"] for key in maker.FIELDS + maker.OUTPUTS}
    plant = maker.build_plant(config, RECORDED[f"{name}/q0"])
    clips = hits = 0
    for i in range(rec["q"].shape[0]):
        quats = rec["quaternions"][i]
        samples = BaseSamples(
            rec["rotations"][i],
            rec["twists"][i],
            rec["accelerations"][i],
            None if np.isnan(quats).all() else quats,
        )
        plant.q, plant.dq = rec["q"][i].copy(), rec["dq"][i].copy()
        report = plant.step(rec["tau"][i], samples)
        np.testing.assert_allclose(plant.q, rec["q_next"][i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.dq, rec["dq_next"][i], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(report.applied_torque, rec["applied"][i])
        assert report.clipped == rec["clipped"][i]
        assert report.limit_hit == rec["hit"][i]
        clips += int(rec["clipped"][i])
        hits += int(rec["hit"][i])
    assert plant.torque_clips == clips
    assert plant.limit_hits == hits


def test_the_recording_exercises_clips_and_limits():
    for name in ("limits_end_stops", "limits_free"):
        assert RECORDED[f"{name}/clipped"].all() and RECORDED[f"{name}/hit"].all()
    stopped = RECORDED["limits_end_stops/q_next"]
    free = RECORDED["limits_free/q_next"]
    assert not np.allclose(stopped, free)  # the end stops did something
