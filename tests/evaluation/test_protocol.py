"""evaluate.py --protocol: the statistics against hand-computed values, the seeds' disjointness from every
seed training uses, normalization (and its degenerate case), a tiny end-to-end run and bad input."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy.stats import trim_mean
from tiny_model import make_seed_group

import evaluate
import train
from stressbot_gym.evaluation import comparison
from stressbot_gym.evaluation import protocol as pr
from stressbot_gym.evaluation.stats import iqm, stratified_bootstrap_interval
from stressbot_gym.integrations.common import TRAIN_SEED
from stressbot_gym.training.config import EVAL_SEED_BASE, MAX_SEED, TRAIN_SEED_BASE
from stressbot_gym.training.imitation import DEMO_SEED_BASE

TASK = "StressBot-OneRobot-v0"


# --------------------------------------------------------------------------- statistics by hand
def test_iqm_by_hand():
    assert iqm([1, 2, 3, 4]) == 2.5  # cut one at each end: (2 + 3) / 2
    assert iqm([100, 1, 2, 3, 4, 5, 6, 7, 8]) == 5.0  # n = 9: cut 2 each end, mean of 3..7
    assert iqm([[0, 10], [1, 100]]) == 5.5  # runs x tasks pooled: 0 1 10 100 -> (1 + 10) / 2
    assert iqm([7]) == 7.0
    x = np.array([[1, 2, 3, 4], [4, 3, 2, 100], [0, 0, 0, 8]])
    np.testing.assert_array_equal(pr.iqm_rows(x), [2.5, 3.5, 0.0])  # (3 + 4) / 2 in the middle row
    rng = np.random.default_rng(3)
    for n in (5, 8, 13):
        v = rng.normal(size=n)
        assert iqm(v) == pytest.approx(trim_mean(v, 0.25))  # rliable's aggregate_iqm


def test_stratified_bootstrap_keeps_every_task_by_hand():
    # every resample draws runs within a task: task A is all 0, task B all 10, so every mean is 5
    # (a bootstrap over the pooled cells would mix them and spread)
    assert stratified_bootstrap_interval([[0, 10], [0, 10]], np.mean) == (5.0, 5.0)
    # task A runs 0 and 1, task B 10 and 10: resampled means (a + 10) / 2 with a in {0, .5, 1}
    # (probabilities 1/4, 1/2, 1/4): the 2.5 % and 97.5 % percentiles are 5 and 5.5
    agg = pr.run_bootstrap([[0, 10], [1, 10]])
    assert agg.mean == (5.25, 5.0, 5.5)
    assert agg.per_task == [(0.5, 0.0, 1.0), (10.0, 10.0, 10.0)]
    assert agg.iqm[0] == pytest.approx(iqm([0, 1, 10, 10])) and agg.interval_over == "training runs (2)"
    # the same draws as stats.stratified_bootstrap_interval (which loops), vectorized
    x = np.array([[0, 3, 9, 1], [1, 5, 9, 2], [2, 4, 8, 7]], dtype=float)
    fast = pr.run_bootstrap(x, samples=300, seed=4)
    assert fast.iqm[1:] == pytest.approx(stratified_bootstrap_interval(x, iqm, samples=300, seed=4))
    assert fast.mean[1:] == pytest.approx(stratified_bootstrap_interval(x, np.mean, samples=300, seed=4))
    np.random.seed(1)  # noqa: NPY002  (no global RNG: the same scores, the same interval)
    first = pr.run_bootstrap([[0, 3, 9], [1, 5, 9], [2, 4, 8]])
    np.random.seed(2)  # noqa: NPY002
    assert pr.run_bootstrap([[0, 3, 9], [1, 5, 9], [2, 4, 8]]) == first


def test_episode_bootstrap_by_hand():
    # task 1 solved every time, task 2 never: 100 and 0 in every resample, mean 50 exactly
    agg = pr.episode_bootstrap([np.ones(4), np.zeros(3)], [(0.0, 1.0), (0.0, 1.0)])
    assert agg.per_task == [(100.0, 100.0, 100.0), (0.0, 0.0, 0.0)]
    assert agg.mean == (50.0, 50.0, 50.0) and agg.iqm == (50.0, 50.0, 50.0)
    # one task of episodes 0, 1: resampled means 0, .5, 1 (1/4, 1/2, 1/4) -> 95 % interval [0, 100]
    one = pr.episode_bootstrap([np.array([0.0, 1.0])], [(0.0, 1.0)])
    assert one.per_task == [(50.0, 0.0, 100.0)] and one.interval_over == "episodes (1 run)"
    # normalized against the references: raw 0.5 between random 0.2 and NC-CA 0.8 is 50
    assert pr.episode_bootstrap([np.array([0.5])], [(0.2, 0.8)]).mean[0] == pytest.approx(50.0)
    with pytest.raises(ValueError, match="one reference per task"):
        pr.episode_bootstrap([np.ones(2)], [])


# --------------------------------------------------------------------------- metric and normalization
def test_a_success_with_a_collision_is_no_success():
    row = {"success": True, "collisions": 0, "error": ""}
    assert pr.episode_score(row) == 1.0
    assert pr.episode_score({**row, "collisions": 1}) == 0.0
    assert pr.episode_score({**row, "success": False}) == 0.0
    assert pr.episode_score({**row, "error": "RuntimeError: boom"}) == 0.0


def test_normalization_and_the_degenerate_case():
    assert pr.normalize(0.13, 0.13, 1.0) == 0.0 and pr.normalize(1.0, 0.13, 1.0) == 100.0
    assert pr.normalize(1.0, 0.0, 0.5) == 200.0  # beating NC-CA is above 100
    np.testing.assert_allclose(pr.normalize(np.array([0.0, 0.25]), 0.0, 0.5), [0.0, 50.0])
    for random_score, ncca in ((0.4, 0.4), (1.0, 1.0), (0.0, 0.0), (0.6, 0.3)):
        assert pr.is_degenerate(random_score, ncca)
        with pytest.raises(pr.DegenerateTaskError, match="not above random's"):
            pr.normalize(0.5, random_score, ncca)
    # a degenerate task keeps its raw score but no normalized one, and is left out of the aggregates
    row = {"policy": "p", "collisions": 0, "error": "", "travel": 1.0, "steps": 3, "timed_out": False,
           "wall_time_s": 0.5, "policy_time_s": 0.0, "planning_time_s": 0.0}  # fmt: skip
    rows = [{**row, "episode": k, "success": k < 2} for k in range(4)]
    plan = {"A": [("p", "p", "any")], "B": [("p", "p", "any")]}
    refs = {"A": {"random": 0.0, "ncca": 1.0}, "B": {"random": 0.5, "ncca": 0.5}}
    scores, agg = pr.score_run({"A": rows, "B": rows}, plan, {"A": 4, "B": 4}, refs, {})
    assert scores[0]["score"] == 50.0 and np.isnan(scores[1]["score"])
    assert scores[1]["cf_success"] == 0.5
    assert scores[0]["time_s"] == 2.0
    assert agg[0]["tasks"] == 1 and agg[0]["left_out"] == "B (degenerate)" and agg[0]["mean"] == 50.0


# --------------------------------------------------------------------------- seeds
def test_protocol_seeds_are_disjoint_from_every_training_seed():
    lo, hi = pr.SEED_BASE, pr.SEED_BASE + pr.SEED_SPAN
    for task, n in pr.TASKS.items():
        seeds = pr.protocol_seeds(task)
        assert len(seeds) == n and seeds[0] == lo and seeds[-1] < hi
        assert task in gym.registry
    # train.py's training envs: TRAIN_SEED_BASE + 10_000 s + 100 r + k for any model seed s >= 0
    assert TRAIN_SEED_BASE >= hi and 0 <= MAX_SEED
    # its periodic evaluation (best_model.zip), the demos and DAgger, the examples' training envs
    for base in (EVAL_SEED_BASE, DEMO_SEED_BASE, DEMO_SEED_BASE + 50_000_000, TRAIN_SEED):
        assert base >= hi
    # held-out evaluations (evaluate.py's and ladder.py's default seeds 0.., train.py --seeds) stay below
    assert comparison.DEFAULT_SEED + comparison.DEFAULT_EPISODES <= lo


def test_held_out_episodes_stop_below_the_protocol(tmp_path, capsys):
    args = [
        "--env",
        TASK,
        "--seeds",
        "0",
        "--heldout-episodes",
        str(pr.SEED_BASE + 1),
        "--out",
        str(tmp_path / "r"),
    ]
    assert train.main(args) == 2
    assert f"--heldout-episodes must be in 0..{pr.SEED_BASE}" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


# --------------------------------------------------------------------------- end to end
def _refs(path: Path, random_score: float = 0.13, ncca: float = 1.0, episodes: int | None = None) -> Path:
    entry = {"first_seed": pr.SEED_BASE, "episodes": episodes or pr.TASKS[TASK], "random": random_score,
             "ncca": ncca}  # fmt: skip
    path.write_text(json.dumps({"protocol": pr.PROTOCOL, "tasks": {TASK: entry}}))
    return path


def _models(folder: Path) -> list[str]:
    """Two tiny OneRobot models alike but for the training seed (one seed group)."""
    return [str(p) for p in make_seed_group(folder)[1]]


def _lines(path: Path) -> int:
    return len(path.read_text().splitlines())


@pytest.mark.slow
def test_tiny_protocol_run_end_to_end_and_resumed(tmp_path, capsys):
    refs, out = _refs(tmp_path / "refs.json"), tmp_path / "run"
    models = _models(tmp_path / "m")
    base = ["--protocol", "--env", TASK, "--references", str(refs), "--no-progress", "--out", str(out)]
    assert evaluate.main([*base, "--episodes", "2", "--policies", "ncca", "random", *models]) == 0
    text = capsys.readouterr().out
    assert "the first 2 episodes of each (a partial run" in text
    assert "training runs (2)" in text and "episodes (1 run)" in text and "IQM [95% CI]" in text
    scores = {r["policy"]: r for r in csv.DictReader((out / "scores.csv").open())}
    assert float(scores["ncca"]["score"]) == 100.0 and scores["ncca"]["episodes"] == "2"
    group = next(k for k in scores if k.startswith("ppo on"))
    assert scores[group]["runs"] == "2" and scores[group]["fit"] == "own"
    agg = {r["policy"]: r for r in json.loads((out / "scores.json").read_text())["aggregates"]}
    assert agg["ncca"]["iqm"] == 100.0 and agg["ncca"]["tasks"] == 1
    assert "| ncca | 100.0" in (out / "leaderboard.md").read_text()
    log = out / TASK / "episodes.jsonl"
    assert _lines(log) == 8
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    assert sorted({r["seed"] for r in rows}) == [pr.SEED_BASE, pr.SEED_BASE + 1]
    # the same command again plays nothing; one more episode plays only that one; --resume as well
    assert evaluate.main([*base, "--episodes", "2", "--policies", "ncca", "random", *models]) == 0
    assert _lines(log) == 8
    assert evaluate.main([*base, "--episodes", "3", "--policies", "ncca", "random"]) == 0
    assert _lines(log) == 10
    capsys.readouterr()
    assert (
        evaluate.main(["--protocol", "--resume", str(out), "--references", str(refs), "--no-progress"]) == 0
    )
    assert _lines(log) == 10 and "ncca" in capsys.readouterr().out
    # a model named on the command line that plays none of the tasks is refused, nothing written
    other = ["--protocol", "--env", "StressBot-TwoRobots-v0", "--references", str(refs)]
    assert evaluate.main([*other, "--out", str(tmp_path / "o"), "--policies", models[0]]) == 2
    assert "plays none of the tasks (StressBot-TwoRobots-v0)" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_write_references_then_score(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(pr, "TASKS", {TASK: 4})
    refs, out = tmp_path / "refs.json", tmp_path / "run"
    args = [
        "--write-references",
        "--env",
        TASK,
        "--references",
        str(refs),
        "--out",
        str(out),
        "--no-progress",
    ]
    assert evaluate.main(args) == 0
    data = json.loads(refs.read_text())
    entry = data["tasks"][TASK]
    assert data["protocol"] == pr.PROTOCOL and entry["episodes"] == 4 and entry["first_seed"] == pr.SEED_BASE
    assert (
        entry["ncca"] == 1.0
        and 0.0 <= entry["random"] <= 1.0
        and entry["command"].startswith("python evaluate.py")
    )
    assert "references of 1 task(s)" in capsys.readouterr().out
    # the protocol run in the same folder reuses the reference episodes and adds mpc's
    assert evaluate.main(["--protocol", "--references", str(refs), "--out", str(out), "--no-progress",
                          "--policies", "ncca", "random", "mpc"]) == 0  # fmt: skip
    assert _lines(out / TASK / "episodes.jsonl") == 12
    assert pr.load_references(refs)[TASK]["ncca"] == 1.0


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--env", "StressBot-Random14-v0"], "is not a protocol task"),
        (["--env", "StressBot-OneRobot-v1"], "did you mean 'StressBot-OneRobot-v0'"),
        (["--seed", "3"], "does not take --seed (the protocol fixes the seeds)"),
        (["--max-steps", "5"], "does not take --max-steps"),
        (["--episodes", "0"], "--episodes must be >= 1, got 0"),
        (["--policies", "ncc"], "unknown policy 'ncc' (did you mean 'ncca'?)"),
        (["--policies", "models/none.zip"], "does not exist"),
        (["--policies", "ncca", "random", "ncca"], "policy 'ncca' is listed twice"),
        (["--ray-address", "auto"], "--ray-address needs --backend ray"),
        (["--write-references", "--policies", "mpc"], "drop --policies"),
        (["--write-references", "--episodes", "3"], "drop --episodes"),
        (["--resume", "nowhere", "--env", TASK], "drop --policies, --env"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, extra, message):
    refs, out = _refs(tmp_path / "refs.json"), tmp_path / "run"
    before = refs.read_text()
    args = ["--protocol", "--references", str(refs), "--out", str(out), "--no-progress", "--env", TASK]
    if "--env" in extra or "--resume" in extra:
        args = args[:-2]
    if "--resume" in extra:
        args = [a for a in args if a not in ("--out", str(out))]
    assert evaluate.main([*args, *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("evaluate.py: error: ") and message in err and err.count("\n") == 1
    assert not out.exists() and refs.read_text() == before


@pytest.mark.parametrize(
    ("refs", "message"),
    [
        (None, "no protocol references at"),
        (
            {"random": 0.1, "ncca": 1.0, "episodes": 7},
            "were measured on {'first_seed': 90000, 'episodes': 7}",
        ),
        ({"random": 2.0, "ncca": 1.0}, "is 2.0, not a score in 0..1"),
        ({"protocol": "other-v9"}, "holds references of 'other-v9'"),
    ],
)
def test_missing_or_stale_references_refuse(tmp_path, capsys, refs, message):
    path, out = tmp_path / "refs.json", tmp_path / "run"
    if refs is not None and "protocol" in refs:
        path.write_text(json.dumps(refs))
    elif refs is not None:
        entry = {"first_seed": pr.SEED_BASE, "episodes": pr.TASKS[TASK], **refs}
        path.write_text(json.dumps({"protocol": pr.PROTOCOL, "tasks": {TASK: entry}}))
    args = ["--protocol", "--env", TASK, "--references", str(path), "--out", str(out), "--policies", "random"]
    assert evaluate.main(args) == 2
    assert message in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("entry", ["scores.csv", "notes", "link"])
def test_a_folder_of_the_users_is_refused_and_untouched(tmp_path, capsys, entry):
    # A run writes scores.csv, leaderboard.md, ... beside its task folders: never into a user's folder.
    out = tmp_path / "mine"
    out.mkdir()
    if entry == "link":
        (tmp_path / "elsewhere").mkdir()
        (out / TASK).symlink_to(tmp_path / "elsewhere")  # a task's name, but a link
    elif entry == "notes":
        (out / entry).mkdir()
    else:
        (out / entry).write_text("mine\n")
    before = sorted(p.name for p in out.iterdir())
    args = ["--protocol", "--env", TASK, "--references", str(_refs(tmp_path / "r.json")), "--out", str(out)]
    assert evaluate.main([*args, "--policies", "random"]) == 2
    assert "not a protocol run's" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == before
    assert entry != "scores.csv" or (out / entry).read_text() == "mine\n"


def test_references_flag_goes_with_the_protocol(tmp_path, capsys):
    assert evaluate.main(["--references", str(tmp_path / "r.json"), "--out", str(tmp_path / "o")]) == 2
    assert "--references goes with --protocol" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_corrupt_model_file_is_named(tmp_path, capsys):
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    args = ["--protocol", "--env", TASK, "--references", str(_refs(tmp_path / "r.json"))]
    assert evaluate.main([*args, "--out", str(tmp_path / "o"), "--policies", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"evaluate.py: error: model file {str(bad)!r}") and not (tmp_path / "o").exists()
