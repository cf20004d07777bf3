"""Policy names and model paths -> constructed :class:`stressbot_gym.agents.base.Policy` objects.

``evaluate.py`` accepts the names below or paths to model files:

.. list-table::
   :header-rows: 1

   * - name
     - policy
     - class, in ``stressbot_gym.agents``
   * - ``ncca``
     - NC-CA, the paper's Algorithm 1 (NC with group-based random walks)
     - ``ncca.NCCAPolicy``
   * - ``nc``
     - min-effort NC, collision-unaware, re-plans on deviation
     - ``open_loop.ReplanningNCPolicy``
   * - ``nc-open-loop``
     - one min-effort NC plan replayed blindly
     - ``open_loop.PurelyOpenLoopNCPolicy``
   * - ``random``
     - uniformly random native actions
     - ``random_policy.RandomPolicy``
   * - ``rrt``
     - composition RRT (paper Sec. V-C; slow)
     - ``rrt.CompositionRRTPolicy``
   * - ``mpc``
     - receding-horizon NC-CA with online estimation, for imperfect robots
     - ``mpc.MPCPolicy``
   * - ``default-model``
     - the evaluated env's shipped model, :func:`default_model`
     - ``SB3Policy``
   * - ``generalist``
     - the shipped size-agnostic model (:data:`GENERALIST_MODEL`), on any swarm of <= 8 groups
     - ``SB3Policy`` (``GeneralistPolicy``)
   * - ``PATH.zip``
     - a model file (rl-zoo3 / legacy: ``trust_model``)
     - ``sb3_policy.SB3Policy``

A spec that ends in ``.zip`` or contains a path separator is a model path; any
other spec must be one of the names, else ``ValueError`` lists them.

``default-model`` resolves per evaluated env (:func:`default_model`): the first file
``stressbot_gym/models/<algo>_<id>.zip`` that exists, trying the ids of the native env in the order of
:func:`model_ids` (its RL option ids such as ``StressBot-X-EgoSafe-v0`` first, then the native id,
then its adapter ids) and, for each id, the algorithms in :data:`DEFAULT_MODEL_ALGOS`
(``maskable_ppo`` first).  With none shipped it is a :class:`NoShippedModelError` listing the
shipped models (an error when named on the command line; skipped with a warning among
evaluate.py's default policies).

The planners' options are frozen dataclasses built on :class:`PolicyOptions` (``NCCAPolicy``'s
:class:`~stressbot_gym.agents.ncca.NCCAOptions`, ...): each field carries its unit and meaning
(:func:`stressbot_gym.fields.option`), :func:`stressbot_gym.fields.options_table` renders them as the
tables of the Planners page, and the keyword options of ``evaluate.py --policy-options`` are their
fields (:func:`option_names`).
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import inspect
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from stressbot_gym.agents.base import Policy
from stressbot_gym.fields import Options

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
"""The shipped models (``stressbot_gym/models/``, package data: an installed wheel has them too), each
named ``<algo>_<env id>.zip``, with their recorded scores in ``scores.json``."""
DEFAULT_MODEL = MODELS_DIR / "maskable_ppo_StressBot-TwoRobots-EgoSafe-v0.zip"
"""The default rung's shipped model (what ``default-model`` is on ``StressBot-TwoRobots-v0``): seed 0 of
``python train.py --algo maskable_ppo --env StressBot-TwoRobots-EgoSafe-v0 --seeds 0 1 2``.
``stressbot_gym/models/ppo_StressBot-TwoRobots-v0.zip`` (``python train.py`` on its defaults) stays shipped as
the plain-PPO reference (:data:`PPO_MODEL`)."""
PPO_MODEL = MODELS_DIR / "ppo_StressBot-TwoRobots-v0.zip"
"""The shipped model of ``python train.py`` on its defaults (PPO on ``StressBot-TwoRobots-Discrete-v0``)."""
GENERALIST_MODEL = MODELS_DIR / "maskable_ppo_generalist.zip"
"""The shipped generalist (``generalist``): one :class:`~stressbot_gym.networks.GeneralistPolicy` for every
swarm size, trained on ``StressBot-SmallSwarms-Generalist-v0`` (docs/generalist.md)."""
DEFAULT_MODEL_ALGOS: tuple[str, ...] = ("maskable_ppo", "ppo", "a2c", "dqn", "sac", "td3")
"""The order in which :func:`default_model` tries algorithms for one env id."""


class PolicyOptions(Options):
    """Base of the planners' options dataclasses (:class:`~stressbot_gym.fields.Options`, decorated with
    :func:`~stressbot_gym.fields.options_dataclass`): what ``evaluate.py --policy-options`` may set."""

    __slots__ = ()

    @classmethod
    def keyword_names(cls) -> list[str]:
        """The fields given as data (``evaluate.py --policy-options``): all but those that take code."""
        return [f.name for f in dataclasses.fields(cls) if "Callable" not in str(f.type)]  # type: ignore[arg-type]


class NoShippedModelError(ImportError):
    """No model is shipped for the evaluated env: the ``default-model`` policy is not available there."""


def model_ids(env_id: str) -> list[str]:
    """The ids a shipped model of native ``env_id`` may be named after, in :func:`default_model`'s order:
    its RL option ids, the native id, its adapter ids (``discrete``, ``multidiscrete``, ``box``)."""
    from stressbot_gym.registration import ADAPTED, RL_OPTION_IDS, native_id

    native = native_id(env_id)
    options = [i for i, (base, _) in RL_OPTION_IDS.items() if base == native]
    return [*options, native, *(i for i, (base, _) in ADAPTED.items() if base == native)]


def shipped_models(models_dir: Path | None = None) -> list[Path]:
    """Every model file in ``models_dir`` (default :data:`MODELS_DIR`), sorted by name."""
    folder = MODELS_DIR if models_dir is None else Path(models_dir)
    return sorted(folder.glob("*.zip")) if folder.is_dir() else []


def default_model(env_id: str, models_dir: Path | None = None) -> Path:
    """The shipped model of the env ``env_id`` in ``models_dir`` (default :data:`MODELS_DIR`; see the
    module docstring for the order tried).

    Raises :class:`NoShippedModelError`, naming the shipped models, when there is none.
    """
    models_dir = MODELS_DIR if models_dir is None else Path(models_dir)
    for mid in model_ids(env_id):
        for algo in DEFAULT_MODEL_ALGOS:
            path = models_dir / f"{algo}_{mid}.zip"
            if path.is_file():
                return path
    shipped = ", ".join(p.name for p in shipped_models(models_dir)) or "none"
    raise NoShippedModelError(
        f"no shipped model for {env_id} (looked for {models_dir.name}/<algo>_<id>.zip with id one of "
        f"{', '.join(model_ids(env_id))}); shipped models: {shipped}; pass a model .zip path instead"
    )


SCRIPTED: dict[str, tuple[str, str]] = {
    "ncca": ("stressbot_gym.agents.ncca", "NCCAPolicy"),
    "nc": ("stressbot_gym.agents.open_loop", "ReplanningNCPolicy"),
    "nc-open-loop": ("stressbot_gym.agents.open_loop", "PurelyOpenLoopNCPolicy"),
    "random": ("stressbot_gym.agents.random_policy", "RandomPolicy"),
    "rrt": ("stressbot_gym.agents.rrt", "CompositionRRTPolicy"),
    "mpc": ("stressbot_gym.agents.mpc", "MPCPolicy"),
}
"""Name -> (module, class) of the scripted policies, imported on first use."""

NAMES: tuple[str, ...] = (*SCRIPTED, "default-model", "generalist")


def is_model_path(spec: str) -> bool:
    """Whether ``spec`` names a model file rather than a policy name."""
    s = str(spec)
    return s.endswith(".zip") or os.sep in s or (os.altsep is not None and os.altsep in s)


def resolve(spec: str, env_id: str | None = None) -> str:
    """Check a policy spec and return it in canonical form (a name, or the model path as given).

    ``default-model`` becomes the shipped model of ``env_id`` (:func:`default_model`;
    :data:`DEFAULT_MODEL` when no env is given).  Raises ``ValueError`` for an unknown name,
    ``FileNotFoundError`` for a missing model file and :class:`NoShippedModelError`.
    """
    s = str(spec)
    if s == "default-model":
        s = str(DEFAULT_MODEL if env_id is None else default_model(env_id))
    if s == "generalist":
        if not GENERALIST_MODEL.is_file():
            raise NoShippedModelError(
                f"the generalist is not shipped ({MODELS_DIR.name}/{GENERALIST_MODEL.name} is missing); "
                "train one (docs/generalist.md) and pass its model .zip path instead"
            )
        s = str(GENERALIST_MODEL)
    if is_model_path(s):
        if not Path(s).is_file():
            raise FileNotFoundError(f"model file {s!r} does not exist")
        return s
    key = s.lower()
    if key not in SCRIPTED:
        close = difflib.get_close_matches(key, NAMES, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(
            f"unknown policy {spec!r}{hint}; use one of {', '.join(NAMES)} or the path of a model .zip file"
        )
    return key


GENERIC_STEMS = ("best_model", "model")
"""Model file names that say nothing alone (train.py and rl-zoo3 write them in every run folder)."""


def label(spec: str) -> str:
    """A short display name: the policy name, or the model file's stem.

    ``runs/train/ppo_X_s0/best_model.zip`` is labelled ``ppo_X_s0/best_model``,
    since every run folder has a ``best_model.zip``.
    """
    s = resolve(spec)
    if not is_model_path(s):
        return s
    p = Path(s)
    return f"{p.parent.name}/{p.stem}" if p.stem in GENERIC_STEMS and p.parent.name else p.stem


def policy_class(name: str) -> type[Policy]:
    """Import the scripted policy class of ``name``; ``ImportError`` says which module is missing."""
    module, cls = SCRIPTED[name]
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name != module:  # a dependency of the module is missing: a real error
            raise
        raise ImportError(f"policy {name!r} is not available: module {module} does not exist yet") from None
    return getattr(mod, cls)


def available(spec: str) -> bool:
    """Whether ``spec`` can be constructed here (its module imports, or its model file exists)."""
    try:
        s = resolve(spec)
        if not is_model_path(s):
            policy_class(s)
    except (ImportError, ValueError, FileNotFoundError):
        return False
    return True


FLAG_OPTIONS = ("trust_model", "allow_env_mismatch")
"""Model-file options that have flags of their own (``evaluate.py --trust-model``, ...), not options."""


def _policy_type(spec: str) -> type:
    s = resolve(spec)
    if is_model_path(s):
        from stressbot_gym.agents.sb3_policy import SB3Policy

        return SB3Policy
    return policy_class(s)


def option_names(spec: str) -> list[str]:
    """The options ``spec``'s policy takes as data (``NCCAPolicy``'s ``d``, ``subgoal``, ``nc_options``,
    ...), from its constructor and, past a ``**options``, its base classes' constructors.

    A policy with an options dataclass (its class's ``OPTIONS``, a :class:`PolicyOptions`) takes that
    dataclass's :meth:`~PolicyOptions.keyword_names`.  Left out: ``env`` and ``seed`` (the sweep sets
    them), options that take code (a ``Callable`` such as ``solver``) and :data:`FLAG_OPTIONS`.
    """
    policy = _policy_type(spec)
    options = getattr(policy, "OPTIONS", None)
    if options is not None:
        return list(options.keyword_names())
    names: list[str] = []
    for cls in policy.__mro__:
        init = cls.__dict__.get("__init__")
        if init is None:
            continue
        params = inspect.signature(init).parameters.values()
        for p in params:
            if p.kind not in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD) or p.name in ("self", "env", "seed"):
                continue
            if p.default is p.empty:  # a required argument (a model's path), not an option
                continue
            if p.name in names or p.name in FLAG_OPTIONS or "Callable" in str(p.annotation):
                continue
            names.append(p.name)
        if not any(p.kind == p.VAR_KEYWORD for p in params):
            break
    return names


def presets(spec: str) -> dict[str, Mapping[str, Any]]:
    """The named option sets of ``spec``'s policy (its class's ``PRESETS``: ``ncca``'s ``scale``, ...), as
    keyword options: a preset that is a :class:`PolicyOptions` gives its :meth:`~PolicyOptions.changes`."""
    named = getattr(_policy_type(spec), "PRESETS", {})
    return {k: v.changes() if isinstance(v, PolicyOptions) else dict(v) for k, v in named.items()}


def auto_preset(spec: str, n_robots: int) -> str | None:
    """The preset ``spec``'s policy takes by itself for a swarm of ``n_robots`` (its class's
    ``AUTO_PRESET = (from_n, name)``: ``ncca`` takes ``scale`` from 14 robots on), or None."""
    auto = getattr(_policy_type(spec), "AUTO_PRESET", None)
    return auto[1] if auto is not None and n_robots >= auto[0] else None


def policy_options(spec: str, given: Mapping[str, Any], n_robots: int | None = None) -> dict[str, Any]:
    """``given`` (a ``preset`` name and options, as ``evaluate.py --policy-options`` takes them) as the
    keyword arguments of ``spec``'s policy: the preset's options, then the given ones over them.

    Without a ``preset``, a swarm of ``n_robots`` gets the policy's :func:`auto_preset`;
    ``preset="none"`` keeps the constructor's defaults. Raises ``ValueError`` for an unknown option or
    preset, naming the nearest valid one; the values themselves are checked by the policy's constructor.
    """
    out: dict[str, Any] = {}
    named = presets(spec)
    preset = given.get("preset")
    if "preset" not in given and n_robots is not None:
        preset = auto_preset(spec, n_robots)
    if preset is not None and preset != "none":
        if not isinstance(preset, str) or preset not in named:
            close = difflib.get_close_matches(str(preset), named, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            shown = ", ".join([*named, "none (the defaults)"])
            raise ValueError(f"policy {spec} has no preset {preset!r}{hint}; its presets: {shown}")
        out.update(named[preset])
    valid = option_names(spec)
    for key, value in given.items():
        if key == "preset":
            continue
        if key not in valid:
            close = difflib.get_close_matches(str(key), valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"policy {spec} has no option {key!r}{hint}; its options: {', '.join(valid)}")
        out[key] = value
    return out


def make_policy(spec: str, env: Any, seed: int | None = None, **options: Any) -> Policy:
    """Construct the policy ``spec`` (a name or a model path) for the native ``env``.

    ``options`` go to the policy's constructor (e.g. ``deterministic=False`` or ``trust_model=True``
    for a model; see :mod:`stressbot_gym.model_files`).
    """
    s = resolve(spec)
    if is_model_path(s):
        from stressbot_gym.agents.sb3_policy import SB3Policy

        return SB3Policy(env, s, seed=seed, **options)
    return policy_class(s)(env, seed=seed, **options)


class PolicyRegistry:
    """This module as a :class:`stressbot_gym.types.PolicySource` (an object that pickles by reference)."""

    resolve = staticmethod(resolve)
    label = staticmethod(label)
    is_model_path = staticmethod(is_model_path)
    make_policy = staticmethod(make_policy)
    policy_options = staticmethod(policy_options)
    shipped_models = staticmethod(shipped_models)


REGISTRY = PolicyRegistry()
"""What ``evaluate.py`` hands the evaluation library to build policies by name."""
