"""The RL options of a StressBot env: the wrappers, their arithmetic, the egocentric features, the live mask.

* :mod:`stressbot_gym.options.rl_options`: :class:`RLOptions`, the options as one frozen, validated
  value, and the presets of the registered option ids (:data:`RL_PRESETS`);
* :mod:`stressbot_gym.options.wrappers`: the Gymnasium wrappers (:class:`StructuredAction`,
  :class:`EgocentricObservation`, :class:`CollisionAwareAction`, :class:`CollisionFreeMask`,
  :class:`RewardOptions`) and :func:`make_rl_env` / :func:`wrap_rl_env`, which stack them;
* :mod:`stressbot_gym.options.arithmetic`: the structured action's arithmetic, a group's
  collision-free input and the reward terms (no gymnasium);
* :mod:`stressbot_gym.options.features`: the egocentric observation features as pure array functions;
* :mod:`stressbot_gym.options.live`: the live action masks (look-ahead over the collision-free actions).

The batched option env (:mod:`stressbot_gym.options.vector`) builds on these; nothing here imports it.
The names below are importable from this package; the wrappers and the live mask load on first use
(gymnasium's wrappers, the path tables and numba are not needed to make an :class:`RLOptions`, which
the registration of the ids does at ``import stressbot_gym``).
"""

from __future__ import annotations

import importlib
from typing import Any

from stressbot_gym.options.rl_options import (
    EGO_SAFE,
    LIVE8_SAFE,
    LIVE_SAFE,
    PATH_SAFE,
    RL_PRESETS,
    STEER_SAFE,
    RLOptions,
)

_LAZY = {
    "CollisionAwareAction": "stressbot_gym.options.wrappers",
    "CollisionFreeMask": "stressbot_gym.options.wrappers",
    "EgocentricObservation": "stressbot_gym.options.wrappers",
    "RewardOptions": "stressbot_gym.options.wrappers",
    "StructuredAction": "stressbot_gym.options.wrappers",
    "group_free_inputs": "stressbot_gym.options.wrappers",
    "make_rl_env": "stressbot_gym.options.wrappers",
    "wrap_rl_env": "stressbot_gym.options.wrappers",
    "live_masks": "stressbot_gym.options.live",
}

__all__ = [
    "EGO_SAFE",
    "LIVE8_SAFE",
    "LIVE_SAFE",
    "PATH_SAFE",
    "RL_PRESETS",
    "STEER_SAFE",
    "CollisionAwareAction",
    "CollisionFreeMask",
    "EgocentricObservation",
    "RLOptions",
    "RewardOptions",
    "StructuredAction",
    "group_free_inputs",
    "live_masks",
    "make_rl_env",
    "wrap_rl_env",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
