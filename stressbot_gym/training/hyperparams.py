"""Hyperparameters: rl-zoo3 YAML files, their special keys, schedules, and a check of every value.

A hyperparameter file (``stressbot_gym/hyperparams/<algo>.yml``, rl-zoo3's layout: one entry per env id,
keyed by the
adapter id trained on, falling back to ``default``) is data someone may have shared: it is read with
:func:`stressbot_gym.limits.parse_yaml` (``yaml.safe_load`` bounded in bytes, alias expansion, depth and
digits) and every value is checked here, by key, before anything is written or built
(:func:`check_hyperparams`), so a bad value is one :class:`~stressbot_gym.usage.UsageError` naming the key
and what it takes. The sizes a file may ask for (envs, rollout, buffers, batches, networks) are capped by
the limits of :mod:`stressbot_gym.limits` before anything is allocated. :func:`build_model_kwargs` turns
checked values into SB3 constructor keywords (schedules, ``policy_kwargs`` classes, action noise).
"""

from __future__ import annotations

import ast
import inspect
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym import limits
from stressbot_gym.limits import short_repr
from stressbot_gym.training.policy_kwargs import check_policy_kwargs, policy_kwargs_objects
from stressbot_gym.usage import UsageError, did_you_mean, one_line, within_limit

HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"
"""``stressbot_gym/hyperparams/``, one rl-zoo3 file per algorithm (package data: an installed wheel
has them too)."""

ZOO_KEYS = ("n_timesteps", "n_envs", "policy", "normalize", "noise_type", "noise_std")
"""rl-zoo3's keys that are not SB3 constructor arguments (train.py implements them)."""
ZOO_UNSUPPORTED = ("env_wrapper", "frame_stack", "callback", "vec_env_wrapper", "eval_env_wrapper")
OWNED_KWARGS = ("env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model")
"""Constructor arguments train.py sets itself (from its options)."""
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
NOISES = ("normal", "ornstein-uhlenbeck")
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")


def hyperparams_file(algo: str, conf_file: str | None) -> Path:
    """``--conf-file`` if given, else ``stressbot_gym/hyperparams/<algo>.yml``."""
    return Path(conf_file) if conf_file else HYPERPARAMS_DIR / f"{algo}.yml"


