"""Where numba keeps swell's compiled kernels, so that a cached kernel is never stale.

numba's disk cache (``cache=True``) stamps each compiled function with a hash of *its own*
source file only. A kernel that calls, or inlines, a kernel of another file keeps its cached
machine code when only that other file changes, so after a ``git pull`` or an edit it can run
the old code without a word (we saw it: a pose kernel ran an AR kernel edited since); a
kernel also keeps the module constants it read when compiled. So, on ``import swell``,
unless ``NUMBA_CACHE_DIR`` is set already, numba's cache directory becomes one keyed by a
digest of all of swell's modules (and numba's version):

    <swell>/__pycache__/kernels-<digest>/      (or, if that is not writable,
    $XDG_CACHE_HOME/swell/kernels-<digest>/     ~/.cache when XDG_CACHE_HOME is unset)

Any change to any module gives a new directory, so every kernel is compiled afresh
once (some seconds to a minute); the directories of earlier digests are removed. The
variable is also set in the environment, for subprocesses (sweep workers, ``swell simnode``).
A ``NUMBA_CACHE_DIR`` of your own is left alone, and so is the staleness it may bring.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

ENV_VARIABLE = "NUMBA_CACHE_DIR"
PREFIX = "kernels-"
PACKAGE = Path(__file__).resolve().parent


def kernel_sources(package: Path = PACKAGE) -> list[Path]:
    """swell's modules, in a fixed order (any of them may hold a constant a kernel reads)."""
    return sorted(package.rglob("*.py"))


def kernels_digest(package: Path = PACKAGE) -> str:
    """A digest of numba's version and the path and bytes of every module of swell."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        numba_version = version("numba")
    except PackageNotFoundError:
        numba_version = "?"
    h = hashlib.sha256(numba_version.encode())
    for path in kernel_sources(package):
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError:
        return False
    return True


def _remove_earlier(parent: Path, keep: Path) -> None:
    for old in parent.glob(PREFIX + "*"):
        if old != keep and old.is_dir():
            shutil.rmtree(old, ignore_errors=True)


def use_digest_keyed_cache(environ: dict[str, str] | None = None) -> Path | None:
    """Point numba's cache at the digest-keyed directory (module docstring); returns it, or
    None if ``NUMBA_CACHE_DIR`` was set already or no candidate is writable."""
    env = os.environ if environ is None else environ
    if env.get(ENV_VARIABLE):
        return None
    name = PREFIX + kernels_digest()
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "swell"
    for parent in (PACKAGE / "__pycache__", user_cache):
        folder = parent / name
        if _writable(folder):
            _remove_earlier(parent, folder)
            env[ENV_VARIABLE] = str(folder)
            config = sys.modules.get("numba.core.config")
            if config is not None and environ is None:  # numba read its settings already
                config.CACHE_DIR = str(folder)
            return folder
    return None
