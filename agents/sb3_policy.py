"""A trained stable-baselines3 model behind the shared :class:`agents.base.Policy` interface.

SB3 models act in an adapter's action space (``Discrete``, ``MultiDiscrete`` or
``Box``, see :mod:`stressbot_gym.wrappers`); :class:`SB3Policy` feeds them the
env's observation (normalised with the training run's ``VecNormalize``
statistics, when it used any) and decodes their action exactly to the native
``(group, u)`` action, so ``evaluate.py`` runs them on the native env beside the
scripted planners::

    env = gym.make("StressBot-TwoRobots-v0")
    policy = SB3Policy(env, "models/ppo_StressBot-TwoRobots-v0.zip")
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)        # (group, u)

Model files
-----------
A model file is SB3's ``.zip``; ``train.py`` adds two members that SB3's own
loader ignores:

* ``stressbot.json``: the algorithm, the env id trained on, the adapter and its
  ``n_bins``, env kwargs, step count (see :func:`read_metadata`);
* ``vecnormalize.pkl``: the pickled ``VecNormalize`` (observation statistics),
  when the run normalised observations.

Files without them (e.g. from ``python -m rl_zoo3.train``) load too: the algorithm
is read from the saved policy class, the adapter is inferred from the action
space, and a ``vecnormalize.pkl`` beside the file (or in rl-zoo3's
``<folder>/<env id>/`` layout) is used if present.  A file that is missing, is no
SB3 model, or whose spaces do not match the env is refused with ``ValueError``
(``FileNotFoundError`` when missing).  Model files contain pickled objects: load
only files you trust.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import tempfile
import time
import warnings
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.base import Policy
from stressbot_gym.registration import ADAPTED, native_id
from stressbot_gym.types import Action
from stressbot_gym.wrappers import DEFAULT_N_BINS, adapter_for_space, wrap

META_MEMBER = "stressbot.json"
VECNORM_MEMBER = "vecnormalize.pkl"
META_FORMAT = 1

ALGOS: tuple[str, ...] = ("ppo", "a2c", "dqn", "sac", "td3")
"""Algorithms that ``train.py`` and :class:`SB3Policy` know, lower case."""


def algo_class(name: str) -> type:
    """The SB3 class of an algorithm name (``"ppo"`` -> ``stable_baselines3.PPO``)."""
    import stable_baselines3 as sb3

    key = str(name).lower()
    if key not in ALGOS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGOS)}")
    return getattr(sb3, key.upper())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` so that ``path`` is never seen half-written.

    The bytes go to a temporary file in the same folder, are flushed to disk, and
    replace ``path`` in one ``os.replace``; an interruption leaves the old file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_model(
    model: Any,
    path: str | os.PathLike[str],
    metadata: dict[str, Any],
    vecnormalize: Any = None,
) -> None:
    """Save an SB3 ``model`` atomically to ``path``, with ``metadata`` and optional ``VecNormalize``.

    ``metadata`` should hold at least ``algo``, ``env_id`` (native id),
    ``adapter`` and ``n_bins``; it is stored as ``stressbot.json`` in the zip.
    """
    buf = io.BytesIO()
    model.save(buf)
    with zipfile.ZipFile(buf, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(META_MEMBER, json.dumps({"format": META_FORMAT, **metadata}, indent=2, default=str))
        if vecnormalize is not None:
            zf.writestr(VECNORM_MEMBER, pickle.dumps(vecnormalize))
    atomic_write_bytes(path, buf.getvalue())


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``stressbot.json`` of a model file, or ``{}`` when it has none.

    Raises ``FileNotFoundError`` if ``path`` is missing and ``ValueError`` if it is no zip.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file {str(p)!r} does not exist")
    if not zipfile.is_zipfile(p):
        raise ValueError(f"{str(p)!r} is not an SB3 model file (not a zip archive); is it corrupt?")
    try:
        with zipfile.ZipFile(p) as zf:
            if META_MEMBER not in zf.namelist():
                return {}
            return json.loads(zf.read(META_MEMBER))
    except (zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError, OSError) as e:
        raise ValueError(f"{str(p)!r} is a corrupt model file: {e}") from None


def _guess_algo(path: Path) -> str:
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
    except (KeyError, zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError, OSError) as e:
        raise ValueError(f"{str(path)!r} is not an SB3 model file or is corrupt: {e}") from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for key in ("dqn", "sac", "td3"):
        if f".{key}." in f"{module}.":
            return key
    if module.startswith("stable_baselines3."):
        return "ppo" if "n_epochs" in data else "a2c"
    raise ValueError(
        f"cannot tell which algorithm saved {str(path)!r} (policy class module {module!r}); "
        f"it needs a stressbot.json member naming one of {', '.join(ALGOS)}"
    )


def _load_vecnormalize(path: Path, meta: dict[str, Any]) -> Any:
    with zipfile.ZipFile(path) as zf:
        if VECNORM_MEMBER in zf.namelist():
            return pickle.loads(zf.read(VECNORM_MEMBER))
    if meta:  # train.py's files always embed their statistics; none means none were used
        return None
    # rl-zoo3 saves <run>/<env id>.zip with <run>/<env id>/vecnormalize.pkl (best_model.zip beside it).
    candidates = [path.parent / path.stem / VECNORM_MEMBER, path.parent / VECNORM_MEMBER]
    candidates += sorted(path.parent.glob(f"StressBot-*/{VECNORM_MEMBER}"))
    for c in candidates:
        if c.is_file():
            with open(c, "rb") as f:
                return pickle.load(f)
    return None


def load_model(path: str | os.PathLike[str], device: str = "cpu") -> tuple[Any, dict[str, Any], Any]:
    """Load a model file: ``(model, metadata, vecnormalize or None)``.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a file
    that is not a loadable SB3 model (wrong format, truncated, corrupt).
    """
    p = Path(path)
    meta = read_metadata(p)
    algo = str(meta.get("algo") or _guess_algo(p)).lower()
    cls = algo_class(algo)
    try:
        with warnings.catch_warnings():
            # SB3 warns about lr schedules saved by older versions; irrelevant for inference
            warnings.simplefilter("ignore")
            model = cls.load(p, device=device)
        vecnormalize = _load_vecnormalize(p, meta)
    except FileNotFoundError:
        raise
    except Exception as e:  # SB3 raises many kinds (KeyError, RuntimeError, pickle errors) on bad files
        raise ValueError(
            f"{str(p)!r} could not be loaded as a {algo.upper()} model (corrupt?): {e}"
        ) from None
    return model, {**meta, "algo": algo}, vecnormalize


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

    Raises ``FileNotFoundError`` / ``ValueError`` as :func:`load_model`, and
    ``ValueError`` when the model's observation or action space does not belong
    to ``env`` (a model trained for another env).  A model trained on another id
    with the same spaces loads with a ``UserWarning``.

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
    ) -> None:
        super().__init__(env, seed)
        self.path = Path(path)
        self.model, self.metadata, self.vecnormalize = load_model(self.path, device=device)
        self.algo = self.metadata["algo"]
        self.deterministic = deterministic
        self.name = self.path.stem
        obs_space = env.observation_space
        if self.model.observation_space != obs_space:
            raise ValueError(
                f"model {str(self.path)!r} was trained for another env: it observes "
                f"{self.model.observation_space}, this env gives {obs_space}"
            )
        self.adapter = self._make_adapter(env)
        trained_on = self.metadata.get("env_id")
        spec = getattr(env, "spec", None)
        here = native_id(spec.id) if spec is not None else None
        if trained_on and here and trained_on != here:
            warnings.warn(
                f"model {str(self.path)!r} was trained on {trained_on}, and is used on {here} "
                "(same spaces, so it runs; results may not mean much)",
                UserWarning,
                stacklevel=2,
            )
        if seed is not None:
            self.model.set_random_seed(seed)
        self.info = self._fresh_info()

    def _make_adapter(self, env: Any) -> gym.ActionWrapper:
        space = self.model.action_space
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
        obs = np.asarray(observation, dtype=np.float32)
        if self.vecnormalize is not None:
            obs = self.vecnormalize.normalize_obs(obs[None])[0].astype(np.float32)
        det = self.deterministic if deterministic is None else bool(deterministic)
        raw, state = self.model.predict(obs, state=state, episode_start=episode_start, deterministic=det)
        action = self.adapter.action(raw)
        dt = time.perf_counter() - t0
        self.info["inference_time"] += dt
        self.info["planning_time"] += dt
        self.info["steps"] += 1
        return action, state
