"""The simulator core: constants, the robot model, group allocation, dynamics, collision geometry, PFSMs.

:mod:`~stressbot_gym.sim.constants` holds the paper's numbers (``u_max``, ``r``, footprint) once;
:class:`~stressbot_gym.sim.robot.RobotModel` is the robots as one value, which the scenario builds
and the planners read.

Nothing under ``stressbot_gym.sim`` imports gymnasium; the environment in
:mod:`stressbot_gym.envs` composes these modules.
"""

from stressbot_gym.sim.dynamics import rollout, step, travel
from stressbot_gym.sim.groups import group_matrix, min_groups

__all__ = ["group_matrix", "min_groups", "rollout", "step", "travel"]
