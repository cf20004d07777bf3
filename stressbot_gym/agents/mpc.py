"""Receding-horizon closed-loop control of imperfect swarms (``mpc``): NC-CA plus feedback and estimation.

Under the robot imperfections of :mod:`stressbot_gym.sim.uncertainty` an open-loop NC plan is hopeless
with the paper's ``r = 0.05``: one unit of ``u`` turns a robot by 20 rad, so 0.25 % turn noise on a
70 rad turn is 0.18 rad of heading error per step.  The controller, however, observes the exact state
after every step.  :class:`MPCPolicy` is :class:`stressbot_gym.agents.ncca.NCCAPolicy` (Algorithm 1: NC
plans, swept collision checks, group-based random walks) with three additions:

*Feedback with warm-started re-plans.*  After every step whose outcome leaves ``replan_tolerance`` of
the plan's prediction, the rest of the plan is corrected from the observed state: bounded Gauss-Newton
(the NC solver's own polish, :func:`stressbot_gym.planning.nc.bounded_newton`) on the remaining activation
sequence, started from the remaining inputs.  The min-norm correction stays close to the old plan, so
the effort optimisation is kept, and a warm re-plan costs a small fraction of a cold NC solve
(``info["warm_time"] / info["n_warm_replans"]`` against ``nc_time / n_nc_calls``; the Robustness page,
docs/robustness.md, has the figures).  When the remaining sequence is too short (fewer inputs than the
2 n goal equations) the correction is a least-squares one.  A correction is accepted while its predicted
final error is within ``plan_tolerance``; otherwise a cold NC solve replaces the plan.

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

The options are :class:`MPCOptions` (MPC's own, and the NC-CA options it plans with); their table is
on the Planners page (docs/planners.md).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any, ClassVar

import numpy as np

from stressbot_gym.agents.ncca import NCCA_PAPER, NCCAOptions, NCCAPolicy
from stressbot_gym.agents.registry import PolicyOptions
from stressbot_gym.fields import as_options, check_flag, check_option_names, option, options_dataclass
from stressbot_gym.planning.estimation import RobotEstimator
from stressbot_gym.planning.nc import SwarmModel, bounded_newton
from stressbot_gym.planning.plan import NCPlan
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.sim.uncertainty import Actuation
from stressbot_gym.types import FloatArray
from stressbot_gym.validation import check_positive

__all__ = ["MPC_NOISY_NCCA", "MPCOptions", "MPCPolicy"]

MPC_NOISY_NCCA = NCCA_PAPER.replace(walk_candidates=4)
"""The NC-CA options MPC plans with when its noise model has an imperfection (and none are given): one
plan, followed to its first predicted collision, no tolerance cut, walks of 4 draws.  Under noise every
step deviates from its prediction and MPC keeps the plan by a warm correction to the goals; NC-CA's
default plan prefixes (cut at the state of least goal potential, or where the tolerance is entered) do
not end on the goals, so no correction could keep them and every step would be a cold solve
(docs/robustness.md).  For exact robots nothing ever deviates, and MPC plans with NC-CA's own defaults."""

_POLISH_TOL = 1e-10  # [length units] residual the Newton corrections aim for (the NC solver's own)
# [rad] spread of the turns at u_max across the estimated radii beyond which coarse plans go per robot
_PER_ROBOT_SPREAD = 1.0


def __getattr__(name: str) -> Any:
    # The old name of MPC_NOISY_NCCA, as the keyword dict it was.
    if name != "MPC_NCCA_DEFAULTS":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        "stressbot_gym.agents.mpc.MPC_NCCA_DEFAULTS is deprecated: use MPC_NOISY_NCCA (an NCCAOptions; "
        "MPC_NOISY_NCCA.changes() gives the keywords)",
        DeprecationWarning,
        stacklevel=2,
    )
    return MPC_NOISY_NCCA.changes()


