"""The model-file format of stressbot-gym and a loader that reads only data.

A model file is a zip written by :func:`save_model` (``train.py`` calls it) with these members:

* ``data``: stable-baselines3's JSON of the algorithm's plain settings (``gamma``, ``n_steps``,
  ``num_timesteps``, ...) with every cloudpickled (``":serialized:"``) entry taken out;
* ``stressbot.json``: what the model was trained on (algorithm, native env id, adapter, ``n_bins``,
  env kwargs, step count; see ``train.py``) and, under ``"sb3"``, everything SB3 would otherwise
  have pickled, written as data: the observation and action spaces, the policy alias, the policy
  keywords (activation / optimizer / extractor classes by name from an allow-list), the schedules
  (constant or linear), the action noise, ``train_freq`` and the episode-info buffers;
* ``policy.pth``, ``*.optimizer.pth``, ``pytorch_variables.pth``: the tensors (SB3's members), read
  with ``torch.load(weights_only=True)``, which refuses anything but tensors and plain containers;
* ``vecnormalize.json``: the ``VecNormalize`` observation/return statistics as numbers, when the run
  normalised observations.

:func:`load_model` builds the algorithm from those data (the SB3 class constructed without an env,
its settings restored, the spaces rebuilt, then ``set_parameters``), so no pickle, cloudpickle or
``eval`` ever runs on a model file. Anything pickled in a file (SB3's ``":serialized:"`` entries as
written by plain ``model.save``, a ``vecnormalize.pkl`` member, files from rl-zoo3 or from earlier
versions of ``train.py``) is refused with :class:`UnsafeModelError` before any of it is read, unless
the caller passes ``trust_model=True`` (``evaluate.py --trust-model``): then SB3's own loader runs,
with ``custom_objects`` replacing the run-time state it does not need. Sibling files are never read.
``python -m stressbot_gym.model_files convert OLD NEW --trust-model`` re-saves a trusted legacy file
in this format and checks that both give the same actions.

A model file is also bounded before and while it is read, each break a ``ValueError`` naming the value
and what is allowed (:class:`~stressbot_gym.limits.LimitError` for a size; every limit named here is a
constant of :mod:`stressbot_gym.limits`): the zip's central directory (``ZIP_ENTRY_BYTES`` per allowed
member), its members (``MODEL_MEMBERS``, each and all unpacked sizes, ``MODEL_MEMBER_BYTES`` and
``MODEL_TOTAL_BYTES``, read through bounded reads since a header can lie; stored or deflated only), the
records of each tensor archive inside it (``TENSOR_RECORDS``, their unpacked sizes within
``MODEL_MEMBER_BYTES``), the JSON members (:func:`stressbot_gym.limits.parse_json`: bytes, nesting
depth, finite numbers), the spaces (``SPACE_ELEMENTS``, ``SPACE_CHOICES``, ``SPACE_DIMS``), the
metadata's texts (``META_TEXT_CHARS``), and the networks and buffers the settings ask for
(``NET_WIDTH``, ``NET_DEPTH``, ``NET_PARAMS``, ``N_CRITICS``, ``N_ENVS``, ``ROLLOUT_STEPS``,
``BUFFER_SIZE``, ``BATCH_SIZE``). The ``data`` keys
must be settings SB3 itself saves for the algorithm (never a method or attribute of its class, such as
``predict``), the tensor members those SB3 writes, and every weight of the policy a finite number.
``trust_model=True`` lifts the limits on the zip and its tensor archives (member count and sizes,
central directory, compression method, tensor records) for a large file you trust; every other check
stays as it is.
"""

from __future__ import annotations

import argparse
import io
import json
import lzma
import math
import os
import struct
import sys
import warnings
import zipfile
import zlib
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym.io import atomic_write_bytes
from stressbot_gym.limits import (
    JSON_BYTES,
    META_TEXT_CHARS,
    MODEL_MEMBER_BYTES,
    MODEL_MEMBERS,
    MODEL_TOTAL_BYTES,
    N_CRITICS,
    NET_PARAMS,
    NET_WIDTH,
    ROLLOUT_STEPS,
    SPACE_CHOICES,
    SPACE_DIMS,
    SPACE_ELEMENTS,
    TENSOR_RECORDS,
    ZIP_ENTRY_BYTES,
    LimitError,
    check_layers,
    check_limit,
    check_settings,
    parse_json,
    short_repr,
)

META_MEMBER = "stressbot.json"
DATA_MEMBER = "data"
VECNORM_MEMBER = "vecnormalize.json"
LEGACY_VECNORM_MEMBER = "vecnormalize.pkl"
VARIABLES_MEMBER = "pytorch_variables.pth"
META_FORMAT = 2
"""Format 1 (before this module) kept SB3's pickled entries and a pickled ``VecNormalize``."""

ALGOS: tuple[str, ...] = ("ppo", "a2c", "dqn", "sac", "td3", "maskable_ppo")
"""Algorithms that ``train.py`` and the loader know, lower case (``maskable_ppo``: sb3-contrib's
``MaskablePPO``, the optional extra ``contrib``)."""
CONTRIB_ALGOS = {"maskable_ppo": "MaskablePPO"}
"""Algorithm name -> class name in ``sb3_contrib``."""
MASKABLE_ALGOS = ("maskable_ppo",)
"""Algorithms whose ``predict`` takes ``action_masks`` (and whose training envs must give them)."""

SERIALIZED = ":serialized:"
TRUST_HINT = (
    "load only files you trust with --trust-model (trust_model=True), or convert it once with "
    "'python -m stressbot_gym.model_files convert OLD NEW --trust-model'"
)

# SB3 attributes that plain ``model.save`` pickles, and what this format does with them.
_REBUILT = (
    "policy_class",
    "lr_schedule",
    "exploration_schedule",
    "rollout_buffer_class",
    "replay_buffer_class",
)
"""Recomputed by SB3's ``_setup_model`` (or fixed by the algorithm) from the plain settings."""
_RUNTIME = ("_last_obs", "_last_episode_starts", "_last_original_obs")
"""Belong to envs that no longer exist; SB3 resets the envs when they are ``None``."""
_SCHEDULES = ("learning_rate", "clip_range", "clip_range_vf")


_COMPRESSIONS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate"}
"""The compression methods of SB3's and this module's zips; bzip2 and lzma members inflate without the
bound a deflate read has, and no writer of model files uses them."""
_BOX_DTYPES = (
    "float16",
    "float32",
    "float64",
    "int8",
    "int16",
    "int32",
    "int64",
    "uint8",
    "uint16",
    "uint32",
    "uint64",
)

# SB3 saves the instance's __dict__, and these it sets only in _setup_model / learn / from the env (SB3
# 2.x, all of ALGOS: test_model_limits saves each and checks its data keys are allowed).
_SAVED_LATER = (
    "observation_space",
    "action_space",
    "n_envs",
    "lr_schedule",
    "exploration_schedule",
    "batch_norm_stats",
    "batch_norm_stats_target",
    "actor_batch_norm_stats",
    "actor_batch_norm_stats_target",
    "critic_batch_norm_stats",
    "critic_batch_norm_stats_target",
)


class UnsafeModelError(ValueError):
    """A model file holds pickled content (code could run on loading); the message says what to do."""


class BadModelError(ValueError):
    """A model file whose contents are no valid model (bad weights, settings, members); the message says
    what is wrong and what is expected."""


