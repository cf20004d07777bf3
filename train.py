"""Train a stable-baselines3 agent on a StressBot env.

    python train.py                                   # PPO on the default rung, saved under runs/train/
    python train.py --algo sac --env StressBot-OneRobot-v0 -n 200000
    python train.py --algo dqn --env StressBot-TwoRobots-v0 --hyperparams learning_rate:1e-3 batch_size:128
    python train.py --env StressBot-v0 --env-kwargs n_robots:2 goal_tolerance:0.5 arena_size:[10,10]
    python train.py --resume runs/train/ppo_StressBot-TwoRobots-Discrete-v0_s0     # continue a run

Algorithms: ``ppo``, ``a2c``, ``dqn``, ``sac``, ``td3``.  SB3 takes no ``Tuple`` action,
so the env is trained through an action adapter (:mod:`stressbot_gym.wrappers`): by
default ``discrete`` for PPO, A2C and DQN and ``box`` for SAC and TD3 (``--adapter``
picks another; DQN needs ``discrete``, SAC and TD3 need ``box``).  ``--env`` takes a
native id (``StressBot-TwoRobots-v0``) or an adapter id (``StressBot-TwoRobots-Box-v0``).

Hyperparameters come from ``hyperparams/<algo>.yml`` (rl-zoo3's layout: one file per
algorithm, one entry per env id, keyed by the adapter id trained on, with the zoo's
special keys ``n_timesteps``, ``n_envs``, ``policy``, ``normalize``, ``noise_type``,
``noise_std`` and ``lin_<x>`` schedules), falling back to the file's ``default`` entry,
then overridden by ``--hyperparams key:value``.  The same files work with
``python -m rl_zoo3.train --algo ppo --env StressBot-TwoRobots-Discrete-v0
--gym-packages stressbot_gym -conf hyperparams/ppo.yml``.

A run folder holds::

    config.json          every resolved setting (what --resume reuses)
    model.zip            the final model          (SB3 zip + stressbot.json [+ vecnormalize.pkl])
    best_model.zip       the best model of the periodic evaluations (success rate, then reward)
    evaluations.csv      step, success rate, mean reward and length of each periodic evaluation
    checkpoints/step_N/  model.zip (+ replay_buffer.pkl for DQN/SAC/TD3) and state.json
    tb/                  TensorBoard logs: tensorboard --logdir runs/train

Every file is written atomically (temporary file + rename; checkpoints as a whole
folder), so an interruption never leaves a half-written model.  Ctrl-C (or SIGTERM)
saves a checkpoint at the current step before exiting with status 130;
``--resume RUN`` reloads the newest checkpoint (model, optimiser, ``VecNormalize``
statistics, replay buffer, step count, best score) and trains up to the run's
``--total-steps`` (or a new, larger one).

Periodic evaluation uses fixed episodes ``reset(seed=EVAL_SEED_BASE + k)`` and training
envs are seeded from ``TRAIN_SEED_BASE``, both far from ``evaluate.py``'s default seeds
0..99, so the reported test episodes are never used to select the best model.

Bad input (an unknown algorithm, env id, env option or hyperparameter key, an
adapter the algorithm cannot use, an existing output folder without
``--overwrite``/``--resume``) is reported in one line and exits with status 2
before anything is written.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import csv
import datetime as _dt
import difflib
import inspect
import json
import os
import shutil
import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from stressbot_gym.cli import UsageError, parse_key_values

REPO_ROOT = Path(__file__).resolve().parent
DEFAULT_ALGO = "ppo"
DEFAULT_ENV = "StressBot-TwoRobots-v0"
DEFAULT_RUNS = Path("runs") / "train"
HYPERPARAMS_DIR = REPO_ROOT / "hyperparams"
DEFAULT_ADAPTER = {"ppo": "discrete", "a2c": "discrete", "dqn": "discrete", "sac": "box", "td3": "box"}
ALLOWED_ADAPTERS = {
    "ppo": ("discrete", "multidiscrete", "box"),
    "a2c": ("discrete", "multidiscrete", "box"),
    "dqn": ("discrete",),
    "sac": ("box",),
    "td3": ("box",),
}
OFF_POLICY = ("dqn", "sac", "td3")
TRAIN_SEED_BASE = 100_000
"""Training env k of seed s first resets with ``TRAIN_SEED_BASE + 10_000 * s + 100 * resumes + k``."""
EVAL_SEED_BASE = 900_000_000
"""Periodic evaluation episode k is ``reset(seed=EVAL_SEED_BASE + k)``."""

# rl-zoo3's keys that are not constructor arguments, and the ones this script does not implement.
ZOO_KEYS = ("n_timesteps", "n_envs", "policy", "normalize", "noise_type", "noise_std")
ZOO_UNSUPPORTED = ("env_wrapper", "frame_stack", "callback", "vec_env_wrapper", "eval_env_wrapper")
OWNED_KWARGS = ("env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model")
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")


def jsonable(value: Any) -> Any:
    """``value`` with tuples as lists and numpy scalars as Python numbers (for config.json)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as indented JSON, atomically (see ``atomic_write_bytes``)."""
    from agents.sb3_policy import atomic_write_bytes

    atomic_write_bytes(path, (json.dumps(jsonable(data), indent=2) + "\n").encode())


def _nearest(word: str, options: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(options), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


# --------------------------------------------------------------------------- env ids
def resolve_env(env_id: str, algo: str, adapter: str | None) -> tuple[str, str, str]:
    """``(native id, adapter, adapter id)`` for ``--env`` and ``--adapter``; ``UsageError`` if invalid."""
    from stressbot_gym.registration import ADAPTED, adapter_id, adapter_ids, registered_ids

    known = registered_ids() + adapter_ids()
    if env_id not in known:
        raise UsageError(
            f"unknown env id {env_id!r}{_nearest(env_id, known)}; use a StressBot id, "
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
            f"{algo.upper()} cannot use the {adapter!r} action adapter; it takes "
            f"{' or '.join(ALLOWED_ADAPTERS[algo])}"
        )
    return native, adapter, adapter_id(native, adapter)


def env_make_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    """The ``gym.make`` keywords of the training env of ``config``."""
    kwargs = dict(config["env_kwargs"])
    if config["adapter"] != "box":
        kwargs["n_bins"] = config["n_bins"]
    return kwargs


def make_env(config: dict[str, Any]) -> Any:
    """One training env (adapter id + kwargs), in a ``Monitor`` for episode statistics."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import stressbot_gym  # noqa: F401  (registers the ids in subprocesses too)

    return Monitor(gym.make(config["train_env_id"], **env_make_kwargs(config)))


