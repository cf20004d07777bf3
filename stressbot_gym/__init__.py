"""stressbot-gym: group-based control of MicroStressBot swarms with one global signal.

Importing the package registers its Gymnasium ids, so
``gymnasium.make("stressbot_gym:StressBot-Paper6-v0")`` works without a prior import.
"""

from stressbot_gym.registration import register_envs, registered_ids
from stressbot_gym.sim.groups import group_matrix, min_groups

__version__ = "0.1.0"  # the one place of the version: pyproject.toml reads it (see CHANGELOG.md)
__all__ = ["__version__", "group_matrix", "min_groups", "register_envs", "registered_ids"]

register_envs()