def _why(e: BaseException) -> str:
    """An exception's message on one line, bounded (some repeat the offending value in full)."""
    return " ".join(str(e).split())[:200]


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def algo_class(name: str) -> type:
    """The SB3 class of an algorithm name (``"ppo"`` -> ``stable_baselines3.PPO``,
    ``"maskable_ppo"`` -> ``sb3_contrib.MaskablePPO``; ``ValueError`` when sb3-contrib is missing)."""
    import stable_baselines3 as sb3

    key = str(name).lower()
    if key not in ALGOS:
        raise ValueError(f"unknown algorithm {short_repr(name)}; choose one of {', '.join(ALGOS)}")
    if key in CONTRIB_ALGOS:
        try:
            import sb3_contrib
        except ImportError:
            raise ValueError(
                f"algorithm {key} needs sb3-contrib: pip install 'stressbot-gym[contrib]'"
            ) from None
        return getattr(sb3_contrib, CONTRIB_ALGOS[key])
    return getattr(sb3, key.upper())


EXTRA_POLICIES: dict[str, dict[str, str]] = {"maskable_ppo": {"GeneralistPolicy": "GeneralistPolicy"}}
"""Policy aliases beyond SB3's own, per algorithm: alias -> class name in :mod:`stressbot_gym.networks`
(the only module such a name is looked up in)."""


def policy_aliases(algo: str) -> dict[str, type]:
    """Every policy alias a model file (and ``train.py``'s ``policy`` hyperparameter) may name for
    ``algo``: SB3's ``policy_aliases`` and :data:`EXTRA_POLICIES` (``"GeneralistPolicy"``)."""
    aliases = dict(algo_class(algo).policy_aliases)
    extra = EXTRA_POLICIES.get(str(algo).lower(), {})
    if extra:
        from stressbot_gym import networks

        aliases.update({alias: getattr(networks, name) for alias, name in extra.items()})
    return aliases


# --------------------------------------------------------------------------- data encodings
def _allowed_classes() -> dict[str, type]:
    """The classes a model file may name (by ``module.Name``); nothing else is ever looked up."""
    import torch
    from stable_baselines3.common import torch_layers
    from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike

    acts = ("ReLU", "Tanh", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Softplus", "SELU", "Mish")
    classes: list[type] = [getattr(torch.nn, a) for a in acts]
    classes += [torch.optim.Adam, torch.optim.AdamW, torch.optim.RMSprop, torch.optim.SGD, RMSpropTFLike]
    classes += [torch_layers.FlattenExtractor, torch_layers.NatureCNN, torch_layers.CombinedExtractor]
    return {f"{c.__module__}.{c.__qualname__}": c for c in classes}


def _encode_kwargs(value: Any, what: str) -> Any:
    if isinstance(value, dict):
        return {str(k): _encode_kwargs(v, f"{what}.{k}") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_encode_kwargs(v, what) for v in value]
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, np.generic) or (isinstance(value, np.ndarray) and value.ndim == 0):
        return value.item()  # e.g. the env's 0-d info["is_success"] in SB3's ep_success_buffer
    if isinstance(value, type):
        for name, cls in _allowed_classes().items():
            if cls is value:
                return {":class:": name}
    raise ValueError(f"cannot save {what}={value!r} as data (allowed classes: {sorted(_allowed_classes())})")


def _decode_kwargs(value: Any, what: str) -> Any:
    if isinstance(value, dict):
        if set(value) == {":class:"}:
            allowed = _allowed_classes()
            name = value[":class:"]
            if not isinstance(name, str) or name not in allowed:
                raise ValueError(
                    f"{what} names class {short_repr(name)}, which is not allowed "
                    f"(allowed: {', '.join(allowed)})"
                )
            return allowed[name]
        return {k: _decode_kwargs(v, f"{what}.{k}") for k, v in value.items()}
    if isinstance(value, list):
        return [_decode_kwargs(v, what) for v in value]
    return value


def space_to_json(space: Any) -> dict[str, Any]:
    """A Box / Discrete / MultiDiscrete / MultiBinary space as plain data."""
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        return {"type": "Box", "low": space.low.tolist(), "high": space.high.tolist(),
                "shape": list(space.shape), "dtype": str(space.dtype)}  # fmt: skip
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.MultiDiscrete):
        return {"type": "MultiDiscrete", "nvec": space.nvec.tolist(), "start": space.start.tolist()}
    if isinstance(space, spaces.MultiBinary):
        return {"type": "MultiBinary", "n": np.asarray(space.n).tolist()}
    raise ValueError(f"cannot save a {type(space).__name__} space as data")


def _shape(value: Any, what: str) -> tuple[int, ...]:
    """A space's shape: at most :data:`SPACE_DIMS` positive integers of at most :data:`SPACE_ELEMENTS`
    elements in all (the allocation it asks for is bounded before anything is allocated)."""
    dims = value if isinstance(value, list) else [value]
    if not all(_is_int(n) and n >= 1 for n in dims):
        raise ValueError(f"{what} is {short_repr(value)}; expected positive integers")
    check_limit(len(dims), SPACE_DIMS, f"the number of dimensions of {what}", "SPACE_DIMS")
    elements = math.prod(dims)
    check_limit(elements, SPACE_ELEMENTS, f"the number of elements of {what}", "SPACE_ELEMENTS")
    return tuple(dims)


