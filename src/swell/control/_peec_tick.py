"""Compiled (numba) tick of PEEC's fast path (``swell.control._peec_fast``), in one call: every
value check (``_peec_checks``), the errors over the horizon and the first action (Eqs.
4.11-4.16, 4.33), the manipulability, J^+, the joint speed box (Eqs. 4.29-4.31) and, when a limit
binds, the reduced QP (Eq. 4.28) by DAQP's own C entry (``_daqp_native``) and qd = J^+ x scaled
into the box.

Arguments. A numba call costs about 65-100 ns per array argument, so the controller's own
arrays travel in one: ``state`` (float64), holding the constants (joint bounds of the input
check, the gains K, k0, S, the limits, the settings), every workspace (the rows of ``work``,
the errors, the QP's H, f, A, b, x and lambda) at the offsets of ``offsets(n, L)`` and, from
``offsets(n, L)[-1]`` on, DAQP's block (read as int64: its problem, result and settings structs
pointing into ``state``, ``_daqp_native.bind``). The rest are the tick's inputs as ``PEEC.step``
receives them (``peec_tick_native_bare``: a tick without the optional base twist, base
acceleration and reference acceleration, three arguments fewer). Pinocchio's T_base_ee, 12
doubles in ``data.oMf`` (R column by column, then p), is read in place at the address in
``state``'s header (``address_view``): no copy per tick, no argument.

The numbers. J qd, J J^T, J^+ and J^+ x* are formed in loops on preallocated rows (no BLAS or
LAPACK call, no temporary): J J^T's lower Cholesky factor C gives both the manipulability
sqrt(det(J J^T)) = prod C_ii (whether damping engages) and J^+ = J^T (J J^T)^-1 by two triangular
solves per joint. ``PEEC._step_general`` (the numpy form beside this kernel) takes the same
quantities from BLAS and LAPACK (numpy's products, ``np.linalg.solve``'s LU): the two agree to
about 1e-15 on joint speeds of order 1, not bit for bit; ``tests/test_control_peec_fast.py``
checks them to 1e-12 with the same flags, status and counters, and
``tests/test_speed_equivalence.py`` the steps recorded before the speed work to 1e-12. The
errors and first action are ``horizon_into``'s (the general path's too), the QP is
``daqp.solve``'s own call and the scaling ``scale_into_box`` (= ``redundancy.scale_to_limits``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

from swell.control import _daqp_native
from swell.control._peec_checks import tick_ok
from swell.control._peec_kernels import (
    _finite,
    horizon_into,
    scale_into_box,
    speed_box,
)

# what the tick found: the command is in the workspace (qd in ROW_DQ; the twist x* in ROW_TARGET,
# or the QP's x), the QP is set up for the caller (no native DAQP), the general path must run
# (a bad input, a rejected forecast, damping, a shape it does not handle), the QP failed (the
# caller's documented fallback), the QP's qd is not finite
TICK_DONE, TICK_QP, TICK_GENERAL, TICK_QP_DONE, TICK_QP_FAILED, TICK_QP_NONFINITE = range(6)
# rows of the workspace ``work`` (max(n, 6) wide): x*, qd, the box, the scale, J qd, a column
# of the triangular solve, J J^T's Cholesky factor (6 rows)
ROW_TARGET, ROW_DQ, ROW_LO, ROW_HI, ROW_SCALE, ROW_TWIST, ROW_Y, ROW_C = range(8)
WORK_ROWS = ROW_C + 6
# ``params``: dt, largest position deviation, smallest trace of R_meas^T R_i, manipulability
# threshold, rotation-vector errors (1) or quaternion (0), constrained (1) or not (0)
PARAMS = 6
_HEADER = 3  # state[0] = n, state[1] = L, state[2] the address of T_base_ee (as int64 bits)
EE_ADDRESS = 2


@njit(cache=True, nogil=True, inline="always")
def offsets(n: int, L: int):
    """Offsets in ``state`` of (q_bounds (2, n), K (L, 6), k0, S, limits (3, n), params,
    work (WORK_ROWS, max(n, 6)), errors (L, 6), scratch (7, 3), H (6, 6), f, A (2n, 6),
    bupper (2n), blower (2n), x (6), lam (2n)) and where DAQP's block begins (its
    ``_daqp_native.block_words(2 * n)`` words end ``state``)."""
    q_bounds = _HEADER
    K = q_bounds + 2 * n
    k0 = K + 6 * L
    S = k0 + 6
    limits = S + 6
    params = limits + 3 * n
    work = params + PARAMS
    errors = work + WORK_ROWS * max(n, 6)
    scratch = errors + 6 * L
    H = scratch + 21
    f = H + 36
    A = f + 6
    bupper = A + 12 * n
    blower = bupper + 2 * n
    x = blower + 2 * n
    lam = x + 6
    end = lam + 2 * n
    return (q_bounds, K, k0, S, limits, params, work, errors, scratch, H, f, A, bupper, blower,
            x, lam, end)  # fmt: skip


# indices into ``offsets``
(_QB, _K, _K0, _S, _LIM, _PAR, _WORK, _ERR, _SCR, _H, _F, _A, _BU, _BL, _X, _LAM, _END) = range(17)


@intrinsic
def matrix_view(typingctx, flat, rows, cols):
    """The (rows, cols) C-order view of the first rows * cols entries of ``flat`` (1-D,
    C-contiguous float64: a slice of ``state``): what ``flat.reshape((rows, cols))`` returns,
    without the run-time helpers numba's reshape calls (about 20 ns each, hot; ten per tick)
    and without a reference count (nor do its own views have one): valid while ``flat``'s
    array is alive, which the caller of the kernel holds (``state``), and never returned to
    Python by the kernel. The caller passes a ``flat`` of at least rows * cols entries
    (``offsets``)."""
    if not (isinstance(flat, types.Array) and flat.ndim == 1 and flat.layout == "C"):
        return None
    matrix = flat.copy(ndim=2, layout="C")

    def codegen(context, builder, signature, args):
        source = make_array(signature.args[0])(context, builder, args[0])
        view = make_array(matrix)(context, builder)
        r = context.cast(builder, args[1], signature.args[1], types.intp)
        c = context.cast(builder, args[2], signature.args[2], types.intp)
        item = source.itemsize
        populate_array(
            view,
            data=source.data,
            shape=cgutils.pack_array(builder, [r, c]),
            strides=cgutils.pack_array(builder, [builder.mul(c, item), item]),
            itemsize=item,
            meminfo=None,
            parent=None,
        )
        return view._getvalue()

    return matrix(flat, rows, cols), codegen


_VECTOR = types.Array(types.float64, 1, "C")


@intrinsic
def address_view(typingctx, address, length):
    """The float64 vector of ``length`` entries at ``address`` (int64), without a reference
    count: Pinocchio's T_base_ee in ``data.oMf`` (``state[EE_ADDRESS]``, written by
    ``PeecFastPath`` from ``ee_placement_view``, which checks the layout; the fast path holds
    ``data``, so the address stays valid while it is bound)."""

    def codegen(context, builder, signature, args):
        view = make_array(_VECTOR)(context, builder)
        data = builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))
        size = context.get_constant(types.intp, 8)
        populate_array(
            view,
            data=data,
            shape=cgutils.pack_array(builder, [args[1]]),
            strides=cgutils.pack_array(builder, [size]),
            itemsize=size,
            meminfo=None,
        )
        return view._getvalue()

    return _VECTOR(types.int64, types.intp), codegen


@njit(cache=True, nogil=True, inline="always")
def matvec(M: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = M x, each entry summed over the columns in order (no BLAS call: M is 6 x n or
    n x 6 here)."""
    for i in range(M.shape[0]):
        acc = 0.0
        for j in range(M.shape[1]):
            acc += M[i, j] * x[j]
        out[i] = acc