def check_env_kwargs(config: dict[str, Any]) -> None:
    """Build and reset the training env once; a bad option becomes a ``UsageError``."""
    try:
        env = make_env(config)
        env.reset(seed=0)
        env.close()
    except (TypeError, ValueError) as e:
        raise UsageError(f"bad --env-kwargs for {config['env_id']}: {e}") from None


# --------------------------------------------------------------------------- hyperparameters
def hyperparams_file(algo: str, conf_file: str | None) -> Path:
    """``--conf-file`` if given, else ``hyperparams/<algo>.yml``."""
    return Path(conf_file) if conf_file else HYPERPARAMS_DIR / f"{algo}.yml"


def load_hyperparams(algo: str, train_env_id: str, native: str, conf_file: str | None) -> tuple[dict, str]:
    """The YAML entry for the env (adapter id, then native id, then ``default``) and where it came from."""
    path = hyperparams_file(algo, conf_file)
    if not path.is_file():
        if conf_file:
            raise UsageError(f"hyperparameter file {str(path)!r} does not exist")
        return {}, "SB3 defaults (no hyperparams file)"
    try:
        with open(path) as f:
            # rl-zoo3 files use YAML merge keys and !!float tags; safe_load handles both.
            table = yaml.safe_load(f) or {}
    except yaml.YAMLError as e:
        raise UsageError(f"cannot parse {str(path)!r}: {e}") from None
    if not isinstance(table, dict):
        raise UsageError(f"{str(path)!r} must map env ids to hyperparameters")
    for key in (train_env_id, native, "default"):
        if key in table:
            entry = table[key] or {}
            if not isinstance(entry, dict):
                raise UsageError(f"{str(path)!r}: entry {key!r} must be a mapping")
            return dict(entry), f"{path.name}:{key}"
    return {}, f"SB3 defaults ({path.name} has no entry for {train_env_id} or default)"


