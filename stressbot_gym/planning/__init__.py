"""Planning maths of the paper's planners, below the policies and above the simulator.

* :mod:`stressbot_gym.planning.nc`: the minimum-effort NC solver (paper eq. 8,
  :func:`~stressbot_gym.planning.nc.solve_min_effort`), with its numerics in ``_nc_core``, the
  optional CasADi/IPOPT back end in ``_nc_casadi`` and the BLAS thread cap in ``_nc_threads``.
* :mod:`stressbot_gym.planning.plan`: one NC call from a state, the re-rolled :class:`NCPlan`, and
  plan-state tests shared by the NC planners.
* :mod:`stressbot_gym.planning.collisions`: :class:`SweepChecker`, collision prediction for planned
  steps with the environment's own swept geometry.
* :mod:`stressbot_gym.planning.estimation`: :class:`RobotEstimator`, online turning-radius
  estimates and misfire detection from observed motion (for closed-loop planners such as ``mpc``).

Imports run downward only: this package uses :mod:`stressbot_gym.sim` and never imports gymnasium,
the environment or :mod:`stressbot_gym.agents` (the policies built on it).
"""

from stressbot_gym.planning.collisions import SweepChecker
from stressbot_gym.planning.estimation import RobotEstimator
from stressbot_gym.planning.nc import NCOptions, NCResult, default_n_steps, random_sequence, solve_min_effort
from stressbot_gym.planning.plan import NCPlan, at_goals, call_nc, state_matches

__all__ = [
    "NCOptions",
    "NCPlan",
    "NCResult",
    "RobotEstimator",
    "SweepChecker",
    "at_goals",
    "call_nc",
    "default_n_steps",
    "random_sequence",
    "solve_min_effort",
    "state_matches",
]
