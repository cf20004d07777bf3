"""Several swarms in one env: each episode is played on one of them, drawn at reset.

The generalist (:mod:`stressbot_gym.networks`) learns on swarms of several sizes at once;
:class:`RungMixture` gives it one Gymnasium env for that: it holds one RL-option env per *rung* (a
registered id with scenario overrides), all with the same observation and action spaces (the
``Generalist`` option pads robots and groups to fixed counts), and at every ``reset`` draws which one
plays the episode from its own ``np_random``.  The drawn env is reset with a seed drawn from the same
generator, so ``reset(seed=s)`` fixes the rung and the episode, bit for bit.

Each rung keeps its own time limit (its id's ``max_episode_steps``, or the rung's own
``max_episode_steps`` override), so the mixture's id is registered without one: an episode ends when
the drawn rung's does.  ``info["rung"]`` names the rung of the current episode; ``action_masks()`` is
the drawn env's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from stressbot_gym.options.rl_options import RLOptions
from stressbot_gym.options.wrappers import make_rl_env

__all__ = ["Rung", "RungMixture", "make_mixture_env"]

Rung = tuple[str, Mapping[str, Any]]
"""One rung: a native id and the scenario keywords that change it (``{}``: the id as registered;
``max_episode_steps`` sets its time limit)."""


class RungMixture(gym.Env):
    """One RL-option env per rung, one of them drawn per episode (the module docstring).

    Args:
        rungs: ``(native id, scenario overrides)`` pairs (a bare id stands for ``(id, {})``).
        options: the RL options every rung is wrapped in (their spaces must agree: pad robots and
            groups, e.g. :data:`~stressbot_gym.options.rl_options.GENERALIST` with ``pad_robots``).
        weights: relative frequency of each rung (default: equal); non-negative, not all zero.

    Raises ``ValueError`` for no rungs, bad weights, or rungs whose spaces differ (naming them).
    """

    metadata = {"render_modes": []}  # noqa: RUF012  (gymnasium's class attribute)

    def __init__(
        self,
        rungs: Sequence[str | Rung],
        options: RLOptions,
        weights: Sequence[float] | None = None,
    ) -> None:
        if isinstance(rungs, str) or not len(rungs):
            raise ValueError(
                f"rungs must be a non-empty sequence of ids or (id, overrides) pairs, got {rungs!r}"
            )
        parsed: list[Rung] = []
        for rung in rungs:
            rid, over = (rung, {}) if isinstance(rung, str) else rung
            if not isinstance(rid, str) or not isinstance(over, Mapping):
                raise ValueError(f"a rung is an id or an (id, overrides) pair, got {rung!r}")
            parsed.append((rid, dict(over)))
        w = np.ones(len(parsed)) if weights is None else np.asarray(weights, dtype=np.float64)
        if w.shape != (len(parsed),) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise ValueError(
                f"weights must be {len(parsed)} finite non-negative numbers, not all zero, got {weights!r}"
            )
        self.rungs = tuple(parsed)
        self.probabilities = w / w.sum()
        self.options = options
        self.envs = [make_rl_env(rid, options, **over) for rid, over in self.rungs]
        first = self.envs[0]
        for (rid, over), env in zip(self.rungs, self.envs, strict=True):
            if env.observation_space != first.observation_space or env.action_space != first.action_space:
                raise ValueError(
                    f"rung {rid} {over or ''} has spaces {env.observation_space}, {env.action_space}; "
                    f"rung {self.rungs[0][0]} has {first.observation_space}, {first.action_space}: pad "
                    "robots and groups so that every rung has the same spaces"
                )
        self.observation_space = first.observation_space
        self.action_space = first.action_space
        self.index = 0

    @property
    def current(self) -> gym.Env:
        """The env playing the current episode."""
        return self.envs[self.index]

    def rung_name(self, index: int | None = None) -> str:
        """``id`` or ``id{overrides}`` of rung ``index`` (default: the current one)."""
        rid, over = self.rungs[self.index if index is None else index]
        return rid if not over else f"{rid}{dict(sorted(over.items()))}"

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self.index = int(self.np_random.choice(len(self.envs), p=self.probabilities))
        obs, info = self.current.reset(seed=int(self.np_random.integers(2**31 - 1)), options=options)
        return obs, {**info, "rung": self.rung_name()}

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.current.step(action)
        return obs, reward, terminated, truncated, {**info, "rung": self.rung_name()}

    def action_masks(self) -> np.ndarray:
        """The drawn env's mask (all True if it has none)."""
        inner = getattr(self.current, "action_masks", None)
        return np.ones(int(self.action_space.n), dtype=bool) if inner is None else inner()

    def close(self) -> None:
        for env in self.envs:
            env.close()
        super().close()


def make_mixture_env(
    rungs: Sequence[str | Rung],
    weights: Sequence[float] | None = None,
    options: RLOptions | None = None,
    **kwargs: Any,
) -> RungMixture:
    """``gym.make`` entry point of the mixture ids: :class:`RungMixture` of ``rungs`` with the RL
    options ``options`` changed by the option keywords in ``kwargs`` (``pad_robots=6``, ...).

    Raises ``TypeError`` for a keyword that is no RL option (the mixture has no scenario of its own:
    change a rung through its overrides)."""
    opts, rest = RLOptions.split(kwargs, options)
    if rest:
        raise TypeError(
            f"the mixture takes RL options and rungs, not scenario keywords {sorted(rest)}; change a rung "
            "through its (id, overrides) pair"
        )
    return RungMixture(rungs, opts, weights)
