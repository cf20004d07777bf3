"""evaluate.py on several seeds of one algorithm and env: their spread (mean / t, IQM / bootstrap)."""

from __future__ import annotations

import json

from tiny_model import SEEDED_META, make_seed_group

import evaluate
from stressbot_gym.agents.registry import REGISTRY
from stressbot_gym.evaluation import comparison
from stressbot_gym.model_files import save_model

ENV = "StressBot-OneRobot-v0"


def test_models_alike_but_for_the_seed_are_one_group(tmp_path, capsys):
    model, paths = make_seed_group(tmp_path, n_steps=64)
    meta = SEEDED_META
    alone = tmp_path / "other.zip"
    save_model(model, alone, {**meta, "algo": "a2c", "seed": 0})  # another algorithm: no group
    policies = [(str(p), REGISTRY.label(str(p))) for p in [*paths, alone]]
    groups = comparison.seed_groups([*policies, ("nc", "nc")], REGISTRY)
    assert groups == {"ppo on StressBot-OneRobot-Discrete-v0": [policies[0][1], policies[1][1]]}

    out = tmp_path / "run"
    args = ["--env", ENV, "--episodes", "2", "--policies", *map(str, paths), "nc", "--no-plots"]
    args.append("--no-progress")
    assert evaluate.main([*args, "--out", str(out)]) == 0
    assert "across training seeds" in capsys.readouterr().out
    rows = json.loads((out / "summary.json").read_text())["across_seeds"]
    assert [(r["metric"], r["n"]) for r in rows] == [("success_rate", 2), ("travel_mean", 2)]
    summary = {s["policy"]: s for s in json.loads((out / "summary.json").read_text())["summary"]}
    travel = [summary[label]["travel_mean"] for _, label in policies[:2]]
    assert rows[1]["mean"] == sum(travel) / 2
