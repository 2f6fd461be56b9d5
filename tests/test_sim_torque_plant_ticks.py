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

from swell.errors import InvalidArgumentError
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


@pytest.mark.parametrize("name", sorted(maker.CASES))
def test_the_compiled_tick_is_the_general_path_to_the_bit(name):
    """``TorquePlant.step``'s compiled tick (``swell.sim.torque_rk4``) against its general
    path (the one for arms with continuous or virtual joints), forced on the same plant."""
    config = maker.CASES[name][0]
    rec = {key: RECORDED[f"{name}/{key}"] for key in maker.FIELDS}
    compiled = maker.build_plant(config, RECORDED[f"{name}/q0"])
    general = maker.build_plant(config, RECORDED[f"{name}/q0"])
    assert compiled._rk4 is not None
    general._rk4 = None
    for i in range(rec["q"].shape[0]):
        quats = rec["quaternions"][i]
        samples = BaseSamples(
            rec["rotations"][i],
            rec["twists"][i],
            rec["accelerations"][i],
            None if np.isnan(quats).all() else quats,
        )
        reports = []
        for plant in (compiled, general):
            plant.q, plant.dq = rec["q"][i].copy(), rec["dq"][i].copy()
            reports.append(plant.step(list(rec["tau"][i]) if i == 0 else rec["tau"][i], samples))
        np.testing.assert_array_equal(compiled.q, general.q)
        np.testing.assert_array_equal(compiled.dq, general.dq)
        np.testing.assert_array_equal(reports[0].applied_torque, reports[1].applied_torque)
        assert (reports[0].clipped, reports[0].limit_hit) == (
            reports[1].clipped,
            reports[1].limit_hit,
        )
    assert (compiled.torque_clips, compiled.limit_hits) == (
        general.torque_clips,
        general.limit_hits,
    )


def test_the_compiled_tick_refuses_what_the_general_path_refuses():
    config = maker.CASES["pjtm_rk4x3"][0]
    plant = maker.build_plant(config, RECORDED["pjtm_rk4x3/q0"])
    q, dq = plant.q.copy(), plant.dq.copy()
    still = BaseSamples.still(plant.samples_per_tick)
    with pytest.raises(InvalidArgumentError, match="joint torque command"):
        plant.step(np.r_[np.zeros(6), np.inf], still)
    with pytest.raises(InvalidArgumentError, match="shape"):
        plant.step(np.zeros(3), still)
    with pytest.raises(InvalidArgumentError, match="base samples"):
        plant.step(np.zeros(7), BaseSamples.still(3))
    np.testing.assert_array_equal(plant.q, q)  # nothing moved
    np.testing.assert_array_equal(plant.dq, dq)


@pytest.mark.parametrize(
    "field, shape",
    [
        ("rotations", (7, 3, 2)),
        ("twists", (6, 6)),
        ("accelerations", (7, 3)),
        ("quaternions", (5, 4)),
    ],
)
def test_misshapen_base_samples_are_refused_by_name(field, shape):
    plant = maker.build_plant(maker.CASES["pjtm_rk4x3"][0], RECORDED["pjtm_rk4x3/q0"])
    k = plant.samples_per_tick
    arrays = {
        "rotations": np.repeat(np.eye(3)[None], k, axis=0),
        "twists": np.zeros((k, 6)),
        "accelerations": np.zeros((k, 6)),
        "quaternions": np.tile([0.0, 0.0, 0.0, 1.0], (k, 1)),
    }
    arrays[field] = np.zeros(shape)
    for compiled in (True, False):
        if not compiled:
            plant._rk4 = None
        with pytest.raises(InvalidArgumentError, match=field):
            plant.step(np.zeros(7), BaseSamples(**arrays))
