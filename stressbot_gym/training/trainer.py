"""One training run: envs and model, ``learn`` with periodic evaluation, checkpoints, best model, resume.

:func:`start_run` and :func:`resume_run` are what ``train.py`` calls: they check and build everything
(envs, model, checkpoint) *before* the run folder is claimed, then hold the folder's lock for the whole
run (a second train.py on the same folder refuses). :class:`Trainer` runs ``model.learn`` with
:class:`RunCallback`, which evaluates every ``eval_freq`` steps on fixed episodes
(``reset(seed=EVAL_SEED_BASE + k)``, far from evaluate.py's test seeds), keeps the best model, and
checkpoints every ``checkpoint_freq`` steps at rollout boundaries, the only moments a snapshot loses
nothing. Ctrl-C / SIGTERM saves a checkpoint at the current step. The training envs are one batched
``StressBotVectorEnv`` behind SB3's ``VecEnv`` interface (``vec_env="batched"``, the default) or SB3's
``DummyVecEnv`` / ``SubprocVecEnv`` of single envs, seeded alike (batched and dummy are tested to train
the same model, bit for bit).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from stressbot_gym.evaluation.runner import run_episode
from stressbot_gym.io import DirLock
from stressbot_gym.training import runs
from stressbot_gym.training.config import (
    EVAL_SEED_BASE,
    OFF_POLICY,
    RESUME_CHANGEABLE,
    TRAIN_SEED_BASE,
    TrainConfig,
    env_make_kwargs,
    make_env,
    resume_changes,
)
from stressbot_gym.training.hyperparams import build_model_kwargs, normalize_kwargs
from stressbot_gym.usage import UsageError, one_line, sigterm_as_interrupt

REPLAY_BUFFER = "replay_buffer.npz"
"""An off-policy checkpoint's replay buffer, as plain arrays (see ``model_files.save_replay_buffer``)."""


def model_metadata(config: TrainConfig, model: Any, **extra: Any) -> dict[str, Any]:
    """The ``stressbot.json`` of a model file: what it was trained on and how (see ``model_files``)."""
    import stable_baselines3

    import stressbot_gym

    return {
        "algo": config.algo,
        "env_id": config.env_id,
        "train_env_id": config.train_env_id,
        "adapter": config.adapter,
        "n_bins": config.n_bins,
        "env_kwargs": config.env_kwargs,
        "seed": config.seed,
        "num_timesteps": int(model.num_timesteps),
        "normalize": normalize_kwargs(config.hyperparams) is not None,
        "versions": {
            "stressbot_gym": stressbot_gym.__version__,
            "stable_baselines3": stable_baselines3.__version__,
        },
        **extra,
    }


# --------------------------------------------------------------------------- training-time evaluation
class _NormalizedModel:
    """An SB3 model seen through its run's ``VecNormalize`` statistics, with SB3's ``predict``;
    ``masks()`` (a masked algorithm's) gives the env's current ``action_masks``."""

    def __init__(self, model: Any, vecnormalize: Any, masks: Callable[[], Any] | None = None) -> None:
        self.model, self.vecnormalize, self.masks = model, vecnormalize, masks

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Any, Any]:
        obs = (
            observation
            if self.vecnormalize is None
            else self.vecnormalize.normalize_obs(observation[None])[0]
        )
        if self.masks is not None:
            return self.model.predict(obs, state, episode_start, deterministic, action_masks=self.masks())
        return self.model.predict(obs, state, episode_start, deterministic)


def evaluate_model(model: Any, vecnormalize: Any, config: TrainConfig, n_episodes: int) -> dict[str, float]:
    """Deterministic episodes ``EVAL_SEED_BASE + k`` on a fresh env: success rate, mean reward, length.

    Played by the shared episode runner (:func:`stressbot_gym.evaluation.runner.run_episode`), so a
    training-time success is exactly what ``evaluate.py`` counts as one.
    """
    from stressbot_gym.model_files import MASKABLE_ALGOS

    env = make_env(config)
    masks = env.get_wrapper_attr("action_masks") if config.algo in MASKABLE_ALGOS else None
    policy = _NormalizedModel(model, vecnormalize, masks)
    try:
        rows = [run_episode(policy, env, EVAL_SEED_BASE + k)[0] for k in range(n_episodes)]
    finally:
        env.close()
    for row in rows:
        if row["error"]:
            raise RuntimeError(f"evaluation episode {row['seed']} failed: {row['error']}")
    if not rows:
        return {"success_rate": float("nan"), "mean_reward": float("nan"), "mean_length": float("nan")}
    return {
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "mean_reward": float(np.mean([r["return"] for r in rows])),
        "mean_length": float(np.mean([r["steps"] for r in rows])),
    }


