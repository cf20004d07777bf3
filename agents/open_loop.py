"""Scripted-policy machinery and the minimum-effort NC policies (the paper's "minimum effort").

:class:`ScriptedPolicy` is the common base of the paper's planners (:class:`ReplanningNCPolicy`,
:class:`agents.ncca.NCCAPolicy`, :class:`agents.rrt.CompositionRRTPolicy`,
:class:`agents.random_policy.RandomPolicy`): it checks that the environment is a StressBot
environment, reads the exact float64 state from ``env.unwrapped`` at every :meth:`predict`, checks
the observation, times planning, and keeps the per-episode ``info`` dict.

:class:`ReplanningNCPolicy` (registry name ``nc``) solves the minimum-effort problem (paper eq. 8,
:func:`agents.nc.solve_min_effort`) from the start and plays the plan step by step, ignoring
collisions; it is *not* open-loop: whenever the state deviates from the plan's prediction (a robot
halted by a contact in ``"stop"`` mode, noise) it re-plans from the actual state.
:class:`PurelyOpenLoopNCPolicy` (registry name ``nc-open-loop``) is the same with
``replan_on_deviation=False``: one plan, replayed blindly.  Run either on an environment made with
``collision="pass"`` to reproduce the paper's "minimum effort" column of Table II (robots move
through each other and the environment counts the contacts; the two then coincide).
``OpenLoopNCPolicy`` is the old name of :class:`ReplanningNCPolicy`, kept as an alias.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.base import Policy
from stressbot_gym.sim import dynamics
from stressbot_gym.types import Action, FloatArray, IntArray

__all__ = ["NCPlan", "OpenLoopNCPolicy", "PurelyOpenLoopNCPolicy", "ReplanningNCPolicy", "ScriptedPolicy"]

_REQUIRED = ("scenario", "world", "positions", "headings", "goals", "check_action")


def _default_solver() -> Callable[..., Any]:
    try:
        from agents.nc import solve_min_effort
    except ImportError as e:  # pragma: no cover - only while agents/nc.py is missing
        raise ImportError(
            "the minimum-effort NC solver agents.nc.solve_min_effort is not available; "
            "pass solver=... explicitly"
        ) from e
    return solve_min_effort


def _check_positive(name: str, value: float, *, allow_zero: bool = False, integer: bool = False) -> None:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if ok:
        ok = math.isfinite(float(value)) and (value >= 0 if allow_zero else value > 0)
    if ok and integer:
        ok = int(value) == value
    if not ok:
        kind = "an integer" if integer else "a finite number"
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {kind} {bound}, got {value!r}")


class ScriptedPolicy(Policy):
    """Base of the scripted planners: environment checks, exact state, timing, per-episode ``info``.

    Subclasses implement :meth:`_act` ``(positions, headings, goals) -> (group, u)`` and may extend
    :meth:`_begin_episode`.  :meth:`predict` returns ``(action, state)`` with ``action`` the native
    ``(int group, float64 array of shape (1,))`` pair, always inside the action space.

    Args:
        env: a StressBot environment (possibly wrapped); its ``unwrapped`` must expose
            ``scenario, world, positions, headings, goals, check_action``.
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
        self.check_values = bool(check_values)
        self._members = np.asarray(self.scenario.groups, dtype=np.int64) != 0
        self._radii = np.asarray(self.scenario.turning_radius, dtype=np.float64)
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

        Uses the attributes ``solver``, ``n_steps``, ``nc_options`` and ``_turning_radius`` that the
        planning subclasses set; draws the solver's seed from the policy's generator.  Raises whatever
        the solver raises.
        """
        res = self.solver(  # type: ignore[attr-defined]
            P.copy(),
            H.copy(),
            G.copy(),
            self.scenario.groups,
            n_steps=self.n_steps,  # type: ignore[attr-defined]
            u_max=float(self.scenario.u_max),
            turning_radius=self._turning_radius,  # type: ignore[attr-defined]
            seed=int(self.np_random.integers(2**31 - 1)),
            **self.nc_options,  # type: ignore[attr-defined]
        )
        seq = np.asarray(res.sequence, dtype=np.int64).reshape(-1)
        u = np.clip(np.asarray(res.u, dtype=np.float64).reshape(-1), 0.0, float(self.scenario.u_max))
        return res, seq, u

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
        self.check_observation(observation)
        P, H, G = self._snapshot()
        sim_steps = getattr(self.sim, "steps", None)
        fresh = (
            (episode_start is not None and bool(np.any(episode_start)))
            or (sim_steps == 0 and self._steps > 0)
            or (self._goals_seen is not None and not np.array_equal(self._goals_seen, G))
        )
        if fresh and self._steps > 0:
            self._steps = 0
            self._clear_info()
            self._begin_episode()
        self._goals_seen = G.copy()
        g, u = self._act(P, H, G)
        u = min(max(float(u), 0.0), float(self.scenario.u_max))
        self._steps += 1
        self.info["n_steps"] = self._steps
        if self.info["status"] == "running":
            # The environment ends the episode on the step that lands every robot (or on the last
            # step of the budget), so the policy never sees that state: judge the step's outcome now.
            P1, _ = dynamics.step(P, H, self._members[g], u, self._radii)
            limit = getattr(self, "max_steps", None) or self.max_episode_steps
            if self._at_goals(P1, G):
                self.info["status"] = "done"
            elif limit is not None and self._steps >= limit:
                self._timeout(f"step budget of {limit} steps used up")
        self.info["planning_time"] += time.perf_counter() - t0
        return (int(g), np.array([u], dtype=np.float64)), state

    def _act(self, positions: FloatArray, headings: FloatArray, goals: FloatArray) -> tuple[int, float]:
        raise NotImplementedError

    def check_observation(self, observation: np.ndarray) -> None:
        """Raise ``ValueError`` if ``observation`` does not belong to this policy's environment.

        Checks the shape (as :meth:`agents.base.Policy.check_observation`) and, with
        ``check_values``, that the values match the environment's current state.
        """
        super().check_observation(observation)
        if not self.check_values or self.sim.positions is None:
            return
        expected = self._expected_observation()
        obs = np.asarray(observation, dtype=np.float64)
        if not np.allclose(obs, expected, atol=1e-5, rtol=0.0):
            raise ValueError(
                f"{type(self).__name__}: the observation does not match the current state of its "
                "environment (it comes from another environment or an earlier step); pass the "
                "observation returned by this environment's last reset/step, or construct the "
                "policy with check_values=False behind an observation wrapper"
            )

    def _expected_observation(self) -> FloatArray:
        # The observation layout documented in StressBotEnv: per robot x, y, cos, sin, goal x, y, dx, dy.
        s = np.asarray(self.scenario.arena_size, dtype=np.float64)
        P, H, G = self.sim.positions, self.sim.headings, self.sim.goals
        obs = np.concatenate(
            (2.0 * P / s - 1.0, np.cos(H)[:, None], np.sin(H)[:, None], 2.0 * G / s - 1.0, (G - P) / s),
            axis=1,
        )
        return np.clip(obs.ravel(), -1.0, 1.0).astype(np.float32).astype(np.float64)

    def _snapshot(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Copies of the exact state: planning never touches the environment's arrays."""
        if self.sim.positions is None or self.sim.headings is None or self.sim.goals is None:
            raise ValueError(f"{type(self).__name__}.predict called before env.reset()")
        return (
            np.array(self.sim.positions, dtype=np.float64),
            np.array(self.sim.headings, dtype=np.float64),
            np.array(self.sim.goals, dtype=np.float64),
        )

    def _elapsed(self) -> float:
        """Planning time of the episode so far, including the ``predict`` call in progress [s]."""
        return self.info["planning_time"] + time.perf_counter() - self._t_predict

    def _at_goals(self, positions: FloatArray, goals: FloatArray) -> bool:
        d = np.hypot(*(positions - goals).T)
        return bool((d <= self.scenario.goal_tolerance).all())

    def _timeout(self, reason: str) -> None:
        if not self.info["timed_out"]:
            self.info["timed_out"] = True
            self.info["status"] = "timed_out"
            self.info["timeout_reason"] = reason


