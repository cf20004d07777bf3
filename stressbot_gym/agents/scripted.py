"""The base of every scripted planner: environment checks, the exact state, timing, per-episode ``info``.

:class:`ScriptedPolicy` is the common base of the paper's planners
(:class:`stressbot_gym.agents.open_loop.ReplanningNCPolicy`, :class:`stressbot_gym.agents.ncca.NCCAPolicy`,
:class:`stressbot_gym.agents.rrt.CompositionRRTPolicy`,
:class:`stressbot_gym.agents.random_policy.RandomPolicy`): it checks that the environment is a StressBot
environment, plans from the environment's public state snapshot
(:meth:`stressbot_gym.envs.StressBotEnv.snapshot`) at every :meth:`~ScriptedPolicy.predict`, checks
the observation against the shared encoder (:func:`stressbot_gym.envs.observation.encode_observation`),
times planning, and keeps the per-episode ``info`` dict.  :class:`NCPolicyBase` adds what the NC
planners share: one NC solve per (re-)plan, executed step by step.  The planning maths
(:mod:`stressbot_gym.planning`) stays in the library; this module is episode bookkeeping only.

Public helpers for subclasses: :func:`check_positive` (option checks) and :func:`default_solver`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from stressbot_gym.agents.base import Policy
from stressbot_gym.agents.registry import PolicyOptions
from stressbot_gym.envs.observation import encode_observation
from stressbot_gym.envs.state import EnvState
from stressbot_gym.fields import check_flag, option, options_dataclass
from stressbot_gym.planning.plan import NCPlan, at_goals, call_nc
from stressbot_gym.types import Action, FloatArray
from stressbot_gym.validation import check_positive

__all__ = ["NCPolicyBase", "ScriptedPolicy", "check_positive", "default_solver"]

_REQUIRED = ("scenario", "snapshot")


def default_solver() -> Callable[..., Any]:
    """The default NC solver, :func:`stressbot_gym.planning.nc.solve_min_effort` (imported on first use)."""
    from stressbot_gym.planning.nc import solve_min_effort

    return solve_min_effort


class ScriptedPolicy(Policy):
    """Base of the scripted planners: environment checks, exact state, timing, per-episode ``info``.

    Subclasses implement :meth:`_act` ``(positions, headings, goals) -> (group, u)`` and may extend
    :meth:`_begin_episode`.  :meth:`predict` returns ``(action, state)`` with ``action`` the native
    ``(int group, float64 array of shape (1,))`` pair, always inside the action space.

    Args:
        env: a StressBot environment (possibly wrapped); its ``unwrapped`` must expose
            ``scenario`` and ``snapshot()``.
        seed: seed of the policy's own generator :attr:`np_random` (the environment's is never used).
        check_values: besides the observation's shape, check that its values are those of the
            environment's current state (catches observations of another environment or an old step).
            Turn off for observation wrappers that rescale the observation.

    Raises:
        TypeError: ``env`` is not a StressBot environment.
    """

    def __init__(self, env: Any, seed: int | None = None, *, check_values: bool = True) -> None:
        super().__init__(env, seed)
        sim = getattr(env, "unwrapped", env)
        missing = [a for a in _REQUIRED if not hasattr(sim, a)]
        if missing:
            raise TypeError(
                f"{type(self).__name__} needs a StressBot environment whose unwrapped env exposes "
                f"{', '.join(_REQUIRED)}; {type(sim).__name__} lacks {', '.join(missing)}"
            )
        self.sim = sim
        self.scenario = sim.scenario
        self.robot = self.scenario.robot
        self.check_values = bool(check_values)
        self._steps = 0
        self._goals_seen: FloatArray | None = None
        self._t_predict = time.perf_counter()
        self._clear_info()

    # -- episode bookkeeping ---------------------------------------------------------------------------

    def _clear_info(self) -> None:
        self.info = {
            "planning_time": 0.0,
            "timed_out": False,
            "status": "running",
            "n_steps": 0,
            "n_replans": 0,
            "n_random_walk_steps": 0,
        }

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: forget the plan and clear :attr:`info`; ``seed`` reseeds :attr:`np_random`."""
        super().reset(seed)
        self._steps = 0
        self._goals_seen = None
        self._clear_info()
        self._begin_episode()

    def _begin_episode(self) -> None:
        """Hook: forget per-episode plans (called by :meth:`reset` and on a detected new episode)."""

    @property
    def max_episode_steps(self) -> int | None:
        """The environment's registered step limit, if it has one."""
        for e in (self.env, self.sim):
            spec = getattr(e, "spec", None)
            limit = getattr(spec, "max_episode_steps", None)
            if limit is not None:
                return int(limit)
        return None

    def _call_nc(self, P: FloatArray, H: FloatArray, G: FloatArray) -> tuple[Any, np.ndarray, FloatArray]:
        """Run the subclass's NC ``solver`` from ``(P, H)`` to ``G``: ``(result, sequence, clipped u)``.

        Uses the attributes ``solver`` and ``n_steps`` that the planning subclasses set, and the
        options of :meth:`_solve_options`; draws the solver's seed from the policy's generator.
        Raises whatever the solver raises.
        """
        return call_nc(
            self.solver,  # type: ignore[attr-defined]
            self.robot,
            P,
            H,
            G,
            n_steps=self.n_steps,  # type: ignore[attr-defined]
            seed=int(self.np_random.integers(2**31 - 1)),
            options=self._solve_options(P, H),
        )

    def _solve_options(self, P: FloatArray, H: FloatArray) -> Mapping[str, Any]:
        """The solver keywords of one NC solve from ``(P, H)``: ``nc_options``, unless a subclass adds
        options that depend on the state."""
        return self.nc_options  # type: ignore[attr-defined, no-any-return]

    # -- predict ----------------------------------------------------------------------------------------

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Action, Any]:
        """Return the next ``(group, u)`` action from the environment's exact current state.

        ``state`` is passed through unchanged (scripted planners keep their plan internally).  A new
        episode is detected from ``episode_start``, from the environment's step counter going back
        to 0, or from new goals; the plan is then dropped as by :meth:`reset` (without reseeding).

        Raises:
            ValueError: the observation does not belong to this policy's environment, or the
                environment was never reset.
        """
        t0 = self._t_predict = time.perf_counter()
        snap = self._env_state()
        self.check_observation(observation, snap)
        # Copies of the exact state: planning never touches the environment's arrays.
        P = np.array(snap.positions, dtype=np.float64)
        H = np.array(snap.headings, dtype=np.float64)
        G = np.array(snap.goals, dtype=np.float64)
        fresh = (
            (episode_start is not None and bool(np.any(episode_start)))
            or (snap.steps == 0 and self._steps > 0)
            or (self._goals_seen is not None and not np.array_equal(self._goals_seen, G))
        )
        if fresh and self._steps > 0:
            self._steps = 0
            self._clear_info()
            self._begin_episode()
        self._goals_seen = G.copy()
        g, u = self._act(P, H, G)
        u = min(max(float(u), 0.0), float(self.robot.u_max))
        self._steps += 1
        self.info["n_steps"] = self._steps
        if self.info["status"] == "running":
            # The environment ends the episode on the step that lands every robot (or on the last
            # step of the budget), so the policy never sees that state: judge the step's outcome now.
            P1, _ = self.robot.step(P, H, g, u)
            limit = getattr(self, "max_steps", None) or self.max_episode_steps
            if self._at_goals(P1, G):
                self.info["status"] = "done"
            elif limit is not None and self._steps >= limit:
                self._timeout(f"step budget of {limit} steps used up")
        self.info["planning_time"] += time.perf_counter() - t0
        return (int(g), np.array([u], dtype=np.float64)), state

    def _act(self, positions: FloatArray, headings: FloatArray, goals: FloatArray) -> tuple[int, float]:
        raise NotImplementedError

    def check_observation(self, observation: np.ndarray, snapshot: EnvState | None = None) -> None:
        """Raise ``ValueError`` if ``observation`` does not belong to this policy's environment.

        Checks the shape (as :meth:`stressbot_gym.agents.base.Policy.check_observation`) and, with
        ``check_values``, that the values match the environment's current state (``snapshot``,
        default the environment's own; nothing is checked before the first reset).
        """
        super().check_observation(observation)
        if not self.check_values:
            return
        if snapshot is None:
            try:
                snapshot = self.sim.snapshot()
            except ValueError:
                return
        expected = encode_observation(
            snapshot.positions, snapshot.headings, snapshot.goals, self.scenario.arena_size
        ).astype(np.float64)
        obs = np.asarray(observation, dtype=np.float64)
        if not np.allclose(obs, expected, atol=1e-5, rtol=0.0):
            raise ValueError(
                f"{type(self).__name__}: the observation does not match the current state of its "
                "environment (it comes from another environment or an earlier step); pass the "
                "observation returned by this environment's last reset/step, or construct the "
                "policy with check_values=False behind an observation wrapper"
            )

    def _env_state(self) -> EnvState:
        try:
            return self.sim.snapshot()
        except ValueError:
            raise ValueError(f"{type(self).__name__}.predict called before env.reset()") from None

    def _elapsed(self) -> float:
        """Planning time of the episode so far, including the ``predict`` call in progress [s]."""
        return self.info["planning_time"] + time.perf_counter() - self._t_predict

    def _at_goals(self, positions: FloatArray, goals: FloatArray) -> bool:
        return at_goals(positions, goals, self.scenario.goal_tolerance)

    def _timeout(self, reason: str) -> None:
        if not self.info["timed_out"]:
            self.info["timed_out"] = True
            self.info["status"] = "timed_out"
            self.info["timeout_reason"] = reason


