"""The small model file the model-file tests craft their inputs from (shared by their ``tiny`` fixture)."""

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
