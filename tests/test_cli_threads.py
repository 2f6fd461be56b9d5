"""The swell command's BLAS thread policy (``swell.cli.threads``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from swell.cli.threads import LIBRARY_VARIABLES, blas_thread_limit, set_thread_environment
from swell.errors import InvalidArgumentError


def test_one_thread_unless_told_otherwise():
    assert blas_thread_limit({}) == 1
    assert blas_thread_limit({"SWELL_BLAS_THREADS": "3"}) == 3
    assert blas_thread_limit({"SWELL_BLAS_THREADS": "0"}) is None  # the libraries' own
    assert blas_thread_limit({"SWELL_BLAS_THREADS": " "}) == 1  # empty: as unset


@pytest.mark.parametrize("name", LIBRARY_VARIABLES)
def test_a_library_variable_the_user_set_is_kept(name):
    assert blas_thread_limit({name: "4"}) is None
    env = {name: "4"}
    set_thread_environment(env)
    assert env == {name: "4"}
    # SWELL_BLAS_THREADS wins over them
    env = {name: "4", "SWELL_BLAS_THREADS": "2"}
    set_thread_environment(env)
    assert all(env[v] == "2" for v in LIBRARY_VARIABLES)


@pytest.mark.parametrize("value", ["x", "-1", "1.5"])
def test_a_bad_count_is_refused_naming_the_variable(value):
    with pytest.raises(InvalidArgumentError, match="SWELL_BLAS_THREADS"):
        blas_thread_limit({"SWELL_BLAS_THREADS": value})
    env = {"SWELL_BLAS_THREADS": value}
    set_thread_environment(env)  # left for main() to report
    assert env == {"SWELL_BLAS_THREADS": value}


def _clean_environment(**extra: str) -> dict[str, str]:
    env = {
        k: v for k, v in os.environ.items() if k not in (*LIBRARY_VARIABLES, "SWELL_BLAS_THREADS")
    }
    env.update(extra)
    return env


PROBE = (
    "import swell.cli, scipy.linalg, json; from threadpoolctl import threadpool_info; "
    "print(json.dumps([i['num_threads'] for i in threadpool_info()]))"
)


def test_every_blas_loaded_under_the_command_runs_one_thread():
    """numpy's BLAS (loaded with swell.cli) and scipy's (loaded after) both get one thread."""
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env=_clean_environment(), capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    counts = json.loads(out.stdout)
    assert counts and all(n == 1 for n in counts)


def test_the_command_reports_a_bad_count_in_one_line():
    out = subprocess.run(
        [sys.executable, "-m", "swell.cli", "--version"],
        env=_clean_environment(SWELL_BLAS_THREADS="many"),
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert "SWELL_BLAS_THREADS='many'" in out.stderr
    assert "Traceback" not in out.stderr
