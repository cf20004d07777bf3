"""Every example in ``examples/`` trains with a tiny budget and prints its held-out success rate."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

REPORT = re.compile(r"^held-out success rate: (\d\.\d{3}) over (\d+) episodes \(seeds 0\.\.(\d+)\)$")


def _rate(stdout: str, n: int) -> float:
    last = stdout.strip().splitlines()[-1]
    m = REPORT.match(last)
    assert m, f"last line is not the report: {last!r}"
    assert int(m.group(2)) == n and int(m.group(3)) == n - 1
    rate = float(m.group(1))
    assert 0.0 <= rate <= 1.0
    return rate


def _example(run_script, name: str, *args: str, **kw) -> str:
    return run_script([str(ROOT / "examples" / name), *args], **kw)


@pytest.mark.parametrize("mode", ["sync", "async", "vector_entry_point"])
def test_cleanrl_ppo(run_script, mode):
    out = _example(
        run_script, "cleanrl_ppo.py", "--total-steps", "256", "--num-envs", "2", "--num-steps", "64",
        "--vectorization-mode", mode, "--eval-episodes", "3",
    )  # fmt: skip
    assert out.count("env steps") == 2  # 256 steps = 2 updates of 2 envs x 64 steps
    _rate(out, 3)


def test_cleanrl_ppo_refuses_an_id_without_discrete_actions(run_script):
    err = _example(run_script, "cleanrl_ppo.py", "--env", "StressBot-OneRobot-Box-v0", fails=True)
    assert "no Discrete action space" in err


def test_torchrl_ppo(run_script):
    out = _example(
        run_script,
        "torchrl_ppo.py",
        "--total-steps",
        "256",
        "--frames-per-batch",
        "128",
        "--eval-episodes",
        "3",
    )
    assert out.count("env steps") == 2
    _rate(out, 3)


def test_rllib_ppo_with_a_remote_env_runner(run_script):
    # the example starts ray.init(num_cpus=2) itself and shuts it down
    out = _example(
        run_script, "rllib_ppo.py", "--total-steps", "200", "--batch", "200", "--num-env-runners", "1",
        "--num-cpus", "2", "--eval-episodes", "3",
    )  # fmt: skip
    assert "env steps" in out
    _rate(out, 3)
