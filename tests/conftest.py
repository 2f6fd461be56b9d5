"""Fixtures shared by the test files: robot models (loaded once per session) and the real logs.

The robot fixtures are session-scoped: loading a model costs tens of milliseconds, and every
test that moves a model's Pinocchio data recomputes what it reads, so sharing one is safe.
``needs_data`` marks a test that reads the shared real logs (skipped, saying so, without them);
``slow`` marks scenario tests that run a closed loop (``pytest -m "not slow"`` for a quick pass).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from shared_data import DATA
from swell.robots import Robot, load

needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared data {DATA} is not present")


@pytest.fixture(scope="session")
def sawyer() -> Robot:
    return load("sawyer")


@pytest.fixture(scope="session")
def ur3() -> Robot:
    return load("ur3")


@pytest.fixture(scope="session")
def blasting() -> Robot:
    """The Robolink with the virtual nozzle end-effector and ball joint (9 DOF, Section 6.4.2)."""
    return load("robolink_blasting")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of the real logs (``../shared/data``); see ``tests/shared_data.py``."""
    return DATA