def check_hyperparams(algo: str, hyperparams: dict[str, Any], source: str) -> None:
    """``UsageError`` naming the nearest valid key for any key the algorithm does not take."""
    from agents.sb3_policy import algo_class

    params = inspect.signature(algo_class(algo).__init__).parameters
    valid = sorted({*params, *ZOO_KEYS} - {"self", *OWNED_KWARGS})
    for key in hyperparams:
        if key in ZOO_UNSUPPORTED:
            raise UsageError(
                f"hyperparameter {key!r} ({source}) is rl-zoo3 only; train.py does not support it"
            )
        if key in OWNED_KWARGS:
            raise UsageError(f"hyperparameter {key!r} ({source}) is set by train.py (use its options)")
        if key not in valid:
            raise UsageError(
                f"unknown hyperparameter {key!r} for {algo.upper()} ({source}){_nearest(key, valid)}; "
                f"valid keys: {', '.join(valid)}"
            )


def _schedule(value: Any) -> Any:
    from stable_baselines3.common.utils import LinearSchedule

    if isinstance(value, str) and value.startswith("lin_"):
        return LinearSchedule(float(value[4:]), 0.0, 1.0)
    if isinstance(value, str):
        return float(value)
    return value


def build_model_kwargs(algo: str, hyperparams: dict[str, Any], n_actions: int) -> dict[str, Any]:
    """SB3 constructor keywords from a (checked) hyperparameter dict, zoo conventions applied."""
    import torch

    kwargs = {k: v for k, v in hyperparams.items() if k not in ZOO_KEYS}
    for key in SCHEDULE_KEYS:
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    if isinstance(kwargs.get("policy_kwargs"), str):
        # rl-zoo3 writes policy_kwargs as a Python expression such as "dict(net_arch=[64, 64])".
        names = {"dict": dict, "nn": torch.nn, "th": torch, "__builtins__": {}}
        try:
            kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], names)
        except Exception as e:
            raise UsageError(f"cannot evaluate policy_kwargs {hyperparams['policy_kwargs']!r}: {e}") from None
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    noise = hyperparams.get("noise_type")
    if noise:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        std = float(hyperparams.get("noise_std", 0.1)) * np.ones(n_actions)
        noises = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}
        if noise not in noises:
            raise UsageError(f"noise_type must be one of {sorted(noises)}, got {noise!r}")
        kwargs["action_noise"] = noises[noise](mean=np.zeros(n_actions), sigma=std)
    return kwargs


def normalize_kwargs(hyperparams: dict[str, Any]) -> dict[str, Any] | None:
    """``VecNormalize`` keywords from the zoo's ``normalize`` key (bool, dict or dict string), or None."""
    value = hyperparams.get("normalize", False)
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            raise UsageError(f"normalize must be a bool or a dict, got {value!r}") from None
    if value is False or value is None:
        return None
    out = dict(value) if isinstance(value, dict) else {}
    if "gamma" in hyperparams and "gamma" not in out:  # as rl-zoo3: discount the reward statistics alike
        out["gamma"] = float(hyperparams["gamma"])
    return out