# --------------------------------------------------------------------------- the callback
class RunCallback(BaseCallback):
    """Progress bar, periodic evaluation and checkpoints of a :class:`Trainer` during ``learn``."""

    def __init__(self, trainer: Trainer, start_step: int, elapsed: Callable[[], float]) -> None:
        super().__init__()
        self.trainer = trainer
        self.start_step = start_step
        self.elapsed = elapsed
        self.pbar: Any = None
        self.next_eval = self.next_ckpt = 0

    def _on_training_start(self) -> None:
        cfg = self.trainer.config
        self.next_eval = (self.start_step // cfg.eval_freq + 1) * cfg.eval_freq
        self.next_ckpt = (self.start_step // cfg.checkpoint_freq + 1) * cfg.checkpoint_freq
        if self.trainer.progress:
            from tqdm import tqdm

            self.pbar = tqdm(
                total=cfg.total_steps, initial=self.start_step, unit="step", dynamic_ncols=True,
                desc=f"{cfg.algo} {cfg.env_id}",
            )  # fmt: skip

    def _on_step(self) -> bool:
        if self.pbar is not None:
            self.pbar.update(self.model.num_timesteps - self.pbar.n)
        return True

    def _on_rollout_start(self) -> None:
        # Between rollouts every collected step has been stored (replay buffer) or
        # trained on (rollout buffer): the only moment a snapshot loses nothing.
        cfg, trainer = self.trainer.config, self.trainer
        n = self.model.num_timesteps
        trainer.safe_step = n
        if n >= self.next_eval and cfg.eval_episodes > 0:
            self.next_eval = (n // cfg.eval_freq + 1) * cfg.eval_freq
            trainer.periodic_eval(self.logger, self.elapsed(), self.pbar)
        if n >= self.next_ckpt:
            self.next_ckpt = (n // cfg.checkpoint_freq + 1) * cfg.checkpoint_freq
            trainer.state["train_time_s"] = self.elapsed()
            trainer.save_checkpoint()

    def _on_training_end(self) -> None:
        if self.pbar is not None:
            self.pbar.close()


# --------------------------------------------------------------------------- the trainer
class Trainer:
    """One training run: builds envs and model, runs ``learn`` with evaluation and checkpoints.

    Building (:meth:`build_new`, :meth:`build_resumed`) writes nothing; the run folder is written
    from :meth:`learn` on. Use as a context manager to release the folder lock and envs.
    """

    def __init__(self, config: TrainConfig, run_dir: Path, progress: bool = True) -> None:
        self.config = config
        self.run_dir = Path(run_dir)
        self.progress = progress
        self.state: dict[str, Any] = {"resumes": 0, "train_time_s": 0.0, "best": None}
        self.safe_step = 0
        """The step count at the last rollout boundary (see ``RunCallback._on_rollout_start``)."""
        self.vecnormalize: Any = None
        self.model: Any = None
        self.venv: Any = None
        self.lock: DirLock | None = None

    # ---------------------------------------------------------------- construction
    def _batched_venv(self) -> Any:
        """The batched training env, or None (with a notice) for an RL option id it cannot build yet."""
        import gymnasium as gym
        from stable_baselines3.common.vec_env import VecMonitor

        from stressbot_gym.integrations.sb3 import make_sb3_vec_env
        from stressbot_gym.registration import MIXTURES, RL_OPTION_IDS

        cfg = self.config
        if cfg.train_env_id in MIXTURES:  # a different scenario every episode: nothing to batch
            print(f"train.py: note: {cfg.train_env_id} draws a rung per episode, which the batched env "
                  "cannot; training on dummy envs", file=sys.stderr, flush=True)  # fmt: skip
            return None
        try:
            # One vector env, bit-equal to the single envs; VecMonitor records what Monitor does there.
            return VecMonitor(make_sb3_vec_env(cfg.train_env_id, cfg.n_envs, **env_make_kwargs(cfg)))
        except (NotImplementedError, ValueError, gym.error.Error) as e:
            if cfg.train_env_id not in RL_OPTION_IDS:  # the batched env builds every other id: a real error
                raise
            print(f"train.py: note: the batched env cannot build {cfg.train_env_id} yet ({one_line(e)}); "
                  "training on dummy envs", file=sys.stderr, flush=True)  # fmt: skip
            return None

    def _make_venv(self) -> Any:
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

        cfg = self.config
        venv = self._batched_venv() if cfg.vec_env == "batched" else None
        if venv is None:
            fns: list[Callable[[], Any]] = [lambda: make_env(cfg) for _ in range(cfg.n_envs)]
            venv = SubprocVecEnv(fns) if cfg.vec_env == "subproc" else DummyVecEnv(fns)
        nk = normalize_kwargs(cfg.hyperparams)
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
        self.venv.seed(TRAIN_SEED_BASE + 10_000 * self.config.seed + 100 * self.state["resumes"])

    def build_new(self) -> None:
        """Envs and a fresh model; an SB3 rejection of the hyperparameters is a ``UsageError``."""
        import torch
        from stable_baselines3.common.utils import set_random_seed

        from stressbot_gym.model_files import algo_class, policy_aliases

        cfg = self.config
        torch.set_num_threads(cfg.threads)
        set_random_seed(cfg.seed)
        try:
            self.venv = self._make_venv()
        except Exception as e:  # the options passed the single env's check (build_config) yet failed here
            raise UsageError(f"cannot build the {cfg.vec_env} training envs: {one_line(e)}") from None
        hp = cfg.hyperparams
        kwargs = build_model_kwargs(cfg.algo, hp, int(np.prod(self.venv.action_space.shape or (1,))))
        try:
            self.model = algo_class(cfg.algo)(
                policy_aliases(cfg.algo)[hp.get("policy", "MlpPolicy")],
                self.venv,
                seed=cfg.seed,
                device=cfg.device,
                verbose=0,
                tensorboard_log=str(self.run_dir / "tb"),
                **kwargs,
            )
        except Exception as e:  # SB3 / torch check the combination; any refusal is bad input
            self.close()
            raise UsageError(
                f"{cfg.algo.upper()} rejected the hyperparameters ({cfg.hyperparams_source}): {one_line(e)}"
            ) from None
        self._seed_venv()

    def build_resumed(self, checkpoint: Path, state: dict[str, Any]) -> None:
        """Model, optimiser, ``VecNormalize`` statistics and replay buffer from ``checkpoint``."""
        import torch

        from stressbot_gym.model_files import load_model, load_replay_buffer, read_metadata

        cfg = self.config
        torch.set_num_threads(cfg.threads)
        self.state = dict(state)
        self.state["resumes"] = int(self.state.get("resumes", 0)) + 1
        # A checkpoint of this (locked, train.py-made) run folder: written by train.py itself.
        model, _, self.vecnormalize = load_model(checkpoint / "model.zip", device=cfg.device)
        self.venv = self._make_venv()
        model.set_env(self.venv)
        model.tensorboard_log = str(self.run_dir / "tb")
        # The saved last observation belongs to envs that no longer exist: start fresh episodes.
        model._last_obs = None
        if cfg.algo in OFF_POLICY and (checkpoint / REPLAY_BUFFER).is_file():
            load_replay_buffer(model, checkpoint / REPLAY_BUFFER)
        self.model = model
        best = self.run_dir / "best_model.zip"
        if best.is_file():  # an evaluation after the checkpoint still counts: its model was saved
            self.state["best"] = read_metadata(best).get("eval", self.state.get("best"))
        runs.trim_evaluations(self.run_dir, int(self.state["num_timesteps"]))
        self._seed_venv()

    def close(self) -> None:
        """Close the envs and release the folder lock (idempotent)."""
        if self.venv is not None:
            with contextlib.suppress(Exception):  # subprocess envs may already be gone after Ctrl-C
                self.venv.close()
            self.venv = None
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    def __enter__(self) -> Trainer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- saving
    def save_checkpoint(self) -> Path:
        """Write ``checkpoints/step_N`` as a whole and prune older ones (:func:`runs.write_checkpoint`)."""
        from stressbot_gym.model_files import save_model, save_replay_buffer

        step = int(self.model.num_timesteps)

        def write_files(folder: Path) -> None:
            meta = model_metadata(self.config, self.model)
            save_model(self.model, folder / "model.zip", meta, self.vecnormalize)
            if self.config.algo in OFF_POLICY:
                save_replay_buffer(self.model, folder / REPLAY_BUFFER)

        state = {
            **self.state,
            "num_timesteps": step,
            "saved_at": _dt.datetime.now().isoformat(timespec="seconds"),
        }
        return runs.write_checkpoint(self.run_dir, step, write_files, state)

    def save_model_file(self, name: str, **extra: Any) -> Path:
        from stressbot_gym.model_files import save_model

        path = self.run_dir / name
        save_model(self.model, path, model_metadata(self.config, self.model, **extra), self.vecnormalize)
        return path

    # ---------------------------------------------------------------- the run
    def evaluate(self, n_episodes: int) -> dict[str, float]:
        """The current model on the periodic evaluation episodes (see :func:`evaluate_model`)."""
        return evaluate_model(self.model, self.vecnormalize, self.config, n_episodes)

    def learn(self) -> dict[str, Any]:
        """Train up to ``total_steps``; returns what happened (``interrupted``, paths, scores)."""
        cfg = self.config
        start_step = int(self.model.num_timesteps)
        remaining = cfg.total_steps - start_step
        t_start = time.perf_counter()
        time_before = float(self.state.get("train_time_s", 0.0))

        def elapsed() -> float:
            return time_before + time.perf_counter() - t_start

        interrupted = False
        with sigterm_as_interrupt():
            try:
                if remaining > 0:
                    self.model.learn(
                        total_timesteps=remaining,
                        callback=RunCallback(self, start_step, elapsed),
                        reset_num_timesteps=False,
                        tb_log_name=cfg.algo.upper(),
                        progress_bar=False,
                    )
            except KeyboardInterrupt:
                interrupted = True
                if cfg.algo not in OFF_POLICY:
                    # The interrupted rollout is discarded, so its steps do not count as done.
                    self.model.num_timesteps = max(self.safe_step, start_step)
        if not interrupted and cfg.eval_episodes > 0:
            if self.state.get("last_eval_step") != int(self.model.num_timesteps):
                self.periodic_eval(None, elapsed(), None)
        self.state["train_time_s"] = elapsed()
        ckpt = self.save_checkpoint()
        if self.venv is not None:
            with contextlib.suppress(Exception):  # subprocess envs may already be gone after Ctrl-C
                self.venv.close()
            self.venv = None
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
        """Evaluate, log (TensorBoard, evaluations.csv, a line), and keep the best model."""
        n = int(self.model.num_timesteps)
        result = self.evaluate(self.config.eval_episodes)
        row = {"step": n, **{k: round(v, 6) for k, v in result.items()}, "train_time_s": round(train_time, 2)}
        runs.append_evaluation(self.run_dir, row)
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


# --------------------------------------------------------------------------- starting a run
def start_run(config: TrainConfig, run_dir: Path, overwrite: bool = False, progress: bool = True) -> Trainer:
    """A built :class:`Trainer` for a new run in ``run_dir``, the folder claimed, locked and configured.

    Everything that can refuse (an unwritable folder, SB3 rejecting the hyperparameters, a folder
    that is not train.py's to overwrite, a folder in use) refuses before the first byte is written.
    """
    run_dir = Path(run_dir)
    runs.check_run_dir_writable(run_dir)
    trainer = Trainer(config, run_dir, progress=progress)
    trainer.build_new()
    try:
        trainer.lock = runs.claim_run_dir(run_dir, overwrite)
        runs.write_config(run_dir, config)
    except BaseException:
        trainer.close()
        raise
    return trainer


def dry_run(config: TrainConfig, run_dir: Path) -> None:
    """Check everything a new run in ``run_dir`` would check (the model is built), writing nothing."""
    runs.check_run_dir_writable(Path(run_dir))
    with Trainer(config, Path(run_dir), progress=False) as trainer:
        trainer.build_new()


def resume_run(run_dir: Path, progress: bool = True, **changes: Any) -> Trainer:
    """A :class:`Trainer` continuing the run in ``run_dir`` from its newest checkpoint, folder locked.

    ``changes`` are the settings a resume may change (``total_steps``, ``vec_env``, ``threads``,
    ``eval_freq``, ``eval_episodes``, ``checkpoint_freq``, ``device``; ``None`` keeps the run's). Each
    one that differs from the run's saved value is printed (``resuming with eval_episodes 10 (was 0)``)
    once the run is open.
    """
    run_dir = Path(run_dir)
    saved = runs.read_config(run_dir)
    config = resume_changes(saved, **changes)
    checkpoint = runs.latest_checkpoint(run_dir)
    if checkpoint is None:
        raise UsageError(f"cannot resume: {str(run_dir)!r} has no complete checkpoint yet; start it again")
    state = runs.read_checkpoint_state(checkpoint)
    done = state["num_timesteps"]
    if config.total_steps < done:
        raise UsageError(f"--total-steps {config.total_steps} is below the {done} steps already done")
    runs.check_run_dir_writable(run_dir)
    runs.check_resumable(run_dir)
    trainer = Trainer(config, run_dir, progress=progress)
    trainer.lock = runs.lock_run_dir(run_dir)
    try:
        latest = runs.latest_checkpoint(run_dir)  # the newest now that no other run can write one
        if latest != checkpoint:
            raise UsageError(f"{str(run_dir)!r} changed while being opened; try again")
        runs.remove_stale_checkpoints(run_dir)
        try:
            trainer.build_resumed(checkpoint, state)
        except UsageError:
            raise
        except Exception as e:  # a damaged checkpoint or evaluations.csv: say which, keep the folder
            raise UsageError(
                f"cannot resume from {str(checkpoint)!r}: {type(e).__name__}: {one_line(e)}"
            ) from None
        runs.write_config(run_dir, config)
    except BaseException:
        trainer.close()
        raise
    for key in RESUME_CHANGEABLE:  # said only now, once nothing refused: the run goes on with them
        if changes.get(key) is not None and getattr(config, key) != getattr(saved, key):
            print(f"resuming with {key} {getattr(config, key)} (was {getattr(saved, key)})", flush=True)
    return trainer
