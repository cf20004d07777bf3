"""Moved to :mod:`stressbot_gym.options.wrappers` (the RL option wrappers); this path re-exports them.

:class:`~stressbot_gym.options.rl_options.RLOptions` and the option values live in
:mod:`stressbot_gym.options.rl_options`.
"""

from stressbot_gym.options.rl_options import ACTION_FORMS, DEFAULT_N_PHI, OBSERVATIONS, RLOptions
from stressbot_gym.options.wrappers import (
    CollisionAwareAction,
    CollisionFreeMask,
    EgocentricObservation,
    RewardOptions,
    StructuredAction,
    group_free_inputs,
    make_rl_env,
    wrap_rl_env,
)

__all__ = [
    "ACTION_FORMS",
    "DEFAULT_N_PHI",
    "OBSERVATIONS",
    "CollisionAwareAction",
    "CollisionFreeMask",
    "EgocentricObservation",
    "RLOptions",
    "RewardOptions",
    "StructuredAction",
    "group_free_inputs",
    "make_rl_env",
    "wrap_rl_env",
]
