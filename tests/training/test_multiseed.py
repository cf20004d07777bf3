"""train.py --seeds (local backend): a run per seed, resumed where it stopped, held-out statistics; refusals.

The Ray backend of --seeds (same models as --seed S) is tested in tests/test_ray.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import train
from stressbot_gym.training import multiseed
from stressbot_gym.training.config import EVAL_SEED_BASE, TRAIN_SEED_BASE

ENV = "StressBot-OneRobot-v0"
RUN = "ppo_StressBot-OneRobot-Discrete-v0"
TINY = [
    *("--env", ENV, "--n-envs", "1", "--eval-freq", "128", "--eval-episodes", "2"),
    *("--checkpoint-freq", "128", "--hyperparams", "n_steps:64", "batch_size:32", "n_epochs:1"),
    *("--no-progress", "--heldout-episodes", "2"),
]


def _summary(out: Path) -> dict:
    return json.loads((out / f"{RUN}_seeds" / "seeds_summary.json").read_text())


def test_seeds_train_then_resume_then_skip(tmp_path, capsys):
    out = tmp_path / "runs"
    assert train.main([*TINY, "-n", "128", "--seeds", "3", "--out", str(out)]) == 0
    first = _summary(out)
    assert [(r["seed"], r["status"], r["num_timesteps"]) for r in first["per_seed"]] == [(3, "trained", 128)]
    assert (out / f"{RUN}_s3" / "model.zip").is_file()
    # the held-out sweep is an evaluate.py folder on seeds 0..1, away from the trainer's seeds
    ev = json.loads((out / f"{RUN}_seeds" / "heldout_s3" / "config.json").read_text())
    assert (ev["seed"], ev["episodes"]) == (0, 2) and ev["episodes"] <= TRAIN_SEED_BASE < EVAL_SEED_BASE
    # a longer budget continues the seed from its checkpoint (as after an interruption) ...
    assert train.main([*TINY, "-n", "256", "--seeds", "3", "--out", str(out)]) == 0
    again = _summary(out)["per_seed"][0]
    assert (again["status"], again["num_timesteps"]) == ("resumed", 256)
    # ... and a finished seed is only re-summarised
    assert train.main([*TINY, "-n", "256", "--seeds", "3", "--out", str(out)]) == 0
    assert _summary(out)["per_seed"][0]["status"] == "done"
    text = capsys.readouterr().out
    assert "IQM" in text and "95% stratified-bootstrap CI" in text and "95% t-CI" in text
    # another run in the same folder is refused, not mixed in
    rc = train.main([*TINY, "-n", "256", "--seeds", "3", "--out", str(out), "--n-bins", "5"])
    assert rc == 2 and "holds another run (its n_bins differ" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seeds", "0", "--seed", "1"], "drop --seed"),
        (["--seeds", "0", "--resume"], "drop --resume"),
        (["--seeds", "0", "0"], "repeats"),
        (["--seeds", "0", "--heldout-episodes", "-1"], "--heldout-episodes must be in"),
        (["--seeds", "0", "--ray-address", "auto"], "needs --backend ray"),
        (["--backend", "ray"], "go(es) with --seeds"),
    ],
)
def test_bad_seed_options_refuse_before_writing(tmp_path, capsys, extra, message):
    out = tmp_path / "runs"
    assert train.main([*TINY, "--out", str(out), *extra]) == 2
    assert message in capsys.readouterr().err and not out.exists()


def test_summary_of_seed_results():
    results = [{"seed": s, "status": "trained", "num_timesteps": 1, "success_rate": v, "travel_mean": 2.0}
               for s, v in enumerate([0.1, 0.5, 0.6, 0.9])]  # fmt: skip
    agg = {a["metric"]: a for a in multiseed.summarize_seeds(results)}
    assert agg["success_rate"]["n"] == 4 and agg["success_rate"]["iqm"] == pytest.approx(0.55)
    assert agg["travel_mean"]["mean_ci_low"] == agg["travel_mean"]["mean_ci_high"] == 2.0