# --------------------------------------------------------------------------- config
def build_config(args: argparse.Namespace) -> dict[str, Any]:
    """Validate the command line into a config dict (nothing is written)."""
    from agents.sb3_policy import ALGOS

    algo = (args.algo or DEFAULT_ALGO).lower()
    if algo not in ALGOS:
        raise UsageError(
            f"unknown algorithm {args.algo!r}{_nearest(algo, ALGOS)}; choose one of {', '.join(ALGOS)}"
        )
    native, adapter, train_env_id = resolve_env(args.env or DEFAULT_ENV, algo, args.adapter)
    n_bins = 7 if args.n_bins is None else int(args.n_bins)
    if args.n_bins is not None and adapter == "box":
        raise UsageError("--n-bins applies to the discrete adapters only, not to 'box'")
    if n_bins < 1:
        raise UsageError(f"--n-bins must be >= 1, got {n_bins}")
    hp, source = load_hyperparams(algo, train_env_id, native, args.conf_file)
    check_hyperparams(algo, hp, source)
    overrides = parse_key_values(args.hyperparams, "--hyperparams")
    check_hyperparams(algo, overrides, "--hyperparams")
    hp.update(overrides)
    env_kwargs = parse_key_values(args.env_kwargs, "--env-kwargs")
    if "n_bins" in env_kwargs or "adapter" in env_kwargs:
        raise UsageError("set the adapter with --adapter / --n-bins, not in --env-kwargs")
    total = args.total_steps if args.total_steps is not None else int(float(hp.get("n_timesteps", 1_000_000)))
    n_envs = args.n_envs if args.n_envs is not None else int(hp.get("n_envs", 8))
    for name, value, low in (("--total-steps", total, 1), ("--n-envs", n_envs, 1)):
        if value < low:
            raise UsageError(f"{name} must be >= {low}, got {value}")
    seed = 0 if args.seed is None else int(args.seed)
    config = {
        "algo": algo,
        "env_id": native,
        "adapter": adapter,
        "n_bins": n_bins,
        "train_env_id": train_env_id,
        "env_kwargs": env_kwargs,
        "hyperparams": hp,
        "hyperparams_source": source + (" + --hyperparams" if overrides else ""),
        "total_steps": int(total),
        "n_envs": int(n_envs),
        "vec_env": args.vec_env or "dummy",
        "seed": seed,
        "eval_freq": int(args.eval_freq),
        "eval_episodes": int(args.eval_episodes),
        "checkpoint_freq": int(args.checkpoint_freq),
        "threads": int(args.threads),
        "device": args.device,
    }
    for key in ("eval_freq", "eval_episodes", "checkpoint_freq", "threads"):
        if config[key] < (0 if key == "eval_episodes" else 1):
            raise UsageError(f"--{key.replace('_', '-')} must be positive, got {config[key]}")
    build_model_kwargs(algo, hp, 1)  # surfaces a bad policy_kwargs / noise_type now
    normalize_kwargs(hp)
    check_env_kwargs(config)
    return config


def default_run_dir(config: dict[str, Any]) -> Path:
    """``runs/train/<algo>_<adapter id>_s<seed>``: where a run goes without ``--out``."""
    return DEFAULT_RUNS / f"{config['algo']}_{config['train_env_id']}_s{config['seed']}"


def prepare_run_dir(run_dir: Path, overwrite: bool) -> None:
    """Refuse an existing folder unless ``overwrite``; then only delete what looks like a run folder."""
    if run_dir.exists():
        if not overwrite:
            raise UsageError(
                f"output folder {str(run_dir)!r} already exists; pass --overwrite to replace it, "
                f"--resume {run_dir} to continue it, or --out for another folder"
            )
        is_run = (run_dir / "config.json").is_file() or (run_dir.is_dir() and not any(run_dir.iterdir()))
        if not is_run:
            raise UsageError(
                f"--overwrite refused: {str(run_dir)!r} is not a train.py run folder (no config.json)"
            )
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)


