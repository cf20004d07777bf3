"""Every command-line script answers ``--help`` (argparse formats help strings only when asked, so a
stray ``%`` in one breaks ``--help`` and nothing else). The benchmarks, run as ``python -m
benchmarks.<name>``, are checked all in one process by tests/benchmarks/test_harness.py."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = [ROOT / "evaluate.py", ROOT / "train.py"]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_help(script: Path) -> None:
    done = subprocess.run(
        [sys.executable, str(script), "--help"], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "usage:" in done.stdout
