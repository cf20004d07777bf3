"""The small model files the evaluation tests use: the one the model-file tests craft their inputs from
(their ``tiny`` fixture) and a seed group of two."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
from stable_baselines3 import PPO

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.model_files import save_model

ENV = "StressBot-OneRobot-v0"
META = {"algo": "ppo", "env_id": ENV, "adapter": "discrete", "n_bins": 7, "env_kwargs": {}}


def make_tiny(path: Path) -> Path:
    """A data-only PPO model file of OneRobot's discrete adapter (untrained) at ``path``."""
    model = PPO("MlpPolicy", gym.make("StressBot-OneRobot-Discrete-v0"), n_steps=32, batch_size=32, seed=0)
    save_model(model, path, META)
    return path


SEEDED_META = {**META, "train_env_id": "StressBot-OneRobot-Discrete-v0"}
"""What ``train.py`` records of an untrained OneRobot PPO model, less the seed."""


def make_seed_group(folder: Path, n_steps: int = 32) -> tuple[PPO, list[Path]]:
    """Two model files alike but for their training seed (0 and 1: one seed group),
    ``folder/s<seed>/model.zip``, and the model they hold."""
    model = PPO(
        "MlpPolicy", gym.make("StressBot-OneRobot-Discrete-v0"), n_steps=n_steps, batch_size=32, seed=0
    )
    paths = []
    for seed in (0, 1):
        paths.append(folder / f"s{seed}" / "model.zip")
        paths[-1].parent.mkdir(parents=True)
        save_model(model, paths[-1], {**SEEDED_META, "seed": seed})
    return model, paths
