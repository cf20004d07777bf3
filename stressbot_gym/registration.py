"""Registered environment ids (idempotent; runs when ``stressbot_gym`` is imported).

Four families, all registered by :func:`register_envs`:

* the paper's scenarios (family ``"paper"``, unchanged since v0: Paper6, Random5,
  ObstaclesA/B and the generic ``StressBot-v0``);
* large swarms (family ``"scale"``, docs/scale.md): ``StressBot-Random{14,30,62,126,254}-v0``, the
  paper's Random5 task at its 5-robot density (:func:`scale_kwargs`) with the fewest groups of
  Table I;
* the RL ladder (family ``"ladder"``): easier tasks, from one robot up to the paper's
  Random5 and obstacle scenarios, with coarser goal tolerances, a turning radius
  that makes one full turn cost ``u_max``, and short episodes: OneRobot, TwoRobots, ThreeRobots,
  Random5Easy, ObstaclesEasy, then the large rungs ``StressBot-Random{14,30}Easy-v0``
  (:data:`EASY_SCALE_SIZES`: :func:`scale_kwargs` with the ladder's r and tolerance, i.e. Random5Easy's
  density and the fewest groups, m = 4 and 5, with step limits measured on NC-CA, docs/scale.md);
* adapter ids (:data:`ADAPTED`): for every native id ``StressBot-X-v0`` above,
  ``StressBot-X-Discrete-v0``, ``StressBot-X-MultiDiscrete-v0`` and
  ``StressBot-X-Box-v0`` expose the action through the adapters of
  :mod:`stressbot_gym.envs.adapters`, so SB3 and rl-zoo3 can train on them as they are;
* RL option ids (:data:`RL_OPTION_IDS`): for every native id ``StressBot-X-v0``, the ids of the RL
  options of :data:`RL_OPTIONS`, built by :func:`stressbot_gym.options.wrappers.make_rl_env` on the
  native id with the native time limit: ``StressBot-X-EgoSafe-v0`` = egocentric observation, the
  native 7-bin ``Discrete`` action, the collision-aware clip of ``u`` and the collision-free action
  mask (``action_masks()``, for sb3-contrib's ``MaskablePPO``), the configuration that learns
  ThreeRobots (docs/rl.md); ``StressBot-X-LiveSafe-v0``, the same with a mask that also refuses the
  actions that lock the swarm one step ahead; ``StressBot-X-PathSafe-v0``, EgoSafe with the goal
  measured along obstacle-avoiding paths and the nearest bearings (``"egocentric-path"``).  Their
  vector entry point is the batched option stack (:data:`RL_VECTOR_ENTRY_POINT`).

Native ids, their options and time limits are one table, :data:`SPECS` (:class:`ScenarioSpec`);
:data:`SCENARIOS`, :data:`LADDER` and :data:`LADDER_ORDER` are views of it.  Time limits come from
``max_episode_steps`` there, never from ``terminated``.
:func:`registered_ids` lists the native ids, :func:`adapter_ids` the adapter ids and
:func:`rl_option_ids` the RL option ids; :func:`native_id` maps any of them to its native id.
Other libraries can call :func:`register_envs` from their own hooks (e.g.
rl-zoo3's ``--gym-packages stressbot_gym`` simply imports the package).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from stressbot_gym.envs import ADAPTED_ENTRY_POINT, ENTRY_POINT, VECTOR_ENTRY_POINT
from stressbot_gym.envs.adapters import ID_SUFFIXES
from stressbot_gym.options.rl_options import (
    GENERALIST,
    RL_ENTRY_POINT,
    RL_PRESETS,
    RL_VECTOR_ENTRY_POINT,
    RLOptions,
)
from stressbot_gym.scenarios import OBSTACLES_A, OBSTACLES_B, PAPER6, RANDOM5
from stressbot_gym.sim.constants import TURNING_RADIUS, U_MAX
from stressbot_gym.sim.groups import min_groups

LADDER_TURNING_RADIUS = U_MAX / (2.0 * np.pi)
"""r = u_max / (2 pi) ~ 0.557: the largest input turns a non-member exactly once around, so
every heading change in (0, 2 pi] is one step and the 7 bins of the discrete adapter turn by
multiples of 2 pi / 7.  The paper's r = 0.05 turns by 70 rad at u_max: a heading then depends
on u modulo 0.31, which no coarse discretisation (and little RL) can use."""

_EASY: dict[str, Any] = {"u_max": U_MAX, "turning_radius": LADDER_TURNING_RADIUS, "goal_tolerance": 1.0}

SCALE_SIZES: tuple[int, ...] = (14, 30, 62, 126, 254)
"""Swarm sizes of the ``"scale"`` family: ``2**m - 2`` for m = 4 .. 8, the most robots m groups serve."""


def scale_kwargs(n_robots: int) -> dict[str, Any]:
    """Random5 grown to ``n_robots`` at the paper's density: 5 robots per 20 x 20 [length units^2].

    The square arena has side ``sqrt(80 n)`` (20 at n = 5), starts and goals are sampled over all of
    it, ``r = 0.05`` and the default goal tolerance 0.1 as in the paper, with the fewest groups
    Table I allows (``n <= 2**m - 2``).
    """
    side = float(np.sqrt(80.0 * n_robots))
    return {
        "n_robots": int(n_robots),
        "n_groups": min_groups(n_robots),
        "arena_size": (side, side),
        "u_max": U_MAX,
        "turning_radius": TURNING_RADIUS,
    }


# Step limits of the scale ids, about 290 n: one NC plan is 6-8 n steps, and NC-CA, which re-plans and
# walks, took 350-1,200 steps on the solved 14-robot cases of benchmarks/scale.py; at n >= 30 its time
# budget, not the step limit, is what ends the unsolved episodes.
_SCALE_STEPS: dict[int, int] = {14: 4000, 30: 8000, 62: 16000, 126: 32000, 254: 64000}


EASY_SCALE_SIZES: tuple[int, ...] = (14, 30)
"""Swarm sizes of the large ladder rungs ``StressBot-Random{14,30}Easy-v0``: the two smallest
:data:`SCALE_SIZES` (the fewest groups, m = 4 and 5) at Random5Easy's density, with the ladder's r and
tolerance."""

# Step limits of the large ladder rungs (docs/scale.md, "The large ladder rungs"), about 107 steps per robot:
# NC-CA (scale preset) took 456-929 steps on the 17 of 20 held-out Random14Easy episodes it solved (its 3
# failures were locks, which no limit cures), so 1,500 leaves 1.6x the longest.  At n = 30 it solved none
# of 6 within its 120 s budget, so no episode there measures a limit: 3,200 is the same 107 steps a robot.
_EASY_SCALE_STEPS: dict[int, int] = {14: 1500, 30: 3200}


@dataclass(frozen=True)
class ScenarioSpec:
    """One registered native id: its scenario options, episode limit, family and place on the ladder.

    Attributes:
        id: the gymnasium id, ``Name-vN``.
        kwargs: :class:`~stressbot_gym.scenarios.ScenarioConfig` overrides.
        max_episode_steps: the ``TimeLimit`` of the id (the only truncation).
        family: ``"paper"`` (the paper's scenarios, unchanged since v0), ``"ladder"`` (RL rungs) or
            ``"scale"`` (large swarms at the paper's density).
        rung: position on the RL ladder, easiest first (``None``: not on it).
        description: what the task is, in one line.
    """

    id: str
    kwargs: Mapping[str, Any]
    max_episode_steps: int
    family: Literal["paper", "ladder", "scale"]
    rung: int | None = None
    description: str = ""


# The one table of native ids.  Paper limits leave NC-CA room to finish (its random walks and
# re-planning take many more steps than one open-loop NC plan); ladder rungs are short, and each
# changes one or two things from the one below.
SPECS: tuple[ScenarioSpec, ...] = (
    ScenarioSpec("StressBot-v0", {}, 1000, "paper", None, "generic: every option at its default"),
    ScenarioSpec(
        "StressBot-Paper6-v0", PAPER6, 1000, "paper", 10, "Sec. V-A: 6 robots, fixed starts and goals"
    ),
    ScenarioSpec("StressBot-Random5-v0", RANDOM5, 1000, "paper", 7, "Sec. V-B, Table II: 5 robots sampled"),
    ScenarioSpec("StressBot-ObstaclesA-v0", OBSTACLES_A, 3000, "paper", 8, "Table III: obstacles mid-field"),
    ScenarioSpec(
        "StressBot-ObstaclesB-v0", OBSTACLES_B, 3000, "paper", 9, "Table III: obstacles by the goals"
    ),
    ScenarioSpec(
        "StressBot-OneRobot-v0",
        {**_EASY, "n_robots": 1, "n_groups": 2, "arena_size": (10.0, 10.0)},
        50,
        "ladder",
        0,
        "one robot in G2 only: G1 turns it, G2 drives it (pure steer-and-drive)",
    ),
    ScenarioSpec(
        "StressBot-TwoRobots-v0",
        {**_EASY, "n_robots": 2, "n_groups": 2, "arena_size": (10.0, 10.0)},
        100,
        "ladder",
        1,
        "two robots, two groups: each robot drives exactly when the other turns",
    ),
    ScenarioSpec(
        "StressBot-ThreeRobots-v0",
        {**_EASY, "n_robots": 3, "n_groups": 3, "arena_size": (10.0, 10.0)},
        150,
        "ladder",
        2,
        "three robots need three groups (Table I); G1 has no member and turns everyone",
    ),
    ScenarioSpec(
        "StressBot-Random5Easy-v0",
        {**RANDOM5, **_EASY},
        200,
        "ladder",
        3,
        "the paper's Random5 with the ladder's r and tolerance",
    ),
    ScenarioSpec(
        "StressBot-ObstaclesEasy-v0",
        {**OBSTACLES_A, **_EASY},
        300,
        "ladder",
        4,
        "ObstaclesA (two circular obstacles mid-field) with the ladder's r and tolerance",
    ),
    *(
        ScenarioSpec(
            f"StressBot-Random{n}Easy-v0",
            {**scale_kwargs(n), **_EASY},
            _EASY_SCALE_STEPS[n],
            "ladder",
            rung,
            f"{n} robots, {min_groups(n)} groups at Random5Easy's density, the ladder's r and tolerance",
        )
        for rung, n in enumerate(EASY_SCALE_SIZES, start=5)
    ),
    *(
        ScenarioSpec(
            f"StressBot-Random{n}-v0",
            scale_kwargs(n),
            _SCALE_STEPS[n],
            "scale",
            None,
            f"large swarm: {n} robots, {min_groups(n)} groups, sampled at Random5's density",
        )
        for n in SCALE_SIZES
    ),
)

SPEC_BY_ID: dict[str, ScenarioSpec] = {s.id: s for s in SPECS}

SCENARIOS: dict[str, tuple[dict[str, Any], int]] = {
    s.id: (s.kwargs, s.max_episode_steps) for s in SPECS if s.family == "paper"
}
"""The paper's ids: id -> (kwargs, max_episode_steps) (a view of :data:`SPECS`)."""

LADDER: dict[str, tuple[dict[str, Any], int]] = {
    s.id: (s.kwargs, s.max_episode_steps) for s in SPECS if s.family == "ladder"
}
"""The RL rungs, easiest first: id -> (kwargs, max_episode_steps) (a view of :data:`SPECS`)."""

SCALE: dict[str, tuple[dict[str, Any], int]] = {
    s.id: (dict(s.kwargs), s.max_episode_steps) for s in SPECS if s.family == "scale"
}
"""The large-swarm ids, smallest first: id -> (kwargs, max_episode_steps) (a view of :data:`SPECS`)."""

LADDER_ORDER: tuple[str, ...] = tuple(
    s.id for s in sorted((s for s in SPECS if s.rung is not None), key=lambda s: s.rung or 0)
)
"""The ladder from the easiest rung up to the paper's own scenarios (which stay as they are)."""


def _suffixed(env_id: str, suffix: str) -> str:
    name, sep, version = env_id.rpartition("-v")
    if not sep or not version.isdigit():
        raise ValueError(f"{env_id!r} is not a versioned id of the form Name-vN")
    return f"{name}-{suffix}-v{version}"


def adapter_id(env_id: str, adapter: str) -> str:
    """``adapter_id("StressBot-Random5-v0", "box") == "StressBot-Random5-Box-v0"``."""
    key = str(adapter).lower()
    if key not in ID_SUFFIXES:
        raise ValueError(f"unknown action adapter {adapter!r}; choose one of {sorted(ID_SUFFIXES)}")
    return _suffixed(env_id, ID_SUFFIXES[key])


ADAPTED: dict[str, tuple[str, str]] = {
    adapter_id(base, adapter): (base, adapter) for base in SPEC_BY_ID for adapter in ID_SUFFIXES
}
"""Adapter id -> ``(native id, adapter name)``; same scenario kwargs and time limit as the native id."""

RL_OPTIONS: dict[str, RLOptions] = RL_PRESETS
"""RL option name (the id suffix) -> its :class:`~stressbot_gym.options.rl_options.RLOptions`
(:data:`stressbot_gym.options.rl_options.RL_PRESETS`, where each preset says what it is: EgoSafe,
LiveSafe, Live8Safe, SteerSafe, PathSafe).  An id registers ``{"env_id": native id, **options.kwargs()}``
as the kwargs of :func:`stressbot_gym.options.wrappers.make_rl_env`."""


def rl_option_id(env_id: str, option: str) -> str:
    """``rl_option_id("StressBot-ThreeRobots-v0", "EgoSafe") == "StressBot-ThreeRobots-EgoSafe-v0"``."""
    if option not in RL_OPTIONS:
        raise ValueError(f"unknown RL option {option!r}; choose one of {sorted(RL_OPTIONS)}")
    return _suffixed(env_id, option)


RL_OPTION_FAMILIES = ("paper", "ladder")
"""Families whose ids get RL option ids; the large swarms (``"scale"``) have none yet: their envs are
for the planners, and every option id adds a per-id run to the test suite."""

RL_OPTION_IDS: dict[str, tuple[str, str]] = {
    rl_option_id(s.id, option): (s.id, option)
    for s in SPECS
    if s.family in RL_OPTION_FAMILIES
    for option in RL_OPTIONS
}
"""RL option id -> ``(native id, option name)``; same scenario kwargs and time limit as the native id."""


def _register(
    env_id: str,
    spec: ScenarioSpec,
    entry_point: str,
    extra: Mapping[str, Any],
    vector_entry_point: str | None = VECTOR_ENTRY_POINT,
) -> None:
    # The one gym.register call: every id, native, adapted or with RL options, goes through here.
    if env_id in gym.registry:
        return
    gym.register(
        id=env_id,
        entry_point=entry_point,
        vector_entry_point=vector_entry_point,
        kwargs={**extra, **spec.kwargs},
        max_episode_steps=spec.max_episode_steps,
    )


MIXTURE_ENTRY_POINT = "stressbot_gym.options.mixture:make_mixture_env"
"""``gym.make`` entry point of the mixture ids (:class:`stressbot_gym.options.mixture.RungMixture`)."""


def _random_easy(n_robots: int, n_groups: int, max_episode_steps: int) -> tuple[str, dict[str, Any]]:
    # Random5Easy grown or shrunk to n robots at its density (arena side sqrt(80 n)).
    side = float(np.sqrt(80.0 * n_robots))
    over = {"n_robots": n_robots, "n_groups": n_groups, "arena_size": (side, side)}
    return "StressBot-Random5Easy-v0", {**over, "max_episode_steps": max_episode_steps}


@dataclass(frozen=True)
class MixtureSpec:
    """One registered mixture id (:class:`~stressbot_gym.options.mixture.RungMixture`): the rungs an
    episode is drawn from, how often each, and the RL options they are all wrapped in.

    Attributes:
        id: the gymnasium id.
        rungs: ``(native id, scenario overrides)`` pairs; each keeps its own time limit.
        weights: relative frequency of each rung.
        options: the RL options (they must give every rung the same spaces).
        evaluate_on: the native id a model trained on the mixture is evaluated on where one id is
            needed (``train.py --seeds``' held-out sweep, the run's ``env_id``).
        description: what it is for, in one line.
    """

    id: str
    rungs: tuple[tuple[str, Mapping[str, Any]], ...]
    weights: tuple[float, ...]
    options: RLOptions
    evaluate_on: str
    description: str = ""


MIXTURES: dict[str, MixtureSpec] = {
    m.id: m
    for m in (
        MixtureSpec(
            "StressBot-SmallSwarms-Generalist-v0",
            (
                ("StressBot-TwoRobots-v0", {}),
                ("StressBot-ThreeRobots-v0", {}),
                _random_easy(4, 3, 200),
                ("StressBot-Random5Easy-v0", {}),
                _random_easy(6, 3, 250),
                _random_easy(6, 4, 250),
                ("StressBot-ObstaclesEasy-v0", {}),
            ),
            (1.0, 2.0, 2.0, 3.0, 2.0, 2.0, 3.0),
            dataclasses.replace(GENERALIST, pad_robots=6),
            "StressBot-Random5Easy-v0",
            "the generalist's training swarms: 2 to 6 robots, 2 to 4 groups, with and without obstacles",
        ),
    )
}
"""Mixture id -> its :class:`MixtureSpec`: envs whose episodes are drawn from several rungs, for the
size-agnostic generalist (docs/generalist.md); no time limit of their own (each rung keeps its own)."""


def mixture_ids() -> list[str]:
    """Every mixture id this package registers (see :data:`MIXTURES`)."""
    return list(MIXTURES)


def register_envs() -> None:
    """Register every id of :data:`SPECS` with its adapter and RL option ids, and the mixture ids;
    again, a no-op."""
    for spec in SPECS:
        _register(spec.id, spec, ENTRY_POINT, {})
    for env_id, (base, adapter) in ADAPTED.items():
        _register(env_id, SPEC_BY_ID[base], ADAPTED_ENTRY_POINT, {"adapter": adapter})
    for env_id, (base, option) in RL_OPTION_IDS.items():
        # make_rl_env builds the native id itself (its time limit inside); ours is the same limit.
        options = {"env_id": base, **RL_OPTIONS[option].kwargs()}
        _register(env_id, SPEC_BY_ID[base], RL_ENTRY_POINT, options, RL_VECTOR_ENTRY_POINT)
    for mix in MIXTURES.values():
        if mix.id not in gym.registry:
            rungs = [(rid, dict(over)) for rid, over in mix.rungs]
            kwargs = {"rungs": rungs, "weights": list(mix.weights), **mix.options.kwargs()}
            gym.register(id=mix.id, entry_point=MIXTURE_ENTRY_POINT, kwargs=kwargs, max_episode_steps=None)


def registered_ids() -> list[str]:
    """Every native-action id this package registers (paper scenarios, the ladder, then large swarms).

    The adapter ids, whose actions SB3 accepts, are listed by :func:`adapter_ids`, the RL option
    ids by :func:`rl_option_ids`.
    """
    return [s.id for s in SPECS]


def adapter_ids() -> list[str]:
    """Every adapter id this package registers (see :data:`ADAPTED`)."""
    return list(ADAPTED)


def rl_option_ids() -> list[str]:
    """Every RL option id this package registers (see :data:`RL_OPTION_IDS`), native ids' order."""
    return list(RL_OPTION_IDS)


def native_id(env_id: str) -> str:
    """The native-action id behind ``env_id`` (itself when it is native or unknown to this package)."""
    if env_id in ADAPTED:
        return ADAPTED[env_id][0]
    return RL_OPTION_IDS[env_id][0] if env_id in RL_OPTION_IDS else env_id
