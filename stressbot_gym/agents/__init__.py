"""Agents for stressbot-gym: policies only (the paper's planners as scripted policies, and RL agents).

Every agent implements :class:`stressbot_gym.agents.base.Policy`; the scripted planners share
:class:`stressbot_gym.agents.scripted.ScriptedPolicy`. The maths they plan with (NC solver, swept
checker) lives in :mod:`stressbot_gym.planning`, the independent checker in
:mod:`stressbot_gym.verification`. The policies are imported on first use
(``from stressbot_gym.agents import NCCAPolicy``), so that importing the package stays light. In a
checkout, ``agents`` (the repository's ``agents/``) is this very package under the layout's shorter name.
"""

from __future__ import annotations

import importlib
from typing import Any

from stressbot_gym.agents.base import Policy

_LAZY = {
    "NCCAPolicy": "stressbot_gym.agents.ncca",
    "OpenLoopNCPolicy": "stressbot_gym.agents.open_loop",
    "ReplanningNCPolicy": "stressbot_gym.agents.open_loop",
    "PurelyOpenLoopNCPolicy": "stressbot_gym.agents.open_loop",
    "ScriptedPolicy": "stressbot_gym.agents.scripted",
    "RandomPolicy": "stressbot_gym.agents.random_policy",
    "CompositionRRTPolicy": "stressbot_gym.agents.rrt",
}

__all__ = ["Policy", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