def _int_array(value: Any, what: str) -> np.ndarray:
    """Integers from JSON as int64, refusing floats, booleans and integers beyond int64 (no silent cast)."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iu" or arr.size > SPACE_ELEMENTS:
        raise ValueError(f"{what} is {short_repr(value)}; expected integers")
    return arr.astype(np.int64)


def _space(d: Any) -> Any:
    from gymnasium import spaces

    if not isinstance(d, dict):
        raise ValueError("expected a JSON object")
    kind = d.get("type")
    if kind == "Box":
        if d.get("dtype") not in _BOX_DTYPES:
            raise ValueError(f"dtype {short_repr(d.get('dtype'))}; expected one of {', '.join(_BOX_DTYPES)}")
        dtype = np.dtype(d["dtype"])
        shape = _shape(d.get("shape"), "the shape")
        low = np.asarray(d["low"], dtype=dtype).reshape(shape)
        return spaces.Box(low, np.asarray(d["high"], dtype=dtype).reshape(shape), shape, dtype)
    if kind == "Discrete":
        n, start = d.get("n"), d.get("start", 0)
        if not (_is_int(n) and 1 <= n <= SPACE_CHOICES and _is_int(start) and abs(start) < 2**62):
            raise ValueError(
                f"n={short_repr(n)}, start={short_repr(start)}; expected 1 <= n <= {SPACE_CHOICES:,} "
                "(SPACE_CHOICES) and an integer start"
            )
        return spaces.Discrete(n, start=start)
    if kind == "MultiDiscrete":
        nvec = _int_array(d.get("nvec"), "nvec")
        if nvec.size == 0 or nvec.ndim > SPACE_DIMS or nvec.min() < 1 or nvec.max(initial=1) > SPACE_CHOICES:
            raise ValueError(f"nvec {short_repr(d['nvec'])} must be positive and at most {SPACE_CHOICES:,}")
        check_limit(int(nvec.sum()), SPACE_CHOICES, "the choices of nvec in all", "SPACE_CHOICES")
        start = None if d.get("start") is None else _int_array(d["start"], "start")
        if start is not None and (start.shape != nvec.shape or np.abs(start).max(initial=0) >= 2**62):
            raise ValueError(f"start {short_repr(d['start'])} does not fit nvec {short_repr(d['nvec'])}")
        return spaces.MultiDiscrete(nvec, start=start)
    if kind == "MultiBinary":
        n = d.get("n")
        _shape(n, "n")
        return spaces.MultiBinary(n)
    raise ValueError(
        f"unknown space type {short_repr(kind)}; expected Box, Discrete, MultiDiscrete or MultiBinary"
    )


def space_from_json(d: Any) -> Any:
    """The space :func:`space_to_json` wrote (``ValueError`` for anything else, :class:`~stressbot_gym.
    limits.LimitError` for a space larger than :data:`SPACE_ELEMENTS` / :data:`SPACE_CHOICES`)."""
    try:
        return _space(d)
    except LimitError:
        raise
    # gymnasium asserts some of its rules, numpy raises OverflowError for a value beyond the dtype
    except (KeyError, TypeError, ValueError, OverflowError, AssertionError, IndexError) as e:
        raise ValueError(f"bad space description {short_repr(d)}: {_why(e)}") from None


def _schedule_to_json(value: Any, what: str) -> Any:
    from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule, LinearSchedule

    if value is None or isinstance(value, int | float):
        return value
    if isinstance(value, FloatSchedule):
        return _schedule_to_json(value.value_schedule, what)
    if isinstance(value, ConstantSchedule):
        return float(value.val)
    if isinstance(value, LinearSchedule):
        return {"linear": [float(value.start), float(value.end), float(value.end_fraction)]}
    raise ValueError(f"cannot save the schedule {what}={value!r} as data (constant or LinearSchedule only)")


def _schedule_from_json(value: Any, what: str) -> Any:
    from stable_baselines3.common.utils import LinearSchedule

    if value is None or _is_real(value):
        return value
    if isinstance(value, dict) and set(value) == {"linear"}:
        ends = value["linear"]
        if isinstance(ends, list) and len(ends) == 3 and all(_is_real(v) for v in ends):
            return LinearSchedule(*(float(v) for v in ends))
    raise ValueError(
        f"bad schedule {what}={short_repr(value)}; expected a number, null or "
        '{"linear": [start, end, end_fraction]}'
    )


def _noise_to_json(noise: Any) -> Any:
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    if noise is None:
        return None
    if isinstance(noise, NormalActionNoise):
        return {"type": "normal", "mean": noise._mu.tolist(), "sigma": noise._sigma.tolist()}
    if isinstance(noise, OrnsteinUhlenbeckActionNoise):
        return {"type": "ornstein-uhlenbeck", "mean": noise._mu.tolist(), "sigma": noise._sigma.tolist(),
                "theta": noise._theta, "dt": noise._dt, "prev": noise.noise_prev.tolist()}  # fmt: skip
    raise ValueError(f"cannot save action noise {noise!r} as data")


def _noise_from_json(d: Any) -> Any:
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    if d is None:
        return None
    try:
        kind = d.get("type") if isinstance(d, dict) else None
        if kind in ("normal", "ornstein-uhlenbeck"):
            mean = np.asarray(d["mean"], dtype=np.float64)
            sigma = np.asarray(d["sigma"], dtype=np.float64)
            if mean.shape != sigma.shape or mean.size > SPACE_ELEMENTS:
                raise ValueError(f"mean has shape {mean.shape}, sigma {sigma.shape}")
            if kind == "normal":
                return NormalActionNoise(mean, sigma)
            if not (_is_real(d["theta"]) and _is_real(d["dt"])):
                raise ValueError("theta and dt must be numbers")
            noise = OrnsteinUhlenbeckActionNoise(mean, sigma, theta=float(d["theta"]), dt=float(d["dt"]))
            prev = np.asarray(d["prev"], dtype=np.float64)
            if prev.shape != mean.shape:
                raise ValueError(f"prev has shape {prev.shape}, mean {mean.shape}")
            noise.noise_prev = prev
            return noise
    except (KeyError, TypeError, ValueError, OverflowError) as e:
        raise ValueError(f"bad action noise {short_repr(d)}: {_why(e)}") from None
    raise ValueError(
        f"bad action noise {short_repr(d)}; expected null or a normal / ornstein-uhlenbeck noise"
    )


def vecnormalize_to_json(vn: Any) -> dict[str, Any]:
    """The statistics and settings of a ``VecNormalize`` (Box observations) as plain data."""

    def rms(r: Any) -> dict[str, Any]:
        return {
            "mean": np.asarray(r.mean).tolist(),
            "var": np.asarray(r.var).tolist(),
            "count": float(r.count),
        }

    if isinstance(vn.obs_rms, dict):
        raise ValueError("cannot save VecNormalize statistics of a Dict observation space")
    keys = ("clip_obs", "clip_reward", "norm_obs", "norm_reward", "gamma", "epsilon", "training")
    return {
        "obs_rms": rms(vn.obs_rms),
        "ret_rms": rms(vn.ret_rms),
        "observation_space": space_to_json(vn.observation_space),
        "action_space": space_to_json(vn.action_space),
        **{k: getattr(vn, k) for k in keys},
    }


def vecnormalize_from_json(d: dict[str, Any]) -> Any:
    """A ``VecNormalize`` with no venv yet (as after unpickling; call ``set_venv`` to train on)."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import VecNormalize

    # Statistics that do not fit the observations would break normalize_obs in every episode: checked here.
    def rms(r: Any, shape: tuple[int, ...], what: str) -> RunningMeanStd:
        mean = np.asarray(r["mean"], dtype=np.float64)
        var = np.asarray(r["var"], dtype=np.float64)
        if mean.shape != shape or var.shape != shape:
            raise ValueError(f"{what} mean / var have shapes {mean.shape} / {var.shape}, expected {shape}")
        if not _is_real(r["count"]) or r["count"] <= 0 or (var < 0).any():
            raise ValueError(f"{what} needs a positive count and variances >= 0")
        out = RunningMeanStd(shape=shape)
        out.mean, out.var, out.count = mean, var, float(r["count"])
        return out

    try:
        if not isinstance(d, dict):
            raise TypeError("expected a JSON object")
        state: dict[str, Any] = {}
        for k in ("clip_obs", "clip_reward", "gamma", "epsilon"):
            if not _is_real(d[k]) or (k in ("clip_obs", "epsilon") and d[k] <= 0):
                raise ValueError(
                    f"{k} is {short_repr(d[k])}; expected a number (positive for clip_obs and epsilon)"
                )
            state[k] = float(d[k])
        for k in ("norm_obs", "norm_reward", "training"):
            value = d.get(k, False) if k == "training" else d[k]
            if not isinstance(value, bool):
                raise ValueError(f"{k} is {short_repr(value)}; expected true or false")
            state[k] = value
        obs_space = space_from_json(d["observation_space"])
        state.update(
            obs_rms=rms(d["obs_rms"], obs_space.shape, "obs_rms"),
            ret_rms=rms(d["ret_rms"], (), "ret_rms"),
            norm_obs_keys=None,
            observation_space=obs_space,
            action_space=space_from_json(d["action_space"]),
        )
    except LimitError:
        raise
    except (KeyError, TypeError, ValueError, OverflowError) as e:
        raise ValueError(f"bad {VECNORM_MEMBER}: {_why(e)}") from None
    vn = VecNormalize.__new__(VecNormalize)
    vn.__setstate__(state)
    return vn