def load_hyperparams(
    algo: str, train_env_id: str, native: str, conf_file: str | None
) -> tuple[dict[str, Any], str]:
    """The YAML entry for the env (adapter id, then native id, then ``default``) and where it came from."""
    path = hyperparams_file(algo, conf_file)
    if not path.is_file():
        if conf_file:
            what = "is a folder" if path.is_dir() else "is not a file" if path.exists() else "does not exist"
            raise UsageError(f"hyperparameter file {str(path)!r} {what}")
        return {}, "SB3 defaults (no hyperparams file)"
    try:
        with path.open("rb") as f:  # read no more than the limit: the file may be anything
            data = f.read(limits.YAML_BYTES + 1)
    except OSError as e:
        raise UsageError(f"cannot read {str(path)!r}: {e.strerror or e}") from None
    if len(data) > limits.YAML_BYTES:
        raise UsageError(
            f"hyperparameter file {str(path)!r} is larger than the limit of {limits.YAML_BYTES:,} bytes "
            "(YAML_BYTES)"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise UsageError(f"{str(path)!r} is not UTF-8 text (byte {e.start}); save it as UTF-8 YAML") from None
    try:
        # rl-zoo3 files use YAML merge keys and !!float tags; safe_load handles both and builds no objects.
        table = limits.parse_yaml(text, f"hyperparameter file {str(path)!r}") or {}
    except ValueError as e:  # bad YAML or a broken limit; the message names which
        raise UsageError(one_line(e)) from None
    if not isinstance(table, dict):
        raise UsageError(f"{str(path)!r} must map env ids to hyperparameters")
    for key in (train_env_id, native, "default"):
        if key in table:
            entry = table[key] or {}
            if not isinstance(entry, dict):
                raise UsageError(f"{str(path)!r}: entry {short_repr(key)} must be a mapping")
            return dict(entry), f"{path.name}:{key}"
    return {}, f"SB3 defaults ({path.name} has no entry for {train_env_id} or default)"


def check_keys(algo: str, hyperparams: Mapping[Any, Any], source: str) -> None:
    """``UsageError`` naming the nearest valid key for any key the algorithm does not take."""
    from stressbot_gym.model_files import algo_class

    params = inspect.signature(algo_class(algo).__init__).parameters
    valid = sorted({*params, *ZOO_KEYS} - {"self", *OWNED_KWARGS})
    for key in hyperparams:
        if key in ZOO_UNSUPPORTED:
            raise UsageError(
                f"hyperparameter {short_repr(key)} ({source}) is rl-zoo3 only; train.py does not support it"
            )
        if key in OWNED_KWARGS:
            raise UsageError(
                f"hyperparameter {short_repr(key)} ({source}) is set by train.py (use its options)"
            )
        if key not in valid:
            raise UsageError(
                f"unknown hyperparameter {short_repr(key)} for {algo.upper()} ({source})"
                f"{did_you_mean(str(key), valid)}; "
                f"valid keys: {', '.join(valid)}"
            )


# --------------------------------------------------------------------------- value checks
Check = Callable[[str, Any], Any]


def _number(v: Any) -> float | None:
    """``v`` as a finite float (numbers, or strings YAML left unparsed such as ``"1e-3"``), else None."""
    if isinstance(v, bool):
        return None
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            return None
    try:  # an integer beyond float range (from a config.json) is out of range like inf
        if isinstance(v, int | float) and math.isfinite(v):
            return float(v)
    except OverflowError:
        return None
    return None


def real(low: float | None = None, high: float | None = None, low_open: bool = False) -> Check:
    """A finite number in ``[low, high]`` (``(low, high]`` with ``low_open``)."""

    def check(key: str, v: Any) -> float:
        x = _number(v)
        ok = x is not None and (low is None or x > low or (x == low and not low_open))
        ok = ok and (high is None or x <= high)  # type: ignore[operator]
        if not ok:
            lo = "" if low is None else f"{'>' if low_open else '>='} {low:g}"
            hi = "" if high is None else f"<= {high:g}"
            rng = " and ".join(s for s in (lo, hi) if s)
            raise UsageError(
                f"hyperparameter {key} must be a number{' ' + rng if rng else ''}, got {short_repr(v)}"
            )
        return x  # type: ignore[return-value]

    return check


def integer(low: int) -> Check:
    """A whole number >= ``low`` (``2e3`` counts; ``2.5`` does not)."""

    def check(key: str, v: Any) -> int:
        x = _number(v)
        if x is None or x != int(x) or x < low:
            raise UsageError(f"hyperparameter {key} must be an integer >= {low}, got {short_repr(v)}")
        return int(x)

    return check


def boolean(key: str, v: Any) -> bool:
    if isinstance(v, bool):
        return v
    raise UsageError(f"hyperparameter {key} must be true or false, got {short_repr(v)}")


def optional(check: Check) -> Check:
    def inner(key: str, v: Any) -> Any:
        return None if v is None else check(key, v)

    return inner


def schedule(check: Check) -> Check:
    """A constant checked by ``check``, or rl-zoo3's ``lin_<start>`` (linear from start to 0)."""

    def inner(key: str, v: Any) -> Any:
        if isinstance(v, str) and v.startswith("lin_"):
            check(key, v[4:])
            return v
        try:
            return check(key, v)
        except UsageError:
            raise UsageError(
                f"hyperparameter {key} must be a positive number or lin_<number> (a linear schedule), "
                f"got {short_repr(v)}"
            ) from None

    return inner


def auto_or(check: Check) -> Check:
    """SB3's ``"auto"`` / ``"auto_<initial value>"``, or a value checked by ``check``."""

    def inner(key: str, v: Any) -> Any:
        if isinstance(v, str) and (v == "auto" or (v.startswith("auto_") and _number(v[5:]) is not None)):
            return v
        try:
            return check(key, v)
        except UsageError:
            raise UsageError(
                f"hyperparameter {key} must be 'auto', 'auto_<number>' or a number, got {short_repr(v)}"
            ) from None

    return inner


def train_freq(key: str, v: Any) -> int | list[Any]:
    if isinstance(v, list | tuple) and len(v) == 2 and v[1] in ("step", "episode"):
        return [integer(1)(key, v[0]), v[1]]
    try:
        return integer(1)(key, v)
    except UsageError:
        raise UsageError(
            f"hyperparameter {key} must be an integer >= 1 or [n, step|episode], got {short_repr(v)}"
        ) from None


def scalar_mapping(key: str, v: Any) -> dict[str, Any]:
    """A mapping of option names to booleans / numbers (the buffers' keyword arguments)."""
    if v is None:
        return {}
    if isinstance(v, Mapping) and all(isinstance(k, str) for k in v):
        out: dict[str, Any] = {}
        for k, x in v.items():
            if not isinstance(x, bool) and _number(x) is None:
                raise UsageError(
                    f"hyperparameter {key}.{k} must be a number or true or false, got {short_repr(x)}"
                )
            out[k] = x if isinstance(x, bool) else _number(x)
        return out
    raise UsageError(
        f"hyperparameter {key} must be a mapping of option names to numbers or booleans, got {short_repr(v)}"
    )


def refused(why: str) -> Check:
    def inner(key: str, v: Any) -> Any:
        if v is None:
            return None
        raise UsageError(f"hyperparameter {key} is not accepted: {why}")

    return inner


def normalize(key: str, v: Any) -> bool | dict[str, Any]:
    """rl-zoo3's ``normalize``: a bool, or the ``VecNormalize`` options as a mapping or literal string."""
    if isinstance(v, str):
        try:
            v = ast.literal_eval(v)  # a literal only: literal_eval runs no code
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            raise UsageError(
                f"hyperparameter normalize must be a bool or a mapping, got {short_repr(v)}"
            ) from None
    if v is None or isinstance(v, bool):
        return bool(v)
    if not isinstance(v, Mapping):
        raise UsageError(f"hyperparameter normalize must be a bool or a mapping, got {short_repr(v)}")
    out: dict[str, Any] = {}
    for k, x in v.items():
        if k not in NORMALIZE_KEYS:
            raise UsageError(
                f"hyperparameter normalize: unknown option {short_repr(k)}"
                f"{did_you_mean(str(k), NORMALIZE_KEYS)}; options: {', '.join(NORMALIZE_KEYS)}"
            )
        if k in ("norm_obs", "norm_reward"):
            out[k] = boolean(f"normalize.{k}", x)
        elif k == "gamma":
            out[k] = real(0.0, 1.0)(f"normalize.{k}", x)
        else:
            out[k] = real(0.0, low_open=True)(f"normalize.{k}", x)
    return out


def noise_type(key: str, v: Any) -> str | None:
    if v is None or v is False or v in NOISES:
        return v or None
    raise UsageError(f"hyperparameter noise_type must be one of {', '.join(NOISES)}, got {short_repr(v)}")


CHECKS: dict[str, Check] = {
    # rl-zoo3's own keys
    "n_timesteps": integer(1),
    "n_envs": integer(1),
    "normalize": normalize,
    "noise_type": noise_type,
    "noise_std": real(0.0),
    # SB3 constructor arguments ("policy" and "policy_kwargs" are checked against the policy class)
    "learning_rate": schedule(real(0.0, low_open=True)),
    "clip_range": schedule(real(0.0, low_open=True)),
    "clip_range_vf": optional(schedule(real(0.0, low_open=True))),
    "gamma": real(0.0, 1.0),
    "gae_lambda": real(0.0, 1.0),
    "tau": real(0.0, 1.0),
    "ent_coef": auto_or(real(0.0)),
    "target_entropy": auto_or(real()),
    "vf_coef": real(0.0),
    "max_grad_norm": real(0.0, low_open=True),
    "target_kl": optional(real(0.0, low_open=True)),
    "rms_prop_eps": real(0.0, low_open=True),
    "exploration_fraction": real(0.0, 1.0),
    "exploration_initial_eps": real(0.0, 1.0),
    "exploration_final_eps": real(0.0, 1.0),
    "target_policy_noise": real(0.0),
    "target_noise_clip": real(0.0),
    "n_steps": integer(1),
    "batch_size": integer(1),
    "n_epochs": integer(1),
    "buffer_size": integer(1),
    "learning_starts": integer(0),
    "gradient_steps": integer(-1),
    "target_update_interval": integer(1),
    "policy_delay": integer(1),
    "sde_sample_freq": integer(-1),
    "stats_window_size": integer(1),
    "train_freq": train_freq,
    "normalize_advantage": boolean,
    "use_rms_prop": boolean,
    "use_sde": boolean,
    "use_sde_at_warmup": boolean,
    "optimize_memory_usage": boolean,
    "replay_buffer_kwargs": scalar_mapping,
    "rollout_buffer_kwargs": scalar_mapping,
    "replay_buffer_class": refused("it names a class, and train.py reads hyperparameters as data only"),
    "rollout_buffer_class": refused("it names a class, and train.py reads hyperparameters as data only"),
    "action_noise": refused("use noise_type (normal | ornstein-uhlenbeck) and noise_std"),
}
"""What each hyperparameter takes; the checked value (numbers as numbers) is what config.json stores."""


def policy_class(algo: str, name: Any) -> type:
    """The SB3 policy class of alias ``name`` (``MlpPolicy``...) for ``algo``; ``UsageError`` if unknown."""
    from stressbot_gym.model_files import policy_aliases

    aliases = policy_aliases(algo)
    if not isinstance(name, str) or name not in aliases:
        raise UsageError(
            f"hyperparameter policy must be one of {', '.join(aliases)}, got {short_repr(name)}"
            f"{did_you_mean(str(name), aliases)}"
        )
    return aliases[name]


def check_hyperparams(algo: str, hyperparams: Mapping[Any, Any], source: str) -> dict[str, Any]:
    """Every key and value of ``hyperparams`` checked; returns them normalised (plain JSON data).

    ``source`` names where they came from in error messages. Raises :class:`UsageError`.
    """
    check_keys(algo, hyperparams, source)
    out: dict[str, Any] = {}
    policy = policy_class(algo, hyperparams.get("policy", "MlpPolicy"))
    for key, value in hyperparams.items():
        if key == "policy":
            out[key] = value
        elif key == "policy_kwargs":
            out[key] = check_policy_kwargs(value, policy)
        elif key in CHECKS:
            out[key] = CHECKS[key](key, value)
        else:  # a constructor argument this SB3 version added: only plain data passes
            raise UsageError(f"hyperparameter {short_repr(key)} ({source}) is not supported by train.py")
    if "noise_type" in out and out["noise_type"] is not None and algo not in ("sac", "td3"):
        raise UsageError(f"hyperparameter noise_type applies to SAC and TD3, not {algo.upper()}")
    _check_sizes(out, source)
    return out


def default_n_steps(algo: str) -> int | None:
    """The algorithm's own ``n_steps`` (its rollout length per env), or None for off-policy algorithms."""
    from stressbot_gym.model_files import algo_class

    param = inspect.signature(algo_class(algo).__init__).parameters.get("n_steps")
    return None if param is None or not isinstance(param.default, int) else param.default


def check_rollout(algo: str, hyperparams: Mapping[str, Any], n_envs: int, source: str) -> None:
    """``UsageError`` when ``n_envs`` envs of ``n_steps`` each (the algorithm's default when not given)
    make an on-policy rollout larger than :data:`~stressbot_gym.limits.ROLLOUT_STEPS` transitions.

    The rollout buffer is allocated whole when the model is built, so this is checked before, with the
    number of envs the run will have (``--n-envs`` or the file's ``n_envs``).
    """
    n_steps = hyperparams.get("n_steps", default_n_steps(algo))
    if isinstance(n_steps, int):
        what = f"the rollout, n_envs x n_steps = {n_envs:,} x {n_steps:,} ({source}),"
        within_limit(n_envs * n_steps, limits.ROLLOUT_STEPS, what, "ROLLOUT_STEPS")


def _check_sizes(hp: Mapping[str, Any], source: str) -> None:
    """The sizes checked hyperparameters ask to allocate, each within its limit (values are numbers here).

    ``n_steps`` alone is within the rollout limit here; with the run's number of envs (which
    ``--n-envs`` may set) it is checked by :func:`check_rollout`.
    """
    try:
        limits.check_settings(hp, lambda key: f"hyperparameter {key} ({source})")
    except limits.LimitError as e:
        raise UsageError(one_line(e)) from None
    if isinstance(hp.get("n_steps"), int):
        within_limit(
            hp["n_steps"], limits.ROLLOUT_STEPS, f"hyperparameter n_steps ({source})", "ROLLOUT_STEPS"
        )


# --------------------------------------------------------------------------- SB3 keywords
def _schedule(value: Any) -> Any:
    from stable_baselines3.common.utils import LinearSchedule

    if isinstance(value, str) and value.startswith("lin_"):
        return LinearSchedule(float(value[4:]), 0.0, 1.0)
    return value


def build_model_kwargs(algo: str, hyperparams: Mapping[str, Any], n_actions: int) -> dict[str, Any]:
    """SB3 constructor keywords from checked hyperparameters, zoo conventions applied."""
    kwargs = {k: v for k, v in hyperparams.items() if k not in ZOO_KEYS}
    for key in SCHEDULE_KEYS:
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = policy_kwargs_objects(kwargs["policy_kwargs"])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    noise = hyperparams.get("noise_type")
    if noise:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        std = float(hyperparams.get("noise_std", 0.1)) * np.ones(n_actions)
        noises = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}
        kwargs["action_noise"] = noises[noise](mean=np.zeros(n_actions), sigma=std)
    return kwargs


def normalize_kwargs(hyperparams: Mapping[str, Any]) -> dict[str, Any] | None:
    """``VecNormalize`` keywords from the zoo's ``normalize`` key (bool, dict or dict string), or None."""
    value = normalize("normalize", hyperparams.get("normalize", False))
    if value is False:
        return None
    out = dict(value) if isinstance(value, dict) else {}
    if "gamma" in hyperparams and "gamma" not in out:  # as rl-zoo3: discount the reward statistics alike
        out["gamma"] = float(hyperparams["gamma"])
    return out
