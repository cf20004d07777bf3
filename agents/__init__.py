"""Agents for stressbot-gym: policies only (the paper's planners as scripted policies, and RL agents).

Every agent implements :class:`agents.base.Policy`; the scripted planners share
:class:`agents.scripted.ScriptedPolicy`.  The maths they plan with (NC solver, swept checker) lives
in :mod:`stressbot_gym.planning`, the independent checker in :mod:`stressbot_gym.verification`.
The policies are imported on first use (``from agents import NCCAPolicy``), so that
``import agents`` stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

from agents.base import Policy

_LAZY = {
    "NCCAPolicy": "agents.ncca",
    "OpenLoopNCPolicy": "agents.open_loop",
    "ReplanningNCPolicy": "agents.open_loop",
    "PurelyOpenLoopNCPolicy": "agents.open_loop",
    "ScriptedPolicy": "agents.scripted",
    "RandomPolicy": "agents.random_policy",
    "CompositionRRTPolicy": "agents.rrt",
}

__all__ = ["Policy", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
