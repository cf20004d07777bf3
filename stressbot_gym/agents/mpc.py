"""Receding-horizon closed-loop control of imperfect swarms (``mpc``): NC-CA plus feedback and estimation.

Under the robot imperfections of :mod:`stressbot_gym.sim.uncertainty` an open-loop NC plan is hopeless
with the paper's ``r = 0.05``: one unit of ``u`` turns a robot by 20 rad, so 0.25 % turn noise on a
70 rad turn is 0.18 rad of heading error per step.  The controller, however, observes the exact state
after every step.  :class:`MPCPolicy` is :class:`stressbot_gym.agents.ncca.NCCAPolicy` (Algorithm 1: NC
plans, swept
collision checks, group-based random walks) with three additions:

*Feedback with warm-started re-plans.*  After every step whose outcome leaves ``replan_tolerance`` of
the plan's prediction, the rest of the plan is corrected from the observed state: bounded Gauss-Newton
(the NC solver's own polish, :func:`stressbot_gym.planning.nc.bounded_newton`) on the remaining activation
sequence, started from the remaining inputs.  The min-norm correction stays close to the old plan, so
the effort optimisation is kept; a warm re-plan cost 2.6-6.4 ms against 61-110 ms for a cold NC
solve in ``benchmarks/robustness_mpc.py`` (columns ``warm_ms`` and ``cold_ms``, from
``info["warm_time"] / info["n_warm_replans"]`` and ``nc_time / n_nc_calls``).  When the remaining
sequence is too short (fewer inputs than the 2 n goal equations) the correction is a least-squares
one.  A correction is accepted while its predicted final error is within ``plan_tolerance``;
otherwise a cold NC solve replaces the plan.

*Noise-shaped final approach.*  A step of input ``u`` turns a non-member by ``u / r`` with relative
error ``s_t`` (turn noise) and the drive that follows moves its robot by up to ``u``, so the final
position error a step leaves is about ``u^2 s_t / r``.  Within ``fine_radius`` of the goals (every
robot), cold plans are solved with inputs capped at ``u_fine = sqrt(error_budget * goal_tolerance * r
/ s)``, ``s`` the turn noise combined with the radius estimates' uncertainty, and the warm
corrections keep that cap.  Without noise ``u_fine = u_max`` and nothing changes.

*Online estimation.*  :class:`stressbot_gym.planning.estimation.RobotEstimator` estimates each
robot's turning radius from its observed turns and flags misfires; plans and predictions use the
estimated radii (the policy's ``robot`` is the scenario's :class:`~stressbot_gym.sim.robot.RobotModel`
with the estimates as its radii; the solver's direct method, which takes per-robot radii, for fine
plans; coarse plans keep the fast lattice method with the mean estimate and are polished on the
per-robot model).

Collision safety is NC-CA's: every executed step is swept from the observed state with footprints
grown by ``margin / 2``, and the margin grows with the drive noise, ``margin + margin_gain *
drive_noise * u_max``, enough for both robots of a pair to overshoot by ``margin_gain / 2`` standard
deviations.  A PFSM misfire (a robot driving when commanded to turn) is not covered.

Without imperfections (level 0) every step agrees with its prediction, no warm re-plan, fine plan
or estimate is ever used, and the policy takes exactly NC-CA's actions for the same seed.
"""

from __future__ import annotations

import difflib
import inspect
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import fields, replace
from typing import Any, ClassVar

import numpy as np

from stressbot_gym.agents.ncca import PAPER_OPTIONS, NCCAPolicy
from stressbot_gym.planning.estimation import RobotEstimator
from stressbot_gym.planning.nc import SwarmModel, bounded_newton
from stressbot_gym.planning.plan import NCPlan
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.sim.uncertainty import Actuation
from stressbot_gym.types import FloatArray
from stressbot_gym.validation import check_positive

__all__ = ["MPC_NCCA_DEFAULTS", "MPCPolicy"]

