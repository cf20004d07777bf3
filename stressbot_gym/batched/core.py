"""The batched simulator: ``N`` swarms of one scenario as arrays, stepped all at once (no gymnasium).

:class:`BatchedSwarms` owns the state of ``N`` independent episodes of one
:class:`~stressbot_gym.scenarios.Scenario` — ``(N, n, 2)`` positions and goals, ``(N, n)`` headings,
step counts, travel, per-robot distances and ``at_goal``, the true turning radii — and advances all
of them by eq. (2) with the batched swept collision detection of :mod:`stressbot_gym.sim.contact_kernels`
and the step stages of :mod:`stressbot_gym.batched.step_kernels`.

Equality contract: swarm ``i`` evolves exactly as one :class:`~stressbot_gym.envs.stressbot.StressBotEnv`
whose ``np_random`` is ``rngs[i]``: the same float64 state (bit for bit), the same reward parts,
the same random draws in the same order.  To get this, both envs run the same code: every step
stage is one kernel of :mod:`~stressbot_gym.batched.step_kernels` (the single env calls them on its
one swarm), the reset's features are the same functions there, and everything that draws random
numbers (sampling an episode, the uncertainty options, the PFSM control path) calls the single env's
own code per swarm with that swarm's generator.  The exact (``control="abstract"``, no uncertainty)
path draws nothing and is fully compiled.

This module does not import gymnasium.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from stressbot_gym.batched import step_kernels
from stressbot_gym.scenarios import REWARD_PARTS, Scenario
from stressbot_gym.sim import contact_kernels
from stressbot_gym.sim.geometry import CollisionWorld
from stressbot_gym.types import BoolArray, FloatArray, IntArray

__all__ = ["BatchStep", "BatchedSwarms"]

N_FEATURES = 8  # per robot, as stressbot_gym.envs.stressbot.OBS_FEATURES


def _kernels(jit: bool) -> SimpleNamespace:
    """The step's kernels, compiled or as their pure-python ``py_func`` (the reference path)."""
    names = ("actuate_exact", "displace", "observe", "post_step", "row_sums", "rewards")
    fns = {name: getattr(step_kernels, name) for name in names}
    fns["sweep_batch"] = contact_kernels.sweep_batch
    return SimpleNamespace(**{name: fn if jit else fn.py_func for name, fn in fns.items()})


@dataclass(frozen=True, eq=False)
class BatchStep:
    """What one batched step produced (arrays over the ``N`` swarms)."""

    reward: FloatArray
    """``(N,)`` sum of the weighted parts."""
    parts: dict[str, FloatArray]
    """Weighted reward parts, ``(N,)`` each, keyed by :data:`~stressbot_gym.scenarios.REWARD_PARTS`."""
    terminated: BoolArray
    """``(N,)`` every goal reached, or a contact with ``collision="terminate"``."""
    collisions: IntArray
    """``(N,)`` contact events this step."""
    step_travel: FloatArray
    """``(N,)`` distance driven this step, summed over robots."""


