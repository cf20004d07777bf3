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
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import warnings
import zipfile
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym.io import atomic_write_bytes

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


class UnsafeModelError(ValueError):
    """A model file holds pickled content (code could run on loading); the message says what to do."""


def algo_class(name: str) -> type:
    """The SB3 class of an algorithm name (``"ppo"`` -> ``stable_baselines3.PPO``,
    ``"maskable_ppo"`` -> ``sb3_contrib.MaskablePPO``; ``ValueError`` when sb3-contrib is missing)."""
    import stable_baselines3 as sb3

    key = str(name).lower()
    if key not in ALGOS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGOS)}")
    if key in CONTRIB_ALGOS:
        try:
            import sb3_contrib
        except ImportError:
            raise ValueError(
                f"algorithm {key} needs sb3-contrib: pip install 'stressbot-gym[contrib]'"
            ) from None
        return getattr(sb3_contrib, CONTRIB_ALGOS[key])
    return getattr(sb3, key.upper())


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
            if value[":class:"] not in allowed:
                raise ValueError(f"{what} names class {value[':class:']!r}, which is not allowed")
            return allowed[value[":class:"]]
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


def space_from_json(d: Any) -> Any:
    """The space :func:`space_to_json` wrote (``ValueError`` for anything else)."""
    from gymnasium import spaces

    try:
        kind = d["type"]
        if kind == "Box":
            dtype = np.dtype(d["dtype"])
            if dtype.kind not in "fiu":
                raise ValueError(f"dtype {dtype}")
            shape = tuple(int(n) for n in d["shape"])
            low = np.asarray(d["low"], dtype=dtype).reshape(shape)
            return spaces.Box(low, np.asarray(d["high"], dtype=dtype).reshape(shape), shape, dtype)
        if kind == "Discrete":
            return spaces.Discrete(int(d["n"]), start=int(d.get("start", 0)))
        if kind == "MultiDiscrete":
            return spaces.MultiDiscrete(np.asarray(d["nvec"], dtype=np.int64), start=d.get("start"))
        if kind == "MultiBinary":
            return spaces.MultiBinary(d["n"])
        raise ValueError(f"unknown space type {kind!r}")
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"bad space description {d!r}: {e}") from None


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

    if value is None or isinstance(value, int | float):
        return value
    if isinstance(value, dict) and set(value) == {"linear"} and len(value["linear"]) == 3:
        return LinearSchedule(*(float(v) for v in value["linear"]))
    raise ValueError(f"bad schedule {what}={value!r}")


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
    if d.get("type") == "normal":
        return NormalActionNoise(np.asarray(d["mean"]), np.asarray(d["sigma"]))
    if d.get("type") == "ornstein-uhlenbeck":
        noise = OrnsteinUhlenbeckActionNoise(
            np.asarray(d["mean"]), np.asarray(d["sigma"]), theta=float(d["theta"]), dt=float(d["dt"])
        )
        noise.noise_prev = np.asarray(d["prev"])
        return noise
    raise ValueError(f"bad action noise {d!r}")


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

    def rms(r: dict[str, Any]) -> RunningMeanStd:
        out = RunningMeanStd(shape=np.asarray(r["mean"]).shape)
        out.mean = np.asarray(r["mean"], dtype=np.float64)
        out.var = np.asarray(r["var"], dtype=np.float64)
        out.count = float(r["count"])
        return out

    try:
        state = {k: d[k] for k in ("clip_obs", "clip_reward", "norm_obs", "norm_reward", "gamma", "epsilon")}
        state.update(
            obs_rms=rms(d["obs_rms"]),
            ret_rms=rms(d["ret_rms"]),
            training=bool(d.get("training", False)),
            norm_obs_keys=None,
            observation_space=space_from_json(d["observation_space"]),
            action_space=space_from_json(d["action_space"]),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"bad {VECNORM_MEMBER}: {e}") from None
    vn = VecNormalize.__new__(VecNormalize)
    vn.__setstate__(state)
    return vn


# --------------------------------------------------------------------------- saving
def _policy_alias(model: Any) -> str:
    for alias, cls in type(model).policy_aliases.items():
        if cls is model.policy_class:
            return alias
    raise ValueError(f"cannot save policy class {model.policy_class!r} as data (use MlpPolicy/CnnPolicy)")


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
def _open_zip(path: Path) -> zipfile.ZipFile:
    if not path.is_file():
        raise FileNotFoundError(f"model file {str(path)!r} does not exist")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{str(path)!r} is not an SB3 model file (not a zip archive); is it corrupt?")
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as e:
        raise ValueError(f"{str(path)!r} is a corrupt model file: {e}") from None


