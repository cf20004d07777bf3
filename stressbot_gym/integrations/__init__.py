"""Glue between stressbot-gym and RL libraries (RLlib, TorchRL); each imports its library lazily.

* :mod:`stressbot_gym.integrations.rllib` (extra ``.[rllib]``): ``register()`` makes every id
  known to Ray Tune's registry, so remote RLlib env runners can build it;
* :mod:`stressbot_gym.integrations.torchrl` (extra ``.[torchrl]``): ``make_env()``, a TorchRL
  ``GymEnv`` with the env's info keys read into the tensordict;
* :mod:`stressbot_gym.integrations.common`: what the ``examples/`` share (the held-out evaluation,
  the seeds, the "install the extra" error).

CleanRL-style PPO and rl-zoo3 need no glue: see ``examples/cleanrl_ppo.py`` and ``docs/integrations.md``.
"""
