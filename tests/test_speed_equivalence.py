"""The fast controller steps compute what the code before the speed work computed.

``tests/data/speed_reference.npz`` holds every tick's inputs and command of short closed loops
(PEEC constrained, unconstrained and with joint-limit weighting; WLN; PJTM L = 30; EJTM with
and without a horizon), recorded with the code as it was before issue 15's speed work by
``tests/data/make_speed_reference.py``. Each case is replayed here, in order, through a fresh
controller built the same way, and each command must agree with the recorded one to 1e-12
(absolute, on values of order 1 to 100), its flags and status exactly, and the controller's
counters at the end exactly.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from swell.control.acceleration import AccelerationReference, BaseMotionMeasurement
from swell.control.base import ArmState, StaticForecast
from swell.robots import load

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
from make_speed_reference import CASES  # noqa: E402

TOLERANCE = 1e-12
COUNTERS = ("qp_solves", "qp_failures", "forecast_rejections", "torque_clips", "damped_steps")


@pytest.fixture(scope="module")
def recording():
    with np.load(DATA / "speed_reference.npz") as data:
        return {k: data[k] for k in data.files}


def _inputs(rec: dict, name: str, i: int):
    get = lambda key: rec[f"{name}/{key}"]  # noqa: E731
    arm = ArmState(get("q")[i].copy(), get("dq")[i].copy())
    base = BaseMotionMeasurement(
        pin.SE3(get("base_R")[i], get("base_p")[i]),
        get("base_twist")[i].copy() if get("base_twist_given")[i] else None,
        get("base_acc")[i].copy() if get("base_acc_given")[i] else None,
    )
    forecast = None
    if f"{name}/fc_positions" in rec:
        variance = None
        if f"{name}/fc_variance" in rec and get("fc_variance_given")[i]:
            variance = get("fc_variance")[i].copy()
        forecast = StaticForecast(
            get("fc_positions")[i].copy(), get("fc_rotations")[i].copy(), variance
        )
    reference = AccelerationReference(
        get("ref_positions")[i].copy(),
        get("ref_rotations")[i].copy(),
        get("ref_twist")[i].copy(),
        get("ref_acc")[i].copy(),
    )
    return arm, base, forecast, reference


def _agree(got, recorded: np.ndarray, given: bool, what: str) -> None:
    if not given:
        assert got is None, what
        return
    assert got is not None, what
    np.testing.assert_allclose(got, recorded, rtol=0, atol=TOLERANCE, err_msg=what)


@pytest.mark.parametrize("name", list(CASES))
def test_replayed_steps_agree_with_the_recording(recording, name):
    make = CASES[name][0]
    controller = make(load("sawyer"))
    controller.reset()
    get = lambda key: recording[f"{name}/{key}"]  # noqa: E731
    n = len(get("q"))
    assert n >= 60
    for i in range(n):
        command = controller.step(*_inputs(recording, name, i))
        where = f"{name} tick {i}"
        np.testing.assert_allclose(
            command.joint_velocity, get("joint_velocity")[i], rtol=0, atol=TOLERANCE, err_msg=where
        )
        for field in ("joint_torque", "joint_acceleration", "ee_twist_base"):
            _agree(
                getattr(command, field), get(field)[i], get(field + "_given")[i], f"{where} {field}"
            )
        assert command.saturated == get("saturated")[i], where
        assert command.fallback == get("fallback")[i], where
        assert command.status == get("status")[i], where
        assert abs(command.scale - get("scale")[i]) <= TOLERANCE, where
    counters = [getattr(controller.diagnostics, c) for c in COUNTERS]
    assert counters == get("counters").tolist()


def test_the_recording_exercises_the_paths(recording):
    """The constrained PEEC case solves QPs on many ticks and the torque cases command torque:
    the comparison above covers the QP and the torque paths, not only the easy ticks."""
    solves = recording["peec_constrained/counters"][0]
    assert solves > 30
    assert recording["peec_weighted/counters"][0] > 10
    assert recording["peec_unconstrained/saturated"].sum() > 20  # the scaling path
    for name in ("wln", "pjtm_L30", "ejtm", "ejtm_L30"):
        assert recording[f"{name}/joint_torque_given"].all()
