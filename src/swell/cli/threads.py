"""How many threads BLAS and OpenMP get while a ``swell`` command runs.

swell's matrices are small (6 x 7 Jacobians, 40 x 40 AR normal matrices, 300 x 300 GP
kernels): a multithreaded BLAS spends more on waking and synchronising its threads than on the
arithmetic, and on a machine whose cores are busy with other work it is far slower still. On a
shared 2-core machine a 300 x 300 Cholesky factor took 9-94 ms on OpenBLAS's two threads
against 0.46 ms on one, and ``swell forecast evaluate`` (README's seven models) spent most of its
time there. So the command runs BLAS on one thread unless told otherwise:

- ``SWELL_BLAS_THREADS=N`` sets the count (``0``: leave the libraries' own choice);
- otherwise, if ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` or ``MKL_NUM_THREADS`` is set,
  the libraries keep what it says;
- otherwise one thread.

Two steps make it hold for every library: ``set_thread_environment`` (called when
``swell.cli`` is imported, before numpy, scipy and scikit-learn load their BLAS) puts the count
in the libraries' variables, for the libraries loaded later and for subprocesses (sweep
workers, ``swell simnode``); ``swell.cli.main`` also applies it with ``threadpoolctl`` to the
libraries already loaded. The library itself (``import swell``) changes nothing: a program that
embeds it keeps its own settings (``threadpoolctl.threadpool_limits`` is the tool for choosing
them).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

from swell.errors import InvalidArgumentError

ENV_VARIABLE = "SWELL_BLAS_THREADS"
LIBRARY_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def blas_thread_limit(environ: Mapping[str, str] | None = None) -> int | None:
    """The thread limit for BLAS and OpenMP (module docstring), or None to leave it alone."""
    env = os.environ if environ is None else environ
    given = env.get(ENV_VARIABLE)
    if given is not None and given.strip():
        try:
            count = int(given)
        except ValueError:
            count = -1
        if count < 0:
            raise InvalidArgumentError(
                f"{ENV_VARIABLE}={given!r}: expected a whole number of threads >= 0 "
                "(0 leaves the BLAS libraries' own choice)",
                name=ENV_VARIABLE,
            )
        return count or None
    if any(env.get(name, "").strip() for name in LIBRARY_VARIABLES):
        return None
    return 1


def set_thread_environment(environ: dict[str, str] | None = None) -> None:
    """Put ``blas_thread_limit``'s count in ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` and
    ``MKL_NUM_THREADS`` (``os.environ`` by default) when it gives one. A bad
    ``SWELL_BLAS_THREADS`` is left for ``swell.cli.main`` to report."""
    env = os.environ if environ is None else environ
    try:
        limit = blas_thread_limit(env)
    except InvalidArgumentError:
        return
    if limit is not None:
        for name in LIBRARY_VARIABLES:
            env[name] = str(limit)