@njit(cache=True, nogil=True, inline="always")
def gram_cholesky(jac: np.ndarray, C: np.ndarray) -> float:
    """The lower Cholesky factor C of J J^T (6 x 6, into ``C``), J J^T's entries formed on the
    way; returns sqrt(det(J J^T)) = prod C_ii, the manipulability, or -1 if J J^T is not
    positive definite."""
    n = jac.shape[1]
    for i in range(6):
        for j in range(i + 1):
            acc = 0.0
            for k in range(n):
                acc += jac[i, k] * jac[j, k]
            for m in range(j):
                acc -= C[i, m] * C[j, m]
            if i == j:
                if not acc > 0.0:
                    return -1.0
                C[i, i] = np.sqrt(acc)
            else:
                C[i, j] = acc / C[j, j]
    w = 1.0
    for i in range(6):
        w *= C[i, i]
    return w


@njit(cache=True, nogil=True, inline="always")
def pseudoinverse(jac: np.ndarray, C: np.ndarray, y: np.ndarray, pinv: np.ndarray) -> None:
    """J^+ = J^T (J J^T)^-1 (Eq. 4.3 with W = I, no damping) into ``pinv`` (n x 6) from the
    Cholesky factor C of J J^T: per joint k, C y = J[:, k] and C^T z = y give row k of J^+."""
    n = jac.shape[1]
    for k in range(n):
        for i in range(6):
            acc = jac[i, k]
            for m in range(i):
                acc -= C[i, m] * y[m]
            y[i] = acc / C[i, i]
        for i in range(5, -1, -1):
            acc = y[i]
            for m in range(i + 1, 6):
                acc -= C[m, i] * pinv[k, m]
            pinv[k, i] = acc / C[i, i]


