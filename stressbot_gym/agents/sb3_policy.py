"""A trained stable-baselines3 model behind the shared :class:`stressbot_gym.agents.base.Policy` interface.

SB3 models act in an adapter's action space (``Discrete``, ``MultiDiscrete`` or
``Box``, see :mod:`stressbot_gym.envs.adapters`); :class:`SB3Policy` feeds them the
env's observation (normalised with the training run's ``VecNormalize``
statistics, when it used any) and decodes their action exactly to the native
``(group, u)`` action, so ``evaluate.py`` runs them on the native env beside the
scripted planners::

    env = gym.make("StressBot-TwoRobots-v0")
    policy = SB3Policy(env, "stressbot_gym/models/ppo_StressBot-TwoRobots-v0.zip")
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)        # (group, u)

A model trained on an RL option id (``StressBot-X-EgoSafe-v0``, :data:`stressbot_gym.registration.
RL_OPTIONS`) acts on the *native* env too: the policy wraps that very env instance in the option's
wrapper stack (:func:`stressbot_gym.options.wrappers.wrap_rl_env`), feeds the model the stack's observation
(the egocentric features of the env's current state), passes ``action_masks`` to a masked model
(``MaskablePPO``) and returns the action as the stack decodes it, collision-aware clip included, so
the native env sees exactly the input the wrapped training env would have applied.

The model file is read by :mod:`stressbot_gym.model_files`, which owns the format and loads
only data (no pickle runs); a legacy file with pickled content needs ``trust_model=True``
(``evaluate.py --trust-model``).  A file that is missing, is no model, whose spaces do not
match the env, or whose metadata names another env (or an id that is not registered) is refused
with ``ValueError`` (``FileNotFoundError`` when missing) before its weights are read; the last
one plays with ``allow_env_mismatch=True`` (and a ``UserWarning``) when its spaces fit.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from stressbot_gym.agents.base import Policy
from stressbot_gym.envs.adapters import DEFAULT_N_BINS, adapter_for_space, wrap
from stressbot_gym.io import atomic_write_bytes
from stressbot_gym.model_files import (
    ALGOS,
    MASKABLE_ALGOS,
    UnsafeModelError,
    algo_class,
    inspect_model,
    load_checked,
    load_model,
    read_metadata,
    save_model,
)
from stressbot_gym.options.wrappers import wrap_rl_env
from stressbot_gym.registration import ADAPTED, MIXTURES, RL_OPTION_IDS, RL_OPTIONS, native_id
from stressbot_gym.types import Action

__all__ = [  # the model-file names re-exported for older imports; they live in model_files
    "ALGOS",
    "SB3Policy",
    "UnsafeModelError",
    "algo_class",
    "atomic_write_bytes",
    "load_model",
    "read_metadata",
    "save_model",
]


class SB3Policy(Policy):
    """A trained SB3 model acting on a native StressBot env.

    Parameters
    ----------
    env:
        The native env (``Tuple`` actions) the policy will act on, e.g.
        ``gym.make("StressBot-TwoRobots-v0")``.
    path:
        The model file (``.zip``) written by ``train.py`` or rl-zoo3.
    seed:
        Seeds the model's sampling when ``deterministic=False``.
    deterministic:
        Default of :meth:`predict`'s ``deterministic`` when the caller passes ``None``.
    device:
        Torch device for inference (``"cpu"``: a batch of one is fastest there).
    trust_model:
        Allow a legacy file with pickled content (SB3's own loader runs; code in the file may run).
    allow_env_mismatch:
        Play a model whose metadata names another env than ``env`` (or an id that is not registered)
        when its spaces fit, with a ``UserWarning`` instead of the ``ValueError``.
    lookahead:
        For a model trained on a masked RL option id (``EgoSafe``, ``LiveSafe``, ...): act behind this
        mask instead of the option's own (a ``CollisionFreeMask.LOOKAHEADS`` value, ``True`` for the
        plain collision-free mask), e.g. a LiveSafe model behind the 8-step ``"live8"`` shield; the
        spaces are the same, only the allowed actions change.  ``ValueError`` for any other model.

    Notes
    -----
    Raises ``FileNotFoundError`` / ``ValueError`` / ``UnsafeModelError`` as
    :func:`stressbot_gym.model_files.load_model`, and
    ``ValueError`` when the model was trained for another env: its observation or
    action space does not belong to ``env``, or its metadata's ``env_id`` (native id) or
    ``train_env_id`` (adapter / RL option id) is not registered or is not an id of ``env``'s
    native id (``allow_env_mismatch`` plays the latter with a ``UserWarning``).

    A model trained on an RL option id observes the env it was built on through the option's
    wrappers (the ``observation`` argument is checked, then each observation wrapper of the stack
    maps it; the egocentric one reads the env's current state, as in training), so call
    :meth:`predict` with the observation the env just returned, as every episode loop does.

    ``info`` holds ``inference_time`` (seconds spent in the network this
    episode), ``planning_time`` (the same: a learned policy plans nothing
    ahead), ``timed_out`` (always False) and ``steps``.
    """

    name = "sb3"

    def __init__(
        self,
        env: Any,
        path: str | os.PathLike[str],
        seed: int | None = None,
        deterministic: bool = True,
        device: str = "cpu",
        trust_model: bool = False,
        lookahead: bool | str | None = None,
        allow_env_mismatch: bool = False,
    ) -> None:
        super().__init__(env, seed)
        self.lookahead = lookahead
        self.path = Path(path)
        checked = inspect_model(self.path, trust_model=trust_model)
        self.metadata = {**checked.metadata, "algo": checked.algo}
        self.algo = checked.algo
        # A generalist (networks.GeneralistPolicy) plays any swarm: its own rows, not its training shape.
        self.generalist = (self.metadata.get("sb3") or {}).get("policy") == "GeneralistPolicy"
        mismatch = None if self.generalist else self._env_mismatch(env)
        if mismatch is not None and not allow_env_mismatch:
            raise ValueError(
                f"model {str(self.path)!r} was trained for another env: {mismatch}; pass "
                "allow_env_mismatch=True (evaluate.py --allow-env-mismatch) to play it anyway, if its spaces "
                "fit this env"
            )
        self.deterministic = deterministic
        self.name = self.path.stem
        self.stack = self._option_stack(env)
        if checked.observation_space is not None:  # a data-only file: refuse before reading weights
            self._check_spaces(env, checked.observation_space, checked.action_space)
        self.model, _, self.vecnormalize = load_checked(checked, device=device)
        self.adapter = self._check_spaces(env, self.model.observation_space, self.model.action_space)
        self._chain = self._wrappers(self.adapter, env)
        self._masks = getattr(self.adapter, "action_masks", None) if self.algo in MASKABLE_ALGOS else None
        if mismatch is not None:
            warnings.warn(
                f"model {str(self.path)!r} was {mismatch} "
                "(same spaces, so it runs; results may not mean much)",
                UserWarning,
                stacklevel=2,
            )
        if seed is not None:
            self.model.set_random_seed(seed)
        self.info = self._fresh_info()

    def _env_mismatch(self, env: Any) -> str | None:
        """How the env ids of the model's metadata disagree with ``env``'s (None: they agree).

        ``env_id`` is the native id the model plays, ``train_env_id`` the id it was trained on (an
        adapter or RL option id of that native id, or the native id itself): both must be registered
        and belong to ``env``'s native id.  Without metadata (an rl-zoo3 file) or an ``env`` without a
        registered id there is nothing to compare, and only the spaces decide.
        """
        env_id, train_id = self.metadata.get("env_id"), self.metadata.get("train_env_id")
        spec = getattr(env, "spec", None)
        here = native_id(spec.id) if spec is not None and spec.id in gym.registry else None
        used = f"used on {here}" if here else "used on an env without a registered id"
        for mid in (env_id, train_id):
            if mid and mid not in gym.registry:
                return f"trained on {mid}, which is not a registered env id, and is {used}"
        if env_id and train_id and native_id(train_id) != native_id(env_id):
            return (
                f"trained on {train_id}, an id of {native_id(train_id)}, though its env_id is {env_id}, "
                f"and is {used}"
            )
        trained = native_id(env_id or train_id) if env_id or train_id else None
        if trained and here and trained != here:
            return f"trained on {trained}, and is {used}"
        return None

    def _generalist_stack(self, env: Any) -> gym.Wrapper:
        """The generalist's options around ``env``, its rows padded to exactly the env's robots."""
        trained = self.metadata.get("train_env_id")
        if trained not in MIXTURES:
            raise ValueError(
                f"model {str(self.path)!r} is a generalist trained on {trained}, which is not a registered "
                f"mixture id ({', '.join(MIXTURES)}): its options are unknown"
            )
        base = env.unwrapped
        scenario = getattr(base, "scenario", None)
        if scenario is None:
            raise ValueError(f"the generalist plays StressBot envs, got {type(base).__name__}")
        options = MIXTURES[trained].options
        groups = options.pad_groups or 0
        if scenario.n_groups > groups:
            raise ValueError(
                f"the generalist {str(self.path)!r} plays swarms of at most {groups} groups; this env has "
                f"{scenario.n_groups}"
            )
        try:
            return wrap_rl_env(env, options, pad_robots=scenario.n_robots)
        except (TypeError, ValueError) as e:
            raise ValueError(f"the generalist {str(self.path)!r} cannot play this env ({e})") from None

    def _option_stack(self, env: Any) -> gym.Wrapper | None:
        """The RL option wrappers of the model's training id around ``env`` (None: not an option id)."""
        trained = self.metadata.get("train_env_id")
        if self.generalist and self.lookahead is None:
            return self._generalist_stack(env)
        if self.lookahead is not None and not (
            trained in RL_OPTION_IDS and RL_OPTIONS[RL_OPTION_IDS[trained][1]].mask
        ):
            raise ValueError(
                f"lookahead={self.lookahead!r} needs a model trained on a masked RL option id "
                f"(StressBot-X-EgoSafe-v0, -LiveSafe-v0, ...); {str(self.path)!r} was trained on {trained}"
            )
        if trained not in RL_OPTION_IDS:
            return None
        options = RL_OPTIONS[RL_OPTION_IDS[trained][1]]
        changes: dict[str, Any] = {}
        if self.lookahead is not None:
            changes["mask"] = self.lookahead
        if options.action in ("discrete", "multidiscrete"):
            changes["n_bins"] = int(self.metadata.get("n_bins") or DEFAULT_N_BINS)
        try:
            return wrap_rl_env(env, options, **changes)
        except (TypeError, ValueError) as e:
            raise ValueError(
                f"model {str(self.path)!r} was trained on {trained}, whose options do not fit this env ({e})"
            ) from None

    @staticmethod
    def _wrappers(outer: Any, env: Any) -> list[gym.Wrapper]:
        """The wrappers from ``outer`` down to (not including) ``env``, outermost first."""
        chain: list[gym.Wrapper] = []
        e = outer
        while e is not env and isinstance(e, gym.Wrapper):
            chain.append(e)
            e = e.env
        return chain

    def _check_spaces(self, env: Any, obs_space: Any, space: Any) -> gym.Wrapper:
        if self.generalist and self.stack is not None:  # any number of rows, the same features and action
            from stressbot_gym.networks import TOKEN_FEATURES

            rows = getattr(obs_space, "shape", (0,))[-1]
            if rows % TOKEN_FEATURES or space != self.stack.action_space:
                raise ValueError(
                    f"model {str(self.path)!r} is a GeneralistPolicy but observes {obs_space} and acts in "
                    f"{space}; the generalist's option gives rows of {TOKEN_FEATURES} features and "
                    f"{self.stack.action_space}"
                )
            return self.stack
        if self.stack is not None:  # an RL option id's model: the stack is the env it was trained on
            if obs_space != self.stack.observation_space or space != self.stack.action_space:
                raise ValueError(
                    f"model {str(self.path)!r} was trained for another env: it observes {obs_space} and "
                    f"acts in {space}; {self.metadata.get('train_env_id')} on this env gives "
                    f"{self.stack.observation_space} and {self.stack.action_space}"
                )
            return self.stack
        if obs_space != env.observation_space:
            raise ValueError(
                f"model {str(self.path)!r} was trained for another env: it observes "
                f"{obs_space}, this env gives {env.observation_space}"
            )
        adapter = self.metadata.get("adapter")
        if adapter is None and self.metadata.get("train_env_id") in ADAPTED:
            adapter = ADAPTED[self.metadata["train_env_id"]][1]
        try:
            if adapter is not None:
                n_bins = int(self.metadata.get("n_bins") or DEFAULT_N_BINS)
                wrapped = wrap(env, adapter, n_bins if adapter != "box" else DEFAULT_N_BINS)
                if wrapped.action_space != space:
                    raise ValueError(f"its {adapter} adapter here gives {wrapped.action_space}")
                return wrapped
            return adapter_for_space(env, space)
        except (TypeError, ValueError) as e:
            raise ValueError(
                f"model {str(self.path)!r} was trained for another env: it acts in {space}, "
                f"which does not fit this env's action space {env.action_space} ({e})"
            ) from None

    @staticmethod
    def _fresh_info() -> dict[str, Any]:
        return {"inference_time": 0.0, "planning_time": 0.0, "timed_out": False, "steps": 0}

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: clear ``info``; ``seed`` reseeds the model's sampling."""
        super().reset(seed)
        if seed is not None:
            self.model.set_random_seed(seed)
        self.info = self._fresh_info()

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool | None = True,
    ) -> tuple[Action, Any]:
        """The native ``(group, u)`` action for ``observation`` (and the recurrent ``state``, unused)."""
        self.check_observation(observation)
        t0 = time.perf_counter()
        obs = observation
        for w in reversed(self._chain):  # inner to outer, as the wrapped env would observe
            if isinstance(w, gym.ObservationWrapper):
                obs = w.observation(obs)
        obs = np.asarray(obs, dtype=np.float32)
        if self.vecnormalize is not None:
            obs = self.vecnormalize.normalize_obs(obs[None])[0].astype(np.float32)
        det = self.deterministic if deterministic is None else bool(deterministic)
        masks = {} if self._masks is None else {"action_masks": self._masks()}
        if self.generalist:  # SB3's predict would hold the rows to the training swarm's count
            raw = self.model.policy.act(obs, masks.get("action_masks"), det)
        else:
            raw, state = self.model.predict(
                obs, state=state, episode_start=episode_start, deterministic=det, **masks
            )
        action = raw
        for w in self._chain:  # outer to inner, as the wrapped env's step would decode it
            if isinstance(w, gym.ActionWrapper):
                action = w.action(action)
        dt = time.perf_counter() - t0
        self.info["inference_time"] += dt
        self.info["planning_time"] += dt
        self.info["steps"] += 1
        return action, state
