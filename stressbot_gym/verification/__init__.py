"""Independent verification of planned episodes, kept apart from the simulator it checks.

:func:`~stressbot_gym.verification.replay.replay` re-simulates eq. (2) with numpy only and certifies
collision-freedom of the continuous motion by sub-stepping and a Lipschitz bound.  Nothing in this
package imports :mod:`stressbot_gym.sim`, :mod:`stressbot_gym.planning`, :mod:`stressbot_gym.envs`
or gymnasium, so its verdict never trusts the code under test.
"""

from stressbot_gym.verification.replay import ReplayCollision, ReplayResult, replay

__all__ = ["ReplayCollision", "ReplayResult", "replay"]
