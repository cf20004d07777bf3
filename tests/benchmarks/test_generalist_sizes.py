"""benchmarks/generalist_sizes.py on a tiny run: the size axis' tasks, the table, the seed groups, resume."""

from __future__ import annotations

import csv
from pathlib import Path

import gymnasium as gym
import pytest

from benchmarks import generalist_sizes as gs
from stressbot_gym.model_files import save_model

pytest.importorskip("sb3_contrib")

MIX = "StressBot-SmallSwarms-Generalist-v0"


def _model(path: Path, seed: int) -> Path:
    from sb3_contrib import MaskablePPO

    from stressbot_gym.networks import GeneralistPolicy

    model = MaskablePPO(GeneralistPolicy, gym.make(MIX), seed=seed, policy_kwargs={"embed_dim": 8})
    meta = {"algo": "maskable_ppo", "env_id": "StressBot-Random5Easy-v0", "train_env_id": MIX}
    save_model(model, path, {**meta, "adapter": "discrete", "n_bins": 7})
    return path


def test_the_size_axis_is_random5easy_at_its_density():
    known = gs.registered_sizes()
    assert known[5] == ("StressBot-Random5Easy-v0", gym.spec("StressBot-Random5Easy-v0").max_episode_steps)
    env_id, kwargs, limit = gs.size_task(8, known)
    assert env_id == "StressBot-Random5Easy-v0" and kwargs["n_robots"] == 8 and kwargs["n_groups"] == 4
    assert kwargs["arena_size"][0] == pytest.approx(640**0.5)
    assert limit >= known[5][1]  # more robots, no fewer steps
    assert gs.size_task(5, known) == ("StressBot-Random5Easy-v0", {}, None)
    assert gs.step_limit(1, known) == max(50, round(known[5][1] / 5))


def test_tiny_sizes_run(tmp_path, capsys):
    a, b = _model(tmp_path / "a.zip", 0), _model(tmp_path / "b.zip", 1)
    out = tmp_path / "out"
    argv = ["--sizes", "2", "1", "--episodes", "2", "--policies", str(a), str(b), "random"]
    argv += ["--seed-groups", f"tiny={a},{b}", "--out", str(out), "--no-progress"]
    assert gs.main(argv) == 0
    with open(out / "sizes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["n"], r["policy"]) for r in rows] == [(n, p) for n in ("1", "2") for p in ("a", "b", "random")]
    assert all(r["episodes"] == "2" for r in rows)
    with open(out / "sizes_over_seeds.csv", newline="") as f:
        over = list(csv.DictReader(f))
    assert [(r["n"], r["policy"], r["seeds"]) for r in over] == [("1", "tiny", "2"), ("2", "tiny", "2")]
    for r in over:  # two seeds: the IQM cuts nothing, so it is their mean
        assert float(r["success_iqm"]) == float(r["success"])
        assert float(r["time_s"]) > 0
    assert (out / "success_vs_n.png").read_bytes()[:4] == b"\x89PNG"
    printed = capsys.readouterr().out
    assert "| n | policy | episodes | success | collisions | steps | time_s |" in printed.splitlines()
    log = (out / "n2" / "episodes.jsonl").read_text()
    assert gs.main(argv) == 0  # a second run plays nothing again
    assert (out / "n2" / "episodes.jsonl").read_text() == log
    assert gs.main(["--sizes", "0", "--out", str(out)]) == 2
    assert "every size in 1..254" in capsys.readouterr().err
    assert gs.main(["--seed-groups", "x=nope.zip", "--out", str(out)]) == 2
