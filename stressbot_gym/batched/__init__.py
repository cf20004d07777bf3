"""Batched simulation of many swarms at once (no gymnasium): state arrays and compiled contacts.

:class:`~stressbot_gym.batched.core.BatchedSwarms` steps ``N`` swarms of one scenario together with the
compiled swept collision detection of :mod:`stressbot_gym.sim.contact_kernels` and the step stages of
:mod:`stressbot_gym.batched.step_kernels` (which the single env runs on its one swarm).  The gymnasium face is
:class:`stressbot_gym.envs.vector.StressBotVectorEnv`; :mod:`stressbot_gym.batched.sb3` (SB3's ``VecEnv``) and
:mod:`stressbot_gym.batched.rl` (the RL option stack, batched) import gymnasium and are not imported here.
"""

from stressbot_gym.batched.core import BatchedSwarms, BatchStep

__all__ = ["BatchStep", "BatchedSwarms"]