@options_dataclass
class NCPlannerOptions(PolicyOptions):
    """The options every NC planner has (:class:`NCPolicyBase`): plan length, solver, budgets.
    :class:`~stressbot_gym.agents.open_loop.ReplanningNCOptions` and
    :class:`~stressbot_gym.agents.ncca.NCCAOptions` extend it; the tables of every field are on the
    Planners page (docs/planners.md)."""

    n_steps: int | None = option(None, "NC plan length k; `None`: the solver's default (8 n).", "steps")
    solver: Callable[..., Any] | None = option(
        None, "The NC solver; `None`: `stressbot_gym.planning.nc.solve_min_effort` (same signature)."
    )
    nc_options: Mapping[str, Any] = option(doc="Extra keywords for the solver.", factory=dict)
    replan_tolerance: float = option(
        1e-6,
        "Deviation of the state from the plan's prediction that triggers a re-plan (the plan is re-rolled "
        "with the env's own dynamics, so without contacts or noise the two agree to the last bit).",
        "length units / rad",
    )
    max_steps: int | None = option(
        None, "Step budget of an episode; `None`: the env's `max_episode_steps` (else 10,000).", "steps"
    )
    time_budget: float = option(
        30.0, "Wall-time budget of an episode's `predict` calls; when it is used up the policy holds.", "s"
    )
    check_values: bool = option(
        True,
        "Check that each observation's values are the env's current state "
        "(see `stressbot_gym.agents.scripted.ScriptedPolicy`).",
    )

    def __post_init__(self) -> None:
        NCPlannerOptions._check_planner(self)

    def _check_planner(self) -> None:
        if self.n_steps is not None:
            check_positive("n_steps", self.n_steps, integer=True)
            object.__setattr__(self, "n_steps", int(self.n_steps))
        if self.solver is not None and not callable(self.solver):
            raise TypeError(
                "solver must be callable like stressbot_gym.planning.nc.solve_min_effort, "
                f"got {self.solver!r}"
            )
        if not isinstance(self.nc_options, Mapping):
            raise TypeError(f"nc_options must be a mapping of solver keywords, got {self.nc_options!r}")
        object.__setattr__(self, "nc_options", dict(self.nc_options))
        check_positive("replan_tolerance", self.replan_tolerance)
        object.__setattr__(self, "replan_tolerance", float(self.replan_tolerance))
        if self.max_steps is not None:
            check_positive("max_steps", self.max_steps, integer=True)
            object.__setattr__(self, "max_steps", int(self.max_steps))
        check_positive("time_budget", self.time_budget)
        object.__setattr__(self, "time_budget", float(self.time_budget))
        object.__setattr__(self, "check_values", check_flag("check_values", self.check_values))


