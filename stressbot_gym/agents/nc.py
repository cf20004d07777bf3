"""Re-export of the minimum-effort NC solver, which lives in :mod:`stressbot_gym.planning.nc`.

Kept so that ``from stressbot_gym.agents.nc import solve_min_effort`` (the README's and users' import path)
keeps
working; new code imports :mod:`stressbot_gym.planning`.
"""

from stressbot_gym.planning.nc import NCOptions, NCResult, default_n_steps, random_sequence, solve_min_effort

__all__ = ["NCOptions", "NCResult", "default_n_steps", "random_sequence", "solve_min_effort"]