# --------------------------------------------------------------------------- saving
def _policy_alias(model: Any) -> str:
    algo = next((name for name in ALGOS if type(model) is _algo_or_none(name)), None)
    aliases = policy_aliases(algo) if algo is not None else type(model).policy_aliases
    for alias, cls in aliases.items():
        if cls is model.policy_class:
            return alias
    raise ValueError(
        f"cannot save policy class {model.policy_class!r} as data (use {', '.join(aliases) or 'MlpPolicy'})"
    )


def _algo_or_none(name: str) -> type | None:
    try:
        return algo_class(name)
    except ValueError:  # sb3-contrib missing: no model of its algorithms exists to save
        return None


def _sb3_section(model: Any, data: dict[str, Any]) -> dict[str, Any]:
    """What SB3 pickled in ``data``, as data; ``ValueError`` for anything this format cannot hold."""
    from stable_baselines3.common.buffers import (
        DictReplayBuffer,
        DictRolloutBuffer,
        ReplayBuffer,
        RolloutBuffer,
    )

    sec: dict[str, Any] = {
        "policy": _policy_alias(model),
        "observation_space": space_to_json(model.observation_space),
        "action_space": space_to_json(model.action_space),
        "policy_kwargs": _encode_kwargs(dict(model.policy_kwargs), "policy_kwargs"),
        "schedules": {k: _schedule_to_json(getattr(model, k), k) for k in _SCHEDULES if hasattr(model, k)},
    }
    if hasattr(model, "action_noise"):
        sec["action_noise"] = _noise_to_json(model.action_noise)
    if hasattr(model, "train_freq"):
        tf = model.train_freq
        sec["train_freq"] = [int(tf.frequency), tf.unit.value] if hasattr(tf, "unit") else tf
    for name in ("ep_info_buffer", "ep_success_buffer"):
        buf = getattr(model, name, None)
        sec[name] = None if buf is None else {"maxlen": buf.maxlen, "items": _encode_kwargs(list(buf), name)}
    known = {*_REBUILT, *_RUNTIME, *_SCHEDULES, "observation_space", "action_space", "policy_kwargs",
             "action_noise", "train_freq", "ep_info_buffer", "ep_success_buffer"}  # fmt: skip
    buffers: list[type] = [RolloutBuffer, DictRolloutBuffer, ReplayBuffer, DictReplayBuffer]
    if type(model).__module__.startswith("sb3_contrib."):  # MaskablePPO's own (rebuilt the same way)
        from sb3_contrib.common.maskable.buffers import MaskableDictRolloutBuffer, MaskableRolloutBuffer

        buffers += [MaskableRolloutBuffer, MaskableDictRolloutBuffer]
    for key in ("rollout_buffer_class", "replay_buffer_class"):
        if getattr(model, key, None) is not None and getattr(model, key) not in buffers:
            raise ValueError(f"cannot save {key}={getattr(model, key)!r} as data")
    other = [k for k, v in data.items() if isinstance(v, dict) and SERIALIZED in v and k not in known]
    if other:
        raise ValueError(f"cannot save {', '.join(other)} as data (SB3 would pickle them)")
    return sec


def model_bytes(model: Any, metadata: dict[str, Any], vecnormalize: Any = None) -> bytes:
    """The bytes of a model file (see the module docstring); ``ValueError`` if it cannot be data only."""
    buf = io.BytesIO()
    model.save(buf)
    buf.seek(0)
    out = io.BytesIO()
    with zipfile.ZipFile(buf) as src, zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as dst:
        data = json.loads(src.read(DATA_MEMBER))
        sec = _sb3_section(model, data)
        plain = {k: v for k, v in data.items() if not (isinstance(v, dict) and SERIALIZED in v)}
        for key in ("policy_kwargs", *_SCHEDULES):
            plain.pop(key, None)  # kept in stressbot.json's decoded form only
        dst.writestr(DATA_MEMBER, json.dumps(plain, indent=2))
        for name in src.namelist():
            if name != DATA_MEMBER:
                dst.writestr(name, src.read(name))
        meta = {k: v for k, v in metadata.items() if k not in ("format", "sb3")}
        dst.writestr(
            META_MEMBER, json.dumps({"format": META_FORMAT, **meta, "sb3": sec}, indent=2, default=str)
        )
        if vecnormalize is not None:
            dst.writestr(VECNORM_MEMBER, json.dumps(vecnormalize_to_json(vecnormalize), indent=2))
    return out.getvalue()


def save_model(
    model: Any,
    path: str | os.PathLike[str],
    metadata: dict[str, Any],
    vecnormalize: Any = None,
) -> None:
    """Save an SB3 ``model`` atomically to ``path``, with ``metadata`` and optional ``VecNormalize``.

    ``metadata`` should hold at least ``algo``, ``env_id`` (native id), ``adapter`` and ``n_bins``;
    it is stored in ``stressbot.json``. Nothing in the file is pickled (see the module docstring).
    """
    atomic_write_bytes(path, model_bytes(model, metadata, vecnormalize))


# The arrays of an SB3 ``ReplayBuffer`` that hold its contents; everything else is rebuilt by the model.
_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_replay_buffer(model: Any, path: str | os.PathLike[str]) -> None:
    """Save an off-policy ``model``'s replay buffer as a plain ``.npz`` (no pickle), atomically.

    SB3's own ``save_replay_buffer`` pickles the buffer object, so loading one from a folder someone
    sent would run code; this format holds only arrays and two integers.
    """
    buf = model.replay_buffer
    arrays = {name: getattr(buf, name) for name in _BUFFER_ARRAYS if getattr(buf, name, None) is not None}
    arrays["pos_full"] = np.array([buf.pos, int(buf.full)], dtype=np.int64)
    out = io.BytesIO()
    np.savez(out, **arrays)
    atomic_write_bytes(path, out.getvalue())


def load_replay_buffer(model: Any, path: str | os.PathLike[str]) -> None:
    """Fill ``model``'s replay buffer from :func:`save_replay_buffer`'s file (``allow_pickle=False``).

    Refuses, with ``ValueError``, a file whose arrays do not fit the model's buffer (another env,
    another buffer size).
    """
    buf = model.replay_buffer
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"replay buffer {str(path)!r} is not readable ({exc})") from None
    for name in _BUFFER_ARRAYS:
        have = getattr(buf, name, None)
        if have is None:
            continue
        if name not in data or data[name].shape != have.shape:
            got = data[name].shape if name in data else "missing"
            raise ValueError(
                f"replay buffer {str(path)!r}: {name} has shape {got}, the model's buffer needs {have.shape}"
            )
    pos_full = data.get("pos_full")
    if pos_full is None or pos_full.shape != (2,) or not 0 <= int(pos_full[0]) <= buf.buffer_size:
        raise ValueError(f"replay buffer {str(path)!r}: missing or invalid position")
    for name in _BUFFER_ARRAYS:
        if getattr(buf, name, None) is not None:
            getattr(buf, name)[...] = data[name]
    buf.pos, buf.full = int(pos_full[0]), bool(pos_full[1])


# --------------------------------------------------------------------------- reading
_EOCD, _ZIP64_LOCATOR, _ZIP64_EOCD = b"PK\x05\x06", b"PK\x06\x07", b"PK\x06\x06"