class NCPolicyBase(ScriptedPolicy):
    """Plan with NC, execute step by step, re-plan on deviation or when the plan is used up.

    The shared base of :class:`stressbot_gym.agents.open_loop.ReplanningNCPolicy` and
    :class:`stressbot_gym.agents.ncca.NCCAPolicy`
    (options as documented there).
    """

    def __init__(self, env: Any, seed: int | None = None, options: NCPlannerOptions | None = None) -> None:
        opts = NCPlannerOptions() if options is None else options
        if not isinstance(opts, NCPlannerOptions):
            raise TypeError(f"options must be an NCPlannerOptions (or a subclass), got {opts!r}")
        super().__init__(env, seed, check_values=opts.check_values)
        self.n_steps = opts.n_steps
        self.solver = opts.solver if opts.solver is not None else default_solver()
        self.nc_options = dict(opts.nc_options)
        self.replan_tolerance = opts.replan_tolerance
        limit = self.max_episode_steps
        self.max_steps = (
            opts.max_steps if opts.max_steps is not None else (limit if limit is not None else 10_000)
        )
        self.time_budget = opts.time_budget
        self.plan: NCPlan | None = None

    def _clear_info(self) -> None:
        super()._clear_info()
        self.info.update(
            {
                "n_nc_calls": 0,
                "n_nc_failures": 0,
                "nc_time": 0.0,
                "nc_errors": [],
                "plan_travel": [],
            }
        )

    def _begin_episode(self) -> None:
        self.plan = None

    def _budget_left(self) -> bool:
        if self._steps >= self.max_steps:
            self._timeout(f"step budget of {self.max_steps} steps used up")
        elif self._elapsed() >= self.time_budget:
            self._timeout(f"time budget of {self.time_budget} s used up")
        return not self.info["timed_out"]

    def _solve(self, P: FloatArray, H: FloatArray, G: FloatArray) -> NCPlan | None:
        """One NC solve from the given state; ``None`` (counted, never raised) if the solver fails."""
        self.info["n_nc_calls"] += 1
        t0 = time.perf_counter()
        try:
            res, seq, u = self._call_nc(P, H, G)
            if (
                seq.shape != u.shape
                or seq.size == 0
                or (seq < 0).any()
                or (seq >= self.scenario.n_groups).any()
            ):
                raise ValueError(f"solver returned sequence {seq.shape} and u {u.shape} that do not fit")
            if not np.isfinite(u).all():
                raise ValueError("solver returned non-finite inputs")
            solve_time = float(getattr(res, "solve_time", time.perf_counter() - t0))
        except Exception as e:  # a failed solve must not end the episode
            self.info["nc_errors"].append(f"{type(e).__name__}: {e}")
            self.info["n_nc_failures"] += 1
            self.info["nc_time"] += time.perf_counter() - t0
            return None
        plan = NCPlan.build(
            self.robot, P, H, G, seq, u, goal_tolerance=self.scenario.goal_tolerance, solve_time=solve_time
        )
        if not plan.reaches_goals:
            self.info["n_nc_failures"] += 1
        self.info["nc_time"] += time.perf_counter() - t0
        self.info["plan_travel"].append(plan.travel)
        return plan

    def _on_plan(self, P: FloatArray, H: FloatArray) -> bool:
        """The state is where the current plan predicted it (within ``replan_tolerance``)."""
        return self.plan is not None and self.plan.on_plan(P, H, self.replan_tolerance)

    @staticmethod
    def _hold() -> tuple[int, float]:
        """The do-nothing action: u = 0 moves and turns nobody."""
        return 0, 0.0
