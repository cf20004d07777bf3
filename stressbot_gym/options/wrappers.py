"""RL options that expose the physics of a StressBot env: composable Gymnasium wrappers.

* :class:`StructuredAction`: ``(group, whole turns c, heading change phi)`` decoding exactly to
  ``u = 2 pi r c + r phi`` (members drive ``u``, every other robot turns by exactly ``phi`` modulo
  ``2 pi``), as ``MultiDiscrete([m, n_c, n_phi])``, ``Discrete(m n_c n_phi)`` or ``Box``.
* :class:`EgocentricObservation`: per robot, goal distance and bearing relative to its heading, its
  heading, group bits and gaps to the nearest robot, obstacle and wall
  (:mod:`stressbot_gym.options.features`);
  ``scale="u_max"`` or ``"footprint"`` makes it invariant to the arena size; ``paths=True`` measures
  the goal along the shortest obstacle-avoiding path and adds the bearings of the nearest robot,
  obstacle and wall.
* :class:`CollisionAwareAction`: limits the native ``u`` to the activated group's collision-free input
  (the env's own swept geometry), so no commanded motion ends in a contact.
* :class:`CollisionFreeMask`: ``action_masks()`` for sb3-contrib's ``MaskablePPO``: only the
  discrete actions whose ``u`` is collision-free are allowed (no commanded contact, no wasted step).
* :class:`PadGroupsAction`: the binned ``Discrete(m * n_bins)`` action and its mask offered for
  ``M >= m`` groups, so envs of every group count share one action space (the generalist).
* :class:`RewardOptions`: adds named reward parts (``info["reward_<part>"]``): potential-based shaping
  ``gamma Phi(s') - Phi(s)``, the paper's effort (eq. 8) and an extra per-contact penalty.

Order of composition (outermost first), as :func:`make_rl_env` builds it::

    [PadGroupsAction ->] [CollisionFreeMask ->] StructuredAction | DiscreteAction
        -> CollisionAwareAction -> RewardOptions -> EgocentricObservation -> gym.make(native id)

The action wrappers and :class:`RewardOptions` take the *native* ``(group, u)`` action from the
wrapper outside them; the observation wrapper may sit anywhere.  The arithmetic lives in
:mod:`stressbot_gym.options.arithmetic` and :mod:`stressbot_gym.options.features` (no gymnasium there).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from stressbot_gym import validation
from stressbot_gym.envs.adapters import _native_space, wrap
from stressbot_gym.options import features
from stressbot_gym.options.arithmetic import (
    TWO_PI,
    common_radius,
    goal_potential,
    max_turns,
    paper_effort,
    structured_input,
)
from stressbot_gym.options.rl_options import (
    ACTION_FORMS,
    COLLISION_AWARE_MODES,
    DEFAULT_N_PHI,
    LOOKAHEAD_DEPTHS,
    OBSERVATIONS,
    STRUCTURED_ACTIONS,
    RLOptions,
    check_reward_weights,
)
from stressbot_gym.sim.contact_kernels import free_inputs_of
from stressbot_gym.sim.geometry import _convex_hull_ccw
from stressbot_gym.sim.paths import PathField

__all__ = [
    "ACTION_FORMS",
    "OBSERVATIONS",
    "CollisionAwareAction",
    "CollisionFreeMask",
    "EgocentricObservation",
    "PadGroupsAction",
    "RLOptions",
    "RewardOptions",
    "StructuredAction",
    "group_free_inputs",
    "make_rl_env",
    "wrap_rl_env",
]


def _base(env: gym.Env) -> Any:
    base = env.unwrapped
    if not hasattr(base, "scenario") or not hasattr(base, "world"):
        raise TypeError(f"expected a StressBot env (with .scenario and .world), got {type(base).__name__}")
    return base


class StructuredAction(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """``(group, c, phi)`` -> native ``(group, u = 2 pi r c + r phi)`` for robots sharing one radius ``r``.

    Args:
        env: a StressBot env with the native ``(group, u)`` action (possibly wrapped).
        form: ``"multidiscrete"`` -> ``MultiDiscrete([m, n_c, n_phi])``, action ``(g, c, k)`` with
            ``phi = 2 pi k / n_phi``; ``"discrete"`` -> ``Discrete(m n_c n_phi)``, index
            ``(g n_c + c) n_phi + k``; ``"box"`` -> ``Box(-1, 1, (m + 2,))``: group ``argmax a[:m]``
            (ties to the lowest), ``c = round((a[m] + 1) / 2 (n_c - 1))``,
            ``phi = pi (a[m+1] + 1)`` taken modulo ``2 pi`` (entries clipped to ``[-1, 1]`` first).
        n_turns: ``n_c``, the whole-turn counts ``0 .. n_c - 1`` offered; default every count that fits
            in ``u_max`` at ``phi = 0``.
        n_phi: heading-change bins of the discrete forms.

    A ``c`` that would push ``u`` above ``u_max`` (for a large ``phi``) is clipped to the most whole
    turns that fit (:func:`~stressbot_gym.options.arithmetic.structured_input`), so ``phi`` is always
    exact.  Raises ``ValueError`` at construction for per-robot radii, or when some offered ``phi``
    needs ``r phi > u_max``.  ``info["structured"]`` reports the decoded ``group, c, phi, u``.
    """

    def __init__(
        self,
        env: gym.Env,
        form: str = "multidiscrete",
        n_turns: int | None = None,
        n_phi: int = DEFAULT_N_PHI,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, form=form, n_turns=n_turns, n_phi=n_phi)
        super().__init__(env)
        if form not in ACTION_FORMS:
            raise ValueError(f"form must be one of {ACTION_FORMS}, got {form!r}")
        self.n_groups, self.u_max = _native_space(env)
        self.r = common_radius(_base(env).scenario.turning_radius)
        if isinstance(n_phi, bool) or int(n_phi) != n_phi or n_phi < 1:
            raise ValueError(f"n_phi must be a positive integer, got {n_phi!r}")
        self.n_phi = int(n_phi)
        # The largest heading change each form can ask for (box: anything below 2 pi).
        phi_top = TWO_PI * (self.n_phi - 1) / self.n_phi if form != "box" else TWO_PI
        if self.r * phi_top > self.u_max * (1.0 + 1e-12):
            raise ValueError(
                f"r = {self.r:.6g} turns at most u_max / r = {self.u_max / self.r:.6g} rad per step, "
                f"less than the largest heading change {phi_top:.6g} rad of this form; the structured "
                f"action needs 2 pi r <= u_max (or, for the discrete forms, fewer phi bins)"
            )
        c_fit = max_turns(self.r, self.u_max)
        self.n_turns = c_fit + 1 if n_turns is None else int(n_turns)
        if self.n_turns < 1:
            raise ValueError(f"n_turns must be >= 1, got {n_turns!r}")
        self.form = form
        if form == "multidiscrete":
            self.action_space = spaces.MultiDiscrete([self.n_groups, self.n_turns, self.n_phi])
        elif form == "discrete":
            self.action_space = spaces.Discrete(self.n_groups * self.n_turns * self.n_phi)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(self.n_groups + 2,), dtype=np.float32)
        self.last: dict[str, float] = {}

    def decode(self, action: Any) -> tuple[int, int, float]:
        """``(group, c requested, phi)`` of an action of :attr:`action_space`; ``ValueError`` if invalid."""
        a = np.asarray(action)
        if self.form == "box":
            a = a.astype(np.float64)
            if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
                raise ValueError(
                    f"expected a finite action of shape {self.action_space.shape}, got {action!r}"
                )
            g = int(np.argmax(a[: self.n_groups]))
            c = round((min(max(a[-2], -1.0), 1.0) + 1.0) / 2.0 * (self.n_turns - 1))
            phi = math.pi * (min(max(a[-1], -1.0), 1.0) + 1.0)
            return g, c, (phi if phi < TWO_PI else 0.0)
        if not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"expected an integer action of {self.action_space}, got {action!r}")
        if self.form == "discrete":
            n = int(self.action_space.n)
            if a.shape not in ((), (1,)) or not 0 <= int(a.reshape(())) < n:
                raise ValueError(f"expected an integer action in [0, {n}), got {action!r}")
            rest, k = divmod(int(a.reshape(())), self.n_phi)
            g, c = divmod(rest, self.n_turns)
        else:
            if a.shape != (3,):
                raise ValueError(f"expected an integer triple (group, c, phi bin), got {action!r}")
            g, c, k = (int(v) for v in a)
            if not (0 <= g < self.n_groups and 0 <= c < self.n_turns and 0 <= k < self.n_phi):
                raise ValueError(
                    f"expected group in [0, {self.n_groups}), c in [0, {self.n_turns}) and phi bin in "
                    f"[0, {self.n_phi}), got {action!r}"
                )
        return g, c, TWO_PI * k / self.n_phi

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        """Decode to the native ``(group, u)``."""
        g, c, phi = self.decode(action)
        u, c_used = structured_input(c, phi, self.r, self.u_max)
        self.last = {"group": g, "c": c_used, "phi": phi, "u": u}
        return g, np.array([u])

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(self.action(action))
        info["structured"] = dict(self.last)
        return obs, reward, terminated, truncated, info


class CollisionAwareAction(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Limit the native ``u`` to the activated group's collision-free input.

    Before each step the group's members' straight motion by ``u`` is swept through the env's own
    collision world (:func:`~stressbot_gym.options.arithmetic.free_input`); ``u`` becomes the largest
    contact-free ``u' <= u``.

    Args:
        mode: ``"clip"``: ``u' = min(u, u_free)`` (the non-members' heading change changes with it);
            ``"turns"``: take whole turns ``2 pi r`` off ``u`` until it is free, so every non-member's
            heading change is kept; where even ``u mod 2 pi r`` collides it falls back to ``u_free``
            (``info["heading_kept"]`` is False then).  ``"turns"`` needs one shared radius.

    The motion is predicted from the nominal eq. (2); with the uncertainty options (noise, PFSM
    misreads) the realised motion can still collide.  ``info`` gains ``u_requested`` and ``u_applied``.
    """

    MODES = COLLISION_AWARE_MODES

    def __init__(self, env: gym.Env, mode: str = "clip") -> None:
        gym.utils.RecordConstructorArgs.__init__(self, mode=mode)
        super().__init__(env)
        if mode not in self.MODES:
            raise ValueError(f"mode must be one of {self.MODES}, got {mode!r}")
        _native_space(env)
        base = _base(env)
        self.mode = mode
        self._members = np.asarray(base.scenario.members, dtype=bool)
        self._turn = TWO_PI * common_radius(base.scenario.turning_radius) if mode == "turns" else 0.0
        self.last: dict[str, Any] = {}

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        """The native action with ``u`` limited to its collision-free part."""
        base = self.env.unwrapped
        g, u = base.check_action(action)
        cos_sin = np.stack((np.cos(base.headings), np.sin(base.headings)), axis=-1)
        query = ([0], [g], [u])  # one swarm, one group: the batched option env's query for one row
        P, cs = base.positions[None], cos_sin[None]
        free = float(free_inputs_of(base.static_world, P, cs, self._members, *query)[0])
        applied, kept = free, free == u
        if self.mode == "turns" and free < u:
            k = math.ceil((u - free) / self._turn - 1e-12)
            candidate = u - k * self._turn
            if 0.0 <= candidate <= free:
                applied, kept = candidate, True
        self.last = {"u_requested": u, "u_applied": applied, "heading_kept": kept}
        return g, np.array([applied])

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(self.action(action))
        info.update(self.last)
        return obs, reward, terminated, truncated, info


