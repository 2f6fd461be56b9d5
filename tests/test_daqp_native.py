"""DAQP's C entry point called from compiled code (``swell.control._daqp_native``) against
``daqp.solve``: the same x, lambda, cost and exit flag, bit for bit, on the caller's buffers."""

from __future__ import annotations

import importlib.metadata

import daqp
import numpy as np
import pytest

from swell.control import _daqp_native

pytestmark = pytest.mark.skipif(not _daqp_native.AVAILABLE, reason=_daqp_native.REASON)

N, M = 6, 14


def _buffers():
    arrays = {
        "H": np.zeros((N, N)),
        "f": np.zeros(N),
        "A": np.zeros((M, N)),
        "bupper": np.zeros(M),
        "blower": np.full(M, -1e30),
        "x": np.zeros(N),
        "lam": np.zeros(M),
    }
    block = np.zeros(_daqp_native.block_words(M), dtype=np.int64)
    _daqp_native.bind(block, **arrays)
    return block, arrays


def test_native_solves_equal_daqp_solve_bit_for_bit():
    rng = np.random.default_rng(7)
    block, b = _buffers()
    outcomes = set()
    for k in range(400):
        root = rng.normal(size=(N, N)) * (0.2 if k % 2 else 0.0)
        b["H"][:] = root @ root.T + np.diag(rng.random(N) + 0.1)
        b["f"][:] = rng.normal(size=N)
        b["A"][:] = rng.normal(size=(M, N))
        b["bupper"][:] = rng.random(M) * 0.5 - 0.2 * (k % 3)  # some infeasible
        given = {key: b[key].copy() for key in ("H", "f", "A", "bupper", "blower")}
        x, fval, exitflag, info = daqp.solve(
            given["H"], given["f"], given["A"], given["bupper"], given["blower"],
            np.zeros(M, dtype=np.intc),
        )  # fmt: skip
        block[_daqp_native.SENSE :] = -1  # a stale active set from an earlier solve: reset
        flag = _daqp_native.solve(block, M)
        assert flag == exitflag
        outcomes.add(flag > 0)
        for key, value in given.items():  # DAQP leaves its inputs alone
            np.testing.assert_array_equal(b[key], value)
        if exitflag > 0:
            np.testing.assert_array_equal(b["x"], x)
            np.testing.assert_array_equal(b["lam"], info["lam"])
            assert _daqp_native.fval(block) == fval
    assert outcomes == {True, False}  # solved and infeasible problems both checked


def test_bind_refuses_buffers_it_cannot_point_at():
    block, b = _buffers()
    with pytest.raises(ValueError, match="C-contiguous float64"):
        _daqp_native.bind(block, **{**b, "A": np.zeros((N, M)).T})
    with pytest.raises(ValueError, match="C-contiguous float64"):
        _daqp_native.bind(block, **{**b, "x": np.zeros(N, dtype=np.float32)})
    with pytest.raises(ValueError, match="int64"):
        _daqp_native.bind(np.zeros(3, dtype=np.int64), **b)


def test_another_daqp_version_is_refused(monkeypatch):
    monkeypatch.setattr(importlib.metadata, "version", lambda name: "0.12.0")
    address, reason = _daqp_native._locate()
    assert address is None
    assert "0.12.0" in reason
