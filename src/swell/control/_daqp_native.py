"""DAQP's own C entry point, ``daqp_quadprog``, called from compiled (numba) code.

``daqp.solve(H, f, A, bupper, blower, sense)`` without a warm start is, in daqp's Python
interface (``interfaces/daqp-python/daqp.pyx``), the C call

    daqp_quadprog(&result, &problem, &settings)

on a ``DAQPProblem`` that points at the caller's arrays (n variables, m = ms + mA rows of which
ms = m - mA simple bounds, no break points, problem type 0: a QP), a ``DAQPSettings`` holding the
keyword defaults of ``daqp.solve`` and a ``DAQPResult`` that points at fresh x (n) and lambda (m)
arrays. This module makes the same call on preallocated buffers: ``bind`` writes the three
structs into an int64 block once (the arrays' addresses, the sizes, the default settings read
from ``daqp.solve``'s own signature) and ``solve`` (compiled) zeroes ``sense`` (daqp reads it as
a warm-start active set: cold, as ``daqp.solve`` with a fresh sense) and calls DAQP. It is the
same solver on the same data with the same settings, so x, lambda, the cost and the exit flag
are ``daqp.solve``'s bit for bit (``tests/test_daqp_native.py``). DAQP allocates and frees its
workspace inside the call (C memory, no Python objects), as it does under ``daqp.solve``.

(DAQP's reusable workspace, ``daqp.Model`` / ``setup_daqp`` + ``daqp_solve``, is not this
problem: ``daqp_quadprog`` sets the workspace up with the ``DAQP_UPDATE_unconstrained |
DAQP_UPDATE_eliminate`` mask and ``setup_daqp`` with none, so the two differ in the last bits;
that is why the earlier round's ``Model`` did not reproduce ``daqp.solve``.)

The struct layouts are those of daqp 0.11.0 (``include/types.h``; checked against the DWARF
debug information of the installed extension): other versions are refused (``AVAILABLE`` is
False, ``REASON`` says why) and the caller keeps ``daqp.solve``. The symbol is linked by name
(``llvmlite.binding.add_symbol``), as numba's own LAPACK calls are, so the compiled callers stay
in numba's disk cache.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import inspect
import logging

import daqp
import llvmlite.binding as llvm
import numpy as np
from numba import njit, types

SUPPORTED_VERSION = "0.11.0"
_SYMBOL = "swell_daqp_quadprog"

_D, _I, _P = ctypes.c_double, ctypes.c_int, ctypes.c_void_p


class Problem(ctypes.Structure):
    """``DAQPProblem`` (daqp 0.11.0): min 1/2 x^T H x + f^T x s.t. blower <= [x; A x] <= bupper."""

    _fields_ = [
        ("n", _I), ("m", _I), ("ms", _I),
        ("H", _P), ("f", _P), ("A", _P), ("bupper", _P), ("blower", _P), ("sense", _P),
        ("break_points", _P), ("nh", _I), ("problem_type", _I),
    ]  # fmt: skip


class Result(ctypes.Structure):
    """``DAQPResult`` (daqp 0.11.0): x and lambda point at the caller's buffers."""

    _fields_ = [
        ("x", _P), ("lam", _P), ("fval", _D), ("soft_slack", _D),
        ("exitflag", _I), ("iter", _I), ("nodes", _I), ("solve_time", _D), ("setup_time", _D),
    ]  # fmt: skip


class Settings(ctypes.Structure):
    """``DAQPSettings`` (daqp 0.11.0); every field is a keyword of ``daqp.solve``."""

    _fields_ = [
        ("primal_tol", _D), ("dual_tol", _D), ("zero_tol", _D), ("pivot_tol", _D),
        ("progress_tol", _D), ("cycle_tol", _I), ("iter_limit", _I), ("fval_bound", _D),
        ("eps_prox", _D), ("eta_prox", _D), ("rho_soft", _D), ("rel_subopt", _D),
        ("abs_subopt", _D), ("sing_tol", _D), ("refactor_tol", _D), ("time_limit", _D),
        ("w_soft", _D), ("eq_reduction", _I), ("presolve", _I),
    ]  # fmt: skip


_SIZES = {Problem: 80, Result: 64, Settings: 136}  # bytes, from the extension's DWARF
# the block ``bind`` fills: three structs, then sense (int32), in 8-byte words
PROBLEM, RESULT, SETTINGS, SENSE = 0, 10, 18, 35
_EXITFLAG = 2 * RESULT + Result.exitflag.offset // 4  # its index in the block as int32


def block_words(m: int) -> int:
    """Length (int64 words) of the block for a QP with m constraint rows."""
    return SENSE + (m + 1) // 2


def _default_settings() -> dict[str, float]:
    """The keyword defaults of ``daqp.solve``, one per ``DAQPSettings`` field (KeyError if the
    installed signature lacks one)."""
    parameters = inspect.signature(daqp.solve).parameters
    return {name: parameters[name].default for name, _ in Settings._fields_}


