"""The compiled tick of :class:`~swell.forecast.arma.MultiARMA` (q = 0): its state in one buffer.

The arrays the compiled kernels of :mod:`swell.forecast._ar_kernels` work on in place (the Kalman
state ``S = [P | x]``, the companion matrix ``A``, the augmented normal matrix ``M``, the ring
buffer, ``sigma2``, the sensor variance ``R``, ``alpha``, the variance floor) are views of one
float buffer, so a kernel takes that buffer and a small integer array of its dimensions instead
of eight arrays (each argument of a numba call costs about 50 ns to type and unbox, more than the
arithmetic of a small AR tick's refit). The numpy code works on the same views and writes them
in place.
"""

from __future__ import annotations

import numpy as np

from swell.forecast import _ar_kernels

__all__ = ["CompiledTick", "allocate_state"]


def allocate_state(
    channels: int, p: int, q: int, ring: int, window: int, r_mode: int
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    """The state buffer (zeros), its dimensions ``[C, p, q, ring, window, r_mode]`` and its views
    in the order of :data:`swell.forecast._ar_kernels.STATE_PARTS`."""
    dims = np.array([channels, p, q, ring, window, r_mode], dtype=np.int64)
    shapes = _ar_kernels.state_shapes(channels, p, q, ring)
    state = np.zeros(sum(int(np.prod(s)) for s in shapes))
    views, o = [], 0
    for shape in shapes:
        size = int(np.prod(shape))
        views.append(state[o : o + size].reshape(shape))
        o += size
    return state, dims, tuple(views)


class CompiledTick:
    """When :class:`~swell.forecast.arma.MultiARMA` takes its compiled tick and forecast (a
    mixin: it reads the forecaster's orders, window, counters, ``_state`` and ``_dims``)."""

    def _compiled_mode(self) -> bool:
        """Whether this tick runs compiled: the common one (q = 0, window full, a refit every
        tick, no rebuild of the normal matrix due); a sample that is not finite is the caller's
        to check."""
        return (
            _ar_kernels.ENABLED
            and self.q == 0
            and self.refit_every == 1
            and self._count >= self.window
            and self._since_rebuild + 1 < self.window
        )

    def _compiled_done(self, ok: bool) -> None:
        """The bookkeeping after a compiled tick; ``ok`` False: the compiled Cholesky refit
        failed, so refit with the numpy code, which has the fallbacks. (``_last``, the warm-up's
        last sample, is read only during the warm-up.)"""
        self._count += 1
        self._since_rebuild += 1
        self._since_refit = 0
        if not ok:
            self._refit()

    def _update_compiled(self, z: np.ndarray) -> None:
        """The same tick as the numpy code of ``update`` for q = 0, in one compiled call."""
        self._compiled_done(_ar_kernels.ar_tick(self._state, self._dims, z, self._count))

    def compiled_forecast(self, steps: int) -> bool:
        """Whether ``forecast(steps)`` would take the compiled recursion (q = 0, window full,
        ``steps p^2 <= COMPILED_HORIZON_COST``): the pose forecaster then calls its fused
        kernel instead."""
        return (
            _ar_kernels.ENABLED
            and self.q == 0
            and self._count >= self.window
            and steps * self.p * self.p <= _ar_kernels.COMPILED_HORIZON_COST
        )
