"""The torque plant's compiled tick arithmetic (``swell.sim._plant_kernels``) against its numpy
form, to the bit, on random inputs: clipped and unclipped torques, stages of every kind, limit
hits with end stops on and off."""

from __future__ import annotations

import numpy as np
import pytest

from swell.sim._plant_kernels import (
    NOT_FINITE,
    begin_tick,
    begin_tick_numpy,
    rk4_stage,
    rk4_stage_numpy,
)
from swell.sim.base_samples import BaseSamples

N, SUBSTEPS = 7, 3
E = 4 * SUBSTEPS


def _random_rotations(rng, k):
    q = rng.normal(size=(k, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        1,
    ), q


def _buffers(rng):
    state = np.zeros((6, N))
    state[2], state[3] = -np.full(N, 1.5), np.full(N, 1.5)
    state[4] = np.linspace(5.0, 40.0, N)
    return state, np.zeros((7, N)), np.zeros((E, 7 + N)), np.zeros((E, 6 + N)), np.zeros((E, 6 + N))


def _tick_buffers(buffers):
    state, _, qff, vff, aff = buffers
    return state, qff, vff, aff


def _tick_inputs(rng, scale):
    k = 2 * SUBSTEPS + 1
    rotations, quats = _random_rotations(rng, k)
    return (
        rng.normal(size=N) * scale,
        rng.uniform(-1.4, 1.4, N),
        rng.normal(size=N),
        rotations,
        rng.normal(size=(k, 6)),
        rng.normal(size=(k, 6)) * 5,
        quats,
    )


@pytest.mark.parametrize("scale", [1.0, 60.0])  # within the effort limits, beyond some
def test_begin_tick_matches_numpy(scale):
    rng = np.random.default_rng(int(scale))
    inputs = _tick_inputs(rng, scale)
    fast, slow = _buffers(rng), _buffers(rng)
    code = begin_tick(*inputs, *_tick_buffers(fast))
    assert code == begin_tick_numpy(*inputs, *_tick_buffers(slow)) == int(scale > 1)
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a, b)


def test_begin_tick_base_state_is_the_free_flyer_conversion():
    rng = np.random.default_rng(3)
    inputs = _tick_inputs(rng, 1.0)
    state, _, qff, vff, aff = buffers = _buffers(rng)
    begin_tick(*inputs, *_tick_buffers(buffers))
    quats, v, a = BaseSamples(*inputs[3:6], inputs[6]).free_flyer()
    for e, i in enumerate([0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6]):
        np.testing.assert_array_equal(qff[e, 3:7], quats[i])
        np.testing.assert_array_equal(vff[e, :6], v[i])
        np.testing.assert_array_equal(aff[e, :6], a[i])
    np.testing.assert_array_equal(qff[0, 7:], inputs[1])
    np.testing.assert_array_equal(state[1], inputs[2])


def test_begin_tick_refuses_a_non_finite_torque():
    rng = np.random.default_rng(4)
    tau, *rest = _tick_inputs(rng, 1.0)
    tau[3] = np.nan
    buffers = _buffers(rng)
    assert begin_tick(tau, *rest, *_tick_buffers(buffers)) == NOT_FINITE
    assert begin_tick_numpy(tau, *rest, *_tick_buffers(buffers)) == NOT_FINITE
    assert not buffers[0][5].any()  # nothing written


@pytest.mark.parametrize("end_stops", [True, False])
@pytest.mark.parametrize("speed", [0.5, 4e4])  # the second drives joints past their limits
def test_rk4_stages_match_numpy(end_stops, speed):
    rng = np.random.default_rng(int(speed) + end_stops)
    inputs = _tick_inputs(rng, 1.0)
    fast, slow = _buffers(rng), _buffers(rng)
    begin_tick(*inputs, *_tick_buffers(fast))
    begin_tick_numpy(*inputs, *_tick_buffers(slow))
    hits = 0
    for e in range(E):
        acc = speed * rng.uniform(0.5, 1.5, N) * np.where(np.arange(N) % 2, 1.0, -1.0)
        state, stages, qff, vff, _ = fast
        hit = rk4_stage(e, acc, 1e-3 * 10 / 3, end_stops, state, stages, qff, vff)
        state, stages, qff, vff, _ = slow
        assert hit == rk4_stage_numpy(e, acc, 1e-3 * 10 / 3, end_stops, state, stages, qff, vff)
        hits += hit
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_array_equal(a, b)
    assert (hits > 0) == (speed > 1)
    if end_stops:
        assert np.all(np.abs(fast[0][0]) <= 1.5)