def group_free_inputs(env: gym.Env) -> np.ndarray:
    """``(m,)``: each group's collision-free input at ``u_max`` in the current state
    (:func:`~stressbot_gym.options.arithmetic.free_input`, computed by the compiled
    :func:`~stressbot_gym.sim.contact_kernels.free_inputs_of`); a group with no member gets ``u_max``."""
    base = _base(env)
    sc = base.scenario
    cos_sin = np.stack((np.cos(base.headings), np.sin(base.headings)), axis=-1)
    members = np.asarray(sc.members, dtype=bool)
    free = np.full(members.shape[0], float(sc.u_max))
    groups = np.flatnonzero(members.any(axis=1))
    if groups.size:
        rows = (np.zeros(groups.size), groups, np.full(groups.size, sc.u_max))
        free[groups] = free_inputs_of(base.static_world, base.positions[None], cos_sin[None], members, *rows)
    return free


class CollisionFreeMask(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Expose ``action_masks()`` (sb3-contrib's ``MaskablePPO``): the actions whose native ``u`` is
    collision-free in the current state.

    Wraps a flat ``Discrete`` action adapter (``wrappers.DiscreteAction`` or a ``StructuredAction`` of
    form ``"discrete"``).  Action ``i`` decodes to ``(g, u)`` and is allowed iff ``u <= u_free[g]``
    (:func:`group_free_inputs`), so a masked policy never commands a motion that ends in a contact and
    never wastes a step on an input the collision-aware option would cut to zero.  When every action
    is blocked (every group has a member pressed against something, possible with no empty group)
    all actions are allowed and the :class:`CollisionAwareAction` inside, if any, limits ``u``.

    Args:
        lookahead: ``None`` (default), ``"live"``: also refuse the collision-free actions after which
            the swarm is *locked* (every group blocked; one step of look-ahead,
            :mod:`stressbot_gym.options.live`), unless none is left; ``"live2"`` / ``"live4"`` /
            ``"live8"``: keep the actions after which the longest chain of collision-free, unlocking
            steps that a depth-first search finds (up to 2, 4 or 8 steps in all) is longest;
            ``"steerable"``: the one-step test, and also refuse the actions after which some blocked
            robot could not be turned next step.  ``make_rl_env``'s ``mask`` names
            the same values.
    """

    DEPTHS: ClassVar[dict[str, int]] = LOOKAHEAD_DEPTHS
    """Steps of look-ahead of each ``lookahead`` (:func:`stressbot_gym.options.live.live_masks`)."""
    LOOKAHEADS = (None, *DEPTHS)

    def __init__(self, env: gym.Env, lookahead: str | None = None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, lookahead=lookahead)
        super().__init__(env)
        space = env.action_space
        if not isinstance(space, spaces.Discrete) or not isinstance(env, gym.ActionWrapper):
            raise TypeError(f"CollisionFreeMask needs a Discrete action adapter around the env, got {space}")
        if lookahead not in self.LOOKAHEADS:
            raise ValueError(f"lookahead must be one of {self.LOOKAHEADS}, got {lookahead!r}")
        base = _base(env)
        decoded = [env.action(i) for i in range(int(space.n))]
        self._group = np.array([g for g, _ in decoded])
        self._u = np.array([float(np.asarray(u).reshape(())) for _, u in decoded])
        self.lookahead = lookahead
        if lookahead is not None:
            sc = base.scenario
            self._static = base.static_world
            self._members = np.asarray(sc.members, dtype=bool)
            self._radius = np.broadcast_to(np.asarray(sc.turning_radius, dtype=np.float64), (sc.n_robots,))
            positive = self._u[self._u > 0.0]
            self.u_live = float(positive.min()) if positive.size else float(sc.u_max)

    def action_masks(self) -> np.ndarray:
        """``(n_actions,)`` bool: True where the action is collision-free now (and keeps the swarm live)."""
        if self.lookahead is None:
            return self.masks_from_free(group_free_inputs(self.env))
        base = self.env.unwrapped
        free = group_free_inputs(self.env)[None]
        return self.masks_from_free(free, base.positions[None], base.headings[None])[0]

    def masks_from_free(
        self, free: np.ndarray, positions: np.ndarray | None = None, headings: np.ndarray | None = None
    ) -> np.ndarray:
        """``(..., n_actions)`` bool masks from ``(..., m)`` group free inputs (:func:`group_free_inputs`
        of one state, or of a batch of them); a row with no allowed action allows every action.  With
        a ``lookahead`` the ``(N, n, 2)`` positions and ``(N, n)`` headings of the ``N`` states are needed."""
        mask = self._u <= free[..., self._group]
        if self.lookahead is None:
            return np.where(mask.any(axis=-1, keepdims=True), mask, True)
        if positions is None or headings is None:
            raise ValueError("a look-ahead mask needs the states' positions and headings")
        from stressbot_gym.options.live import live_masks

        return live_masks(
            self._static, positions, headings, self._members, self._radius, self._group, self._u,
            mask.reshape(-1, mask.shape[-1]), self.u_live, steerable=self.lookahead == "steerable",
            depth=self.DEPTHS[self.lookahead],
        ).reshape(mask.shape)  # fmt: skip


class PadGroupsAction(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Offer the binned ``Discrete(m * n_bins)`` action (and its mask) as ``Discrete(M * n_bins)``.

    Index ``i`` is group ``i // n_bins``, bin ``i % n_bins``, as :class:`~stressbot_gym.envs.adapters.
    DiscreteAction` numbers them; the groups ``m .. M - 1`` the env does not have are never allowed by
    :meth:`action_masks`, and stepping one raises ``ValueError``.  With
    ``EgocentricObservation(pad_groups=M)`` every env of at most ``M`` groups then has the same action
    space, which a policy that scores each group from its members (:mod:`stressbot_gym.networks`)
    plays whatever the env's ``m``.

    Args:
        env: a ``Discrete(m * n_bins)`` binned adapter around a StressBot env, possibly under a
            :class:`CollisionFreeMask` (whose ``action_masks()`` is padded).
        n_groups: ``M >= m``.
    """

    def __init__(self, env: gym.Env, n_groups: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, n_groups=n_groups)
        super().__init__(env)
        m = int(_base(env).scenario.n_groups)
        space = env.action_space
        if not isinstance(space, spaces.Discrete) or int(space.n) % m:
            raise TypeError(f"PadGroupsAction needs a Discrete(m * n_bins) action with m = {m}, got {space}")
        if isinstance(n_groups, bool) or int(n_groups) != n_groups or n_groups < m:
            raise ValueError(f"n_groups must be an integer >= the env's {m} groups, got {n_groups!r}")
        self.env_groups = m
        self.n_groups = int(n_groups)
        self.n_bins = int(space.n) // m
        self.action_space = spaces.Discrete(self.n_groups * self.n_bins)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        n = int(self.action_space.n)
        i = int(validation.integer_array(action, f"a Discrete({n}) action", ()))
        if not 0 <= i < n:
            raise ValueError(f"expected an integer action in [0, {n}), got {i}")
        group = i // self.n_bins
        if group >= self.env_groups:
            raise ValueError(
                f"action {i} activates group {group}, but this env has {self.env_groups} groups (actions "
                f"0 .. {self.env_groups * self.n_bins - 1}); action_masks() never allows it"
            )
        return self.env.step(i)

    def action_masks(self) -> np.ndarray:
        """``(M * n_bins,)`` bool: the wrapped env's mask (all True without one), then False."""
        out = np.zeros(int(self.action_space.n), dtype=bool)
        inner = getattr(self.env, "action_masks", None)
        k = self.env_groups * self.n_bins
        out[:k] = True if inner is None else np.asarray(inner(), dtype=bool)
        return out


class EgocentricObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Replace the observation by the egocentric features of :mod:`stressbot_gym.options.features`.

    ``Box(-1, 1, (n (8 + m),), float32)``, robot-major (``feature_names`` per robot); with ``paths``
    ``n (14 + m)``.

    Args:
        scale: length unit: ``"arena"`` (the diagonal, default), ``"u_max"`` or ``"footprint"`` (both
            invariant to the arena size), or a number [length units].
        cap: saturation in units of ``scale`` (default :data:`stressbot_gym.options.features.DEFAULT_CAP`,
            8 for a numeric scale).
        paths: goal distance and bearing along the shortest obstacle-avoiding path (the Euclidean ones
            when the straight line is clear) and the bearings of the nearest robot, obstacle and wall
            (:class:`stressbot_gym.sim.paths.PathField`; the ``"egocentric-path"`` observation).
        pad_robots: ``None`` (default) or a swarm size ``N >= n``: every row gains a presence bit
            (``present``) and the rows are padded with zeros to ``N`` robots
            (:func:`stressbot_gym.options.features.pad_robots`), ``Box(-1, 1, (N (9 + m),))``: rungs with the
            same groups but fewer robots then share one observation space (a curriculum).
        pad_groups: ``None`` (default) or a group count ``M >= m``: the member bits are written for
            ``M`` groups, those of the groups ``m .. M - 1`` that the env does not have all 0, so rows
            have ``8 + M`` features whatever the env's ``m`` (with :class:`PadGroupsAction`, the
            size-agnostic generalist's view).
    """

    def __init__(
        self,
        env: gym.Env,
        scale: str | float = features.ARENA,
        cap: float | None = None,
        pad_robots: int | None = None,
        paths: bool = False,
        pad_groups: int | None = None,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, scale=scale, cap=cap, pad_robots=pad_robots, paths=paths, pad_groups=pad_groups
        )
        super().__init__(env)
        sc = _base(env).scenario
        self._sc = sc
        self.unit = features.length_scale(scale, sc.arena_size, sc.u_max, sc.robot_radius)
        self.cap = float(cap if cap is not None else features.DEFAULT_CAP.get(str(scale), 8.0))
        if not (math.isfinite(self.cap) and self.cap > 0):
            raise ValueError(f"cap must be finite and > 0, got {cap!r}")
        self._hulls = [np.asarray(_convex_hull_ccw(p), dtype=np.float64) for p in sc.polygons]
        if not isinstance(paths, bool):
            raise ValueError(f"paths must be True or False, got {paths!r}")
        self._paths = PathField(sc.arena_size, sc.robot_radius, sc.obstacles, sc.polygons) if paths else None
        self._member_rows = np.asarray(sc.members, dtype=np.float64)
        if pad_groups is not None:
            if isinstance(pad_groups, bool) or int(pad_groups) != pad_groups or pad_groups < sc.n_groups:
                raise ValueError(
                    f"pad_groups must be an integer >= the env's {sc.n_groups} groups, got {pad_groups!r}"
                )
            # Groups the env does not have have no members: their bits read 0 in every row.
            pad = np.zeros((int(pad_groups) - sc.n_groups, sc.n_robots))
            self._member_rows = np.vstack((self._member_rows, pad))
        self.pad_groups = None if pad_groups is None else int(pad_groups)
        self.feature_names = features.feature_names(self._member_rows.shape[0], paths)
        self.pad_robots = None if pad_robots is None else int(pad_robots)
        if pad_robots is not None:
            if isinstance(pad_robots, bool) or self.pad_robots != pad_robots or self.pad_robots < sc.n_robots:
                raise ValueError(
                    f"pad_robots must be an integer >= the env's {sc.n_robots} robots, got {pad_robots!r}"
                )
            self.feature_names = (*self.feature_names, "present")
        rows = sc.n_robots if self.pad_robots is None else self.pad_robots
        size = rows * len(self.feature_names)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        """The features of the current state (the wrapped observation is not used).

        Raises ``RuntimeError`` before the env's first ``reset`` (e.g. a policy built on one env instance
        and fed the observations of another: it reads the state of the env it wraps)."""
        base = self.env.unwrapped
        if base.positions is None:
            raise RuntimeError(
                "EgocentricObservation: the wrapped env has no state yet; call reset() on it first "
                "(the features are read from the env this wrapper wraps, not from the observation passed)"
            )
        return self.encode(base.positions, base.headings, base.goals)

    def encode(self, positions: np.ndarray, headings: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """The observation of any batch of states of this scenario: ``(..., n, 2)`` positions and goals,
        ``(..., n)`` headings -> ``(..., n (8 + m))`` float32 (a batched vector env passes ``N`` states;
        ``n (14 + m)`` with ``paths``)."""
        sc = self._sc
        f = features.egocentric_features(
            positions,
            headings,
            goals,
            self._member_rows,
            sc.arena_size,
            sc.robot_radius,
            self.unit,
            self.cap,
            sc.obstacles,
            self._hulls,
            self._paths,
        )
        if self.pad_robots is not None:
            f = features.pad_robots(f, self.pad_robots)
        return f.reshape(*f.shape[:-2], -1).astype(np.float32)


class RewardOptions(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Add weighted reward parts beside the env's own (all weights 0 = unchanged reward).

    Parts, each ``weight * value`` added to the reward and reported as ``info["reward_<part>"]``:

    ================  ======================================================================================
    Part              Value before weighting
    ================  ======================================================================================
    ``shaping``       ``gamma Phi(s') - Phi(s)``, ``Phi = -sum_j d_j / unit`` (``Phi = 0`` at termination)
    ``paper_effort``  ``-|G_g| u``: eq. (8)'s objective for the commanded native action
    ``contact``       ``-info["collisions"]``: a penalty on top of the env's ``collision`` part
    ================  ======================================================================================

    Potential-based shaping leaves the optimal policy unchanged (Ng et al. 1999) when ``gamma`` is the
    learner's discount.  Must wrap an env that takes the native ``(group, u)`` action.
    """

    PARTS = ("shaping", "paper_effort", "contact")

    def __init__(
        self,
        env: gym.Env,
        shaping: float = 0.0,
        paper_effort: float = 0.0,
        contact: float = 0.0,
        gamma: float = 0.99,
        unit: float = 1.0,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, shaping=shaping, paper_effort=paper_effort, contact=contact, gamma=gamma, unit=unit
        )
        super().__init__(env)
        _native_space(env)
        checked = check_reward_weights(
            {
                "shaping": shaping,
                "paper_effort": paper_effort,
                "contact": contact,
                "gamma": gamma,
                "unit": unit,
            }
        )
        self.weights = {k: checked[k] for k in self.PARTS}
        self.gamma, self.unit = checked["gamma"], checked["unit"]
        self._n_members = _base(env).scenario.members.sum(axis=1)
        self._phi = 0.0

    def _potential(self) -> float:
        base = self.env.unwrapped
        return float(goal_potential(base.positions, base.goals, self.unit))

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._phi = self._potential()
        info.update({f"reward_{p}": 0.0 for p in self.PARTS})
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        g, u = self.env.unwrapped.check_action(action)
        obs, reward, terminated, truncated, info = self.env.step(action)
        phi = 0.0 if terminated else self._potential()
        raw = {
            "shaping": self.gamma * phi - self._phi,
            "paper_effort": -float(paper_effort(int(self._n_members[g]), u)),
            "contact": -float(info.get("collisions", 0)),
        }
        self._phi = phi
        parts = {k: self.weights[k] * v for k, v in raw.items()}
        info.update({f"reward_{k}": v for k, v in parts.items()})  # flat, as the env's own parts
        return obs, float(reward) + sum(parts.values()), terminated, truncated, info


def make_rl_env(env_id: str, options: RLOptions | None = None, **kwargs: Any) -> gym.Env:
    """A native StressBot id with the RL options, in the documented order.

    Args:
        env_id: a native id (e.g. ``"StressBot-ThreeRobots-v0"``).
        options: the options (default: :class:`RLOptions`' defaults); :func:`wrap_rl_env` says what
            each does.
        **kwargs: options by name (fields of :class:`RLOptions`, overriding ``options``: how
            ``gym.make(option id, **kwargs)`` passes them); every other keyword goes to
            ``gym.make(env_id)`` (scenario options, ``max_episode_steps``, ...).

    The options are checked before the env is made.
    """
    opts, env_kwargs = RLOptions.split(kwargs, options)
    return wrap_rl_env(gym.make(env_id, **env_kwargs), opts)


def wrap_rl_env(env: gym.Env, options: RLOptions | None = None, **changes: Any) -> gym.Env:
    """Wrap an existing native StressBot env in the RL options, in the documented order (what
    :func:`make_rl_env` builds; ``stressbot_gym.agents.sb3_policy`` wraps the env it is evaluated on
    alike).

    Args:
        env: a StressBot env with the native ``(group, u)`` action (possibly wrapped).
        options: the options (:class:`RLOptions`; default: its defaults).
        **changes: options by name, overriding ``options`` (:meth:`RLOptions.from_kwargs`: an unknown
            name is a ``TypeError`` with the nearest one).

    What the options put on: ``observation`` :class:`EgocentricObservation` (``scale``, ``pad_robots``,
    ``paths`` for ``"egocentric-path"``); ``reward`` :class:`RewardOptions`; ``collision_aware``
    :class:`CollisionAwareAction`; ``action`` the adapters of ``stressbot_gym.envs.adapters`` (``n_bins``)
    or :class:`StructuredAction` (``n_phi``); ``mask`` :class:`CollisionFreeMask` (``True``: the plain
    collision-free mask, a name: its ``lookahead``); ``pad_groups`` :class:`PadGroupsAction` outermost
    (and the member bits of ``EgocentricObservation``).
    """
    opts = RLOptions.from_kwargs(changes, options)
    if opts.observation != "default":
        env = EgocentricObservation(
            env,
            scale=opts.scale,
            pad_robots=opts.pad_robots,
            paths=opts.observation == "egocentric-path",
            pad_groups=opts.pad_groups,
        )
    if opts.reward:
        env = RewardOptions(env, **opts.reward_weights)
    if opts.collision_aware is not None:
        env = CollisionAwareAction(env, mode=opts.collision_aware)
    if opts.action in STRUCTURED_ACTIONS:
        env = StructuredAction(env, form=STRUCTURED_ACTIONS[opts.action], n_phi=opts.n_phi)
    else:
        env = wrap(env, opts.action, opts.n_bins) if opts.action != "box" else wrap(env, opts.action)
    if opts.mask:
        env = CollisionFreeMask(env, lookahead=opts.lookahead)
    return PadGroupsAction(env, opts.pad_groups) if opts.pad_groups is not None else env
