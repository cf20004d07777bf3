"""The simulator core: group allocation, dynamics, collision geometry, PFSMs.

Nothing under ``stressbot_gym.sim`` imports gymnasium; the environment in
:mod:`stressbot_gym.envs` composes these modules.
"""

from stressbot_gym.sim.dynamics import rollout, step, travel
from stressbot_gym.sim.groups import group_matrix, min_groups

__all__ = ["group_matrix", "min_groups", "rollout", "step", "travel"]