def _directory_bytes(tail: bytes) -> int | None:
    """The central-directory size that the end record in ``tail`` (a zip's last bytes) declares, found
    as :mod:`zipfile` finds it (ZIP64 included); None when there is no end record.

    ``zipfile`` reads the whole directory into ``ZipInfo`` objects on opening, however few members the
    record claims, so a file of a few hundred MB could make millions of them: it is measured first.
    """
    i = tail.rfind(_EOCD)
    if i < 0 or len(tail) - i < 22:
        return None
    size = int.from_bytes(tail[i + 12 : i + 16], "little")
    j = i - 20 - 56  # zipfile reads a ZIP64 end record only right before its locator, itself right before
    if j >= 0 and tail[i - 20 : i - 16] == _ZIP64_LOCATOR and tail[j : j + 4] == _ZIP64_EOCD:
        size = int.from_bytes(tail[j + 40 : j + 48], "little")
    return size


def _check_directory(tail: bytes, members: int, what: str) -> None:
    size = _directory_bytes(tail)
    if size is None:
        raise ValueError(f"{what} is a corrupt zip archive: it has no end record")
    check_limit(
        size,
        members * ZIP_ENTRY_BYTES,
        f"the central directory of {what} (bytes)",
        f"{members} members x ZIP_ENTRY_BYTES",
    )


def _file_tail(path: Path) -> bytes:
    with path.open("rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - (22 + 65535 + 20 + 56)))  # end record, longest comment, ZIP64 records
        return f.read()


def _trust_hint(e: LimitError) -> LimitError:
    return LimitError(f"{e}; --trust-model (trust_model=True) lifts this limit for a file you trust")


def _check_members(zf: zipfile.ZipFile, what: str) -> None:
    """Member count, each member's and all members' unpacked sizes as the directory declares them, and
    their compression (the reads are bounded too: :func:`_read_member`)."""
    infos = zf.infolist()
    check_limit(len(infos), MODEL_MEMBERS, f"the number of members of {what}", "MODEL_MEMBERS")
    for info in infos:
        name = short_repr(info.filename)
        if info.compress_type not in _COMPRESSIONS:
            raise ValueError(
                f"member {name} of {what} uses compression method {info.compress_type}; "
                f"model files use {' or '.join(_COMPRESSIONS.values())}"
            )
        check_limit(
            info.file_size, MODEL_MEMBER_BYTES, f"the size of member {name} of {what}", "MODEL_MEMBER_BYTES"
        )
    total = sum(info.file_size for info in infos)
    check_limit(total, MODEL_TOTAL_BYTES, f"the total size of the members of {what}", "MODEL_TOTAL_BYTES")


def _open_zip(path: Path, bounded: bool = True) -> zipfile.ZipFile:
    """The model zip at ``path``, checked against the limits unless ``bounded`` is False (trust)."""
    where = repr(str(path))
    if not path.is_file():
        raise FileNotFoundError(f"model file {where} does not exist")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{where} is not an SB3 model file (not a zip archive); is it corrupt?")
    try:
        if bounded:
            # A zip's members never unpack to less than the zip (bar headers): a larger file is refused
            # before its directory is parsed.
            check_limit(
                path.stat().st_size, MODEL_TOTAL_BYTES, f"the size of {where} (bytes)", "MODEL_TOTAL_BYTES"
            )
            _check_directory(_file_tail(path), MODEL_MEMBERS, where)
    except LimitError as e:
        raise _trust_hint(e) from None
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, struct.error, NotImplementedError) as e:
        raise ValueError(f"{where} is a corrupt model file: {_why(e)}") from None
    if bounded:
        try:
            _check_members(zf, where)
        except LimitError as e:
            zf.close()
            raise _trust_hint(e) from None
        except BaseException:
            zf.close()
            raise
    return zf


def _read_member(
    zf: zipfile.ZipFile, name: str, path: Path, limit: int | None, limit_name: str = ""
) -> bytes:
    """Member ``name``, refused (``LimitError``) when it declares or unpacks to more than ``limit`` bytes."""
    where = repr(str(path))
    try:
        info = zf.getinfo(name)
        if limit is not None:
            check_limit(info.file_size, limit, f"the size of member {name!r} of {where}", limit_name)
        with zf.open(info) as f:
            # Never f.read(limit + 1): zipfile inflates up to the size asked for before it cuts at the
            # declared size, so a 1 KB header over a deflated bomb would still allocate the whole limit.
            # One byte more than declared shows a header that understates (another zip reader's way).
            data = f.read(info.file_size + 1)
    except LimitError:
        raise
    except (
        zipfile.BadZipFile,
        OSError,
        EOFError,
        RuntimeError,
        NotImplementedError,
        ValueError,
        KeyError,
        zlib.error,
        lzma.LZMAError,
        MemoryError,
    ) as e:
        raise ValueError(f"{where} is a corrupt model file ({name}: {_why(e)})") from None
    if len(data) > info.file_size:
        raise LimitError(
            f"member {name!r} of {where} unpacks to more than the {info.file_size:,} bytes its header says"
        )
    return data


def _read_json_member(zf: zipfile.ZipFile, name: str, path: Path) -> Any:
    return parse_json(_read_member(zf, name, path, JSON_BYTES, "JSON_BYTES"), f"{str(path)!r}: {name}")


_META_TEXTS = ("algo", "env_id", "train_env_id", "adapter")
_META_INTS = ("n_bins", "seed", "num_timesteps")


def _check_metadata(meta: Any, path: Path) -> dict[str, Any]:
    """``stressbot.json`` as a dict whose fields that the loader and its callers read have their types.

    The policy, the evaluation's seed groups and ``train.py --resume`` use these fields as ids, dict keys
    and counts; a wrong type there would be a traceback far from the file.
    """
    where = repr(str(path))
    if not isinstance(meta, dict):
        raise ValueError(f"{where}: {META_MEMBER} holds a {type(meta).__name__}, expected a JSON object")
    fmt = meta.get("format")
    if fmt is not None and not _is_int(fmt):
        raise ValueError(
            f"{where}: {META_MEMBER}'s format is {short_repr(fmt)}; expected an integer (this loader reads "
            f"format {META_FORMAT} and, with --trust-model, older ones)"
        )
    if fmt is not None and fmt > META_FORMAT:
        raise ValueError(
            f"{where}: {META_MEMBER}'s format is {fmt}, newer than this loader's {META_FORMAT}; "
            "update stressbot-gym to read it"
        )
    for key in _META_TEXTS:
        value = meta.get(key)
        if value is not None and not (isinstance(value, str) and len(value) <= META_TEXT_CHARS):
            raise ValueError(
                f"{where}: {META_MEMBER}'s {key} is {short_repr(value)}; expected a text of at most "
                f"{META_TEXT_CHARS} characters (META_TEXT_CHARS)"
            )
    for key in _META_INTS:
        value = meta.get(key)
        if value is not None and not _is_int(value):
            raise ValueError(f"{where}: {META_MEMBER}'s {key} is {short_repr(value)}; expected an integer")
    n_bins = meta.get("n_bins")
    if n_bins is not None and not 1 <= n_bins <= SPACE_CHOICES:
        raise ValueError(f"{where}: {META_MEMBER}'s n_bins is {n_bins}; expected 1 to {SPACE_CHOICES:,}")
    for key in ("env_kwargs", "sb3"):
        if meta.get(key) is not None and not isinstance(meta[key], dict):
            raise ValueError(
                f"{where}: {META_MEMBER}'s {key!r} is {short_repr(meta[key])}; expected a JSON object"
            )
    return meta


