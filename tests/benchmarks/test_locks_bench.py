"""benchmarks/locks.py: the lock test, the summary arithmetic, and a short run of the command."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest

from benchmarks import locks


def test_empty_group_never_locks_and_a_fresh_swarm_is_live():
    three = gym.make("StressBot-ThreeRobots-v0")  # G1 has no member
    three.reset(seed=0)
    assert not locks.locked(three, 0.5)
    five = gym.make("StressBot-Random5Easy-v0")
    five.reset(seed=0)
    assert not locks.locked(five, 0.5)
    assert locks.locked(five, math.inf)  # no group drives an infinite input


def test_summary_arithmetic():
    rows = [
        {"success": True, "collisions": 0, "first_lock": ""},
        {"success": False, "collisions": 2, "first_lock": 7},
        {"success": False, "collisions": 0, "first_lock": ""},
        {"success": True, "collisions": 0, "first_lock": 30},
    ]
    s = locks.summarize(rows)
    assert s["success"] == 0.5 and s["collisions"] == 0.5 and s["locked"] == 0.5
    assert s["failed"] == 2 and s["failed_locked"] == 0.5 and s["first_lock_median"] == 18.5


def test_command_prints_the_table_and_writes_the_csv(tmp_path, capsys):
    out = tmp_path / "locks.csv"
    assert (
        locks.main(
            ["--env", "StressBot-TwoRobots-v0", "--policies", "random", "--episodes", "2", "--csv", str(out)]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "| random |" in text and "episodes 0..1" in text
    assert len(out.read_text().strip().splitlines()) == 3
    with pytest.raises(SystemExit):
        locks.main(["--env", "StressBot-TwoRobots-EgoSafe-v0"])
    with pytest.raises(SystemExit):
        locks.main(["--policies", "no-such-policy"])


def test_lookaheads_play_each_model_behind_each_mask_and_scripted_policies_once(capsys):
    from stressbot_gym.agents import registry

    model = str(registry.DEFAULT_MODEL)  # MaskablePPO on TwoRobots-EgoSafe
    argv = ["--env", "StressBot-TwoRobots-v0", "--episodes", "1", "--policies", model, "random"]
    assert locks.main([*argv, "--lookaheads", "own", "live8"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ") and "%" in line]
    labels = [line.split("|")[1].strip() for line in rows]
    assert labels == [registry.label(model), registry.label(model) + " [live8]", "random"]
    with pytest.raises(SystemExit):
        locks.main([*argv, "--lookaheads", "live3"])