def _locate() -> tuple[int | None, str]:
    """(address of ``daqp_quadprog``, "") or (None, why it cannot be used); the default
    settings are read here, once (``daqp.solve`` may be wrapped later)."""
    try:
        version = importlib.metadata.version("daqp")
    except importlib.metadata.PackageNotFoundError:
        return None, "daqp's version is unknown"
    if version != SUPPORTED_VERSION:
        return None, f"daqp {version} (struct layouts known for {SUPPORTED_VERSION} only)"
    if any(ctypes.sizeof(s) != size for s, size in _SIZES.items()):
        return None, "this platform's C struct sizes differ from daqp's"
    try:
        _DEFAULTS.update(_default_settings())
        function = ctypes.CDLL(daqp.__file__).daqp_quadprog
    except (OSError, AttributeError, KeyError, ValueError, TypeError) as exc:
        return None, f"daqp_quadprog cannot be reached ({exc})"
    return ctypes.cast(function, ctypes.c_void_p).value, ""


_DEFAULTS: dict[str, float] = {}  # daqp.solve's keyword defaults, one per settings field
_address, REASON = _locate()
AVAILABLE = _address is not None
"""Whether ``solve`` may be called (else use ``daqp.solve``; ``REASON`` says why not)."""
if AVAILABLE:
    llvm.add_symbol(_SYMBOL, _address)
else:  # the documented fallback: the same QP through daqp.solve, a few microseconds slower
    logging.getLogger("swell.control.peec").info(
        "PEEC's QP goes through daqp.solve, not DAQP's C entry: %s", REASON
    )
_quadprog = types.ExternalFunction(
    _SYMBOL, types.void(types.voidptr, types.voidptr, types.voidptr)
)  # daqp_quadprog(DAQPResult *, DAQPProblem *, DAQPSettings *)


def _address_of(array: np.ndarray, shape: tuple[int, ...]) -> int:
    if (
        type(array) is not np.ndarray
        or array.dtype != np.float64
        or array.shape != shape
        or not array.flags.c_contiguous
    ):
        raise ValueError(f"DAQP buffers must be C-contiguous float64 arrays of shape {shape}")
    return array.ctypes.data


def bind(
    block: np.ndarray,
    H: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    bupper: np.ndarray,
    blower: np.ndarray,
    x: np.ndarray,
    lam: np.ndarray,
) -> None:
    """Write into ``block`` (int64, ``block_words(m)`` long) the problem min 1/2 x^T H x + f^T x
    s.t. blower <= A x <= bupper (A m x n, no simple bounds, every row an inequality) on these
    arrays, its result into ``x`` (n) and ``lam`` (m), and ``daqp.solve``'s default settings.
    The block holds the arrays' addresses: the caller keeps them alive and in place (refill
    them, never rebind the names to new arrays)."""
    m, n = A.shape
    if block.dtype != np.int64 or block.shape != (block_words(m),) or not block.flags.c_contiguous:
        raise ValueError(f"the DAQP block must be a C-contiguous int64 array of {block_words(m)}")
    buffer = block.view(np.uint8)
    problem = Problem.from_buffer(buffer, 8 * PROBLEM)
    result = Result.from_buffer(buffer, 8 * RESULT)
    settings = Settings.from_buffer(buffer, 8 * SETTINGS)
    sense = block[SENSE:].view(np.intc)
    problem.n, problem.m, problem.ms = n, m, 0
    problem.H = _address_of(H, (n, n))
    problem.f = _address_of(f, (n,))
    problem.A = _address_of(A, (m, n))
    problem.bupper = _address_of(bupper, (m,))
    problem.blower = _address_of(blower, (m,))
    problem.sense = sense.ctypes.data
    problem.break_points, problem.nh, problem.problem_type = None, 0, 0
    result.x = _address_of(x, (n,))
    result.lam = _address_of(lam, (m,))
    for name, value in _DEFAULTS.items():
        setattr(settings, name, value)


@njit(cache=True, nogil=True)
def solve(block: np.ndarray, m: int) -> int:
    """Solve the QP that ``bind`` wrote into ``block`` (m rows) cold; returns DAQP's exit flag
    (> 0: solved, x and lambda in the bound arrays). Only when ``AVAILABLE``."""
    sense = block[SENSE:].view(np.int32)
    for i in range(m):
        sense[i] = 0
    _quadprog(block[RESULT:SETTINGS].ctypes, block[PROBLEM:RESULT].ctypes, block[SETTINGS:].ctypes)
    return block.view(np.int32)[_EXITFLAG]


def fval(block: np.ndarray) -> float:
    """The optimal cost of the last ``solve`` on ``block``."""
    return Result.from_buffer(block.view(np.uint8), 8 * RESULT).fval
