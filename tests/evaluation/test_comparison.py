"""The sweep's process hygiene: workers die with their parent (kill -9 included)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _children(pid: int) -> set[int]:
    """Every living descendant of ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, frontier = set(), {pid}
    while frontier:
        frontier = {c for c, p in parents.items() if p in frontier} - out
        out |= frontier
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
@pytest.mark.slow
def test_kill_9_of_the_parent_ends_the_workers(tmp_path):
    out = tmp_path / "run"
    # 4000 episodes: chunks of 500, so rows come back early and the sweep is far from done at the kill
    args = ["--env", "StressBot-OneRobot-v0", "--episodes", "4000", "--workers", "2", "--policies", "random"]
    cmd = [sys.executable, str(ROOT / "evaluate.py"), *args, "--out", str(out), "--no-progress", "--no-plots"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: set[int] = set()
    try:
        deadline = time.monotonic() + 180
        log = out / "episodes.jsonl"
        while time.monotonic() < deadline and proc.poll() is None:
            if log.is_file() and log.stat().st_size > 0 and len(_children(proc.pid)) >= 2:
                break  # both workers started and episodes are coming back
            time.sleep(0.2)
        kids = _children(proc.pid)
        assert proc.poll() is None and len(kids) >= 2, "the workers never started"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(_alive(k) for k in kids):
            time.sleep(0.2)
        left = [k for k in kids if _alive(k)]
        assert not left, f"processes outlived their parent: {left}"
    finally:
        if proc.poll() is None:
            proc.kill()
        for k in kids | _children(proc.pid):  # never leave our own processes behind
            if _alive(k):
                os.kill(k, signal.SIGKILL)