@njit(cache=True, nogil=True, inline="always")
def _tick(q, dq, T_meas, twist, acc, ref_p, ref_R, ref_twist, ref_acc, fc_pos, fc_rot, ee, jac,
          state):  # fmt: skip
    """The tick up to the QP: ``TICK_DONE``, ``TICK_GENERAL`` or ``TICK_QP`` (its rows A =
    [J^+; -J^+], b = [hi; -lo] and f = -S x* written: the problem ``PEEC.solve_constrained``
    poses; ``A[:n]`` is J^+ in C order, as the general path's)."""
    n = q.shape[0]
    L = int(state[1])
    if (
        int(state[0]) != n
        or dq.shape[0] != n
        or jac.shape[0] != 6
        or jac.shape[1] != n
        or ref_p.shape[0] < L + 1
        or ref_p.shape[1] != 3
        or ref_R.shape[0] < L + 1
        or ref_R.shape[1] != 3
        or ref_R.shape[2] != 3
        or fc_pos.shape[0] < L
        or fc_pos.shape[1] != 3
        or fc_rot.shape[0] < L
        or fc_rot.shape[1] != 3
        or fc_rot.shape[2] != 3
        or T_meas.shape[0] != 4
        or T_meas.shape[1] != 4
        or ref_twist.shape[0] != 6
        or (twist.shape[0] != 0 and twist.shape[0] != 6)
        or (acc.shape[0] != 0 and acc.shape[0] != 6)
        or (ref_acc.shape[0] != 0 and ref_acc.shape[0] != 6)
    ):
        return TICK_GENERAL
    at = offsets(n, L)
    width = max(n, 6)
    q_bounds = matrix_view(state[at[_QB] : at[_K]], 2, n)
    if not tick_ok(
        q, q_bounds, dq, T_meas, twist, acc, ref_p, ref_R, L + 1, ref_twist, ref_acc, fc_pos,
        fc_rot, L,
    ):  # fmt: skip
        return TICK_GENERAL  # a fault: the general path describes it
    p_meas, R_meas = T_meas[:3, 3], T_meas[:3, :3]
    K = matrix_view(state[at[_K] : at[_K0]], L, 6)
    k0, S = state[at[_K0] : at[_S]], state[at[_S] : at[_LIM]]
    limits = matrix_view(state[at[_LIM] : at[_PAR]], 3, n)
    params = state[at[_PAR] : at[_WORK]]
    work = matrix_view(state[at[_WORK] : at[_ERR]], WORK_ROWS, width)
    errors = matrix_view(state[at[_ERR] : at[_SCR]], L, 6)
    scratch = matrix_view(state[at[_SCR] : at[_H]], 7, 3)
    target = work[ROW_TARGET, :6]
    twist_now = work[ROW_TWIST, :6]
    matvec(jac, dq, twist_now)
    R_ee = ee[:9].reshape((3, 3)).T  # Pinocchio's rotation is stored column by column
    max_dev, min_trace = horizon_into(
        fc_pos, fc_rot, ref_p[1 : L + 1], ref_R[1 : L + 1], ee[9:12], R_ee, p_meas, R_meas, K,
        k0, twist_now, params[4] > 0.5, errors, target, scratch,
    )  # fmt: skip
    if not (max_dev <= params[1] and min_trace >= params[2]):
        return TICK_GENERAL  # rejected: the general path holds the measured pose
    C = work[ROW_C : ROW_C + 6, :6]
    w = gram_cholesky(jac, C)
    threshold = params[3]
    if w < 0.0 or (threshold > 0.0 and not w >= threshold * (1.0 + 1e-9)):
        return TICK_GENERAL  # at or near the damping threshold: general path
    A = matrix_view(state[at[_A] : at[_BU]], 2 * n, 6)
    pinv = A[:n]  # J^+ (n x 6) where the QP reads it
    pseudoinverse(jac, C, work[ROW_Y, :6], pinv)
    lo, hi, dq_out = work[ROW_LO, :n], work[ROW_HI, :n], work[ROW_DQ, :n]
    matvec(pinv, target, dq_out)
    inside = speed_box(dq_out, q, limits[0], limits[1], limits[2], params[0], lo, hi)
    if not inside and params[5] > 0.5:
        b = state[at[_BU] : at[_BL]]
        f = state[at[_F] : at[_A]]
        for i in range(n):
            for d in range(6):
                A[n + i, d] = -pinv[i, d]
            b[i] = hi[i]
            b[n + i] = -lo[i]
        for d in range(6):  # the reduced QP's linear term: S = diag(S), minimum at x*
            f[d] = -S[d] * target[d]
        return TICK_QP
    work[ROW_SCALE, 0] = 1.0 if inside else scale_into_box(dq_out, lo, hi)
    return TICK_DONE if _finite(dq_out) and _finite(target) else TICK_GENERAL


