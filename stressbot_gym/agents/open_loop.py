"""The minimum-effort NC policies (the paper's "minimum effort" column of Table II).

:class:`ReplanningNCPolicy` (registry name ``nc``) solves the minimum-effort problem (paper eq. 8,
:func:`stressbot_gym.planning.nc.solve_min_effort`) from the start and plays the plan step by step,
ignoring collisions; it is *not* open-loop: whenever the state deviates from the plan's prediction (a
robot halted by a contact in ``"stop"`` mode, noise) it re-plans from the actual state.
:class:`PurelyOpenLoopNCPolicy` (registry name ``nc-open-loop``) is the same with
``replan_on_deviation=False``: one plan, replayed blindly.  Run either on an environment made with
``collision="pass"`` to reproduce the paper's "minimum effort" column of Table II (robots move
through each other and the environment counts the contacts; the two then coincide).
``OpenLoopNCPolicy`` is the old name of :class:`ReplanningNCPolicy`, kept as an alias.  The
scripted-policy base lives in :mod:`stressbot_gym.agents.scripted`; ``ScriptedPolicy`` and ``NCPlan`` are
re-exported here for old imports.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, ClassVar

from stressbot_gym.agents.scripted import NCPolicyBase, ScriptedPolicy
from stressbot_gym.planning.nc import SCALE_FROM_N
from stressbot_gym.planning.nc import SCALE_OPTIONS as NC_SCALE_OPTIONS
from stressbot_gym.planning.plan import NCPlan
from stressbot_gym.types import FloatArray

__all__ = ["NCPlan", "OpenLoopNCPolicy", "PurelyOpenLoopNCPolicy", "ReplanningNCPolicy", "ScriptedPolicy"]


class ReplanningNCPolicy(NCPolicyBase):
    """The collision-unaware minimum-effort plan (paper Sec. IV-A, eq. 8), re-planned on deviation.

    At the first :meth:`predict` of an episode the policy solves eq. (8) with
    :func:`stressbot_gym.planning.nc.solve_min_effort` from the exact current state, then plays the plan
    one step per call. Collisions are ignored: on ``collision="pass"`` the robots follow the plan exactly
    and the environment counts the contacts (the paper's "minimum effort" column). If the state ever
    differs from the plan's prediction by more than ``replan_tolerance`` (e.g. robots halted by a
    collision in ``"stop"`` mode, or noise) it re-plans from the actual state, as it does when a plan ends
    short of the goals. Once at the goals, or when a budget is used up, it holds (``u = 0``).

    Args:
        env: a StressBot environment.
        seed: seed of the policy's generator (it seeds each NC solve).
        n_steps: plan length k passed to the solver; ``None`` uses the solver's default.
        solver: the NC solver, default :func:`stressbot_gym.planning.nc.solve_min_effort` (same signature).
        nc_options: extra keywords for the solver.
        replan_tolerance: largest position [length units] or heading [rad] deviation from the plan
            tolerated before re-planning (default 1e-6: the plan is re-rolled with the environment's
            own dynamics, so without collisions or noise the two agree to the last bit).
        replan_on_deviation: re-plan when the state deviates (default ``True``); ``False`` replays
            the original plan blindly, as a purely open-loop controller
            (:class:`PurelyOpenLoopNCPolicy`).
        max_steps: step budget; default the environment's ``max_episode_steps`` (else 10,000).
        time_budget: wall-time budget of all ``predict`` calls of an episode [s] (default 30).
        check_values: see :class:`stressbot_gym.agents.scripted.ScriptedPolicy`.

    ``info``: ``planning_time, timed_out, status, n_steps, n_replans, n_nc_calls, n_nc_failures,
    nc_time, plan_travel`` (travel of each plan), ``first_plan_travel``, ``nc_errors``.
    """

    name = "nc"
    PRESETS: ClassVar[dict[str, Mapping[str, Any]]] = {"scale": {"nc_options": NC_SCALE_OPTIONS}}
    """Named option sets (``evaluate.py --policy-options nc:preset=scale``): NC's large-swarm settings
    (:data:`stressbot_gym.planning.nc.SCALE_OPTIONS`)."""
    AUTO_PRESET: ClassVar[tuple[int, str] | None] = (SCALE_FROM_N, "scale")
    """The preset ``evaluate.py`` (:func:`stressbot_gym.agents.registry.policy_options`) uses when none is
    given: ``scale``
    from the solver's own threshold :data:`stressbot_gym.planning.nc.SCALE_FROM_N` on, where
    :func:`~stressbot_gym.planning.nc.solve_min_effort` takes those settings by itself anyway (so
    ``preset=none`` there is the same solve; ``nc_options={"scale": False}`` asks for the old one).
    On held-out episodes with ``collision="pass"`` (the paper's minimum-effort setting) ``scale`` lost at
    14 and 30 robots (4 and 10 % shorter, but slower) and won at 62 (3 of 4 planned within the 30 s
    budget, the defaults none).  On the registered ids (``collision="stop"``) it never won: the defaults
    finished more Random5 episodes (``nc`` 3 against 1 of 4, ``nc-open-loop`` 4 against 2) and Random14
    ones (``nc-open-loop`` 3 against 1, ``nc`` none with either), and neither finished a Random30 one
    (docs/presets.md)."""

    def __init__(
        self,
        env: Any,
        seed: int | None = None,
        *,
        n_steps: int | None = None,
        solver: Callable[..., Any] | None = None,
        nc_options: Mapping[str, Any] | None = None,
        replan_tolerance: float = 1e-6,
        replan_on_deviation: bool = True,
        max_steps: int | None = None,
        time_budget: float = 30.0,
        check_values: bool = True,
    ) -> None:
        super().__init__(
            env,
            seed,
            n_steps=n_steps,
            solver=solver,
            nc_options=nc_options,
            replan_tolerance=replan_tolerance,
            max_steps=max_steps,
            time_budget=time_budget,
            check_values=check_values,
        )
        self.replan_on_deviation = bool(replan_on_deviation)

    def _act(self, positions: FloatArray, headings: FloatArray, goals: FloatArray) -> tuple[int, float]:
        if self._at_goals(positions, goals):
            self.info["status"] = "done"
            return self._hold()
        if not self._budget_left():
            return self._hold()
        plan = self.plan
        blind = not self.replan_on_deviation and plan is not None and plan.remaining > 0
        if not blind and not self._on_plan(positions, headings):
            if plan is not None:
                self.info["n_replans"] += 1
            self.plan = plan = self._solve(positions, headings, goals)
            if plan is not None and "first_plan_travel" not in self.info:
                self.info["first_plan_travel"] = plan.travel
            if plan is None:
                return self._hold()
        assert plan is not None
        g, u = int(plan.sequence[plan.index]), float(plan.u[plan.index])
        plan.index += 1
        return g, u


OpenLoopNCPolicy = ReplanningNCPolicy
"""Old name of :class:`ReplanningNCPolicy` (it re-plans on deviation, so it is not open-loop)."""


class PurelyOpenLoopNCPolicy(ReplanningNCPolicy):
    """One minimum-effort plan from the start, replayed blindly: :class:`ReplanningNCPolicy` with
    ``replan_on_deviation=False`` by default (registry name ``nc-open-loop``).

    It re-plans only when a plan is used up short of the goals (e.g. robots halted by contacts);
    same arguments and ``info`` as :class:`ReplanningNCPolicy`.
    """

    name = "nc-open-loop"

    def __init__(self, env: Any, seed: int | None = None, **options: Any) -> None:
        options.setdefault("replan_on_deviation", False)
        super().__init__(env, seed, **options)