@dataclass
class NCPlan:
    """A minimum-effort plan from a given state, re-rolled with the environment's own dynamics.

    Attributes:
        sequence: ``(k,)`` activation sequence (group indices).
        u: ``(k,)`` inputs, clipped into ``[0, u_max]``.
        positions: ``(k + 1, n, 2)`` predicted positions (row 0 is the state planned from).
        headings: ``(k + 1, n)`` predicted headings.
        reaches_goals: the re-rolled plan ends with every robot within ``goal_tolerance``.
        travel: distance driven by all robots over the plan.
        solve_time: the solver's reported time [s].
        index: next step of the plan to execute.
    """

    sequence: IntArray
    u: FloatArray
    positions: FloatArray
    headings: FloatArray
    reaches_goals: bool
    travel: float
    solve_time: float
    index: int = 0

    @property
    def remaining(self) -> int:
        """Steps of the plan not yet executed."""
        return len(self.u) - self.index


class _NCPolicyBase(ScriptedPolicy):
    """Plan with NC, execute step by step, re-plan on deviation or when the plan is used up."""

    def __init__(
        self,
        env: Any,
        seed: int | None = None,
        *,
        n_steps: int | None = None,
        solver: Callable[..., Any] | None = None,
        nc_options: Mapping[str, Any] | None = None,
        replan_tolerance: float = 1e-6,
        max_steps: int | None = None,
        time_budget: float = 30.0,
        check_values: bool = True,
    ) -> None:
        super().__init__(env, seed, check_values=check_values)
        if n_steps is not None:
            _check_positive("n_steps", n_steps, integer=True)
        _check_positive("replan_tolerance", replan_tolerance)
        _check_positive("time_budget", time_budget)
        if max_steps is not None:
            _check_positive("max_steps", max_steps, integer=True)
        if nc_options is not None and not isinstance(nc_options, Mapping):
            raise TypeError(f"nc_options must be a mapping of solver keywords, got {nc_options!r}")
        if solver is not None and not callable(solver):
            raise TypeError(f"solver must be callable like agents.nc.solve_min_effort, got {solver!r}")
        radii = self._radii
        self._turning_radius: float | FloatArray = (
            float(radii[0]) if np.all(radii == radii[0]) else radii.copy()
        )
        self.n_steps = None if n_steps is None else int(n_steps)
        self.solver = solver if solver is not None else _default_solver()
        self.nc_options = dict(nc_options or {})
        self.replan_tolerance = float(replan_tolerance)
        limit = self.max_episode_steps
        self.max_steps = int(max_steps) if max_steps is not None else (limit if limit is not None else 10_000)
        self.time_budget = float(time_budget)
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
        # Re-roll with the environment's dynamics so that predicted and actual states agree bit for bit.
        Pk, Hk = dynamics.rollout(P, H, self.scenario.groups, seq, u, self._radii)
        reaches = self._at_goals(Pk[-1], G)
        if not reaches:
            self.info["n_nc_failures"] += 1
        plan = NCPlan(
            sequence=seq,
            u=u,
            positions=Pk,
            headings=Hk,
            reaches_goals=reaches,
            travel=dynamics.travel(self.scenario.groups, seq, u),
            solve_time=solve_time,
        )
        self.info["nc_time"] += time.perf_counter() - t0
        self.info["plan_travel"].append(plan.travel)
        return plan

    def _on_plan(self, P: FloatArray, H: FloatArray) -> bool:
        """The state is where the current plan predicted it (within ``replan_tolerance``)."""
        plan = self.plan
        if plan is None or plan.remaining <= 0:
            return False
        i = plan.index
        if np.abs(plan.positions[i] - P).max() > self.replan_tolerance:
            return False
        dh = np.abs(np.mod(plan.headings[i] - H + np.pi, 2.0 * np.pi) - np.pi)
        return bool(dh.max() <= self.replan_tolerance)

    @staticmethod
    def _hold() -> tuple[int, float]:
        """The do-nothing action: u = 0 moves and turns nobody."""
        return 0, 0.0


