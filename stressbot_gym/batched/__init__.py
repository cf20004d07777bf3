"""Batched simulation of many swarms at once (no gymnasium): state arrays and compiled contacts.

:class:`~stressbot_gym.batched.core.BatchedSwarms` steps ``N`` swarms of one scenario together with the
compiled swept collision detection of :mod:`stressbot_gym.sim.contact_kernels` and the step stages of
:mod:`stressbot_gym.batched.step_kernels` (which the single env runs on its one swarm).  Its gymnasium
faces live above it: :class:`stressbot_gym.envs.vector.StressBotVectorEnv`, the batched RL option stack
:mod:`stressbot_gym.options.vector` and SB3's ``VecEnv`` in :mod:`stressbot_gym.integrations.sb3`.
"""

from stressbot_gym.batched.core import BatchedSwarms, BatchStep

__all__ = ["BatchStep", "BatchedSwarms"]
