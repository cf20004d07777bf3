"""Agents for stressbot-gym: the paper's planners as scripted policies, and RL agents.

Every agent implements :class:`agents.base.Policy`.
"""

from agents.base import Policy

__all__ = ["Policy"]