def _read_json_member(zf: zipfile.ZipFile, name: str, path: Path) -> Any:
    try:
        return json.loads(zf.read(name).decode("utf-8"))
    except (zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError, OSError, EOFError) as e:
        raise ValueError(f"{str(path)!r} is a corrupt model file ({name}: {e})") from None


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``stressbot.json`` of a model file, or ``{}`` when it has none.

    ``FileNotFoundError`` if ``path`` is missing, ``ValueError`` if it is no zip or the member is not
    a JSON object.
    """
    p = Path(path)
    with _open_zip(p) as zf:
        if META_MEMBER not in zf.namelist():
            return {}
        meta = _read_json_member(zf, META_MEMBER, p)
    if not isinstance(meta, dict):
        raise ValueError(f"{str(p)!r}: {META_MEMBER} holds a {type(meta).__name__}, expected a JSON object")
    return meta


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
        f"cannot tell which algorithm saved {str(path)!r} (policy class module {module!r}); "
        f"it needs a stressbot.json member naming one of {', '.join(ALGOS)}"
    )


def inspect_model(path: str | os.PathLike[str], trust_model: bool = False) -> ModelFile:
    """Check a model file reading only its JSON members; nothing pickled is read or run.

    Raises ``FileNotFoundError`` (missing), ``ValueError`` (not a model file, corrupt, bad metadata) and,
    unless ``trust_model``, :class:`UnsafeModelError` for a file with pickled content.
    """
    p = Path(path)
    meta = read_metadata(p)
    with _open_zip(p) as zf:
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
        reasons.append(f"pickled (':serialized:') entries in {DATA_MEMBER} ({shown})")
    if int(meta.get("format", 0) or 0) < META_FORMAT or "sb3" not in meta:
        reasons.append(
            f"no data-only {META_MEMBER} (format {META_FORMAT}); it is not a stressbot-gym model file"
        )
    algo = str(meta.get("algo") or "").lower()
    data_only = not found and int(meta.get("format", 0) or 0) >= META_FORMAT and "sb3" in meta
    if reasons and not trust_model:
        raise UnsafeModelError(f"refusing to load {str(p)!r}: it holds {'; '.join(reasons)}; {TRUST_HINT}")
    if not data_only:
        return ModelFile(p, meta, algo or _guess_algo(data, p), True, data=data, legacy_reasons=reasons)
    algo_class(algo)  # ValueError for an unknown one
    sec = meta["sb3"]
    if not isinstance(sec, dict):
        raise ValueError(f"{str(p)!r}: {META_MEMBER}'s 'sb3' is not a JSON object")
    obs_space = space_from_json(sec.get("observation_space"))
    act_space = space_from_json(sec.get("action_space"))
    return ModelFile(p, meta, algo, bool(reasons), obs_space, act_space, data, reasons)


def _load_tensors(zf: zipfile.ZipFile, device: str) -> tuple[dict[str, Any], dict[str, Any]]:
    import torch

    params: dict[str, Any] = {}
    variables: dict[str, Any] = {}
    for name in zf.namelist():
        if not name.endswith(".pth"):
            continue
        obj = torch.load(io.BytesIO(zf.read(name)), map_location=device, weights_only=True)
        if name == VARIABLES_MEMBER:
            variables = obj
        else:
            params[name[: -len(".pth")]] = obj
    return params, variables


def _build_safe(mf: ModelFile, device: str) -> tuple[Any, Any]:
    from stable_baselines3.common.save_util import recursive_setattr

    sec = mf.metadata["sb3"]
    cls = algo_class(mf.algo)
    if sec.get("policy") not in cls.policy_aliases:
        raise ValueError(f"{str(mf.path)!r}: unknown policy {sec.get('policy')!r} for {mf.algo.upper()}")
    data = dict(mf.data)
    data.update(
        observation_space=mf.observation_space,
        action_space=mf.action_space,
        policy_kwargs=_decode_kwargs(sec.get("policy_kwargs") or {}, "policy_kwargs"),
        **{k: None for k in (*_REBUILT[1:], *_RUNTIME)},
    )
    data.pop("policy_class", None)
    for k, v in (sec.get("schedules") or {}).items():
        if k in _SCHEDULES:
            data[k] = _schedule_from_json(v, k)
    if "action_noise" in sec:
        data["action_noise"] = _noise_from_json(sec["action_noise"])
    if "train_freq" in sec:
        data["train_freq"] = (
            tuple(sec["train_freq"]) if isinstance(sec["train_freq"], list) else sec["train_freq"]
        )
    for name in ("ep_info_buffer", "ep_success_buffer"):
        b = sec.get(name)
        data[name] = None if b is None else deque(b["items"], maxlen=b["maxlen"])
    model = cls(policy=sec["policy"], env=None, device=device, _init_setup_model=False)
    model.__dict__.update(data)
    model._setup_model()
    with zipfile.ZipFile(mf.path) as zf:
        params, variables = _load_tensors(zf, device)
        vn = None
        if VECNORM_MEMBER in zf.namelist():
            vn = vecnormalize_from_json(_read_json_member(zf, VECNORM_MEMBER, mf.path))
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
        with zipfile.ZipFile(mf.path) as zf:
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
    except FileNotFoundError:
        raise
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
