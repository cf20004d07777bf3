"""Batched simulation of many swarms at once (no gymnasium): state arrays and compiled contacts.

:class:`~stressbot_gym.batched.core.BatchedSwarms` steps ``N`` swarms of one scenario together;
:mod:`stressbot_gym.batched.contact` holds the compiled swept-collision kernel.  The gymnasium face is
:class:`stressbot_gym.envs.vector.StressBotVectorEnv`; :mod:`stressbot_gym.batched.sb3` (SB3's ``VecEnv``) and
:mod:`stressbot_gym.batched.rl` (the RL option stack, batched) import gymnasium and are not imported here.
"""

from stressbot_gym.batched.core import BatchedSwarms, BatchStep

__all__ = ["BatchStep", "BatchedSwarms"]
