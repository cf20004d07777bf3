"""Gymnasium environments of stressbot-gym."""

from stressbot_gym.envs.stressbot import StressBotEnv

__all__ = ["StressBotEnv"]
