"""The action adapters, kept under their first public path; they live in :mod:`stressbot_gym.envs.adapters`.

The RL-option wrappers (observation, action forms, masks, reward options) are in
:mod:`stressbot_gym.options`.
"""

from stressbot_gym.envs.adapters import (
    ADAPTERS,
    DEFAULT_N_BINS,
    BoxAction,
    DiscreteAction,
    MultiDiscreteAction,
    adapter_for_space,
    make_adapted,
    unwrap_adapter,
    wrap,
)

__all__ = [
    "ADAPTERS",
    "DEFAULT_N_BINS",
    "BoxAction",
    "DiscreteAction",
    "MultiDiscreteAction",
    "adapter_for_space",
    "make_adapted",
    "unwrap_adapter",
    "wrap",
]