def _metadata(zf: zipfile.ZipFile, path: Path) -> dict[str, Any]:
    if META_MEMBER not in zf.namelist():
        return {}
    return _check_metadata(_read_json_member(zf, META_MEMBER, path), path)


def read_metadata(path: str | os.PathLike[str], trust_model: bool = False) -> dict[str, Any]:
    """The ``stressbot.json`` of a model file, or ``{}`` when it has none.

    ``FileNotFoundError`` if ``path`` is missing, ``ValueError`` if it is no zip, breaks a limit (lifted
    by ``trust_model``, see the module docstring) or the member is not a JSON object of the expected
    field types.
    """
    p = Path(path)
    with _open_zip(p, bounded=not trust_model) as zf:
        return _metadata(zf, p)


@dataclass
class ModelFile:
    """A model file checked without loading any of it: its metadata and, when data-only, its spaces."""

    path: Path
    metadata: dict[str, Any]
    algo: str
    legacy: bool
    """Whether it holds pickled content (loadable only with ``trust_model=True``)."""
    observation_space: Any = None
    action_space: Any = None
    data: dict[str, Any] = field(default_factory=dict)
    legacy_reasons: list[str] = field(default_factory=list)
    trusted: bool = False
    """Whether the caller trusts the file (``trust_model=True``): the zip's size limits are lifted."""


def _find_serialized(value: Any, where: str) -> list[str]:
    if isinstance(value, dict):
        if SERIALIZED in value:
            return [where]
        return [s for k, v in value.items() for s in _find_serialized(v, f"{where}.{k}")]
    if isinstance(value, list):
        return [s for k, v in enumerate(value) for s in _find_serialized(v, f"{where}[{k}]")]
    return []


def _guess_algo(data: dict[str, Any], path: Path) -> str:
    # Reads the plain "__module__" text beside SB3's pickled policy class (never the pickle itself).
    pc = data.get("policy_class")
    module = str(pc.get("__module__", "")) if isinstance(pc, dict) else ""
    if module.startswith("sb3_contrib.common.maskable."):
        return "maskable_ppo"
    for key in ("dqn", "sac", "td3"):
        if f".{key}." in f"{module}.":
            return key
    if module.startswith("stable_baselines3."):
        return "ppo" if "n_epochs" in data else "a2c"
    raise ValueError(
        f"cannot tell which algorithm saved {str(path)!r} (policy class module {short_repr(module)}); "
        f"it needs a stressbot.json member naming one of {', '.join(ALGOS)}"
    )


def inspect_model(path: str | os.PathLike[str], trust_model: bool = False) -> ModelFile:
    """Check a model file reading only its JSON members; nothing pickled is read or run.

    Raises ``FileNotFoundError`` (missing), ``ValueError`` (not a model file, corrupt, bad metadata,
    a broken limit: :class:`~stressbot_gym.limits.LimitError`) and, unless ``trust_model``,
    :class:`UnsafeModelError` for a file with pickled content.
    """
    p = Path(path)
    with _open_zip(p, bounded=not trust_model) as zf:
        meta = _metadata(zf, p)
        names = set(zf.namelist())
        if DATA_MEMBER not in names:
            raise ValueError(f"{str(p)!r} is not an SB3 model file or is corrupt: it has no {DATA_MEMBER!r}")
        data = _read_json_member(zf, DATA_MEMBER, p)
    if not isinstance(data, dict):
        raise ValueError(f"{str(p)!r} is a corrupt model file: its {DATA_MEMBER!r} is not a JSON object")
    reasons = []
    if LEGACY_VECNORM_MEMBER in names:
        reasons.append(f"a pickled {LEGACY_VECNORM_MEMBER} member")
    found = _find_serialized(data, DATA_MEMBER)
    if found:
        shown = ", ".join(found[:4]) + (", ..." if len(found) > 4 else "")
        reasons.append(f"pickled (':serialized:') entries in {DATA_MEMBER} ({short_repr(shown, 300)})")
    # "sb3": null is allowed by the field check (an absent section) but is no data-only section
    current = (meta.get("format") or 0) >= META_FORMAT and isinstance(meta.get("sb3"), dict)
    if not current:
        reasons.append(
            f"no data-only {META_MEMBER} (format {META_FORMAT}); it is not a stressbot-gym model file"
        )
    algo = (meta.get("algo") or "").lower()
    data_only = not found and current
    if reasons and not trust_model:
        raise UnsafeModelError(f"refusing to load {str(p)!r}: it holds {'; '.join(reasons)}; {TRUST_HINT}")
    if not data_only:
        return ModelFile(
            p,
            meta,
            algo or _guess_algo(data, p),
            True,
            data=data,
            legacy_reasons=reasons,
            trusted=trust_model,
        )
    algo_class(algo)  # ValueError for an unknown one
    sec = meta["sb3"]
    obs_space = space_from_json(sec.get("observation_space"))
    act_space = space_from_json(sec.get("action_space"))
    return ModelFile(p, meta, algo, bool(reasons), obs_space, act_space, data, reasons, trust_model)


def _check_tensor_archive(raw: bytes, name: str, path: Path) -> None:
    """A tensor member is torch's zip format, with few records of bounded unpacked size: ``torch.load``
    allocates each record's storage at the size its header declares."""
    what = f"{name} of {str(path)!r}"
    if not zipfile.is_zipfile(io.BytesIO(raw)):
        # a plain ValueError: load_checked reports it as the corrupt file it most likely is
        raise ValueError(f"{what} is not a tensor archive (the zip format of torch.save)")
    _check_directory(raw[-(22 + 65535 + 20 + 56) :], TENSOR_RECORDS, what)
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as inner:
            infos = inner.infolist()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, struct.error) as e:
        raise ValueError(f"{what} is a corrupt tensor archive: {_why(e)}") from None
    check_limit(len(infos), TENSOR_RECORDS, f"the number of records of {what}", "TENSOR_RECORDS")
    total = sum(i.file_size for i in infos)
    check_limit(
        total, MODEL_MEMBER_BYTES, f"the unpacked size of the records of {what}", "MODEL_MEMBER_BYTES"
    )