class ReplanningNCPolicy(_NCPolicyBase):
    """The collision-unaware minimum-effort plan (paper Sec. IV-A, eq. 8), re-planned on deviation.

    At the first :meth:`predict` of an episode the policy solves eq. (8) with
    :func:`agents.nc.solve_min_effort` from the exact current state, then plays the plan one step per
    call.  Collisions are ignored: on ``collision="pass"`` the robots follow the plan exactly and the
    environment counts the contacts (the paper's "minimum effort" column).  If the state ever differs
    from the plan's prediction by more than ``replan_tolerance`` (e.g. robots halted by a collision in
    ``"stop"`` mode, or noise) it re-plans from the actual state, as it does when a plan ends short of
    the goals.  Once at the goals, or when a budget is used up, it holds (``u = 0``).

    Args:
        env: a StressBot environment.
        seed: seed of the policy's generator (it seeds each NC solve).
        n_steps: plan length k passed to the solver; ``None`` uses the solver's default.
        solver: the NC solver, default :func:`agents.nc.solve_min_effort` (same signature).
        nc_options: extra keywords for the solver.
        replan_tolerance: largest position [length units] or heading [rad] deviation from the plan
            tolerated before re-planning (default 1e-6: the plan is re-rolled with the environment's
            own dynamics, so without collisions or noise the two agree to the last bit).
        replan_on_deviation: re-plan when the state deviates (default ``True``); ``False`` replays
            the original plan blindly, as a purely open-loop controller
            (:class:`PurelyOpenLoopNCPolicy`).
        max_steps: step budget; default the environment's ``max_episode_steps`` (else 10,000).
        time_budget: wall-time budget of all ``predict`` calls of an episode [s] (default 30).
        check_values: see :class:`ScriptedPolicy`.

    ``info``: ``planning_time, timed_out, status, n_steps, n_replans, n_nc_calls, n_nc_failures,
    nc_time, plan_travel`` (travel of each plan), ``first_plan_travel``, ``nc_errors``.
    """

    name = "min_effort"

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

    name = "min_effort_open_loop"

    def __init__(self, env: Any, seed: int | None = None, **options: Any) -> None:
        options.setdefault("replan_on_deviation", False)
        super().__init__(env, seed, **options)
