"""numba's cache directory keyed by a digest of swell's sources (``swell._kernel_cache``)."""

from __future__ import annotations

import os
import subprocess
import sys

from swell import _kernel_cache
from swell._kernel_cache import ENV_VARIABLE, kernels_digest, use_digest_keyed_cache


def _package(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "a.py").write_text("X = 1\n")
    (package / "sub" / "b.py").write_text("from numba import njit\n")
    return package


def test_any_change_to_any_module_changes_the_digest(tmp_path):
    package = _package(tmp_path)
    first = kernels_digest(package)
    assert kernels_digest(package) == first
    (package / "a.py").write_text("X = 2\n")  # a constant a kernel may read, no numba in it
    second = kernels_digest(package)
    assert second != first
    (package / "sub" / "b.py").write_text("from numba import njit  # edited\n")
    assert kernels_digest(package) not in (first, second)


def test_a_cache_dir_of_the_users_own_is_left_alone():
    env = {ENV_VARIABLE: "/somewhere/mine"}
    assert use_digest_keyed_cache(env) is None
    assert env == {ENV_VARIABLE: "/somewhere/mine"}


def test_the_folder_is_keyed_by_the_digest_and_earlier_ones_go(tmp_path, monkeypatch):
    package = _package(tmp_path)
    monkeypatch.setattr(_kernel_cache, "PACKAGE", package)
    monkeypatch.setattr(_kernel_cache, "kernels_digest", lambda: "d1")
    old = package / "__pycache__" / "kernels-d0"
    old.mkdir(parents=True)
    env: dict[str, str] = {}
    folder = use_digest_keyed_cache(env)
    assert folder == package / "__pycache__" / "kernels-d1" and folder.is_dir()
    assert env[ENV_VARIABLE] == str(folder)
    assert not old.exists()


def test_an_unwritable_package_falls_back_to_the_user_cache(tmp_path, monkeypatch):
    package = _package(tmp_path)
    (package / "__pycache__").write_text("a file where the folder would be")
    monkeypatch.setattr(_kernel_cache, "PACKAGE", package)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    env: dict[str, str] = {}
    folder = use_digest_keyed_cache(env)
    assert folder is not None and folder.parent == tmp_path / "xdg" / "swell"


def test_importing_swell_points_numba_there_before_any_kernel_compiles():
    env = {k: v for k, v in os.environ.items() if k != ENV_VARIABLE}
    probe = (
        "import swell, numba.core.config as c, os; "
        "from swell._kernel_cache import kernels_digest; "
        "import swell.control.peec; "
        "print(c.CACHE_DIR == os.environ['NUMBA_CACHE_DIR'], kernels_digest() in c.CACHE_DIR)"
    )
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True"]
