"""Moved to :mod:`stressbot_gym.options.live` (the live action masks of the RL options); this path
re-exports them."""

from stressbot_gym.options.live import MAX_NODES, live_masks, nominal_successors

__all__ = ["MAX_NODES", "live_masks", "nominal_successors"]
