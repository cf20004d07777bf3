"""``train.py --resume`` keeps the run's saved settings unless one is given (issue 28).

The options a resume may change have no argparse defaults: a plain ``--resume`` used to replace a run's
``--eval-episodes 0 --checkpoint-freq 2048`` by 100 and 50,000 and evaluate. Each setting given that
differs from the saved one is said (``resuming with eval_episodes 1 (was 0)``).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
from pathlib import Path

import pytest

import train
from stressbot_gym.training.config import (
    DEFAULT_CHECKPOINT_FREQ,
    DEFAULT_DEVICE,
    DEFAULT_EVAL_EPISODES,
    DEFAULT_EVAL_FREQ,
    DEFAULT_THREADS,
    RESUME_CHANGEABLE,
    resume_changes,
)
from stressbot_gym.training.runs import read_config
from stressbot_gym.usage import UsageError

ENV = "StressBot-OneRobot-v0"
TINY = ["--env", ENV, "--n-envs", "1", "--no-progress", "--hyperparams", "n_steps:32", "batch_size:32"]
TINY += ["n_epochs:1"]


@pytest.fixture(scope="module")
def quiet_run(tmp_path_factory) -> Path:
    """32 steps trained without evaluations and with rare checkpoints (one, at the end)."""
    run = tmp_path_factory.mktemp("quiet") / "run"
    argv = [*TINY, "-n", "32", "--eval-episodes", "0", "--checkpoint-freq", "2048", "--out", str(run)]
    assert train.main(argv) == 0
    return run


def _config(run: Path) -> dict:
    return json.loads((run / "config.json").read_text())


def _evaluations(run: Path) -> list[dict]:
    if not (run / "evaluations.csv").exists():
        return []
    with open(run / "evaluations.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_a_plain_resume_keeps_the_saved_settings(quiet_run, tmp_path, capsys):
    run = shutil.copytree(quiet_run, tmp_path / "run")
    before = _config(run)
    capsys.readouterr()
    assert train.main(["--resume", str(run), "-n", "64", "--no-progress"]) == 0
    out = capsys.readouterr().out
    after = _config(run)
    assert after["eval_episodes"] == 0 and after["checkpoint_freq"] == 2048 and after["total_steps"] == 64
    assert {k: v for k, v in after.items() if k != "total_steps"} == {
        k: v for k, v in before.items() if k != "total_steps"
    }
    assert _evaluations(run) == [], "no evaluation: eval_episodes stays 0"
    assert "resuming with total_steps 64 (was 32)" in out
    assert "eval_episodes" not in out and "checkpoint_freq" not in out


def test_a_changed_setting_is_said_and_an_unchanged_one_is_not(quiet_run, tmp_path, capsys):
    run = shutil.copytree(quiet_run, tmp_path / "run")
    capsys.readouterr()
    argv = ["--resume", str(run), "--eval-episodes", "1", "--checkpoint-freq", "2048", "--no-progress"]
    assert train.main(argv) == 0
    out = capsys.readouterr().out
    assert "resuming with eval_episodes 1 (was 0)" in out
    assert "checkpoint_freq" not in out and "total_steps" not in out  # given as saved / not given
    assert _config(run)["eval_episodes"] == 1


def test_a_refused_resume_says_no_change_and_writes_nothing(quiet_run, tmp_path, capsys):
    run = shutil.copytree(quiet_run, tmp_path / "run")
    before = (run / "config.json").read_bytes()
    capsys.readouterr()
    assert train.main(["--resume", str(run), "--eval-episodes", "3", "-n", "8", "--no-progress"]) == 2
    captured = capsys.readouterr()
    assert "resuming with" not in captured.out and "below the" in captured.err
    assert (run / "config.json").read_bytes() == before


def test_resume_changes_keeps_what_is_not_given_and_checks_the_saved_file(quiet_run):
    saved = read_config(quiet_run)
    assert resume_changes(saved, **dict.fromkeys(RESUME_CHANGEABLE)) == saved
    assert resume_changes(saved, device="cpu", threads=2).threads == 2
    with pytest.raises(UsageError, match=r"config\.json checkpoint_freq must be >= 1"):
        resume_changes(dataclasses.replace(saved, checkpoint_freq=0))
    with pytest.raises(UsageError, match=r"config\.json vec_env must be one of"):
        resume_changes(dataclasses.replace(saved, vec_env="threads"))
    with pytest.raises(UsageError, match="--eval-freq must be >= 1"):
        resume_changes(saved, eval_freq=0)


def test_a_new_run_gets_the_defaults_and_the_help_shows_them(tmp_path, capsys):
    assert train.main(["--env", ENV, "--out", str(tmp_path / "run"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    for key, value in (
        ("eval_freq", DEFAULT_EVAL_FREQ),
        ("eval_episodes", DEFAULT_EVAL_EPISODES),
        ("checkpoint_freq", DEFAULT_CHECKPOINT_FREQ),
        ("threads", DEFAULT_THREADS),
        ("device", DEFAULT_DEVICE),
    ):
        assert f"'{key}': {value!r}" in out
    text = " ".join(train.build_parser().format_help().split())
    assert f"(default {DEFAULT_EVAL_FREQ})" in text and f"(default {DEFAULT_EVAL_EPISODES})" in text
    assert f"(default {DEFAULT_CHECKPOINT_FREQ})" in text and f"(default {DEFAULT_DEVICE})" in text
    assert "(default: None)" not in text