class BatchedSwarms:
    """``N`` swarms of one scenario, stepped together.

    Args:
        scenario: the resolved scenario (``StressBotEnv(...).scenario``).
        world: its collision world (the single env's ``world``; supplies obstacle clearances when
            sampling episodes and the static geometry of the sweep).
        num_envs: ``N``.
        jit: run the kernels compiled by numba (default) or as plain python (the slow reference
            path; both give identical results).

    ``rngs[i]`` is swarm ``i``'s generator; the owner sets it before :meth:`reset` (the vector env
    seeds it as the single env's ``reset(seed=...)`` would).  State arrays are replaced, never
    written in place, so arrays handed out (e.g. in infos) stay valid.
    """

    def __init__(self, scenario: Scenario, world: CollisionWorld, num_envs: int, *, jit: bool = True) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.scenario = scenario
        self.world = world
        self.num_envs = N = int(num_envs)
        sc = scenario
        n = sc.n_robots
        self.n_robots = n
        self._members = sc.members
        self._drive_unit, self._turn_radius = step_kernels.actuation_tables(self._members, sc.turning_radius)
        self._exact = sc.actuation.exact and sc.actuation.control == "abstract"
        self._stop = sc.collision != "pass"
        self._clip_obs = sc.collision == "pass"
        self._scale = np.asarray(sc.arena_size, dtype=np.float64)
        self._obs_scale = 2.0 / self._scale
        self._weight_arr = np.array([float(sc.reward_weights[p]) for p in REWARD_PARTS])
        self._static = contact_kernels.static_world(world)
        self._jit = bool(jit)
        self._k = _kernels(self._jit)
        self._no_record = (
            np.empty((0, 0)),
            np.empty((0, 0), dtype=np.int64),
            np.empty((0, 0), dtype=np.int64),
        )
        self.rngs: list[np.random.Generator | None] = [None] * N
        self._no_misfire = np.zeros((N, n), dtype=bool)
        self._no_misfire.flags.writeable = False  # shared by every exact step's info
        self.positions: FloatArray = np.zeros((N, n, 2))
        self.headings: FloatArray = np.zeros((N, n))
        self.cos_sin: FloatArray = np.zeros((N, n, 2))
        self.goals: FloatArray = np.zeros((N, n, 2))
        self._goal_obs: FloatArray = np.zeros((N, n, 2))
        self.true_turning_radius: FloatArray = np.broadcast_to(sc.turning_radius, (N, n)).copy()
        self.steps: IntArray = np.zeros(N, dtype=np.int64)
        self.travel: FloatArray = np.zeros(N)
        self.distances: FloatArray = np.zeros((N, n))
        self.dist_sum: FloatArray = np.zeros(N)
        self.at_goal: BoolArray = np.zeros((N, n), dtype=bool)
        self.is_success: BoolArray = np.zeros(N, dtype=bool)
        self.misfires: BoolArray = np.zeros((N, n), dtype=bool)
        self.realised_drive: FloatArray = np.zeros((N, n))
        self.realised_turn: FloatArray = np.zeros((N, n))
        self.collisions: IntArray = np.zeros(N, dtype=np.int64)
        self.step_travel: FloatArray = np.zeros(N)
        self.parts: dict[str, FloatArray] = {p: np.zeros(N) for p in REWARD_PARTS}
        self._obs = np.zeros((N, n * N_FEATURES), dtype=np.float32)
        self._order = np.tile(np.arange(n, dtype=np.int64), (N, 1))  # the kernel's broad-phase order
        self.last_contacts: tuple[FloatArray, IntArray, IntArray] | None = None

    # ------------------------------------------------------------------ reset
    def reset(self, envs: IntArray) -> None:
        """Start a new episode in each swarm of ``envs`` (indices), drawing from its generator."""
        idx = np.asarray(envs, dtype=np.int64)
        if idx.size == 0:
            return
        sc, n = self.scenario, self.n_robots
        P = np.empty((idx.size, n, 2))
        H = np.empty((idx.size, n))
        G = np.empty((idx.size, n, 2))
        R = np.empty((idx.size, n))
        for j, i in enumerate(idx.tolist()):
            rng = self.rngs[i]
            if rng is None:
                raise RuntimeError(f"sub-env {i} has no generator; seed it before reset")
            # the single env's reset: the episode's layout first, then the true radii
            P[j], H[j], G[j] = sc.sample(rng, self.world)
            R[j] = sc.actuation.sample_radii(rng, sc.robot)
        cs = step_kernels.heading_cos_sin(H)
        goal_obs = np.empty((idx.size, n, 2))
        obs = np.empty((idx.size, n * N_FEATURES), dtype=np.float32)
        self._k.observe(P, cs, G, self._obs_scale, self._scale, self._clip_obs, goal_obs, obs)
        self.positions = _put(self.positions, idx, P)
        self.headings = _put(self.headings, idx, H)
        self.cos_sin = _put(self.cos_sin, idx, cs)
        self.goals = _put(self.goals, idx, G)
        self._goal_obs = _put(self._goal_obs, idx, goal_obs)
        self._obs = _put(self._obs, idx, obs)
        self.true_turning_radius = _put(self.true_turning_radius, idx, R)
        dist = step_kernels.goal_distances(P, G)
        self.distances = _put(self.distances, idx, dist)
        self.dist_sum = _put(self.dist_sum, idx, dist.sum(axis=1))
        self.at_goal = _put(self.at_goal, idx, dist <= sc.goal_tolerance)
        self.is_success = self.at_goal.all(axis=1)
        self.steps = _put(self.steps, idx, 0)
        self.travel = _put(self.travel, idx, 0.0)
        self.step_travel = _put(self.step_travel, idx, 0.0)
        self.collisions = _put(self.collisions, idx, 0)
        self.misfires = _put(self.misfires, idx, False)
        self.realised_drive = _put(self.realised_drive, idx, 0.0)
        self.realised_turn = _put(self.realised_turn, idx, 0.0)
        self.parts = {p: _put(v, idx, 0.0) for p, v in self.parts.items()}

    # ------------------------------------------------------------------ step
    def step(
        self, group: IntArray, u: FloatArray, live: BoolArray | None = None, *, record: bool = False
    ) -> BatchStep:
        """Advance every swarm by one validated action ``(group[i], u[i])``.

        Swarms with ``live[i] == False`` do not move and draw nothing (the vector env resets them right
        after).  ``record=True`` keeps the contacts in :attr:`last_contacts` ``(time, robot, other)``
        arrays of shape ``(N, capacity)``, the first ``collisions[i]`` entries of row ``i`` valid.
        """
        sc = self.scenario
        N, n = self.num_envs, self.n_robots
        if live is not None:
            u = np.where(live, u, 0.0)
        k = self._k
        disp = np.empty((N, n, 2))
        if self._exact:
            drive = np.empty((N, n))
            dtheta = np.empty((N, n))
            k.actuate_exact(group, u, self._drive_unit, self._turn_radius, self.cos_sin, drive, dtheta, disp)
            misfire = self._no_misfire
        else:
            drive = np.zeros((N, n))
            dtheta = np.zeros((N, n))
            misfire = np.zeros((N, n), dtype=bool)
            envs = range(N) if live is None else np.flatnonzero(live).tolist()
            for i in envs:
                g = int(group[i])
                act = sc.actuation(
                    self.rngs[i],
                    self._members[g],
                    float(u[i]),
                    self.true_turning_radius[i],
                    group=g,
                    robot=sc.robot,
                )
                drive[i], dtheta[i], misfire[i] = act.drive, act.dtheta, act.misfire
            k.displace(drive, self.cos_sin, disp)
        end = np.empty((N, n, 2))
        frac = np.empty((N, n))
        ncoll = np.empty(N, dtype=np.int64)
        if record:
            s = self._static
            cap = n * (n + s[3].shape[0] + 1) + n * n + 1
            rec = (np.empty((N, cap)), np.empty((N, cap), dtype=np.int64), np.empty((N, cap), dtype=np.int64))
        else:
            rec = self._no_record
        w, h, r, boxes, C, V, Nrm, S = self._static
        k.sweep_batch(
            self.positions,
            disp,
            self._stop,
            w,
            h,
            r,
            boxes,
            C,
            V,
            Nrm,
            S,
            end,
            frac,
            ncoll,
            *rec,
            self._order,
        )
        self.last_contacts = rec if record else None
        headings = np.empty((N, n))
        cs = np.empty((N, n, 2))
        realised = np.empty((N, n))
        dist = np.empty((N, n))
        obs = np.empty((N, n * N_FEATURES), dtype=np.float32)
        k.post_step(
            end, frac, drive, dtheta, self.headings, self.cos_sin, self.goals, self._goal_obs,
            self._obs_scale, self._scale, self._clip_obs, self.positions, self.distances,
            headings, cs, realised, dist, obs,
        )  # fmt: skip
        step_travel = k.row_sums(realised)
        dist_sum = k.row_sums(dist)
        self.positions = end
        self.headings, self.cos_sin = headings, cs
        self.misfires = misfire
        self.realised_drive = realised
        self.realised_turn = dtheta
        self.step_travel = step_travel
        self.travel = self.travel + step_travel
        self.steps = self.steps + 1
        self.collisions = ncoll
        self._obs = obs
        old_dist_sum = self.dist_sum
        self.distances, self.dist_sum = dist, dist_sum
        at_goal = np.empty((N, n), dtype=bool)
        is_success = np.empty(N, dtype=bool)
        parts = np.empty((len(REWARD_PARTS), N))
        reward = np.empty(N)
        terminated = np.empty(N, dtype=bool)
        k.rewards(
            dist, sc.goal_tolerance, old_dist_sum, dist_sum, step_travel, ncoll, self._weight_arr,
            step_kernels.COMPENSATED_SUM, sc.collision == "terminate", at_goal, is_success, parts, reward,
            terminated,
        )  # fmt: skip
        self.at_goal, self.is_success = at_goal, is_success
        self.parts = dict(zip(REWARD_PARTS, parts, strict=True))
        return BatchStep(reward, self.parts, terminated, ncoll, step_travel)

    # ------------------------------------------------------------------ observation
    def observation(self) -> np.ndarray:
        """``(N, 8 n)`` float32 observations, robot-major, as ``StressBotEnv``'s (see its docstring).

        The array is new after every step and reset, so it may be handed out without a copy.
        """
        return self._obs

    @property
    def nbytes(self) -> int:
        """Bytes held by the state arrays (generators not included)."""
        total = 0
        for v in vars(self).values():
            if isinstance(v, np.ndarray):
                total += v.nbytes
        return total + sum(v.nbytes for v in self.parts.values())


def _put(arr: np.ndarray, idx: IntArray, values: object) -> np.ndarray:
    """A copy of ``arr`` with rows ``idx`` set (state arrays are never written in place)."""
    out = arr.copy()
    out[idx] = values
    return out