MPC_NCCA_DEFAULTS: dict[str, Any] = {**PAPER_OPTIONS, "walk_candidates": 4}
"""NC-CA options MPC uses unless given: NC-CA's defaults before issue 12 (one plan, followed to its first
predicted collision, no tolerance cut, the walk of 4 draws).  Under noise every step deviates from
its prediction, and MPC keeps the plan by a warm correction to the goals; the issue-12 plans (prefixes
cut at the state of least goal potential, or where the tolerance is entered) do not end on the goals,
so no correction could keep them and every step became a cold solve of up to 4 candidates (ObstaclesA
at level 0.05: 30-97 s of planning per episode instead of about 9 s).  Any of them can be overridden.
They apply only when the noise model has an imperfection: for exact robots nothing ever deviates, no
correction is needed, and MPC plans with NC-CA's own defaults (so it travels what NC-CA travels)."""

_POLISH_TOL = 1e-10  # [length units] residual the Newton corrections aim for (the NC solver's own)
# [rad] spread of the turns at u_max across the estimated radii beyond which coarse plans go per robot
_PER_ROBOT_SPREAD = 1.0
_NCCA_OPTIONS = frozenset(inspect.signature(NCCAPolicy.__init__).parameters) - {"self", "env", "seed"}


class MPCPolicy(NCCAPolicy):
    """Receding-horizon NC-CA with online radius estimation and misfire detection (registry ``mpc``).

    Construct with the environment, ``MPCPolicy(env, seed=0, **options)``; every NC-CA option is
    accepted with the same meaning (see :class:`stressbot_gym.agents.ncca.NCCAPolicy`: ``d``, ``d_wall``,
    ``lookahead``, ``walk_u``, ``walk_buffer``, ``walk_tries``, ``walk_candidates``,
    ``walk_min_steps``, ``nc_retries``, ``n_steps``, ``solver``, ``nc_options``, ``max_steps``,
    ``time_budget``, ``check_values``, and issue 12's ``n_candidates``, ``follow``, ...), except the
    ones below.  Where NC-CA's issue-12 planning options differ, MPC defaults to
    :data:`MPC_NCCA_DEFAULTS` when its noise model has any imperfection (its measured configuration;
    see there why), and to NC-CA's own defaults for exact robots.

    Args:
        env: a StressBot environment.
        seed: seed of the policy's generator (NC seeds and the random walk).
        margin: base safety gap kept by every executed step [length units] (default 0.01, as NC-CA);
            the margin used is ``margin + margin_gain * drive_noise * u_max``, capped at
            ``max_margin``.
        margin_gain: growth of the margin with the drive noise [dimensionless] (default 6: both
            robots of a pair may overshoot a full-length drive by 3 standard deviations).
        max_margin: cap of the grown margin [length units] (default 0.15; the goals of the
            registered scenarios are at least 0.2 apart, so they stay reachable).
        replan_tolerance: deviation of the observed state from the plan's prediction that triggers a
            warm re-plan [length units / rad] (default 1e-6: under noise, after every step).
        plan_tolerance: largest predicted final distance to a goal at which a warm-corrected plan is
            kept, as a fraction of the env's ``goal_tolerance`` (default 0.25).
        warm_iterations: Gauss-Newton iterations of a warm re-plan (default 20).
        error_budget: predicted final error one fine step may leave, as a fraction of
            ``goal_tolerance`` (default 0.2); sets ``u_fine``.
        fine_u_max: fixed cap of the fine plans' inputs [length units] instead of the one derived
            from the noise model (``None``, the default); ``<= u_max``.
        fine_radius: distance to its goal [length units] within which every robot must be for cold
            plans to be fine ones; ``None`` (default) uses ``k * u_fine / (2 m)`` (k plan steps, m
            groups: about half of what a fine plan can drive a robot).
        noise_model: the imperfection model the planner assumes: an
            :class:`stressbot_gym.sim.uncertainty.Actuation`, a mapping of its fields, or ``None``
            (default) for the env's own ``scenario.actuation``.  The true radii stay hidden.
        estimate_radii: estimate each robot's turning radius online and plan with the estimates
            (default True; without radius spread in ``noise_model`` the nominal radii are exact and
            are used).
        gate_sigmas: unwrapping gate of the radius filter (default 4, see
            :class:`stressbot_gym.planning.estimation.RobotEstimator`).

    ``info`` adds to NC-CA's: ``n_warm_replans`` (accepted warm corrections), ``n_warm_rejected``,
    ``warm_time`` [s], ``n_fine_plans`` (cold plans with the fine cap), ``n_per_robot_solves``
    (coarse plans re-solved on the per-robot radii because the spread was too large to correct),
    ``u_fine``, ``margin``, ``radius_estimates`` and ``radius_rel_std`` (per robot, lists),
    ``n_radius_observations`` (per robot), ``n_misfires_detected`` and ``misfires``
    (``[step, robot]`` pairs, at most 100).

    Raises:
        ValueError: an option out of range or of the wrong kind (the message names it).
        TypeError: ``env`` is not a StressBot environment, or a non-callable ``solver``.
    """

    name = "mpc"
    AUTO_PRESET: ClassVar[tuple[int, str] | None] = (14, "scale")
    """The preset ``evaluate.py`` (:func:`stressbot_gym.agents.registry.policy_options`) uses from 14 robots
    on when none
    is given: NC-CA's ``scale``, at NC-CA's threshold.  On held-out Random5 / Random14 / Random30 episodes
    of exact robots ``mpc`` travelled exactly what NC-CA travels with either preset (it takes NC-CA's
    actions there), and ``scale`` won from 14 robots on.  With noisy robots (level 0.05) neither preset
    finished a Random14 episode in 120 s, and ``scale`` moved the swarm less (docs/presets.md): for noisy
    large swarms the threshold is not measured."""

    def __init__(
        self,
        env: Any,
        seed: int | None = None,
        *,
        margin: float = 0.01,
        margin_gain: float = 6.0,
        max_margin: float = 0.15,
        replan_tolerance: float = 1e-6,
        plan_tolerance: float = 0.25,
        warm_iterations: int = 20,
        error_budget: float = 0.2,
        fine_u_max: float | None = None,
        fine_radius: float | None = None,
        noise_model: Actuation | Mapping[str, Any] | None = None,
        estimate_radii: bool = True,
        gate_sigmas: float = 4.0,
        solver: Callable[..., Any] | None = None,
        **ncca_options: Any,
    ) -> None:
        unknown = sorted(set(ncca_options) - _NCCA_OPTIONS)
        if unknown:
            close = difflib.get_close_matches(unknown[0], sorted(_NCCA_OPTIONS | _OWN_OPTIONS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"MPCPolicy got unknown option(s) {unknown}{hint}; known options: "
                f"{sorted(_NCCA_OPTIONS | _OWN_OPTIONS)}"
            )
        sim = getattr(env, "unwrapped", env)
        sc = getattr(sim, "scenario", None)
        check_positive("margin", margin, allow_zero=True)
        check_positive("margin_gain", margin_gain, allow_zero=True)
        check_positive("max_margin", max_margin, allow_zero=True)
        check_positive("plan_tolerance", plan_tolerance)
        check_positive("warm_iterations", warm_iterations, integer=True)
        check_positive("error_budget", error_budget)
        check_positive("gate_sigmas", gate_sigmas)
        if fine_radius is not None:
            check_positive("fine_radius", fine_radius)
        if not isinstance(estimate_radii, bool):
            raise ValueError(f"estimate_radii must be True or False, got {estimate_radii!r}")
        noise = self._parse_noise_model(noise_model, sc)
        u_max = float(sc.u_max) if sc is not None else math.inf
        if fine_u_max is not None:
            check_positive("fine_u_max", fine_u_max)
            if fine_u_max > u_max:
                raise ValueError(f"fine_u_max must be <= u_max = {u_max}, got {fine_u_max!r}")
        grown = min(float(margin) + float(margin_gain) * noise.drive_noise * u_max, float(max_margin))
        super().__init__(
            env,
            seed,
            margin=max(float(margin), grown),
            replan_tolerance=replan_tolerance,
            solver=None,
            **{**(MPC_NCCA_DEFAULTS if not noise.exact else {}), **ncca_options},
        )
        if solver is not None and not callable(solver):
            raise TypeError(
                f"solver must be callable like stressbot_gym.planning.nc.solve_min_effort, got {solver!r}"
            )
        self._base_solver = solver if solver is not None else self.solver
        # The NC call of the base class passes the scenario's u_max: cap it for the fine plans here.
        self.solver = self._capped_solver
        self.noise_model = noise
        self.plan_tolerance = float(plan_tolerance)
        self.warm_iterations = int(warm_iterations)
        self.error_budget = float(error_budget)
        self.fine_u_max = None if fine_u_max is None else float(fine_u_max)
        self.fine_radius = None if fine_radius is None else float(fine_radius)
        self.estimate_radii = estimate_radii
        # self.robot is the model the policy plans and predicts with (the base classes read it): the
        # nominal one until the estimator has seen turns, then one with the estimated radii.
        self.nominal_robot: RobotModel = self.robot
        # The turning radius handed to the NC solver: a float (lattice method) or per-robot radii.
        self._solver_radius: float | FloatArray = self.robot.solver_radius
        self._noisy = not noise.exact
        self.estimator = RobotEstimator(
            self.nominal_robot.turning_radius.copy(),
            self.scenario.n_robots,
            radius_spread=noise.turning_radius_spread if estimate_radii else 0.0,
            turn_noise=noise.turn_noise,
            gate_sigmas=gate_sigmas,
        )
        self._u_cap = u_max
        self._plan_cap = u_max
        self._last: tuple[FloatArray, FloatArray, int, float] | None = None
        self._clear_info()

    @staticmethod
    def _parse_noise_model(noise_model: Any, scenario: Any) -> Actuation:
        if noise_model is None:
            act = getattr(scenario, "actuation", None)
            return act if isinstance(act, Actuation) else Actuation()
        if isinstance(noise_model, Actuation):
            return noise_model
        if isinstance(noise_model, Mapping):
            known = {f.name for f in fields(Actuation)}
            unknown = sorted(set(noise_model) - known)
            if unknown:
                raise ValueError(f"noise_model has unknown key(s) {unknown}; known: {sorted(known)}")
            return Actuation(**dict(noise_model))
        raise ValueError(
            f"noise_model must be an Actuation, a mapping of its fields or None, got {noise_model!r}"
        )

    # -- episode bookkeeping ---------------------------------------------------------------------------

    def _clear_info(self) -> None:
        super()._clear_info()
        if not hasattr(self, "estimator"):
            return  # called by the base constructor before the estimator exists
        self.info.update(
            {
                "n_warm_replans": 0,
                "n_warm_rejected": 0,
                "warm_time": 0.0,
                "n_fine_plans": 0,
                "n_per_robot_solves": 0,
                "u_fine": self._u_fine(),
                "margin": self.margin,
                "n_misfires_detected": 0,
                "misfires": [],
            }
        )
        self._report_estimates()

    def _begin_episode(self) -> None:
        super()._begin_episode()
        if not hasattr(self, "estimator"):
            return
        self.estimator.reset()
        self.robot = self.nominal_robot
        self._last = None
        self._plan_cap = float(self.scenario.u_max)

    def _report_estimates(self) -> None:
        est = self.estimator
        self.info["radius_estimates"] = est.radii.tolist()
        self.info["radius_rel_std"] = est.relative_std.tolist()
        self.info["n_radius_observations"] = est.n_turns.tolist()

    # -- estimation ------------------------------------------------------------------------------------

    def _act(self, positions: FloatArray, headings: FloatArray, goals: FloatArray) -> tuple[int, float]:
        self._observe(positions, headings)
        g, u = super()._act(positions, headings, goals)
        self._last = (positions, headings, int(g), float(u))
        return g, u

    def _observe(self, P: FloatArray, H: FloatArray) -> None:
        """Feed the step just taken (previous state, action, observed state) to the estimator."""
        if self._last is None:
            return
        P0, H0, g, u = self._last
        mis = self.estimator.update(P0, H0, P, H, self.robot.members[g], u)
        if mis.any():
            self.info["n_misfires_detected"] += int(mis.sum())
            for j in np.flatnonzero(mis).tolist():
                if len(self.info["misfires"]) < 100:
                    self.info["misfires"].append([self.info["n_steps"] - 1, j])
        if self.estimator.active:
            self.robot = replace(self.nominal_robot, turning_radius=self.estimator.radii)
            self._report_estimates()

    def _u_fine(self) -> float:
        """Input cap of the final approach, from the noise model and the estimates' uncertainty."""
        u_max = float(self.scenario.u_max)
        if self.fine_u_max is not None:
            return self.fine_u_max
        s2 = self.noise_model.turn_noise**2
        if self.estimator.active:
            s2 += float(np.mean(self.estimator.relative_std**2))
        if s2 <= 0.0:
            return u_max
        r = float(np.min(self.nominal_robot.turning_radius))
        return min(
            u_max, math.sqrt(self.error_budget * float(self.scenario.goal_tolerance) * r / math.sqrt(s2))
        )

    # -- planning --------------------------------------------------------------------------------------

    def _capped_solver(self, *args: Any, u_max: float, **kwargs: Any) -> Any:
        return self._base_solver(*args, u_max=min(float(u_max), self._u_cap), **kwargs)

    def _call_nc(self, P: FloatArray, H: FloatArray, G: FloatArray) -> tuple[Any, np.ndarray, FloatArray]:
        """The base class's NC call, with the solver given :attr:`_solver_radius` as the turning radius."""
        planning = self.robot
        n = planning.n_robots
        r = self._solver_radius
        self.robot = replace(planning, turning_radius=np.full(n, r) if np.isscalar(r) else np.asarray(r))
        try:
            return super()._call_nc(P, H, G)
        finally:
            self.robot = planning

    def _replan(self, P: FloatArray, H: FloatArray, G: FloatArray) -> bool:
        """Warm correction of the remaining plan if it still lands within ``plan_tolerance``, else cold NC."""
        plan = self.plan
        if plan is not None and plan.remaining > 0:
            warm = self._warm_replan(plan, P, H, G)
            if warm is not None:
                self.plan = warm
                self._collision_at = self._first_collision(warm)
                return True
        return self._cold_replan(P, H, G)

    def _cold_replan(self, P: FloatArray, H: FloatArray, G: FloatArray) -> bool:
        u_max = float(self.scenario.u_max)
        radii = self.robot.turning_radius
        uniform = bool(np.all(radii == radii[0]))
        if self._noisy:
            u_fine = self._u_fine()
            self.info["u_fine"] = u_fine
            reach = self.fine_radius
            if reach is None:
                k = self.n_steps or 8 * self.scenario.n_robots
                reach = k * u_fine / (2.0 * self.scenario.n_groups)
            if u_fine < u_max and float(np.hypot(*(P - G).T).max()) <= reach:
                self._u_cap = self._plan_cap = u_fine
                self._solver_radius = float(radii[0]) if uniform else radii.copy()
                try:
                    if super()._replan(P, H, G):
                        self.info["n_fine_plans"] += 1
                        return True
                finally:
                    self._u_cap = u_max
        self._plan_cap = u_max
        # Coarse plans keep the lattice method (one shared radius); _solve polishes them per robot.
        self._solver_radius = float(radii[0]) if uniform else float(np.mean(radii))
        return super()._replan(P, H, G)

    def _solve(self, P: FloatArray, H: FloatArray, G: FloatArray) -> NCPlan | None:
        plan = super()._solve(P, H, G)
        radii = self.robot.turning_radius
        shared = np.isscalar(self._solver_radius) and np.all(radii == self._solver_radius)
        if plan is None or shared:
            return plan
        # The solver used one shared radius: correct the plan on the per-robot model.
        t0 = time.perf_counter()
        u, _ = self._newton(P, H, G, plan.sequence, plan.u, self._plan_cap)
        self.info["nc_time"] += time.perf_counter() - t0
        fixed = self._make_plan(
            P, H, G, plan.sequence, u, plan.solve_time, float(self.scenario.goal_tolerance)
        )
        k = 1.0 / radii
        far_apart = float(self.scenario.u_max) * float(k.max() - k.min()) > _PER_ROBOT_SPREAD
        if fixed.reaches_goals or not np.isscalar(self._solver_radius) or not far_apart:
            return fixed
        # Radii too far apart for a local correction (large spread): solve on the per-robot model.
        # With small spreads a failed correction is better left to the next retry's new sequence: at
        # level 0.05, re-solving after every failed correction raised evaluate.py's mean travel on
        # Random5 from 111 to 141.
        shared_r = self._solver_radius
        self._solver_radius = radii.copy()
        self.info["n_per_robot_solves"] += 1
        try:
            return super()._solve(P, H, G)
        finally:
            self._solver_radius = shared_r

    def _warm_replan(self, plan: NCPlan, P: FloatArray, H: FloatArray, G: FloatArray) -> NCPlan | None:
        """The remaining plan corrected from the observed state, or ``None`` if it lands too far off."""
        t0 = time.perf_counter()
        seq = plan.sequence[plan.index :]
        u, _ = self._newton(P, H, G, seq, plan.u[plan.index :], self._plan_cap)
        tol = self.plan_tolerance * float(self.scenario.goal_tolerance)
        new = self._make_plan(P, H, G, seq, u, 0.0, tol)
        self.info["warm_time"] += time.perf_counter() - t0
        if not new.reaches_goals:
            self.info["n_warm_rejected"] += 1
            return None
        self.info["n_warm_replans"] += 1
        self.info["plan_travel"].append(new.travel)
        return new

    def _newton(
        self, P: FloatArray, H: FloatArray, G: FloatArray, seq: np.ndarray, u0: FloatArray, cap: float
    ) -> tuple[FloatArray, bool]:
        robot = self.robot
        model = SwarmModel(
            P, H, G, robot.groups, np.asarray(seq, dtype=np.int64), cap, np.array(robot.turning_radius)
        )
        k = len(seq)
        return bounded_newton(
            model.residual_jacobian,
            np.clip(np.asarray(u0, dtype=np.float64), 0.0, cap),
            np.zeros(k),
            np.full(k, cap),
            tol=_POLISH_TOL,
            max_iter=self.warm_iterations,
        )

    def _make_plan(
        self,
        P: FloatArray,
        H: FloatArray,
        G: FloatArray,
        seq: np.ndarray,
        u: FloatArray,
        solve_time: float,
        tolerance: float,
    ) -> NCPlan:
        """``(seq, u)`` re-rolled on the planning model; it *reaches* if it lands within ``tolerance``."""
        seq = np.asarray(seq, dtype=np.int64)
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, float(self.scenario.u_max))
        return NCPlan.build(self.robot, P, H, G, seq, u, goal_tolerance=tolerance, solve_time=solve_time)


_OWN_OPTIONS = frozenset(inspect.signature(MPCPolicy.__init__).parameters) - {
    "self",
    "env",
    "seed",
    "ncca_options",
}