def _load_tensors(
    zf: zipfile.ZipFile, mf: ModelFile, device: str, objects: Sequence[str]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The state dicts (``objects``: SB3's names, ``policy``, ``policy.optimizer``, ...) and variables."""
    import torch

    allowed = {f"{o}.pth" for o in objects} | {VARIABLES_MEMBER}
    members = [name for name in zf.namelist() if name.endswith(".pth")]
    for name in members:
        if name not in allowed:  # SB3 would load_state_dict into whatever attribute the name reaches
            raise BadModelError(
                f"{str(mf.path)!r} holds the tensor member {short_repr(name)}; a {mf.algo.upper()} model has "
                f"{', '.join(sorted(allowed))}"
            )
    params: dict[str, Any] = {}
    variables: dict[str, Any] = {}
    for name in members:
        limit = None if mf.trusted else MODEL_MEMBER_BYTES
        raw = _read_member(zf, name, mf.path, limit, "MODEL_MEMBER_BYTES")
        if not mf.trusted:
            _check_tensor_archive(raw, name, mf.path)
        obj = torch.load(io.BytesIO(raw), map_location=device, weights_only=True)
        if name == VARIABLES_MEMBER:
            variables = obj
        else:
            params[name[: -len(".pth")]] = obj
    return params, variables


def _check_weights(params: dict[str, Any], variables: Any, names: Sequence[str], mf: ModelFile) -> None:
    """The policy's weights and SB3's variables are tensors of finite numbers (a NaN weight makes every
    action NaN: the model would be accepted and then fail every episode)."""
    import torch

    where = repr(str(mf.path))
    policy = params.get("policy")
    if not isinstance(policy, dict):
        raise BadModelError(
            f"{where}: policy.pth holds {short_repr(policy)}, expected the policy's state dict of tensors"
        )
    if not isinstance(variables, dict) or not set(variables) <= set(names):
        shown = short_repr(list(variables) if isinstance(variables, dict) else variables)
        raise BadModelError(
            f"{where}: {VARIABLES_MEMBER} holds {shown}; a {mf.algo.upper()} model's variables are "
            f"{', '.join(names) or 'none'}"
        )
    for member, tensors in (("policy.pth", policy), (VARIABLES_MEMBER, variables)):
        for key, t in tensors.items():
            if not isinstance(t, torch.Tensor):
                raise BadModelError(
                    f"{where}: {member} holds {short_repr(t)} as {short_repr(key)}, expected a tensor"
                )
            if (t.is_floating_point() or t.is_complex()) and not bool(torch.isfinite(t).all()):
                raise BadModelError(
                    f"{where}: the weights {short_repr(key)} in {member} hold NaN or infinite values; "
                    "a model's weights must be finite numbers"
                )


def _allowed_data_keys(model: Any) -> set[str]:
    """The settings SB3's ``save`` writes for ``model``'s class, from an instance not yet set up.

    ``save`` writes the instance's ``__dict__`` (set in ``__init__``, :data:`_SAVED_LATER` in
    ``_setup_model`` / ``learn``) less ``_excluded_save_params`` and the torch objects it saves apart.
    """
    excluded = set(model._excluded_save_params())
    state_dicts, variables = model._get_torch_save_params()
    excluded |= {name.split(".")[0] for name in (*state_dicts, *variables)}
    # _build_safe sets _REBUILT and _RUNTIME (to None) on every algorithm, so a model it loaded and saved
    # again (train.py --resume) holds them all; their values in the file are never used.
    keys = (*vars(model), *_SAVED_LATER, *_REBUILT, *_RUNTIME)
    return {k for k in keys if k not in excluded and not hasattr(type(model), k)}


def _check_data_keys(model: Any, data: dict[str, Any], mf: ModelFile) -> None:
    # model.__dict__.update(data) would let a key shadow a method ("predict": 1) or replace the env.
    allowed = _allowed_data_keys(model)
    bad = sorted(k for k in data if k not in allowed)
    if not bad:
        return
    cls = type(model)
    kinds = ", ".join(
        f"{k!r} (an attribute of {cls.__name__} itself)" if hasattr(cls, k) else repr(k) for k in bad
    )
    shown = kinds if len(kinds) <= 300 else kinds[:297] + "..."
    raise BadModelError(
        f"{str(mf.path)!r}: its {DATA_MEMBER} sets {shown}, which "
        f"{'is not a setting' if len(bad) == 1 else 'are not settings'} SB3 saves for {cls.__name__}; "
        f"the settings are {', '.join(sorted(allowed))}"
    )


def _check_sizes(data: dict[str, Any], kwargs: dict[str, Any], mf: ModelFile) -> None:
    """The buffers and networks the settings ask ``_setup_model`` to allocate, within the limits."""
    where = repr(str(mf.path))
    check_settings(data, lambda key: f"{key} of {where}")
    if _is_int(data.get("n_steps")) and _is_int(data.get("n_envs")):
        check_limit(
            data["n_steps"] * data["n_envs"], ROLLOUT_STEPS, f"n_steps x n_envs of {where}", "ROLLOUT_STEPS"
        )
    arch = kwargs.get("net_arch")
    nets = [] if arch is None else [arch] if isinstance(arch, list) else arch
    if not isinstance(nets, list | dict):
        raise BadModelError(
            f"{where}: policy_kwargs net_arch is {short_repr(arch)}; expected a list of layer widths "
            "or an object of such lists"
        )
    weights = 0
    for layers in nets.values() if isinstance(nets, dict) else nets:
        if not isinstance(layers, list) or not all(_is_int(w) and w >= 1 for w in layers):
            raise BadModelError(
                f"{where}: policy_kwargs net_arch is {short_repr(arch)}; expected positive layer widths"
            )
        weights += check_layers(layers, f"net_arch of {where}")
    check_limit(weights, NET_PARAMS, f"the hidden-layer weights of net_arch of {where}", "NET_PARAMS")
    # Each critic is a network of its own, and an extractor's width is a layer the net_arch omits.
    if _is_int(kwargs.get("n_critics")):
        check_limit(kwargs["n_critics"], N_CRITICS, f"n_critics of {where}", "N_CRITICS")
    if "embed_dim" in kwargs:  # the generalist's width (networks.SwarmNet): every hidden layer is this wide
        if not _is_int(kwargs["embed_dim"]) or kwargs["embed_dim"] < 1:
            raise BadModelError(f"{where}: policy_kwargs embed_dim is {short_repr(kwargs['embed_dim'])}")
        check_limit(kwargs["embed_dim"], NET_WIDTH, f"policy_kwargs embed_dim of {where}", "NET_WIDTH")
    extractor = kwargs.get("features_extractor_kwargs")
    for key, value in extractor.items() if isinstance(extractor, dict) else ():
        if _is_int(value):
            check_limit(value, NET_WIDTH, f"features_extractor_kwargs {key} of {where}", "NET_WIDTH")


def _expect(value: Any, kind: type | tuple[type, ...], what: str, expected: str, mf: ModelFile) -> Any:
    if not isinstance(value, kind):
        raise BadModelError(f"{str(mf.path)!r}: {what} is {short_repr(value)}; expected {expected}")
    return value


def _train_freq(value: Any, mf: ModelFile) -> Any:
    if _is_int(value) and value >= 1:
        return value
    if (
        isinstance(value, list)
        and len(value) == 2
        and _is_int(value[0])
        and value[0] >= 1
        and value[1] in ("step", "episode")
    ):
        return tuple(value)
    raise BadModelError(
        f"{str(mf.path)!r}: train_freq is {short_repr(value)}; expected a positive integer or "
        '[n, "step" | "episode"]'
    )


def _episode_buffer(value: Any, name: str, mf: ModelFile) -> deque | None:
    if value is None:
        return None
    maxlen = value.get("maxlen") if isinstance(value, dict) else -1
    if isinstance(value.get("items") if isinstance(value, dict) else None, list) and (
        maxlen is None or (_is_int(maxlen) and maxlen >= 0)
    ):
        return deque(value["items"], maxlen=value["maxlen"])
    raise BadModelError(
        f"{str(mf.path)!r}: {name} is {short_repr(value)}; expected null or "
        '{"maxlen": n or null, "items": [...]}'
    )


def _build_safe(mf: ModelFile, device: str) -> tuple[Any, Any]:
    from stable_baselines3.common.save_util import recursive_setattr

    where = repr(str(mf.path))
    sec = mf.metadata["sb3"]
    cls = algo_class(mf.algo)
    policy = sec.get("policy")
    aliases = policy_aliases(mf.algo)
    if not isinstance(policy, str) or policy not in aliases:
        raise BadModelError(
            f"{where}: unknown policy {short_repr(policy)} for {mf.algo.upper()}; expected one of "
            f"{', '.join(aliases)}"
        )
    model = cls(policy=aliases[policy], env=None, device=device, _init_setup_model=False)
    _check_data_keys(model, mf.data, mf)
    raw_kwargs = _expect(sec.get("policy_kwargs") or {}, dict, "policy_kwargs", "a JSON object", mf)
    policy_kwargs = _decode_kwargs(raw_kwargs, "policy_kwargs")
    _check_sizes(mf.data, policy_kwargs, mf)
    data = dict(mf.data)
    data.update(
        observation_space=mf.observation_space,
        action_space=mf.action_space,
        policy_kwargs=policy_kwargs,
        **{k: None for k in (*_REBUILT[1:], *_RUNTIME)},
    )
    data.pop("policy_class", None)
    schedules = _expect(sec.get("schedules") or {}, dict, "schedules", "a JSON object", mf)
    for k, v in schedules.items():
        if k in _SCHEDULES:
            data[k] = _schedule_from_json(v, k)
    if "action_noise" in sec:
        data["action_noise"] = _noise_from_json(sec["action_noise"])
    if "train_freq" in sec:
        data["train_freq"] = _train_freq(sec["train_freq"], mf)
    for name in ("ep_info_buffer", "ep_success_buffer"):
        data[name] = _episode_buffer(sec.get(name), name, mf)
    model.__dict__.update(data)
    model._setup_model()
    state_dicts, variable_names = model._get_torch_save_params()
    # Known only once set up (SAC's log_ent_coef): SB3 saves these apart from data, never in it.
    torch_objects = sorted({n.split(".")[0] for n in (*state_dicts, *variable_names)} & set(mf.data))
    if torch_objects:
        raise BadModelError(
            f"{where}: its {DATA_MEMBER} sets {', '.join(map(repr, torch_objects))}, which SB3 saves as "
            "tensors, not as settings"
        )
    with _open_zip(mf.path, bounded=not mf.trusted) as zf:
        params, variables = _load_tensors(zf, mf, device, state_dicts)
        vn = None
        if VECNORM_MEMBER in zf.namelist():
            vn = vecnormalize_from_json(_read_json_member(zf, VECNORM_MEMBER, mf.path))
    _check_weights(params, variables, variable_names, mf)
    if vn is not None and vn.observation_space != model.observation_space:
        raise BadModelError(
            f"{where}: {VECNORM_MEMBER} holds statistics of {vn.observation_space}, the model observes "
            f"{model.observation_space}"
        )
    model.set_parameters(params, exact_match=True, device=device)
    for name, value in variables.items():
        recursive_setattr(model, f"{name}.data", value.data)
    if getattr(model, "use_sde", False):
        model.policy.reset_noise()
    return model, vn


def _build_trusted(mf: ModelFile, device: str) -> tuple[Any, Any]:
    import pickle

    if mf.observation_space is not None:  # data-only settings: only the statistics are pickled
        model, vn = _build_safe(mf, device)
    else:
        # The run-time state of the saving process: not needed to act or to continue training.
        custom = {k: None for k in (*_RUNTIME, "ep_info_buffer", "ep_success_buffer")}
        model = algo_class(mf.algo).load(mf.path, device=device, custom_objects=custom)
        vn = None
    if vn is None:
        with _open_zip(mf.path, bounded=False) as zf:
            if LEGACY_VECNORM_MEMBER in zf.namelist():
                vn = pickle.loads(zf.read(LEGACY_VECNORM_MEMBER))  # trusted by the caller
    return model, vn


def load_model(
    path: str | os.PathLike[str], device: str = "cpu", trust_model: bool = False
) -> tuple[Any, dict[str, Any], Any]:
    """Load a model file: ``(model, metadata, vecnormalize or None)``; see the module docstring.

    Raises ``FileNotFoundError`` for a missing file, :class:`UnsafeModelError` for pickled content
    without ``trust_model``, and ``ValueError`` for a file that is not a loadable model.
    """
    mf = inspect_model(path, trust_model=trust_model)
    return load_checked(mf, device)


def load_checked(mf: ModelFile, device: str = "cpu") -> tuple[Any, dict[str, Any], Any]:
    """Load a file :func:`inspect_model` accepted (the split lets a caller check spaces first)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # SB3's notes about old versions; irrelevant here
            model, vn = (_build_trusted if mf.legacy else _build_safe)(mf, device)
    except (FileNotFoundError, BadModelError, LimitError, UnsafeModelError):
        raise  # their messages already say what is wrong with the file
    except Exception as e:  # torch / SB3 raise many kinds on bad files; weights_only refusals included
        raise ValueError(
            f"{str(mf.path)!r} could not be loaded as a {mf.algo.upper()} model (corrupt?): "
            f"{type(e).__name__}: {' '.join(str(e).split())[:300]}"
        ) from None
    return model, {**mf.metadata, "algo": mf.algo}, vn


# --------------------------------------------------------------------------- conversion
def convert(old: str | os.PathLike[str], new: str | os.PathLike[str], n_check: int = 100) -> float:
    """Re-save a trusted legacy model file in this format; returns the largest action difference.

    The new file is loaded back without trust and both models act on ``n_check`` observations drawn
    (seeded) from the observation space, normalised as each would be; any difference is an error and
    nothing is written.
    """
    import tempfile

    model, meta, vn = load_model(old, trust_model=True)
    data = model_bytes(model, meta, vn)
    with tempfile.TemporaryDirectory() as d:
        probe = Path(d) / "model.zip"
        probe.write_bytes(data)
        again, _, vn2 = load_model(probe)
    space = model.observation_space
    space.seed(0)
    obs = np.stack([space.sample() for _ in range(n_check)])
    o1 = obs if vn is None else vn.normalize_obs(obs)
    o2 = obs if vn2 is None else vn2.normalize_obs(obs)
    a1, _ = model.predict(np.asarray(o1, dtype=np.float32), deterministic=True)
    a2, _ = again.predict(np.asarray(o2, dtype=np.float32), deterministic=True)
    diff = float(np.max(np.abs(np.asarray(a1, dtype=float) - np.asarray(a2, dtype=float))))
    if diff != 0.0 or not np.array_equal(o1, o2):
        raise ValueError(f"the converted model acts differently (largest difference {diff}); nothing written")
    atomic_write_bytes(new, data)
    return diff


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m stressbot_gym.model_files convert OLD NEW --trust-model``."""
    p = argparse.ArgumentParser(
        prog="python -m stressbot_gym.model_files", description=__doc__.split("\n")[0]
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("convert", help="re-save a legacy (pickled) model file as data only")
    c.add_argument("old")
    c.add_argument("new")
    c.add_argument("--trust-model", action="store_true", help="required: the old file is unpickled")
    args = p.parse_args(argv)
    try:
        if not args.trust_model:
            raise UnsafeModelError(
                "convert unpickles OLD: pass --trust-model if you trust where it came from"
            )
        convert(args.old, args.new)
    except (ValueError, FileNotFoundError, OSError) as e:
        print(f"model_files: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    print(f"wrote {args.new}: same actions as {args.old} on 100 observations")
    return 0


if __name__ == "__main__":
    sys.exit(main())
