"""benchmarks/ladder.py on a tiny run: the table, the CSV, learning curves, resume, scores for run.sh."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import gymnasium as gym
import pytest

from benchmarks import ladder
from stressbot_gym.agents import registry
from stressbot_gym.model_files import save_model

pytest.importorskip("sb3_contrib")

ONE = "StressBot-OneRobot-v0"
EGO = "StressBot-OneRobot-EgoSafe-v0"


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _fake_run(runs: Path, seed: int) -> Path:
    """A train.py-like run folder: an (untrained) MaskablePPO model.zip (final) and an evaluations.csv."""
    from sb3_contrib import MaskablePPO

    d = runs / f"maskable_ppo_{EGO}_s{seed}"
    model = MaskablePPO("MlpPolicy", gym.make(EGO), seed=seed)
    meta = {"algo": "maskable_ppo", "env_id": ONE, "train_env_id": EGO, "adapter": "discrete", "n_bins": 7}
    save_model(model, d / "model.zip", meta)
    (d / "evaluations.csv").write_text("step,success_rate,mean_reward,mean_length,train_time_s\n"
                                       "256,0.0,-1.0,50.0,1.0\n512,0.5,2.0,30.0,2.0\n")  # fmt: skip
    return d


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("ladder")
    runs, models = root / "runs", root / "models"
    for seed in (0, 1, 2):
        _fake_run(runs, seed)
    models.mkdir()
    shutil.copy(runs / f"maskable_ppo_{EGO}_s0" / "model.zip", models / f"maskable_ppo_{EGO}.zip")
    return {"root": root, "runs": runs, "models": models, "out": root / "out", "scores": root / "scores.json"}


def _main(tiny, monkeypatch, *extra: str) -> int:
    monkeypatch.setattr(registry, "MODELS_DIR", tiny["models"])
    # the generalist of the tiny models folder (none unless a test puts one there)
    monkeypatch.setattr(registry, "GENERALIST_MODEL", tiny["models"] / "maskable_ppo_generalist.zip")
    argv = [
        "--rungs",
        ONE,
        "--episodes",
        "3",
        "--baselines",
        "ncca",
        "random",
        "--runs-dir",
        str(tiny["runs"]),
    ]
    argv += ["--out", str(tiny["out"]), "--scores", str(tiny["scores"]), "--no-progress", *extra]
    return ladder.main(argv)


def test_tiny_ladder_run(tiny, monkeypatch, capsys):
    # a score of a model no longer shipped beside it is dropped when the file is rewritten
    tiny["scores"].write_text(json.dumps({"maskable_ppo_gone-v0.zip": {"env_id": ONE, "success_rate": 1.0}}))
    assert _main(tiny, monkeypatch, "--seeds", "0", "1") == 0
    printed = capsys.readouterr().out
    assert "| rung | policy | episodes | success |" in printed
    rows = _rows(tiny["out"] / "ladder.csv")
    assert [r["kind"] for r in rows] == ["baseline", "baseline", "shipped", "seeds"]
    assert [r["policy"] for r in rows[:2]] == ["NC-CA", "random"]
    assert rows[0]["travel_ratio"] == "1.0" and float(rows[0]["success"]) == 1.0
    seeds = rows[3]
    assert seeds["seeds"] == "0 1" and seeds["episodes"] == "3"  # --seeds chose two of the three runs
    assert float(seeds["collisions"]) == 0.0  # EgoSafe models act through the clip and mask
    assert 0.0 <= float(seeds["success_iqm"]) <= 1.0 and rows[0]["success_iqm"] == ""  # seeds rows only
    png = (tiny["out"] / ONE / "learning_curves.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    episodes = (tiny["out"] / ONE / "episodes.jsonl").read_text().splitlines()
    # ncca, random, the shipped model and the two seed models, 3 episodes each
    assert len(episodes) == 5 * 3
    scores = json.loads(tiny["scores"].read_text())
    assert list(scores) == [f"maskable_ppo_{EGO}.zip"]
    entry = scores[f"maskable_ppo_{EGO}.zip"]
    assert entry["env_id"] == ONE and entry["episodes"] == 3 and len(entry["sha256"]) == 64


def test_a_second_run_plays_nothing_again_and_more_seeds_only_add(tiny, monkeypatch, capsys):
    log = tiny["out"] / ONE / "episodes.jsonl"
    before = log.read_text()
    assert _main(tiny, monkeypatch, "--seeds", "0", "1") == 0
    assert log.read_text() == before
    assert _main(tiny, monkeypatch) == 0  # every seed: only seed 2's episodes are new
    after = log.read_text().splitlines()
    assert after[: len(before.splitlines())] == before.splitlines() and len(after) == 6 * 3
    assert _rows(tiny["out"] / "ladder.csv")[3]["seeds"] == "0 1 2"


def test_hardest_shipped_reads_the_scores_of_the_same_file(tiny, monkeypatch, capsys):
    monkeypatch.setattr(registry, "MODELS_DIR", tiny["models"])
    scores = tiny["root"] / "hard.json"
    name = f"maskable_ppo_{EGO}.zip"
    entry = {"env_id": ONE, "success_rate": 0.9, "sha256": ladder.sha256(tiny["models"] / name)}
    scores.write_text(json.dumps({name: entry}))
    assert ladder.hardest_shipped(scores) == ONE
    assert ladder.main(["--hardest-shipped", "--scores", str(scores)]) == 0
    assert capsys.readouterr().out.strip() == ONE
    scores.write_text(json.dumps({name: {**entry, "success_rate": 0.79}}))
    assert ladder.hardest_shipped(scores) is None
    scores.write_text(json.dumps({name: {**entry, "sha256": "0" * 64}}))  # another file's score
    assert ladder.hardest_shipped(scores) is None
    assert ladder.main(["--hardest-shipped", "--scores", str(scores)]) == 1


def test_unknown_rung_is_one_error(capsys, tmp_path):
    assert ladder.main(["--rungs", "StressBot-Nope-v0", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ladder.py: error: unknown rung") and err.count("\n") == 1
    assert ladder.rungs_of(["paper", "ladder"])[:2] == ["StressBot-OneRobot-v0", "StressBot-TwoRobots-v0"]
    assert ladder.rungs_of(["paper"]) == ladder.FAMILIES["paper"] and len(ladder.FAMILIES["paper"]) == 4
    assert len(ladder.FAMILIES["ladder"]) == 5  # the default leaves the 14- and 30-robot rungs out
    assert ladder.rungs_of(["large"]) == ["StressBot-Random14Easy-v0", "StressBot-Random30Easy-v0"]


def test_the_generalist_plays_the_rung_and_is_scored_per_rung(tiny, monkeypatch, capsys):
    from sb3_contrib import MaskablePPO

    from stressbot_gym.networks import GeneralistPolicy

    mix = "StressBot-SmallSwarms-Generalist-v0"
    model = MaskablePPO(GeneralistPolicy, gym.make(mix), seed=0, policy_kwargs={"embed_dim": 8})
    meta = {
        "algo": "maskable_ppo",
        "env_id": "StressBot-Random5Easy-v0",
        "train_env_id": mix,
        "adapter": "discrete",
    }
    general = tiny["models"] / "maskable_ppo_generalist.zip"
    save_model(model, general, {**meta, "n_bins": 7})
    out, scores = tiny["root"] / "gen_out", tiny["root"] / "gen_scores.json"
    try:
        argv = ["--out", str(out), "--scores", str(scores), "--seeds", "0"]
        monkeypatch.setattr(registry, "MODELS_DIR", tiny["models"])
        monkeypatch.setattr(registry, "GENERALIST_MODEL", general)
        base = ["--rungs", ONE, "--episodes", "3", "--baselines", "random", "--runs-dir", str(tiny["runs"])]
        assert ladder.main([*base, *argv, "--no-progress"]) == 0
    finally:
        general.unlink()
    rows = _rows(out / "ladder.csv")
    assert [r["kind"] for r in rows] == ["baseline", "shipped", "generalist", "seeds"]
    assert (
        rows[2]["policy"] == "maskable_ppo_generalist.zip (shipped generalist)" and rows[2]["episodes"] == "3"
    )
    entry = json.loads(scores.read_text())["maskable_ppo_generalist.zip"]
    assert list(entry["rungs"]) == [ONE] and entry["rungs"][ONE]["episodes"] == 3
    assert entry["sha256"] == entry["rungs"][ONE]["sha256"]