# --------------------------------------------------------------------------- checkpoints
def _checkpoint_dirs(run_dir: Path) -> list[tuple[int, Path]]:
    out = []
    for d in (run_dir / "checkpoints").glob("step_*"):
        if (d / "state.json").is_file() and d.name[5:].isdigit():
            out.append((int(d.name[5:]), d))
    return sorted(out)


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest complete checkpoint folder of a run (complete = it has ``state.json``)."""
    dirs = _checkpoint_dirs(run_dir)
    return dirs[-1][1] if dirs else None


def model_metadata(config: dict[str, Any], model: Any, **extra: Any) -> dict[str, Any]:
    """The ``stressbot.json`` of a model file: what it was trained on and how (see agents/sb3_policy.py)."""
    import stable_baselines3

    import stressbot_gym

    return {
        "algo": config["algo"],
        "env_id": config["env_id"],
        "train_env_id": config["train_env_id"],
        "adapter": config["adapter"],
        "n_bins": config["n_bins"],
        "env_kwargs": config["env_kwargs"],
        "seed": config["seed"],
        "num_timesteps": int(model.num_timesteps),
        "normalize": normalize_kwargs(config["hyperparams"]) is not None,
        "versions": {
            "stressbot_gym": stressbot_gym.__version__,
            "stable_baselines3": stable_baselines3.__version__,
        },
        **extra,
    }


class Trainer:
    """One training run: builds envs and model, runs ``learn`` with evaluation and checkpoints."""

    def __init__(self, config: dict[str, Any], run_dir: Path, progress: bool = True) -> None:
        self.config = config
        self.run_dir = run_dir
        self.progress = progress
        self.state: dict[str, Any] = {"resumes": 0, "train_time_s": 0.0, "best": None}
        self.safe_step = 0
        """The step count at the last rollout boundary (see ``RunCallback._on_rollout_start``)."""
        self.vecnormalize: Any = None
        self.model: Any = None
        self.venv: Any = None

    # ---------------------------------------------------------------- construction
    def _make_venv(self) -> Any:
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

        cfg = self.config
        fns: list[Callable[[], Any]] = [lambda: make_env(cfg) for _ in range(cfg["n_envs"])]
        venv = SubprocVecEnv(fns) if cfg["vec_env"] == "subproc" else DummyVecEnv(fns)
        nk = normalize_kwargs(cfg["hyperparams"])
        if nk is not None:
            if self.vecnormalize is not None:  # resumed: keep the statistics learned so far
                self.vecnormalize.set_venv(venv)
                self.vecnormalize.training = True
                venv = self.vecnormalize
            else:
                venv = VecNormalize(venv, **nk)
            self.vecnormalize = venv
        return venv

    def _seed_venv(self) -> None:
        cfg = self.config
        self.venv.seed(TRAIN_SEED_BASE + 10_000 * cfg["seed"] + 100 * self.state["resumes"])

    def build_new(self) -> None:
        import torch
        from stable_baselines3.common.utils import set_random_seed

        from agents.sb3_policy import algo_class

        cfg = self.config
        torch.set_num_threads(cfg["threads"])
        set_random_seed(cfg["seed"])
        self.venv = self._make_venv()
        hp = cfg["hyperparams"]
        kwargs = build_model_kwargs(cfg["algo"], hp, int(np.prod(self.venv.action_space.shape or (1,))))
        try:
            self.model = algo_class(cfg["algo"])(
                hp.get("policy", "MlpPolicy"),
                self.venv,
                seed=cfg["seed"],
                device=cfg["device"],
                verbose=0,
                tensorboard_log=str(self.run_dir / "tb"),
                **kwargs,
            )
        except (TypeError, ValueError, AssertionError) as e:
            raise UsageError(
                f"{cfg['algo'].upper()} rejected the hyperparameters ({cfg['hyperparams_source']}): {e}"
            ) from None
        self._seed_venv()

    def build_resumed(self, checkpoint: Path) -> None:
        import torch

        from agents.sb3_policy import load_model

        cfg = self.config
        torch.set_num_threads(cfg["threads"])
        for stale in (self.run_dir / "checkpoints").glob(".*_step_*"):  # left by a kill mid-save
            shutil.rmtree(stale, ignore_errors=True)
        with open(checkpoint / "state.json") as f:
            self.state = json.load(f)
        self.state["resumes"] = int(self.state.get("resumes", 0)) + 1
        model, _, self.vecnormalize = load_model(checkpoint / "model.zip", device=cfg["device"])
        self.venv = self._make_venv()
        model.set_env(self.venv)
        model.tensorboard_log = str(self.run_dir / "tb")
        # The saved last observation belongs to envs that no longer exist: start fresh episodes.
        model._last_obs = None
        if cfg["algo"] in OFF_POLICY and (checkpoint / "replay_buffer.pkl").is_file():
            model.load_replay_buffer(checkpoint / "replay_buffer.pkl")
        self.model = model
        best = self.run_dir / "best_model.zip"
        if best.is_file():  # an evaluation after the checkpoint still counts: its model was saved
            from agents.sb3_policy import read_metadata

            self.state["best"] = read_metadata(best).get("eval", self.state.get("best"))
        self._trim_evaluations(int(self.state["num_timesteps"]))
        self._seed_venv()

    # ---------------------------------------------------------------- saving
    def save_checkpoint(self) -> Path:
        """Write ``checkpoints/step_N`` as a whole (temporary folder + rename) and prune older ones."""
        from agents.sb3_policy import save_model

        step = int(self.model.num_timesteps)
        ckpt_root = self.run_dir / "checkpoints"
        final = ckpt_root / f"step_{step:012d}"
        tmp = ckpt_root / f".tmp_step_{step:012d}_{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        save_model(self.model, tmp / "model.zip", model_metadata(self.config, self.model), self.vecnormalize)
        if self.config["algo"] in OFF_POLICY:
            self.model.save_replay_buffer(tmp / "replay_buffer.pkl")
        state = {
            **self.state,
            "num_timesteps": step,
            "saved_at": _dt.datetime.now().isoformat(timespec="seconds"),
        }
        write_json_atomic(tmp / "state.json", state)  # last: marks the folder complete
        if final.exists():  # same step saved before (e.g. the end of a segment): replace it whole
            trash = ckpt_root / f".old_step_{step:012d}_{os.getpid()}"
            os.replace(final, trash)
            os.replace(tmp, final)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, final)
        for old_step, d in _checkpoint_dirs(self.run_dir)[:-2]:  # keep the newest two
            if old_step != step:
                shutil.rmtree(d, ignore_errors=True)
        return final

    def save_model_file(self, name: str, **extra: Any) -> Path:
        from agents.sb3_policy import save_model

        path = self.run_dir / name
        save_model(self.model, path, model_metadata(self.config, self.model, **extra), self.vecnormalize)
        return path

    def _trim_evaluations(self, step: int) -> None:
        path = self.run_dir / "evaluations.csv"
        if not path.is_file():
            return
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        kept = [r for r in rows if int(r["step"]) <= step]
        if len(kept) != len(rows):
            self._write_evaluations(kept)

    def _write_evaluations(self, rows: list[dict[str, Any]]) -> None:
        from agents.sb3_policy import atomic_write_bytes

        fields = ["step", "success_rate", "mean_reward", "mean_length", "train_time_s"]
        lines = [",".join(fields)] + [",".join(str(r[k]) for k in fields) for r in rows]
        atomic_write_bytes(self.run_dir / "evaluations.csv", ("\n".join(lines) + "\n").encode())

    def append_evaluation(self, row: dict[str, Any]) -> None:
        path = self.run_dir / "evaluations.csv"
        rows = []
        if path.is_file():
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
        self._write_evaluations([*rows, row])

    # ---------------------------------------------------------------- evaluation
    def evaluate(self, n_episodes: int) -> dict[str, float]:
        """Deterministic episodes ``EVAL_SEED_BASE + k`` on a fresh env: success rate, reward, length."""
        env = make_env(self.config)
        successes, rewards, lengths = [], [], []
        try:
            for k in range(n_episodes):
                obs, _ = env.reset(seed=EVAL_SEED_BASE + k)
                done, total, steps, info, terminated = False, 0.0, 0, {}, False
                while not done:
                    o = obs if self.vecnormalize is None else self.vecnormalize.normalize_obs(obs[None])[0]
                    action, _ = self.model.predict(o, deterministic=True)
                    obs, reward, terminated, truncated, info = env.step(action)
                    total += float(reward)
                    steps += 1
                    done = terminated or truncated
                successes.append(bool(terminated and info.get("is_success", False)))
                rewards.append(total)
                lengths.append(steps)
        finally:
            env.close()
        return {
            "success_rate": float(np.mean(successes)) if successes else float("nan"),
            "mean_reward": float(np.mean(rewards)) if rewards else float("nan"),
            "mean_length": float(np.mean(lengths)) if lengths else float("nan"),
        }

    # ---------------------------------------------------------------- the run
    def learn(self) -> dict[str, Any]:
        from stable_baselines3.common.callbacks import BaseCallback

        cfg = self.config
        trainer = self
        start_step = int(self.model.num_timesteps)
        remaining = cfg["total_steps"] - start_step
        t_start = time.perf_counter()
        time_before = float(self.state.get("train_time_s", 0.0))

        def elapsed() -> float:
            return time_before + time.perf_counter() - t_start

        class RunCallback(BaseCallback):
            def _on_training_start(self) -> None:
                self.next_eval = (start_step // cfg["eval_freq"] + 1) * cfg["eval_freq"]
                self.next_ckpt = (start_step // cfg["checkpoint_freq"] + 1) * cfg["checkpoint_freq"]
                self.pbar = None
                if trainer.progress:
                    from tqdm import tqdm

                    self.pbar = tqdm(
                        total=cfg["total_steps"], initial=start_step, unit="step", dynamic_ncols=True,
                        desc=f"{cfg['algo']} {cfg['env_id']}",
                    )  # fmt: skip

            def _on_step(self) -> bool:
                if self.pbar is not None:
                    self.pbar.update(self.model.num_timesteps - self.pbar.n)
                return True

            def _on_rollout_start(self) -> None:
                # Between rollouts every collected step has been stored (replay buffer) or
                # trained on (rollout buffer): the only moment a snapshot loses nothing.
                n = self.model.num_timesteps
                trainer.safe_step = n
                if n >= self.next_eval and cfg["eval_episodes"] > 0:
                    self.next_eval = (n // cfg["eval_freq"] + 1) * cfg["eval_freq"]
                    trainer.periodic_eval(self.logger, elapsed(), self.pbar)
                if n >= self.next_ckpt:
                    self.next_ckpt = (n // cfg["checkpoint_freq"] + 1) * cfg["checkpoint_freq"]
                    trainer.state["train_time_s"] = elapsed()
                    trainer.save_checkpoint()

            def _on_training_end(self) -> None:
                if self.pbar is not None:
                    self.pbar.close()

        interrupted = False
        previous = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
        try:
            if remaining > 0:
                self.model.learn(
                    total_timesteps=remaining,
                    callback=RunCallback(),
                    reset_num_timesteps=False,
                    tb_log_name=cfg["algo"].upper(),
                    progress_bar=False,
                )
        except KeyboardInterrupt:
            interrupted = True
            if cfg["algo"] not in OFF_POLICY:
                # The interrupted rollout is discarded, so its steps do not count as done.
                self.model.num_timesteps = max(self.safe_step, start_step)
        finally:
            signal.signal(signal.SIGTERM, previous)
        if not interrupted and cfg["eval_episodes"] > 0:
            if self.state.get("last_eval_step") != int(self.model.num_timesteps):
                self.periodic_eval(None, elapsed(), None)
        self.state["train_time_s"] = elapsed()
        ckpt = self.save_checkpoint()
        with contextlib.suppress(Exception):  # subprocess envs may already be gone after Ctrl-C
            self.venv.close()
        if interrupted:
            return {
                "interrupted": True,
                "checkpoint": str(ckpt),
                "num_timesteps": int(self.model.num_timesteps),
            }
        final = self.save_model_file("model.zip", eval=self.state.get("last_eval"))
        return {
            "interrupted": False,
            "model": str(final),
            "best_model": str(self.run_dir / "best_model.zip"),
            "num_timesteps": int(self.model.num_timesteps),
            "train_time_s": self.state["train_time_s"],
            "best": self.state.get("best"),
            "last_eval": self.state.get("last_eval"),
        }

    def periodic_eval(self, logger: Any, train_time: float, pbar: Any) -> None:
        cfg = self.config
        n = int(self.model.num_timesteps)
        result = self.evaluate(cfg["eval_episodes"])
        row = {"step": n, **{k: round(v, 6) for k, v in result.items()}, "train_time_s": round(train_time, 2)}
        self.append_evaluation(row)
        if logger is not None:
            for key, value in result.items():
                logger.record(f"eval/{key}", value)
        best = self.state.get("best")
        score = (result["success_rate"], result["mean_reward"])
        improved = best is None or score > (best["success_rate"], best["mean_reward"])
        if improved:
            self.state["best"] = {**result, "step": n}
            self.save_model_file("best_model.zip", eval=self.state["best"])
        self.state["last_eval"] = {**result, "step": n}
        self.state["last_eval_step"] = n
        msg = (
            f"[eval] step {n:>9,}  success {result['success_rate']:6.1%}  "
            f"reward {result['mean_reward']:8.2f}  length {result['mean_length']:6.1f}"
            + ("  (new best)" if improved else "")
        )
        if pbar is not None:
            pbar.write(msg)
        else:
            print(msg, flush=True)


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


# --------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Train an SB3 agent (PPO, A2C, DQN, SAC, TD3) on a StressBot env.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--algo", help=f"ppo | a2c | dqn | sac | td3 (default {DEFAULT_ALGO})")
    p.add_argument("--env", help=f"native or adapter env id (default {DEFAULT_ENV})")
    p.add_argument("--adapter", help="discrete | multidiscrete | box (default: discrete, box for SAC/TD3)")
    p.add_argument("--n-bins", type=int, help="bins of u for the discrete adapters (default 7)")
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY:VALUE", help="env options, e.g. n_robots:3")
    p.add_argument("-n", "--total-steps", type=int, help="env steps in all (default: n_timesteps of the yml)")
    p.add_argument("--n-envs", type=int, help="parallel envs (default: n_envs of the yml, else 8)")
    p.add_argument(
        "--vec-env",
        choices=("dummy", "subproc"),
        help="dummy (one process; fastest on 2 cores, see benchmarks/train_throughput.py) or subproc",
    )
    p.add_argument("--seed", type=int, help="seed of the model and the training envs (default 0)")
    p.add_argument("--conf-file", help="hyperparameter YAML (default hyperparams/<algo>.yml)")
    p.add_argument("--hyperparams", nargs="*", metavar="KEY:VALUE", help="override hyperparameters")
    p.add_argument("--out", help="run folder (default runs/train/<algo>_<adapter id>_s<seed>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    p.add_argument(
        "--resume",
        nargs="?",
        const="",
        metavar="RUN",
        help="continue the run in RUN (default: the default folder)",
    )
    p.add_argument("--eval-freq", type=int, default=50_000, help="env steps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=100, help="episodes per evaluation (0: none)")
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="env steps between checkpoints")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1 is fastest for these small nets)")
    p.add_argument("--device", default="cpu", help="torch device")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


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
)


def resume_config(args: argparse.Namespace) -> tuple[dict[str, Any], Path]:
    if args.resume:
        run_dir = Path(args.resume)
    elif args.out:
        run_dir = Path(args.out)
    else:  # plain --resume: the run that the same command line without --resume would start
        run_dir = default_run_dir(build_config(args))
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        raise UsageError(f"cannot resume: {str(run_dir)!r} is not a train.py run folder (no config.json)")
    with open(cfg_path) as f:
        config = json.load(f)
    # A plain --resume finds the folder from --algo/--env/--adapter/--seed, so those may be given.
    locating = ("algo", "env", "adapter", "seed") if not (args.resume or args.out) else ()
    given = [k for k in RESUME_FIXED if getattr(args, k) is not None and k not in locating]
    if given:
        raise UsageError(
            f"--resume reuses the run's settings; drop {', '.join('--' + k.replace('_', '-') for k in given)}"
            " (only --total-steps, --vec-env, --threads, --eval-*, --checkpoint-freq, --no-progress change)"
        )
    if latest_checkpoint(run_dir) is None:
        raise UsageError(f"cannot resume: {str(run_dir)!r} has no complete checkpoint yet; start it again")
    if args.total_steps is not None:
        config["total_steps"] = int(args.total_steps)
    if args.vec_env is not None:
        config["vec_env"] = args.vec_env
    for key in ("threads", "eval_freq", "eval_episodes", "checkpoint_freq"):
        config[key] = int(getattr(args, key))
    return config, run_dir


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 done, 2 bad input, 130 interrupted)."""
    args = build_parser().parse_args(argv)
    try:
        if args.resume is not None:
            config, run_dir = resume_config(args)
            checkpoint = latest_checkpoint(run_dir)
            assert checkpoint is not None
            trainer = Trainer(config, run_dir, progress=not args.no_progress)
            trainer.build_resumed(checkpoint)
            done = int(trainer.model.num_timesteps)
            if config["total_steps"] < done:
                raise UsageError(
                    f"--total-steps {config['total_steps']} is below the {done} steps already done"
                )
            write_json_atomic(run_dir / "config.json", config)
            print(f"resuming {run_dir} at step {done:,} of {config['total_steps']:,}", flush=True)
        else:
            config = build_config(args)
            run_dir = Path(args.out) if args.out else default_run_dir(config)
            prepare_run_dir(run_dir, args.overwrite)
            write_json_atomic(run_dir / "config.json", config)
            trainer = Trainer(config, run_dir, progress=not args.no_progress)
            try:
                trainer.build_new()
            except UsageError:
                shutil.rmtree(run_dir, ignore_errors=True)  # nothing was trained: leave nothing behind
                raise
            print(
                f"training {config['algo'].upper()} on {config['train_env_id']} "
                f"for {config['total_steps']:,} steps ({config['n_envs']} {config['vec_env']} envs, "
                f"seed {config['seed']}, "
                f"hyperparameters: {config['hyperparams_source']}) -> {run_dir}",
                flush=True,
            )
    except UsageError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2
    result = trainer.learn()
    if result["interrupted"]:
        print(
            f"\ninterrupted at step {result['num_timesteps']:,}; checkpoint saved in {result['checkpoint']}\n"
            f"continue with: python train.py --resume {run_dir}",
            file=sys.stderr,
        )
        return 130
    best = result.get("best") or {}
    print(
        f"done: {result['num_timesteps']:,} steps in {result['train_time_s']:.0f} s; model {result['model']}"
        + (
            f"; best {best.get('success_rate', float('nan')):.1%} success at step {best.get('step')}"
            if best
            else ""
        ),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