@options_dataclass
class MPCOptions(PolicyOptions):
    """Every option of :class:`MPCPolicy`, checked when made; the table is on the Planners page.

    ``ncca`` holds the NC-CA options MPC plans with (``margin``, ``replan_tolerance``, ``solver`` and
    the rest, with NC-CA's meaning); ``MPCPolicy(env, seed, d=0.5)`` takes NC-CA's fields as keywords
    too, over the NC-CA options that apply (see ``ncca``).  Checks that need the scenario
    (``fine_u_max <= u_max``) are the policy's.
    """

    margin_gain: float = option(
        6.0,
        "Growth of NC-CA's `margin` with the drive noise: the margin used is `margin + margin_gain * "
        "drive_noise * u_max`, at most `max_margin` (6: both robots of a pair may overshoot a full drive "
        "by 3 standard deviations).",
    )
    max_margin: float = option(
        0.15,
        "Cap of the grown margin (the goals of the registered scenarios are at least 0.2 apart, so they "
        "stay reachable).",
        "length units",
    )
    plan_tolerance: float = option(
        0.25,
        "Largest predicted final distance to a goal at which a warm-corrected plan is kept.",
        "goal tolerances",
    )
    warm_iterations: int = option(20, "Gauss-Newton iterations of a warm re-plan.")
    error_budget: float = option(
        0.2, "Predicted final error one fine step may leave; sets `u_fine`.", "goal tolerances"
    )
    fine_u_max: float | None = option(
        None,
        "Fixed cap of the fine plans' inputs instead of the one derived from the noise model; at most "
        "`u_max`.  `None`: derived.",
        "length units",
    )
    fine_radius: float | None = option(
        None,
        "Distance to its goal within which every robot must be for cold plans to be fine ones; `None`: "
        "`k * u_fine / (2 m)` (k plan steps, m groups: about half of what a fine plan can drive a robot).",
        "length units",
    )
    noise_model: Actuation | None = option(
        None,
        "The imperfections the planner assumes: an `Actuation` or a mapping of its fields; `None`: the "
        "env's own `scenario.actuation`.  The true radii stay hidden.",
    )
    estimate_radii: bool = option(
        True,
        "Estimate each robot's turning radius online and plan with the estimates (without radius spread "
        "in the noise model the nominal radii are exact and are used).",
    )
    gate_sigmas: float = option(
        4.0,
        "Unwrapping gate of the radius filter (`stressbot_gym.planning.estimation.RobotEstimator`).",
        "standard deviations",
    )
    ncca: NCCAOptions | None = option(
        None,
        "The NC-CA options (an `NCCAOptions` or a mapping of its fields).  `None`: `MPC_NOISY_NCCA` when "
        "the noise model has an imperfection, else NC-CA's defaults; NC-CA fields given to `MPCPolicy` as "
        "keywords go over whichever applies.",
    )

    def __post_init__(self) -> None:
        for name in ("margin_gain", "max_margin"):
            check_positive(name, getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("plan_tolerance", "error_budget", "gate_sigmas"):
            check_positive(name, getattr(self, name))
            object.__setattr__(self, name, float(getattr(self, name)))
        check_positive("warm_iterations", self.warm_iterations, integer=True)
        object.__setattr__(self, "warm_iterations", int(self.warm_iterations))
        for name in ("fine_u_max", "fine_radius"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name))
                object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "estimate_radii", check_flag("estimate_radii", self.estimate_radii))
        object.__setattr__(self, "noise_model", _noise_model(self.noise_model))
        if self.ncca is not None:
            object.__setattr__(self, "ncca", as_options(NCCAOptions, self.ncca))

    @classmethod
    def keyword_names(cls) -> list[str]:
        """MPC's own data fields, then NC-CA's (the keywords ``MPCPolicy`` and ``--policy-options`` take)."""
        own = [f.name for f in fields(cls) if f.name != "ncca"]
        return [*own, *(n for n in NCCAOptions.keyword_names() if n not in own)]


def _noise_model(noise_model: Any) -> Actuation | None:
    if noise_model is None or isinstance(noise_model, Actuation):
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


