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

from typing import Any, ClassVar

from stressbot_gym.agents.scripted import NCPlannerOptions, NCPolicyBase, ScriptedPolicy
from stressbot_gym.fields import as_options, check_flag, option, options_dataclass
from stressbot_gym.planning.nc import NC_SCALE_OPTIONS, SCALE_FROM_N
from stressbot_gym.planning.plan import NCPlan
from stressbot_gym.types import FloatArray

__all__ = [
    "REPLANNING_NC_SCALE",
    "NCPlan",
    "NCPlannerOptions",
    "OpenLoopNCPolicy",
    "PurelyOpenLoopNCPolicy",
    "ReplanningNCOptions",
    "ReplanningNCPolicy",
    "ScriptedPolicy",
]


@options_dataclass
class ReplanningNCOptions(NCPlannerOptions):
    """Options of :class:`ReplanningNCPolicy` and :class:`PurelyOpenLoopNCPolicy`."""

    replan_on_deviation: bool = option(
        True,
        "Re-plan when the state deviates from the plan; `False` replays the plan blindly "
        "(`PurelyOpenLoopNCPolicy`, whose default it is).",
    )

    def __post_init__(self) -> None:
        NCPlannerOptions._check_planner(self)
        object.__setattr__(
            self, "replan_on_deviation", check_flag("replan_on_deviation", self.replan_on_deviation)
        )


REPLANNING_NC_SCALE = ReplanningNCOptions(nc_options=NC_SCALE_OPTIONS)
"""Preset ``scale`` of ``nc`` and ``nc-open-loop``: the solver's large-swarm settings
(:data:`stressbot_gym.planning.nc.NC_SCALE_OPTIONS`) as ``nc_options`` (docs/presets.md)."""


class ReplanningNCPolicy(NCPolicyBase):
    """The collision-unaware minimum-effort plan (paper Sec. IV-A, eq. 8), re-planned on deviation.

    At the first :meth:`predict` of an episode the policy solves eq. (8) with
    :func:`stressbot_gym.planning.nc.solve_min_effort` from the exact current state, then plays the plan
    one step per call. Collisions are ignored: on ``collision="pass"`` the robots follow the plan exactly
    and the environment counts the contacts (the paper's "minimum effort" column). If the state ever
    differs from the plan's prediction by more than ``replan_tolerance`` (e.g. robots halted by a
    collision in ``"stop"`` mode, or noise) it re-plans from the actual state, as it does when a plan ends
    short of the goals. Once at the goals, or when a budget is used up, it holds (``u = 0``).

    Construct with ``ReplanningNCPolicy(env, seed, options)`` (a :class:`ReplanningNCOptions`), or with
    its fields as keywords over it, ``ReplanningNCPolicy(env, seed, time_budget=60)``; the options are
    listed on the Planners page (docs/planners.md).

    ``info``: ``planning_time, timed_out, status, n_steps, n_replans, n_nc_calls, n_nc_failures,
    nc_time, plan_travel`` (travel of each plan), ``first_plan_travel``, ``nc_errors``.
    """

    name = "nc"
    OPTIONS: ClassVar[type[ReplanningNCOptions]] = ReplanningNCOptions
    """The options dataclass (:func:`stressbot_gym.agents.registry.option_names` lists its fields)."""
    PRESETS: ClassVar[dict[str, ReplanningNCOptions]] = {"scale": REPLANNING_NC_SCALE}
    """Named option sets (``evaluate.py --policy-options nc:preset=scale``): :data:`REPLANNING_NC_SCALE`."""
    AUTO_PRESET: ClassVar[tuple[int, str] | None] = (SCALE_FROM_N, "scale")
    """The preset ``evaluate.py`` (:func:`stressbot_gym.agents.registry.policy_options`) uses when none is
    given: ``scale`` from the solver's own threshold :data:`stressbot_gym.planning.nc.SCALE_FROM_N` on,
    where :func:`~stressbot_gym.planning.nc.solve_min_effort` takes those settings by itself anyway (so
    ``preset=none`` there is the same solve; ``nc_options={"scale": False}`` asks for the old one).  Why
    this threshold: docs/presets.md."""

    def __init__(
        self, env: Any, seed: int | None = None, options: ReplanningNCOptions | None = None, **overrides: Any
    ) -> None:
        opts = (
            self._default_options() if options is None else as_options(ReplanningNCOptions, options)
        ).replace(**overrides)
        super().__init__(env, seed, opts)
        self.options = opts
        self.replan_on_deviation = opts.replan_on_deviation

    @classmethod
    def _default_options(cls) -> ReplanningNCOptions:
        return ReplanningNCOptions()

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

    @classmethod
    def _default_options(cls) -> ReplanningNCOptions:
        return ReplanningNCOptions(replan_on_deviation=False)