@njit(cache=True)  # the GIL kept: releasing it costs about 50 ns a call
def peec_tick(q, dq, T_meas, twist, acc, ref_p, ref_R, ref_twist, ref_acc, fc_pos, fc_rot, jac,
              state):  # fmt: skip
    """The tick without the QP (``_tick``): the caller solves a ``TICK_QP`` (``daqp.solve``
    when ``_daqp_native`` is not available, or replaced at run time)."""
    address = state[:_HEADER].view(np.int64)[EE_ADDRESS]
    if address == 0:
        return TICK_GENERAL  # no placement bound (``PeecFastPath``)
    ee = address_view(address, 12)
    return _tick(
        q, dq, T_meas, twist, acc, ref_p, ref_R, ref_twist, ref_acc, fc_pos, fc_rot, ee, jac, state
    )


@njit(cache=True, nogil=True, inline="always")
def _solve_qp(code, n, state):
    """After ``_tick``'s ``code``: on ``TICK_QP`` the QP by DAQP (the block at the end of
    ``state``, bound to its QP buffers) and qd = J^+ x scaled into the box, as
    ``PEEC._step_general`` does; any other code is returned as it is."""
    if code != TICK_QP:
        return code
    at = offsets(n, int(state[1]))
    if _daqp_native.solve(state[at[_END] :].view(np.int64), 2 * n) <= 0:
        return TICK_QP_FAILED
    x = state[at[_X] : at[_LAM]]
    if not _finite(x):
        return TICK_QP_FAILED
    A = matrix_view(state[at[_A] : at[_BU]], 2 * n, 6)
    work = matrix_view(state[at[_WORK] : at[_ERR]], WORK_ROWS, max(n, 6))
    joint_velocity = work[ROW_DQ, :n]
    matvec(A[:n], x, joint_velocity)  # J^+ x
    work[ROW_SCALE, 0] = scale_into_box(joint_velocity, work[ROW_LO, :n], work[ROW_HI, :n])
    return TICK_QP_DONE if _finite(joint_velocity) else TICK_QP_NONFINITE


@njit(cache=True)  # the GIL kept: releasing it costs about 50 ns a call
def peec_tick_native(q, dq, T_meas, twist, acc, ref_p, ref_R, ref_twist, ref_acc, fc_pos,
                     fc_rot, jac, state):  # fmt: skip
    """The whole tick: ``_tick``, then on ``TICK_QP`` the QP by DAQP (``_solve_qp``):
    ``TICK_QP_DONE`` (qd in ``work[ROW_DQ]``, x in ``state``'s x, the scale in
    ``work[ROW_SCALE, 0]``), ``TICK_QP_FAILED`` (no solution, or a non-finite one: the
    unconstrained qd is left in ``work[ROW_DQ]``) or ``TICK_QP_NONFINITE``. Only when
    ``_daqp_native.AVAILABLE``."""
    address = state[:_HEADER].view(np.int64)[EE_ADDRESS]
    if address == 0:
        return TICK_GENERAL  # no placement bound (``PeecFastPath``)
    ee = address_view(address, 12)
    code = _tick(
        q, dq, T_meas, twist, acc, ref_p, ref_R, ref_twist, ref_acc, fc_pos, fc_rot, ee, jac, state
    )
    return _solve_qp(code, q.shape[0], state)


@njit(cache=True)  # the GIL kept: releasing it costs about 50 ns a call
def peec_tick_native_bare(q, dq, T_meas, ref_p, ref_R, ref_twist, fc_pos, fc_rot, jac, state):
    """``peec_tick_native`` for a tick without the base twist, the base acceleration and the
    reference acceleration (each an empty view of ``state``: not given), three array
    arguments fewer to pass."""
    address = state[:_HEADER].view(np.int64)[EE_ADDRESS]
    if address == 0:
        return TICK_GENERAL  # no placement bound (``PeecFastPath``)
    ee = address_view(address, 12)
    none = state[:0]
    code = _tick(
        q, dq, T_meas, none, none, ref_p, ref_R, ref_twist, none, fc_pos, fc_rot, ee, jac, state
    )
    return _solve_qp(code, q.shape[0], state)