class MPCPolicy(NCCAPolicy):
    """Receding-horizon NC-CA with online radius estimation and misfire detection (registry ``mpc``).

    Construct with the environment and options, ``MPCPolicy(env, seed, options)`` (an
    :class:`MPCOptions`), or with the fields of :class:`MPCOptions` and of
    :class:`~stressbot_gym.agents.ncca.NCCAOptions` as keywords, ``MPCPolicy(env, seed=0,
    error_budget=0.1, d=0.5)``.  The NC-CA options default to :data:`MPC_NOISY_NCCA` when the noise model
    has any imperfection, and to NC-CA's own defaults for exact robots.  Every option is in the tables of
    the Planners page (docs/planners.md).  The policy keeps its options as :attr:`mpc_options` and the
    NC-CA options it runs with (the grown margin included) as :attr:`options`.

    ``info`` adds to NC-CA's: ``n_warm_replans`` (accepted warm corrections), ``n_warm_rejected``,
    ``warm_time`` [s], ``n_fine_plans`` (cold plans with the fine cap), ``n_per_robot_solves``
    (coarse plans re-solved on the per-robot radii because the spread was too large to correct),
    ``u_fine``, ``margin``, ``radius_estimates`` and ``radius_rel_std`` (per robot, lists),
    ``n_radius_observations`` (per robot), ``n_misfires_detected`` and ``misfires``
    (``[step, robot]`` pairs, at most 100).

    Raises:
        ValueError: an option out of range, of the wrong kind or unknown (the message names it).
        TypeError: ``env`` is not a StressBot environment, or a non-callable ``solver``.
    """

    name = "mpc"
    OPTIONS: ClassVar[type[MPCOptions]] = MPCOptions  # type: ignore[assignment]
    """The options dataclass (:func:`stressbot_gym.agents.registry.option_names` lists its keywords)."""
    AUTO_PRESET: ClassVar[tuple[int, str] | None] = (14, "scale")
    """The preset ``evaluate.py`` (:func:`stressbot_gym.agents.registry.policy_options`) uses from 14 robots
    on when none is given: NC-CA's ``scale``, at NC-CA's threshold (chosen on exact robots; for noisy
    large swarms the threshold is open, docs/presets.md)."""

    def __init__(
        self, env: Any, seed: int | None = None, options: MPCOptions | None = None, **overrides: Any
    ) -> None:
        own_names = MPCOptions.field_names()
        own = {k: v for k, v in overrides.items() if k in own_names}
        ncca_overrides = {k: v for k, v in overrides.items() if k not in own_names}
        check_option_names("MPCPolicy", ncca_overrides, [*own_names, *NCCAOptions.field_names()])
        opts = as_options(MPCOptions, options).replace(**own)
        sim = getattr(env, "unwrapped", env)
        sc = getattr(sim, "scenario", None)
        noise = opts.noise_model
        if noise is None:
            act = getattr(sc, "actuation", None)
            noise = act if isinstance(act, Actuation) else Actuation()
        u_max = float(sc.u_max) if sc is not None else math.inf
        if opts.fine_u_max is not None and opts.fine_u_max > u_max:
            raise ValueError(f"fine_u_max must be <= u_max = {u_max}, got {opts.fine_u_max!r}")
        base = opts.ncca
        if base is None:
            base = MPC_NOISY_NCCA if not noise.exact else NCCAOptions()
        ncca = base.replace(**ncca_overrides)
        grown = min(ncca.margin + opts.margin_gain * noise.drive_noise * u_max, opts.max_margin)
        super().__init__(env, seed, ncca.replace(margin=max(ncca.margin, grown)))
        self.mpc_options = opts.replace(ncca=ncca, noise_model=noise)
        self._base_solver = self.solver
        # The NC call of the base class passes the scenario's u_max: cap it for the fine plans here.
        self.solver = self._capped_solver
        self.noise_model = noise
        self.plan_tolerance = opts.plan_tolerance
        self.warm_iterations = opts.warm_iterations
        self.error_budget = opts.error_budget
        self.fine_u_max = opts.fine_u_max
        self.fine_radius = opts.fine_radius
        self.estimate_radii = opts.estimate_radii
        # self.robot is the model the policy plans and predicts with (the base classes read it): the
        # nominal one until the estimator has seen turns, then one with the estimated radii.
        self.nominal_robot: RobotModel = self.robot
        # The turning radius handed to the NC solver: a float (lattice method) or per-robot radii.
        self._solver_radius: float | FloatArray = self.robot.solver_radius
        self._noisy = not noise.exact
        self.estimator = RobotEstimator(
            self.nominal_robot.turning_radius.copy(),
            self.scenario.n_robots,
            radius_spread=noise.turning_radius_spread if opts.estimate_radii else 0.0,
            turn_noise=noise.turn_noise,
            gate_sigmas=opts.gate_sigmas,
        )
        self._u_cap = u_max
        self._plan_cap = u_max
        self._last: tuple[FloatArray, FloatArray, int, float] | None = None
        self._clear_info()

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
        # With small spreads a failed correction is better left to the next retry's new sequence:
        # re-solving after every failed correction costs travel.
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
