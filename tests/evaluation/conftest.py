"""Fixtures shared by the model-file tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from tiny_model import make_tiny


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    """A data-only PPO model file (:func:`tiny_model.make_tiny`), one per test module."""
    return make_tiny(tmp_path_factory.mktemp("m") / "tiny.zip")
