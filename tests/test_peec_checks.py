"""The fast path's one-pass input check (``_peec_checks.tick_ok``) against the validation kernels
it stands for (``validation._tick_fault`` and ``validation._poses_fault``): the same verdict on
valid inputs, on a fault of every kind in every input, and at the thresholds."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.control import validation
from swell.control._peec_checks import tick_ok

L = 10
N = 7
TOL = validation.ROTATION_TOLERANCE


def _valid(rng):
    q_bounds = np.array([np.full(N, -2.0), np.full(N, 2.0)])
    rotations = lambda k: np.array([pin.exp3(rng.normal(size=3)) for _ in range(k)])  # noqa: E731
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = pin.exp3(rng.normal(size=3)), rng.normal(size=3)
    return {
        "q": rng.uniform(-1.9, 1.9, N),
        "q_bounds": q_bounds,
        "dq": rng.normal(size=N),
        "T_meas": T,
        "twist": rng.normal(size=6) if rng.random() < 0.5 else np.empty(0),
        "acc": rng.normal(size=6) if rng.random() < 0.5 else np.empty(0),
        "ref_p": rng.normal(size=(L + 1, 3)),
        "ref_R": rotations(L + 1),
        "ref_twist": rng.normal(size=6),
        "ref_acc": rng.normal(size=6) if rng.random() < 0.5 else np.empty(0),
        "fc_pos": rng.normal(size=(L, 3)),
        "fc_rot": rotations(L),
    }


def _validation_ok(x) -> bool:
    where, _, _ = validation._tick_fault(
        x["q"], x["q_bounds"], x["dq"], x["T_meas"][:3, 3], x["T_meas"][:3, :3], x["twist"],
        x["acc"], x["ref_p"], x["ref_R"], L + 1, x["ref_twist"], x["ref_acc"],
    )  # fmt: skip
    kind, _ = validation._poses_fault(
        x["fc_pos"], x["fc_rot"], L, validation.MAX_POSITION, validation.ROTATION_TOLERANCE
    )
    return where == validation._OK and kind == validation._OK


def _tick_ok(x) -> bool:
    return tick_ok(
        x["q"], x["q_bounds"], x["dq"], x["T_meas"], x["twist"], x["acc"], x["ref_p"],
        x["ref_R"], L + 1, x["ref_twist"], x["ref_acc"], x["fc_pos"], x["fc_rot"], L,
    )  # fmt: skip


def _rotation_of(x, key, rng):
    """(array, index) of one 3 x 3 rotation among the inputs."""
    if key == "T_meas":
        return x["T_meas"][:3, :3]
    return x[key][rng.integers(len(x[key]))]


def _break(x, rng) -> str:
    """Put one fault (or a value at a threshold) into a copy of the inputs; returns what."""
    key = rng.choice(["q", "dq", "twist", "acc", "ref_twist", "ref_acc", "T_meas", "ref_p",
                      "ref_R", "fc_pos", "fc_rot"])  # fmt: skip
    kind = rng.choice(["nan", "inf", "big", "edge"])
    bad = {"nan": np.nan, "inf": -np.inf}.get(kind)
    if key in ("ref_R", "fc_rot", "T_meas"):
        R = _rotation_of(x, key, rng)
        if kind in ("nan", "inf"):
            R[rng.integers(3), rng.integers(3)] = bad
        elif kind == "big":  # a reflection: orthonormal, det -1
            R[:, rng.integers(3)] *= -1.0
        else:  # R^T R - I about at the tolerance
            R *= 1.0 + TOL / 2 * rng.uniform(0.9, 1.1)
        return f"{key} {kind}"
    if key == "T_meas":
        return key
    target = x[key].reshape(-1)
    if target.size == 0:
        return f"{key} not given"
    i = rng.integers(target.size)
    if kind in ("nan", "inf"):
        target[i] = bad
    elif key == "q":  # beyond or right at the joint bounds
        target[i] = x["q_bounds"][1, i] + (rng.choice([0.0, 1e-15, 0.1]))
    elif key in ("ref_p", "fc_pos"):
        target[i] = validation.MAX_POSITION * rng.choice([1.0, 1.0 + 1e-15, 2.0])
    else:
        target[i] = -validation.MAX_RATE * rng.choice([1.0, 1.0 + 1e-15, 2.0])
    return f"{key} {kind}"


def test_valid_inputs_pass():
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = _valid(rng)
        assert _validation_ok(x) and _tick_ok(x)


@pytest.mark.parametrize("seed", range(4))
def test_every_kind_of_fault_gets_the_verdict_of_the_validation_kernels(seed):
    rng = np.random.default_rng(seed)
    verdicts = {True: 0, False: 0}
    for _ in range(300):
        x = _valid(rng)
        what = _break(x, rng)
        expected = _validation_ok(x)
        assert _tick_ok(x) == expected, what
        verdicts[expected] += 1
    assert verdicts[True] > 10 and verdicts[False] > 150  # both sides of the thresholds seen


def test_rows_beyond_the_checked_ones_are_not_read():
    rng = np.random.default_rng(9)
    x = _valid(rng)
    x["ref_p"] = np.vstack([x["ref_p"], [[np.nan] * 3]])
    x["ref_R"] = np.concatenate([x["ref_R"], np.zeros((1, 3, 3))])
    x["fc_pos"] = np.vstack([x["fc_pos"], [[np.inf] * 3]])
    x["fc_rot"] = np.concatenate([x["fc_rot"], np.zeros((1, 3, 3))])
    assert _validation_ok(x) and _tick_ok(x)
