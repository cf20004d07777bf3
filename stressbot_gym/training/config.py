"""The typed configuration of one training run (:class:`TrainConfig`) and how it is built and checked.

In the spirit of CleanRL's ``Args``: one frozen dataclass whose fields are every resolved setting of a
run, documented with their meaning and units. :func:`build_config` makes one from the command-line
choices and the rl-zoo3 hyperparameter file, checking *everything* (algorithm, env id and options,
adapter, every hyperparameter value, device, counts) before anything is written; ``config.json`` is
:meth:`TrainConfig.to_dict`, read back by :meth:`TrainConfig.from_dict` (which refuses an incomplete
or foreign file) for ``--resume``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stressbot_gym import limits
from stressbot_gym.limits import short_repr
from stressbot_gym.training.hyperparams import (
    check_hyperparams,
    check_rollout,
    load_hyperparams,
    normalize_kwargs,
)
from stressbot_gym.usage import UsageError, did_you_mean, one_line, parse_key_values

DEFAULT_ALGO = "ppo"
DEFAULT_ENV = "StressBot-TwoRobots-v0"
DEFAULT_RUNS = Path("runs") / "train"
DEFAULT_N_BINS = 7
DEFAULT_N_ENVS = 8
DEFAULT_TOTAL_STEPS = 1_000_000
DEFAULT_EVAL_FREQ = 100_000
"""Env steps between periodic evaluations; 100 single-env episodes take longer than 100k batched steps."""
DEFAULT_CHECKPOINT_FREQ = 50_000
DEFAULT_EVAL_EPISODES = 100
DEFAULT_THREADS = 1
"""torch threads; 1 is fastest for these small nets."""
DEFAULT_DEVICE = "cpu"
DEFAULT_ADAPTER = {
    "ppo": "discrete", "a2c": "discrete", "dqn": "discrete", "sac": "box", "td3": "box",
    "maskable_ppo": "discrete",
}  # fmt: skip
ALLOWED_ADAPTERS = {
    "ppo": ("discrete", "multidiscrete", "box"),
    "a2c": ("discrete", "multidiscrete", "box"),
    "dqn": ("discrete",),
    "sac": ("box",),
    "td3": ("box",),
    "maskable_ppo": ("discrete",),
}
DEFAULT_RL_OPTION = "EgoSafe"
"""The RL option id a masked algorithm trains on when given a native id (it needs ``action_masks``)."""
OFF_POLICY = ("dqn", "sac", "td3")
VEC_ENVS = ("batched", "dummy", "subproc")
DEFAULT_VEC_ENV = "batched"
DEVICE_TYPES = ("auto", "cpu", "cuda", "mps")
MAX_SEED = 2**32 - 1  # numpy's legacy seeding (SB3's set_random_seed) takes 32-bit seeds
TRAIN_SEED_BASE = 100_000
"""Training env k of seed s first resets with ``TRAIN_SEED_BASE + 10_000 * s + 100 * resumes + k``."""
EVAL_SEED_BASE = 900_000_000
"""Periodic evaluation episode k is ``reset(seed=EVAL_SEED_BASE + k)``."""


@dataclass(frozen=True)
class TrainConfig:
    """Every resolved setting of a training run (what ``config.json`` holds and ``--resume`` reuses)."""

    algo: str
    """SB3 algorithm: ppo | a2c | dqn | sac | td3 | maskable_ppo (sb3-contrib's ``MaskablePPO``)."""
    env_id: str
    """The native StressBot id (``StressBot-TwoRobots-v0``); models are evaluated on it."""
    adapter: str
    """Action adapter trained through: discrete | multidiscrete | box (:mod:`stressbot_gym.envs.adapters`)."""
    n_bins: int
    """Levels of u in [0, u_max] for the discrete adapters [count]."""
    train_env_id: str
    """The adapter id or RL option id trained on (``StressBot-TwoRobots-Discrete-v0``,
    ``StressBot-ThreeRobots-EgoSafe-v0``); keys the hyperparameter file."""
    env_kwargs: dict[str, Any]
    """``gym.make`` options of the env (``--env-kwargs``), as given."""
    hyperparams: dict[str, Any]
    """Checked hyperparameters (rl-zoo3 keys included), plain data; see :mod:`.hyperparams`."""
    hyperparams_source: str
    """Where they came from (``ppo.yml:StressBot-TwoRobots-Discrete-v0 + --hyperparams``)."""
    total_steps: int
    """Env steps to train in all, over every resume [env steps]."""
    n_envs: int
    """Parallel training envs [count]."""
    vec_env: str
    """batched (one :class:`~stressbot_gym.envs.vector.StressBotVectorEnv`, the default) | dummy (SB3's
    ``DummyVecEnv`` of single envs, one process) | subproc (one process per env)."""
    seed: int
    """Seed of the model and of the training envs (see :data:`TRAIN_SEED_BASE`)."""
    eval_freq: int
    """Env steps between periodic evaluations [env steps]."""
    eval_episodes: int
    """Episodes per periodic evaluation (0: none) [episodes]."""
    checkpoint_freq: int
    """Env steps between checkpoints [env steps]."""
    threads: int
    """torch threads [count]."""
    device: str = "cpu"
    """torch device: cpu | cuda | cuda:N | mps | auto."""
    pretrain: dict[str, Any] = field(default_factory=dict)
    """Behaviour cloning before RL (``--pretrain``, :mod:`.imitation`): ``expert``, ``episodes``,
    ``execute``, ``epochs``, ``dagger_rounds``, ``dagger_episodes``; empty: none."""
    init_from: str = ""
    """The run folder whose final policy initialised this model (``--curriculum``'s previous rung)."""
    extra: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    """Unknown keys of an older / newer config.json, kept so that rewriting it loses nothing."""

    def to_dict(self) -> dict[str, Any]:
        """The ``config.json`` content."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "extra"}
        return {**self.extra, **out}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "config.json") -> TrainConfig:
        """The config stored in ``data``; ``UsageError`` naming what is missing or of the wrong type."""
        names = {f.name: f for f in dataclasses.fields(cls) if f.name != "extra"}
        required = [n for n, f in names.items() if f.default is dataclasses.MISSING]
        missing = [n for n in required if n not in data]
        if missing:
            raise UsageError(f"{where} is incomplete: it lacks {', '.join(missing)}; is it a train.py run?")
        kinds = {"env_kwargs": dict, "hyperparams": dict, "pretrain": dict}
        values: dict[str, Any] = {}
        for name in names:
            if name not in data:
                continue
            value = data[name]
            f = names[name]
            kind = kinds.get(name) or (int if f.type == "int" else str)
            if not isinstance(value, kind) or isinstance(value, bool):
                raise UsageError(f"{where}: {name} must be a {kind.__name__}, got {short_repr(value)}")
            values[name] = value
        extra = {k: v for k, v in data.items() if k not in names}
        return cls(**values, extra=extra)

    def summary(self) -> str:
        """One line saying what is trained, how long, on what (for the start-of-run message)."""
        return (
            f"{self.algo.upper()} on {self.train_env_id} for {self.total_steps:,} steps ({self.n_envs} "
            f"{self.vec_env} envs, seed {self.seed}, hyperparameters: {self.hyperparams_source})"
        )

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with ``changes`` (the settings ``--resume`` may change)."""
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------- env ids
def resolve_env(env_id: str, algo: str, adapter: str | None) -> tuple[str, str, str]:
    """``(native id, adapter, id trained on)`` for ``--env`` and ``--adapter``; ``UsageError`` if invalid.

    An RL option id (``StressBot-X-EgoSafe-v0``) is trained on as it is, through its own action
    (``discrete``). A masked algorithm (``maskable_ppo``) needs the action masks of an RL option id:
    a native id stands for its :data:`DEFAULT_RL_OPTION` id, an adapter id is refused.
    """
    from stressbot_gym.model_files import MASKABLE_ALGOS
    from stressbot_gym.registration import (
        ADAPTED,
        MIXTURES,
        RL_OPTION_IDS,
        RL_OPTIONS,
        adapter_id,
        adapter_ids,
        registered_ids,
        rl_option_id,
        rl_option_ids,
    )

    known = registered_ids() + adapter_ids() + rl_option_ids() + list(MIXTURES)
    if env_id in MIXTURES:  # several rungs behind one id: trained on as it is, through its own action
        own = MIXTURES[env_id].options.action
        if adapter is not None and adapter.lower() != own:
            raise UsageError(f"--adapter {adapter} contradicts {env_id}, whose action is {short_repr(own)}")
        if own not in ALLOWED_ADAPTERS[algo]:
            raise UsageError(f"{algo.upper()} cannot use the {short_repr(own)} action of {env_id}")
        return MIXTURES[env_id].evaluate_on, own, env_id
    if algo in MASKABLE_ALGOS and env_id in ADAPTED:
        raise UsageError(
            f"{algo} needs action masks, which the adapter id {env_id} has not: train it on "
            f"{rl_option_id(ADAPTED[env_id][0], DEFAULT_RL_OPTION)} (or the native id)"
        )
    if algo in MASKABLE_ALGOS and env_id in registered_ids():
        env_id = rl_option_id(env_id, DEFAULT_RL_OPTION)
    if env_id in RL_OPTION_IDS:
        native, option = RL_OPTION_IDS[env_id]
        own = RL_OPTIONS[option].action
        if adapter is not None and adapter.lower() != own:
            raise UsageError(f"--adapter {adapter} contradicts {env_id}, whose action is {short_repr(own)}")
        if algo in MASKABLE_ALGOS and not RL_OPTIONS[option].mask:
            raise UsageError(f"{algo} needs action masks, which {env_id} has not")
        if own not in ALLOWED_ADAPTERS[algo]:
            raise UsageError(f"{algo.upper()} cannot use the {short_repr(own)} action of {env_id}")
        return native, own, env_id
    if env_id not in known:
        raise UsageError(
            f"unknown env id {short_repr(env_id)}{did_you_mean(env_id, known)}; use a StressBot id, "
            f"e.g. {', '.join(registered_ids()[1:4])} (list: python -c "
            '"import stressbot_gym; print(stressbot_gym.registered_ids())")'
        )
    if env_id in ADAPTED:
        native, id_adapter = ADAPTED[env_id]
        if adapter is not None and adapter.lower() != id_adapter:
            raise UsageError(f"--adapter {adapter} contradicts the adapter id {env_id} ({id_adapter})")
        adapter = id_adapter
    else:
        native = env_id
        adapter = (adapter or DEFAULT_ADAPTER[algo]).lower()
    if adapter not in ALLOWED_ADAPTERS[algo]:
        raise UsageError(
            f"{algo.upper()} cannot use the {short_repr(adapter)} action adapter; it takes "
            f"{' or '.join(ALLOWED_ADAPTERS[algo])}"
        )
    return native, adapter, adapter_id(native, adapter)


def env_make_kwargs(config: TrainConfig) -> dict[str, Any]:
    """The ``gym.make`` keywords of the training env of ``config``."""
    kwargs = dict(config.env_kwargs)
    if config.adapter != "box":
        kwargs["n_bins"] = config.n_bins
    return kwargs


def make_env(config: TrainConfig) -> Any:
    """One training env (adapter id + kwargs), in a ``Monitor`` for episode statistics."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import stressbot_gym  # noqa: F401  (registers the ids in subprocesses too)

    return Monitor(gym.make(config.train_env_id, **env_make_kwargs(config)))


def check_env_kwargs(config: TrainConfig) -> None:
    """Build and reset the training env once; any failure is a ``UsageError`` naming the options."""
    try:
        env = make_env(config)
        try:
            env.reset(seed=0)
        finally:
            env.close()
    except Exception as e:  # the env validates its options; whatever it raises is bad input here
        raise UsageError(f"bad --env-kwargs for {config.env_id}: {one_line(e)}") from None


# --------------------------------------------------------------------------- checks
def check_device(device: Any) -> str:
    """``device`` if torch (and SB3's ``auto``) understands it; ``UsageError`` otherwise."""
    accepted = "cpu, cuda, cuda:N, mps or auto"
    if not isinstance(device, str) or not device:
        raise UsageError(f"--device must be {accepted}, got {short_repr(device)}")
    if device == "auto":
        return device
    import torch

    try:
        kind = torch.device(device).type
    except (RuntimeError, ValueError, TypeError):
        raise UsageError(f"--device {short_repr(device)} is not a torch device; use {accepted}") from None
    if kind not in DEVICE_TYPES:
        raise UsageError(f"--device {short_repr(device)} is not a training device; use {accepted}")
    return device


def check_storable(value: Any, where: str) -> None:
    """``UsageError`` unless ``value`` is plain JSON data (what config.json can hold exactly)."""
    if value is None or isinstance(value, bool | int | str):
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise UsageError(f"{where} is {short_repr(value)}; only finite numbers are accepted")
        return
    if isinstance(value, list | tuple):
        for i, v in enumerate(value):
            check_storable(v, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise UsageError(f"{where}: key {short_repr(k)} must be a string")
            check_storable(v, f"{where}.{k}")
        return
    raise UsageError(
        f"{where} is a {type(value).__name__} ({short_repr(value)}); expected numbers, strings, lists"
    )


def _or(value: int | None, default: int) -> int:
    """``value`` as an int, or ``default`` for an option not given."""
    return default if value is None else int(value)


def _at_least(name: str, value: int, low: int) -> int:
    if value < low:
        raise UsageError(f"{name} must be >= {low}, got {value}")
    return value


MAX_N_ENVS = {"batched": limits.N_ENVS, "dummy": 4_096, "subproc": 256}
"""The most training envs per kind: the batched env holds 65,536 swarms in well under 1 GiB, while every
dummy env is a whole Python env object and every subprocess env a process (of which 2 cores run 2)."""


def _n_envs(value: int, vec_env: str) -> int:
    _at_least("--n-envs", value, 1)
    if value > MAX_N_ENVS[vec_env]:
        raise UsageError(
            f"--n-envs must be <= {MAX_N_ENVS[vec_env]:,} with --vec-env {vec_env}, got {value:,}"
            + (" (the batched env takes up to 65,536)" if vec_env != "batched" else "")
        )
    return value


def build_config(
    *,
    algo: str | None = None,
    env: str | None = None,
    adapter: str | None = None,
    n_bins: int | None = None,
    env_kwargs: Sequence[str] | None = None,
    total_steps: int | None = None,
    n_envs: int | None = None,
    vec_env: str | None = None,
    seed: int | None = None,
    conf_file: str | None = None,
    hyperparams: Sequence[str] | None = None,
    eval_freq: int | None = None,
    eval_episodes: int | None = None,
    checkpoint_freq: int | None = None,
    threads: int | None = None,
    device: str | None = None,
    pretrain: str | None = None,
    pretrain_episodes: int | None = None,
    pretrain_epochs: int | None = None,
    pretrain_execute: str | None = None,
    dagger_rounds: int | None = None,
) -> TrainConfig:
    """Check the command-line choices (``None``: the default) into a :class:`TrainConfig`.

    ``env_kwargs`` and ``hyperparams`` are ``key:value`` strings as on the command line. Reads the
    hyperparameter file and builds / resets the env once; writes nothing. Raises :class:`UsageError`.
    """
    from stressbot_gym.model_files import ALGOS

    name = (algo or DEFAULT_ALGO).lower()
    if name not in ALGOS:
        raise UsageError(
            f"unknown algorithm {short_repr(algo)}{did_you_mean(name, ALGOS)}; "
            f"choose one of {', '.join(ALGOS)}"
        )
    native, adapter_name, train_env_id = resolve_env(env or DEFAULT_ENV, name, adapter)
    if n_bins is not None and adapter_name == "box":
        raise UsageError("--n-bins applies to the discrete adapters only, not to 'box'")
    bins = _at_least("--n-bins", DEFAULT_N_BINS if n_bins is None else int(n_bins), 1)
    hp, source = load_hyperparams(name, train_env_id, native, conf_file)
    hp = check_hyperparams(name, hp, source)
    overrides = parse_key_values(hyperparams, "--hyperparams")
    if overrides:
        # checked with the file's policy (unless they name their own): its kwargs' keys are that policy's
        own = {"policy": hp["policy"]} if "policy" in hp and "policy" not in overrides else {}
        checked = check_hyperparams(name, {**own, **overrides}, "--hyperparams")
        hp.update({k: v for k, v in checked.items() if k not in own})
        source += " + --hyperparams"
        hp = check_hyperparams(name, hp, source)  # together: an overridden policy changes its kwargs' keys
    options = parse_key_values(env_kwargs, "--env-kwargs")
    if "n_bins" in options or "adapter" in options:
        raise UsageError("set the adapter with --adapter / --n-bins, not in --env-kwargs")
    check_storable(options, "--env-kwargs")
    if vec_env is not None and vec_env not in VEC_ENVS:
        raise UsageError(f"--vec-env must be one of {', '.join(VEC_ENVS)}, got {short_repr(vec_env)}")
    seed = 0 if seed is None else int(seed)
    if not 0 <= seed <= MAX_SEED:
        raise UsageError(f"--seed must be in 0..{MAX_SEED}, got {seed}")
    envs = _n_envs(
        int(n_envs) if n_envs is not None else hp.get("n_envs", DEFAULT_N_ENVS), vec_env or DEFAULT_VEC_ENV
    )
    # the rollout of the envs run (--n-envs or the file's), before check_env_kwargs builds anything
    check_rollout(name, hp, envs, source if n_envs is None else f"--n-envs and {source}")
    config = TrainConfig(
        algo=name,
        env_id=native,
        adapter=adapter_name,
        n_bins=bins,
        train_env_id=train_env_id,
        env_kwargs=options,
        hyperparams=hp,
        hyperparams_source=source,
        total_steps=_at_least(
            "--total-steps",
            int(total_steps) if total_steps is not None else hp.get("n_timesteps", DEFAULT_TOTAL_STEPS),
            1,
        ),
        n_envs=envs,
        vec_env=vec_env or DEFAULT_VEC_ENV,
        seed=seed,
        eval_freq=_at_least("--eval-freq", _or(eval_freq, DEFAULT_EVAL_FREQ), 1),
        eval_episodes=_at_least("--eval-episodes", _or(eval_episodes, DEFAULT_EVAL_EPISODES), 0),
        checkpoint_freq=_at_least("--checkpoint-freq", _or(checkpoint_freq, DEFAULT_CHECKPOINT_FREQ), 1),
        threads=_at_least("--threads", _or(threads, DEFAULT_THREADS), 1),
        device=check_device(DEFAULT_DEVICE if device is None else device),
    )
    check_env_kwargs(config)
    if pretrain is not None or any(
        v is not None for v in (pretrain_episodes, pretrain_epochs, pretrain_execute, dagger_rounds)
    ):
        config = config.replace(
            pretrain=pretrain_settings(
                config, pretrain, pretrain_episodes, pretrain_epochs, pretrain_execute, dagger_rounds
            )
        )
    return config


RESUME_FIXED = (
    "algo",
    "env",
    "adapter",
    "n_bins",
    "env_kwargs",
    "n_envs",
    "seed",
    "conf_file",
    "hyperparams",
    "pretrain",
    "pretrain_episodes",
    "pretrain_epochs",
    "pretrain_execute",
    "dagger_rounds",
)
"""Command-line choices a resumed run takes from its config.json (giving one is an error)."""
RESUME_CHANGEABLE = (
    "total_steps",
    "vec_env",
    "threads",
    "eval_freq",
    "eval_episodes",
    "checkpoint_freq",
    "device",
)
"""Command-line choices a resume may change; one not given (``None``) keeps the run's saved value."""
_RESUME_LOWS = {"total_steps": 1, "eval_freq": 1, "eval_episodes": 0, "checkpoint_freq": 1, "threads": 1}


def resume_changes(saved: TrainConfig, **given: Any) -> TrainConfig:
    """``saved`` with the settings a resume may change (``None`` keeps the saved one), checked.

    The saved settings are checked too: config.json is a file, and may have been edited since.
    """
    from stressbot_gym.model_files import ALGOS

    changes = {k: v for k, v in given.items() if v is not None}
    unknown = [k for k in changes if k not in RESUME_CHANGEABLE]
    if unknown:
        raise UsageError(f"--resume cannot change {', '.join(unknown)}")

    def where(key: str) -> str:
        return "--" + key.replace("_", "-") if key in changes else f"config.json {key}"

    if saved.algo not in ALGOS:
        raise UsageError(f"config.json algo must be one of {', '.join(ALGOS)}, got {short_repr(saved.algo)}")
    config = saved.replace(**changes)
    if config.vec_env not in VEC_ENVS:
        raise UsageError(
            f"{where('vec_env')} must be one of {', '.join(VEC_ENVS)}, got {short_repr(config.vec_env)}"
        )
    _n_envs(config.n_envs, config.vec_env)  # a resume may switch the kind, within that kind's limit
    numbers = {
        key: _at_least(where(key), int(getattr(config, key)), low) for key, low in _RESUME_LOWS.items()
    }
    hyperparams = check_hyperparams(saved.algo, saved.hyperparams, "config.json")
    check_rollout(saved.algo, hyperparams, config.n_envs, "config.json")
    config = config.replace(hyperparams=hyperparams, **numbers)
    check_device(config.device)
    return config


# --------------------------------------------------------------------------- train.py's --pretrain
EXECUTE_MODES = ("expert", "label")
"""Which action the cached demonstrations execute (see the module docstring)."""
EXPERTS = ("ncca",)
"""Experts ``--pretrain`` knows."""
DEFAULT_PRETRAIN = {
    "expert": "ncca",
    "episodes": 200,
    "execute": "expert",
    "epochs": 20,
    "dagger_rounds": 0,
    "dagger_episodes": 20,
}
"""``--pretrain ncca``'s settings unless given: 200 expert episodes, their own input executed, 20
epochs of cloning, no DAgger (see docs/rl.md for what was measured)."""


def pretrain_settings(
    config: Any,
    expert: str | None,
    episodes: int | None = None,
    epochs: int | None = None,
    execute: str | None = None,
    dagger_rounds: int | None = None,
) -> dict[str, Any]:
    """The checked ``TrainConfig.pretrain`` of ``train.py --pretrain``; ``UsageError`` if invalid."""
    from gymnasium import spaces

    from stressbot_gym.envs.adapters import discrete_adapter

    if expert is None:
        raise UsageError(
            "--pretrain-episodes, --pretrain-epochs, --pretrain-execute and --dagger-rounds "
            "need --pretrain ncca"
        )
    if expert not in EXPERTS:
        raise UsageError(
            f"unknown --pretrain expert {expert!r}{did_you_mean(expert, EXPERTS)}; "
            f"use one of {', '.join(EXPERTS)}"
        )
    if config.algo in OFF_POLICY:
        raise UsageError(
            f"--pretrain clones into an actor-critic policy (ppo, a2c, maskable_ppo), not {config.algo}"
        )
    if normalize_kwargs(config.hyperparams) is not None:
        raise UsageError("--pretrain does not support normalize (VecNormalize) hyperparameters yet")
    if execute is not None and execute not in EXECUTE_MODES:
        raise UsageError(f"--pretrain-execute must be one of {', '.join(EXECUTE_MODES)}, got {execute!r}")
    out = dict(DEFAULT_PRETRAIN, expert=expert)
    for name, value, low in (
        ("episodes", episodes, 1),
        ("epochs", epochs, 1),
        ("dagger_rounds", dagger_rounds, 0),
    ):
        if value is not None:
            if int(value) < low:
                flag = "--dagger-rounds" if name == "dagger_rounds" else f"--pretrain-{name}"
                raise UsageError(f"{flag} must be >= {low}, got {value}")
            out[name] = int(value)
    if execute is not None:
        out["execute"] = execute
    env = make_env(config)
    try:
        if not isinstance(env.action_space, spaces.Discrete):
            raise UsageError(
                f"--pretrain needs a Discrete action adapter (NC-CA's input is projected on its bins); "
                f"{config.train_env_id} has {env.action_space}"
            )
        try:
            discrete_adapter(env)
        except TypeError as e:
            raise UsageError(f"--pretrain on {config.train_env_id}: {e}") from None
    finally:
        env.close()
    return out
