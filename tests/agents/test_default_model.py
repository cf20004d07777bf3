"""``default-model`` resolves to the shipped model of the evaluated env, in a documented order."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest

import evaluate
from stressbot_gym.agents import registry
from stressbot_gym.model_files import save_model

THREE = "StressBot-ThreeRobots-v0"


def test_the_default_rung_prefers_its_shipped_maskable_model():
    assert registry.DEFAULT_MODEL.name == "maskable_ppo_StressBot-TwoRobots-EgoSafe-v0.zip"
    assert registry.PPO_MODEL.is_file()  # the plain-PPO reference stays shipped
    assert registry.default_model("StressBot-TwoRobots-v0") == registry.DEFAULT_MODEL
    assert registry.resolve("default-model") == str(registry.DEFAULT_MODEL)  # no env: as before
    assert registry.resolve("default-model", "StressBot-TwoRobots-v0") == str(registry.DEFAULT_MODEL)


def test_model_ids_order_rl_options_then_native_then_adapters():
    assert registry.model_ids(THREE) == [
        "StressBot-ThreeRobots-EgoSafe-v0",
        "StressBot-ThreeRobots-LiveSafe-v0",
        "StressBot-ThreeRobots-Live8Safe-v0",
        "StressBot-ThreeRobots-SteerSafe-v0",
        "StressBot-ThreeRobots-PathSafe-v0",
        THREE,
        "StressBot-ThreeRobots-Discrete-v0",
        "StressBot-ThreeRobots-MultiDiscrete-v0",
        "StressBot-ThreeRobots-Box-v0",
    ]
    assert registry.model_ids("StressBot-ThreeRobots-Box-v0") == registry.model_ids(THREE)


def test_preference_order(tmp_path):
    for name in ("dqn_StressBot-ThreeRobots-Discrete-v0", "ppo_StressBot-ThreeRobots-v0"):
        (tmp_path / f"{name}.zip").write_bytes(b"")
    assert registry.default_model(THREE, tmp_path).name == "ppo_StressBot-ThreeRobots-v0.zip"
    (tmp_path / "ppo_StressBot-ThreeRobots-EgoSafe-v0.zip").write_bytes(b"")
    assert registry.default_model(THREE, tmp_path).name == "ppo_StressBot-ThreeRobots-EgoSafe-v0.zip"
    (tmp_path / "maskable_ppo_StressBot-ThreeRobots-EgoSafe-v0.zip").write_bytes(b"")
    assert registry.default_model(THREE, tmp_path).name == "maskable_ppo_StressBot-ThreeRobots-EgoSafe-v0.zip"
    # another rung's model never stands in
    assert registry.default_model("StressBot-TwoRobots-v0", registry.MODELS_DIR) == registry.DEFAULT_MODEL
    with pytest.raises(registry.NoShippedModelError):
        registry.default_model("StressBot-OneRobot-v0", tmp_path)


def test_no_shipped_model_is_one_clear_error_listing_the_shipped_ones(tmp_path, capsys):
    with pytest.raises(registry.NoShippedModelError) as info:
        registry.default_model("StressBot-Paper6-v0")
    msg = str(info.value)
    assert "no shipped model for StressBot-Paper6-v0" in msg and registry.DEFAULT_MODEL.name in msg
    assert "StressBot-Paper6-EgoSafe-v0" in msg
    out = tmp_path / "out"
    argv = ["--env", "StressBot-OneRobot-v0", "--episodes", "1", "--policies", "default-model"]
    assert evaluate.main([*argv, "--out", str(out), "--no-plots", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith("evaluate.py: error: no shipped model for StressBot-OneRobot-v0")
        and err.count("\n") == 1
    )
    assert registry.DEFAULT_MODEL.name in err and not out.exists()


def test_default_policies_skip_a_missing_shipped_model(tmp_path, capsys):
    out = tmp_path / "out"
    argv = [
        "--env",
        "StressBot-OneRobot-v0",
        "--episodes",
        "1",
        "--out",
        str(out),
        "--no-plots",
        "--no-progress",
    ]
    assert evaluate.main(argv) == 0
    err = capsys.readouterr().err
    assert "skipping default-model: no shipped model for StressBot-OneRobot-v0" in err
    labels = [s["policy"] for s in json.loads((out / "summary.json").read_text())["summary"]]
    assert labels == ["ncca", "nc", "random"]


def test_an_rl_option_id_is_not_evaluated_directly(tmp_path, capsys):
    argv = ["--env", "StressBot-ThreeRobots-EgoSafe-v0", "--episodes", "1", "--policies", "random"]
    assert evaluate.main([*argv, "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "RL option id" in err and THREE in err


def test_default_model_evaluates_a_shipped_egosafe_model_on_the_native_env(tmp_path, monkeypatch, capsys):
    sb3_contrib = pytest.importorskip("sb3_contrib")
    model = sb3_contrib.MaskablePPO("MlpPolicy", gym.make("StressBot-ThreeRobots-EgoSafe-v0"), seed=0)
    meta = {"algo": "maskable_ppo", "env_id": THREE, "train_env_id": "StressBot-ThreeRobots-EgoSafe-v0",
            "adapter": "discrete", "n_bins": 7}  # fmt: skip
    models = tmp_path / "models"
    save_model(model, models / "maskable_ppo_StressBot-ThreeRobots-EgoSafe-v0.zip", meta)
    monkeypatch.setattr(registry, "MODELS_DIR", Path(models))
    out = tmp_path / "out"
    argv = ["--env", THREE, "--episodes", "1", "--policies", "default-model", "--out", str(out)]
    assert evaluate.main([*argv, "--no-plots", "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())["summary"]
    assert [s["policy"] for s in summary] == ["maskable_ppo_StressBot-ThreeRobots-EgoSafe-v0"]
    assert summary[0]["collisions_mean"] == 0
