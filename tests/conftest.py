"""Fixtures and markers for the whole suite.

Two tiers: ``bash scripts/test.sh`` runs every test (CI), ``bash scripts/test.sh --fast`` only the unit
tier, ``-m "not slow and not integration"``. ``integration`` is set here by where a test lives (it runs
another program: a script or benchmark in a subprocess, Ray, another RL library); ``slow`` is set on the
test itself (``@pytest.mark.slow``: two seconds or more on the 2-core reference machine).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import gymnasium
import gymnasium.envs.registration
import gymnasium.wrappers.common
import pytest

INTEGRATION = ("integrations/", "test_ray.py", "test_cli_help.py", "_bench.py")
"""Test paths (relative to tests/) whose tests run other programs: all of them are ``integration``."""
_TESTS = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        where = Path(item.fspath).resolve().relative_to(_TESTS).as_posix()
        if any(part in where for part in INTEGRATION):
            item.add_marker(pytest.mark.integration)


_MISSING = object()
_TIME_LIMIT_HOMES = (gymnasium.wrappers, gymnasium.wrappers.common, gymnasium.envs.registration)


@pytest.fixture(autouse=True)
def _gymnasium_time_limit_restored() -> Iterator[None]:
    """Undo rl_zoo3's global patch of gymnasium's ``TimeLimit`` after each test.

    Importing rl_zoo3 (``rl_zoo3.gym_patches``) replaces ``gymnasium.wrappers.TimeLimit`` for the whole
    process by a subclass that adds a ``TimeLimit.truncated`` info key, so every env that ``gym.make``
    builds afterwards has one more info key than its batched twin. A test that imports rl_zoo3 must not
    change what later tests in the same process (or xdist worker) see.
    """
    saved = [getattr(home, "TimeLimit", _MISSING) for home in _TIME_LIMIT_HOMES]
    yield
    for home, value in zip(_TIME_LIMIT_HOMES, saved, strict=True):
        if value is _MISSING:
            if hasattr(home, "TimeLimit"):
                delattr(home, "TimeLimit")
        elif getattr(home, "TimeLimit", _MISSING) is not value:
            home.TimeLimit = value
