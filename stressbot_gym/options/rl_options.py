"""The RL options of a StressBot env as one frozen, validated value: :class:`RLOptions` and its presets.

:func:`~stressbot_gym.options.wrappers.make_rl_env`, :func:`~stressbot_gym.options.wrappers.wrap_rl_env`,
the batched :class:`~stressbot_gym.options.vector.StressBotRLVectorEnv` and the registered option ids
(:data:`stressbot_gym.registration.RL_OPTIONS`) all take their options as one :class:`RLOptions`; the
keyword form (``gym.make(id, mask="live")``) is turned into one by :meth:`RLOptions.from_kwargs` /
:meth:`RLOptions.split`, so the option names are written once, as the fields below.  Every value is
checked when the options are made, before any env is built, with a one-line error naming the option
and what it accepts.  :data:`RL_PRESETS` names the combinations the option ids register
(``StressBot-X-EgoSafe-v0``, ...); :func:`stressbot_gym.fields.options_table` renders the fields as the
table of the docs (docs/rl.md, "The keywords").

The values each option accepts are owned here too (:data:`OBSERVATIONS`, :data:`ACTIONS`,
:data:`COLLISION_AWARE_MODES`, :data:`LOOKAHEAD_DEPTHS`, :data:`REWARD_KEYS`), and the wrappers of
:mod:`stressbot_gym.options.wrappers` read them from here.  No gymnasium here.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from stressbot_gym.envs.adapters import ADAPTERS, DEFAULT_N_BINS
from stressbot_gym.fields import option
from stressbot_gym.options.features import ARENA, SCALES, check_scale
from stressbot_gym.usage import did_you_mean

__all__ = [
    "ACTIONS",
    "ACTION_FORMS",
    "COLLISION_AWARE_MODES",
    "DEFAULT_N_PHI",
    "EGO_SAFE",
    "GENERALIST",
    "GENERALIST_GROUPS",
    "LIVE8_SAFE",
    "LIVE_SAFE",
    "LOOKAHEAD_DEPTHS",
    "MASKED_ACTIONS",
    "OBSERVATIONS",
    "PATH_SAFE",
    "REWARD_KEYS",
    "RL_ENTRY_POINT",
    "RL_PRESETS",
    "RL_VECTOR_ENTRY_POINT",
    "STEER_SAFE",
    "STRUCTURED_ACTIONS",
    "RLOptions",
    "check_reward_weights",
]

RL_ENTRY_POINT = "stressbot_gym.options.wrappers:make_rl_env"
"""``gym.make`` entry point of the option ids (a string: the wrappers load only when an env is made)."""
RL_VECTOR_ENTRY_POINT = "stressbot_gym.options.vector:StressBotRLVectorEnv"
"""``gym.make_vec(option id, N, vectorization_mode="vector_entry_point")``: the option stack batched
(a string, so numba loads only when a vector env is made)."""

OBSERVATIONS = ("default", "egocentric", "egocentric-path")
"""Observation options: the env's own, :class:`~stressbot_gym.options.wrappers.EgocentricObservation`,
and the same with ``paths=True``."""

ACTION_FORMS = ("multidiscrete", "discrete", "box")
"""Forms of :class:`~stressbot_gym.options.wrappers.StructuredAction`: ``MultiDiscrete`` (PPO, A2C),
``Discrete`` (DQN too), ``Box``."""

STRUCTURED_ACTIONS: dict[str, str] = {
    "structured": "multidiscrete",
    "structured-discrete": "discrete",
    "structured-box": "box",
}
"""The ``action`` names of the structured action -> its form (:data:`ACTION_FORMS`)."""

ACTIONS: tuple[str, ...] = (*ADAPTERS, *STRUCTURED_ACTIONS)
"""``action`` options: the adapters of :mod:`stressbot_gym.envs.adapters`, then the structured ones."""

MASKED_ACTIONS = ("discrete", "structured-discrete")
"""The flat ``Discrete`` actions, the only ones a mask can be put on."""

COLLISION_AWARE_MODES = ("clip", "turns")
"""Modes of :class:`~stressbot_gym.options.wrappers.CollisionAwareAction`."""

LOOKAHEAD_DEPTHS: dict[str, int] = {"live": 1, "live2": 2, "live4": 4, "live8": 8, "steerable": 1}
"""Look-ahead masks (``mask`` option, :class:`~stressbot_gym.options.wrappers.CollisionFreeMask`'s
``lookahead``) -> steps of look-ahead (:func:`stressbot_gym.options.live.live_masks`)."""

DEFAULT_N_PHI = 8
"""Heading-change bins of the discrete structured forms: ``phi in {0, pi/4, ..., 7 pi/4}``."""

REWARD_KEYS = ("shaping", "paper_effort", "contact", "gamma", "unit")
"""Keywords of :class:`~stressbot_gym.options.wrappers.RewardOptions`: three weights, the discount
``gamma`` of the shaping term and its length ``unit``."""


def check_reward_weights(weights: Mapping[str, float]) -> dict[str, float]:
    """``weights`` as floats, checked: keys from :data:`REWARD_KEYS`, finite values, ``0 < gamma <= 1``
    and ``unit > 0``; raises ``ValueError`` (an unknown key with the nearest name)."""
    if not isinstance(weights, Mapping):
        raise ValueError(f"reward must be a mapping of {', '.join(REWARD_KEYS)} -> number, got {weights!r}")
    out: dict[str, float] = {}
    for key, value in weights.items():
        if key not in REWARD_KEYS:
            raise ValueError(
                f"unknown reward key {key!r}{did_you_mean(key, REWARD_KEYS)}; "
                f"the keys are {', '.join(REWARD_KEYS)}"
            )
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
            raise ValueError(f"reward {key} must be a finite number, got {value!r}")
        out[key] = float(value)
    if not (0.0 < out.get("gamma", 1.0) <= 1.0) or not (out.get("unit", 1.0) > 0):
        raise ValueError(
            f"need 0 < gamma <= 1 and unit > 0, got gamma={weights.get('gamma')!r}, "
            f"unit={weights.get('unit')!r}"
        )
    return out


def _positive_int(name: str, value: Any, what: str, integral: bool = False) -> int:
    # integral: a whole float (8.0) counts too, as the wrapper that takes the value accepts it
    kinds = (int, np.integer, float, np.floating) if integral else (int, np.integer)
    whole = isinstance(value, kinds) and not isinstance(value, bool) and math.isfinite(value)
    if not (whole and value == int(value) and value >= 1):
        raise ValueError(f"{name} must be a positive integer ({what}), got {value!r}")
    return int(value)


def _choices(values: Any) -> str:
    return ", ".join(map(repr, values))


@dataclass(frozen=True)
class RLOptions:
    """Which RL option wrappers :func:`~stressbot_gym.options.wrappers.wrap_rl_env` puts around a
    native StressBot env, and how they are set.  Frozen; every field is checked here
    (``ValueError`` naming the option and its values); the defaults change nothing but the action
    (the native 7-bin ``Discrete`` adapter).

    ``reward`` is kept as sorted ``(key, weight)`` pairs (hashable); :meth:`kwargs` and
    :attr:`reward_weights` give it back as a dict.
    """

    observation: str = option(
        "default",
        "the env's own observation, the egocentric features (``EgocentricObservation``), or those "
        "measured along obstacle-avoiding paths with the nearest bearings (``paths=True``)",
        values=f"one of {_choices(OBSERVATIONS)}",
    )
    action: str = option(
        "discrete",
        "the binned adapters of ``stressbot_gym.envs.adapters`` (``n_bins``), or the structured action "
        "``(group, whole turns c, heading change phi)`` as ``MultiDiscrete`` / ``Discrete`` / ``Box`` "
        "(``StructuredAction``, ``n_phi``)",
        values=f"one of {_choices(ACTIONS)}",
    )
    collision_aware: str | None = option(
        None,
        "limit ``u`` to the activated group's collision-free input (``CollisionAwareAction``): "
        "``clip`` to it, or take whole turns ``2 pi r`` off first so headings are kept",
        values=f"None or a mode, {_choices(COLLISION_AWARE_MODES)}",
    )
    reward: Mapping[str, float] | tuple[tuple[str, float], ...] | None = option(
        None,
        "extra reward parts (``RewardOptions``): weights of potential-based shaping, eq. (8)'s effort "
        "and a per-contact penalty, the shaping's ``gamma`` and length ``unit`` [length units]",
        values=f"None or a mapping with keys from {_choices(REWARD_KEYS)}",
    )
    scale: str | float = option(
        ARENA,
        "length unit of the egocentric features: the arena's diagonal, ``u_max`` or the footprint "
        "radius (both invariant to the arena size), or that length itself",
        values=f"one of {_choices(SCALES)} or a number > 0 [length units]",
    )
    n_bins: int = option(
        DEFAULT_N_BINS,
        "bins of ``u`` of the binned adapters: ``u in {u_max / n_bins, ..., u_max}`` (not for ``box``)",
        values="an integer >= 1",
    )
    n_phi: int = option(
        DEFAULT_N_PHI,
        "heading-change bins of the discrete structured forms: ``phi = 2 pi k / n_phi`` [rad]",
        values="an integer >= 1",
    )
    mask: bool | str = option(
        False,
        "``action_masks()`` for ``MaskablePPO`` (``CollisionFreeMask``): only collision-free actions, "
        "and with a look-ahead only those that do not lock the swarm 1, 2, 4 or 8 steps ahead, or "
        f"leave a blocked robot unturnable; needs action {' or '.join(map(repr, MASKED_ACTIONS))}",
        values=f"False, True or one of {_choices(LOOKAHEAD_DEPTHS)}",
    )
    pad_robots: int | None = option(
        None,
        "pad the egocentric rows to this many robots with a presence bit, so rungs of different swarm "
        "sizes share one observation space (a curriculum); needs an egocentric observation",
        values="None or an integer >= the env's robots",
    )
    pad_groups: int | None = option(
        None,
        "write the member bits for this many groups and offer the ``Discrete`` action (and its mask) "
        "for them (``PadGroupsAction``; the groups the env lacks are never allowed), so envs of every "
        "group count share one space (the generalist); needs an egocentric observation and action "
        "``'discrete'``",
        values="None or an integer >= the env's groups",
    )

    def __post_init__(self) -> None:
        # isinstance first: `in` on an array would raise its own, less telling error
        if not isinstance(self.observation, str) or self.observation not in OBSERVATIONS:
            raise ValueError(
                f"observation must be one of {', '.join(OBSERVATIONS)}; got {self.observation!r}"
            )
        if not isinstance(self.action, str) or self.action not in ACTIONS:
            raise ValueError(
                f"action must be one of {', '.join(ACTIONS)}; got {self.action!r}"
                f"{did_you_mean(self.action, ACTIONS)}"
            )
        aware = self.collision_aware
        if aware is not None and (not isinstance(aware, str) or aware not in COLLISION_AWARE_MODES):
            raise ValueError(
                f"collision_aware must be None or a CollisionAwareAction mode, one of "
                f"{_choices(COLLISION_AWARE_MODES)}; got {self.collision_aware!r}"
            )
        if self.reward is not None:
            pairs = self.reward.items() if isinstance(self.reward, Mapping) else self.reward
            try:
                weights = dict(pairs)
            except (TypeError, ValueError):
                raise ValueError(
                    f"reward must be a mapping of {', '.join(REWARD_KEYS)} -> number, got {self.reward!r}"
                ) from None
            weights = check_reward_weights(weights)
            object.__setattr__(self, "reward", tuple(sorted(weights.items())) or None)
        check_scale(self.scale)
        object.__setattr__(self, "n_bins", _positive_int("n_bins", self.n_bins, "bins of u of the adapters"))
        n_phi = _positive_int("n_phi", self.n_phi, "heading-change bins of the structured action", True)
        object.__setattr__(self, "n_phi", n_phi)
        lookaheads = (False, True, *LOOKAHEAD_DEPTHS)
        if not isinstance(self.mask, bool | str) or self.mask not in lookaheads:
            raise ValueError(
                f"mask must be False, True or one of {_choices(LOOKAHEAD_DEPTHS)}, got {self.mask!r}"
            )
        if self.mask and self.action not in MASKED_ACTIONS:
            raise ValueError(
                f"mask={self.mask!r} needs action {' or '.join(map(repr, MASKED_ACTIONS))}, "
                f"got {self.action!r}"
            )
        if self.pad_robots is not None:
            pad = _positive_int("pad_robots", self.pad_robots, "the swarm size of the padded rows", True)
            object.__setattr__(self, "pad_robots", pad)
            if self.observation == "default":
                raise ValueError(f"pad_robots needs an egocentric observation, got {self.observation!r}")
        if self.pad_groups is not None:
            pad = _positive_int("pad_groups", self.pad_groups, "the group count of the padded action", True)
            object.__setattr__(self, "pad_groups", pad)
            if self.observation == "default" or self.action != "discrete":
                raise ValueError(
                    "pad_groups needs an egocentric observation and action 'discrete', got "
                    f"observation={self.observation!r}, action={self.action!r}"
                )

    @property
    def reward_weights(self) -> dict[str, float] | None:
        """The reward keywords as a dict (None: the env's own reward)."""
        return None if self.reward is None else dict(self.reward)

    @property
    def lookahead(self) -> str | None:
        """``CollisionFreeMask``'s ``lookahead`` of the ``mask`` option (None for the plain mask or none)."""
        return self.mask if isinstance(self.mask, str) else None

    def kwargs(self) -> dict[str, Any]:
        """The keywords that differ from the defaults: ``RLOptions(**o.kwargs()) == o`` (the registered
        ids' ``gym.make`` kwargs; ``reward`` as a dict)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value != f.default or type(value) is not type(f.default):  # True vs 1, 2.0 vs 2
                out[f.name] = self.reward_weights if f.name == "reward" else value
        return out

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names (the fields), in order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_kwargs(cls, kwargs: Mapping[str, Any], base: RLOptions | None = None) -> RLOptions:
        """``base`` (default: the defaults) with the options in ``kwargs`` changed.

        Raises ``TypeError`` for a key that is not an option, worded as Python words an unexpected
        keyword, with the nearest option name."""
        if base is not None and not isinstance(base, RLOptions):
            raise TypeError(
                f"options must be an RLOptions or None, got {base!r}; the options by name are keywords "
                f"(observation=..., mask=...)"
            )
        names = cls.names()
        for key in kwargs:
            if key not in names:
                raise TypeError(
                    f"RLOptions got an unexpected keyword argument {key!r}{did_you_mean(key, names)}; "
                    f"the options are {', '.join(names)}"
                )
        return dataclasses.replace(base or cls(), **kwargs)

    @classmethod
    def split(
        cls, kwargs: Mapping[str, Any], base: RLOptions | None = None
    ) -> tuple[RLOptions, dict[str, Any]]:
        """``(options, rest)``: the options among ``kwargs`` applied to ``base`` (:meth:`from_kwargs`),
        and every other keyword (the native env's, for ``gym.make``)."""
        names = cls.names()
        ours = {k: v for k, v in kwargs.items() if k in names}
        return cls.from_kwargs(ours, base), {k: v for k, v in kwargs.items() if k not in names}


EGO_SAFE = RLOptions(observation="egocentric", action="discrete", collision_aware="clip", mask=True)
"""``EgoSafe``: egocentric features (arena scale), the native ``Discrete(m * 7)`` adapter, ``u`` clipped
to the activated group's collision-free input, and ``action_masks()`` allowing only collision-free
actions; trained with ``train.py --algo maskable_ppo`` (docs/rl.md)."""

LIVE_SAFE = dataclasses.replace(EGO_SAFE, mask="live")
"""``LiveSafe``: EgoSafe whose mask also refuses the actions that lock the swarm one step ahead (every
group with a member pressed against something: :mod:`stressbot_gym.options.live`), the failure of
every EgoSafe episode measured on ObstaclesEasy."""

LIVE8_SAFE = dataclasses.replace(EGO_SAFE, mask="live8")
"""``Live8Safe``: LiveSafe whose look-ahead searches 8 steps deep (``mask="live8"``): it keeps the actions
whose successor starts the longest chain of collision-free, unlocking steps that a depth-first search
finds; LiveSafe's models, put behind it unchanged, lock far less on ObstaclesEasy (docs/rl.md)."""

STEER_SAFE = dataclasses.replace(EGO_SAFE, mask="steerable")
"""``SteerSafe``: LiveSafe whose look-ahead also asks that every blocked robot can be turned at the next
step (some free group leaves it out), where LiveSafe still locked 76 % of its ObstaclesEasy episodes."""

PATH_SAFE = dataclasses.replace(EGO_SAFE, observation="egocentric-path")
"""``PathSafe``: EgoSafe with the ``"egocentric-path"`` observation: goal distance and bearing along the
shortest obstacle-avoiding path (:mod:`stressbot_gym.sim.paths`), plus the bearings of the nearest
robot, obstacle and wall (the rungs with obstacles)."""

GENERALIST_GROUPS = 8
"""Groups the generalist's spaces are written for: Table I's largest ``m`` (254 robots)."""

GENERALIST = RLOptions(
    observation="egocentric",
    scale="u_max",
    action="discrete",
    collision_aware="clip",
    mask="live8",
    pad_groups=GENERALIST_GROUPS,
)
"""``Generalist``: Live8Safe's action, clip and mask with lengths in units of ``u_max`` (features that
do not grow with the arena) and the member bits and actions written for 8 groups; with ``pad_robots``
(training on several sizes) or without it (one swarm of any size), what the size-agnostic network of
:mod:`stressbot_gym.networks` plays (docs/generalist.md)."""

RL_PRESETS: dict[str, RLOptions] = {
    "EgoSafe": EGO_SAFE,
    "LiveSafe": LIVE_SAFE,
    "Live8Safe": LIVE8_SAFE,
    "SteerSafe": STEER_SAFE,
    "PathSafe": PATH_SAFE,
}
"""Preset name (the option ids' suffix, ``StressBot-X-EgoSafe-v0``) -> its options; no two alike."""
