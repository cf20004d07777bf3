"""A uniformly random policy: the baseline every planner and learned agent should beat."""

from __future__ import annotations

from typing import Any

from stressbot_gym.agents.scripted import ScriptedPolicy, check_positive
from stressbot_gym.types import FloatArray

__all__ = ["RandomPolicy"]


class RandomPolicy(ScriptedPolicy):
    """Uniformly random native actions: group uniform over the groups, ``u`` uniform in ``[u_low, u_high]``.

    It ignores the state (and collisions), but is a full :class:`stressbot_gym.agents.base.Policy`: it checks
    the observation like every scripted policy, draws only from its own seeded generator, and fills
    ``info`` (``planning_time``, ``n_steps``; ``timed_out`` is always ``False``).

    Args:
        env: a StressBot environment.
        seed: seed of the policy's generator; equal seeds give equal action sequences.
        u_low: smallest input drawn [length units] (default 0).
        u_high: largest input drawn [length units]; default the environment's ``u_max``.
        check_values: see :class:`stressbot_gym.agents.scripted.ScriptedPolicy`.

    Raises:
        ValueError: ``u_low < 0``, ``u_high > u_max`` or ``u_low > u_high``.
    """

    name = "random"

    def __init__(
        self,
        env: Any,
        seed: int | None = None,
        *,
        u_low: float = 0.0,
        u_high: float | None = None,
        check_values: bool = True,
    ) -> None:
        super().__init__(env, seed, check_values=check_values)
        u_max = float(self.robot.u_max)
        hi = u_max if u_high is None else u_high
        check_positive("u_low", u_low, allow_zero=True)
        check_positive("u_high", hi, allow_zero=True)
        if hi > u_max or u_low > hi:
            raise ValueError(f"need 0 <= u_low <= u_high <= u_max = {u_max}, got u_low={u_low}, u_high={hi}")
        self.u_low = float(u_low)
        self.u_high = float(hi)

    def _act(self, positions: FloatArray, headings: FloatArray, goals: FloatArray) -> tuple[int, float]:
        g = int(self.np_random.integers(self.scenario.n_groups))
        u = float(self.np_random.uniform(self.u_low, self.u_high))
        return g, u
