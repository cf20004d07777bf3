"""Helpers of the integration tests: run a script of this checkout in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def run_script(tmp_path):
    """``run_script(args)`` runs ``python *args`` in ``tmp_path`` with this checkout first on the path
    (also for the processes it starts: Ray workers, async vector envs) and returns its stdout; with
    ``fails=True`` it expects a non-zero exit and returns stderr instead."""

    def run(args: list[str], timeout: float = 600, fails: bool = False) -> str:
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        proc = subprocess.run(
            [sys.executable, *args], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout
        )
        if fails:
            assert proc.returncode != 0, f"{args} succeeded:\n{proc.stdout[-3000:]}"
            return proc.stderr
        assert proc.returncode == 0, (
            f"{args} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
        )
        return proc.stdout

    return run
