"""A curriculum over the ladder: train on rung k, continue from its model's policy on rung k + 1.

A policy network moves from one rung to the next only if both rungs have the same observation and
action spaces (an MLP's input and output sizes).  The rungs ThreeRobots (3 robots), Random5Easy and
ObstaclesEasy (5 robots) all have 3 groups, so the ``Discrete`` adapter (``3 n_bins`` actions) is the
same and only the swarm size differs: the egocentric observation's ``pad_robots`` option
(:class:`stressbot_gym.options.wrappers.EgocentricObservation`,
:func:`stressbot_gym.options.features.pad_robots`)
pads every rung to one size with a presence bit, which makes them transferable.

:func:`check_transferable` refuses, with one message naming the rungs and the spaces, a pair that is
not; :func:`transfer_policy` copies the policy's tensors (actor, critic, shared layers) into a fresh
model of the next rung; its optimiser, rollout buffer and step count start afresh.  ``train.py
--curriculum`` and ``benchmarks/rl_ablation.py``'s ``-cur`` configs are built on these two.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gymnasium import spaces

__all__ = ["check_rungs", "check_transferable", "run_curriculum", "rung_dirs", "transfer_policy"]


def _describe(space: spaces.Space) -> str:
    return f"{type(space).__name__}{tuple(space.shape or ())}" + (
        f"(n={space.n})" if isinstance(space, spaces.Discrete) else ""
    )


def check_transferable(
    src: tuple[spaces.Space, spaces.Space],
    dst: tuple[spaces.Space, spaces.Space],
    src_name: str,
    dst_name: str,
) -> None:
    """``ValueError`` unless ``(observation space, action space)`` ``src`` and ``dst`` have the same
    shapes and kinds (what a policy network trained on one needs to act on the other)."""
    (so, sa), (do, da) = src, dst
    same_obs = type(so) is type(do) and so.shape == do.shape
    same_act = (
        type(sa) is type(da) and sa.shape == da.shape and getattr(sa, "n", None) == getattr(da, "n", None)
    )
    if isinstance(sa, spaces.MultiDiscrete) and isinstance(da, spaces.MultiDiscrete):
        same_act = same_act and list(sa.nvec) == list(da.nvec)
    if not (same_obs and same_act):
        raise ValueError(
            f"cannot continue from {src_name} on {dst_name}: their spaces differ (observations "
            f"{_describe(so)} vs {_describe(do)}, actions {_describe(sa)} vs {_describe(da)}); the rungs "
            "need the same groups, and the same swarm size unless the egocentric observation pads "
            "them to one (pad_robots=N)"
        )


def transfer_policy(
    src_model: Any, dst_model: Any, src_name: str = "the last rung", dst_name: str = "this rung"
) -> None:
    """Copy ``src_model``'s policy tensors into ``dst_model`` (SB3 models; spaces checked first)."""
    check_transferable(
        (src_model.observation_space, src_model.action_space),
        (dst_model.observation_space, dst_model.action_space),
        src_name,
        dst_name,
    )
    state = src_model.policy.state_dict()
    own = dst_model.policy.state_dict()
    bad = [k for k in own if k not in state or tuple(state[k].shape) != tuple(own[k].shape)]
    if bad or set(state) != set(own):
        raise ValueError(
            f"cannot continue from {src_name} on {dst_name}: the policy networks differ "
            f"({', '.join(bad) or 'different tensors'}); use the same policy and net_arch on every rung"
        )
    dst_model.policy.load_state_dict(state)


# --------------------------------------------------------------------------- train.py's --curriculum
def rung_dirs(final_dir: Path, configs: Sequence[Any]) -> list[Path]:
    """The run folder of every rung: ``<final>.rung<k>`` for the earlier ones, ``final_dir`` last."""
    final_dir = Path(final_dir)
    return [final_dir.with_name(f"{final_dir.name}.rung{k}") for k in range(len(configs) - 1)] + [final_dir]


def check_rungs(configs: Sequence[Any]) -> None:
    """``UsageError`` unless each rung's training env can take the policy of the rung before it."""
    from stressbot_gym.training.config import make_env
    from stressbot_gym.usage import UsageError

    found = []
    for cfg in configs:
        env = make_env(cfg)
        found.append((env.observation_space, env.action_space))
        env.close()
    for k in range(1, len(configs)):
        try:
            check_transferable(found[k - 1], found[k], configs[k - 1].train_env_id, configs[k].train_env_id)
        except ValueError as e:
            raise UsageError(str(e)) from None


def _finished_model(run_dir: Path, config: Any) -> Any | None:
    """The final model of a finished run of ``config`` in ``run_dir`` (None if there is none)."""
    from stressbot_gym.model_files import load_model
    from stressbot_gym.training import runs

    if not (run_dir / "model.zip").is_file() or runs.read_config(run_dir).to_dict() != config.to_dict():
        return None
    model, _, _ = load_model(run_dir / "model.zip")  # train.py's own file in its marked folder
    return model


def run_curriculum(
    configs: Sequence[Any], final_dir: Path, overwrite: bool = False, progress: bool = True
) -> dict[str, Any]:
    """Train the rungs ``configs`` in order, each model starting from the previous rung's final policy.

    Rung ``k`` runs in :func:`rung_dirs`' folder as an ordinary train.py run (evaluations, checkpoints,
    ``config.json`` with ``init_from`` naming the previous rung's folder).  Run again with the same
    settings, a finished rung is reused (its ``model.zip``) and an interrupted one is resumed, so an
    interrupted curriculum loses nothing.  Returns the last rung's :meth:`Trainer.learn` result (with
    ``interrupted`` and ``run_dir``).
    """
    from stressbot_gym.training import runs
    from stressbot_gym.training.trainer import resume_run, start_run

    check_rungs(configs)
    dirs = rung_dirs(final_dir, configs)
    previous: Any = None
    result: dict[str, Any] = {}
    for k, (cfg, run_dir) in enumerate(zip(configs, dirs, strict=True)):
        cfg = cfg.replace(init_from=str(dirs[k - 1]) if k else "")
        done = _finished_model(run_dir, cfg) if run_dir.is_dir() else None
        if done is not None:
            print(f"[curriculum] rung {k}: {cfg.train_env_id} already trained in {run_dir}", flush=True)
            previous = done
            result = {
                "interrupted": False,
                "model": str(run_dir / "model.zip"),
                "num_timesteps": int(done.num_timesteps),
                "train_time_s": 0.0,
                "run_dir": str(run_dir),
            }
            continue
        resumable = run_dir.is_dir() and runs.latest_checkpoint(run_dir) is not None
        if resumable and runs.read_config(run_dir).to_dict() == cfg.to_dict():
            trainer = resume_run(run_dir, progress)
        else:
            trainer = start_run(cfg, run_dir, overwrite=overwrite, progress=progress)
            if previous is not None:
                transfer_policy(previous, trainer.model, configs[k - 1].train_env_id, cfg.train_env_id)
                trainer.save_checkpoint()  # a resume continues from the transferred policy
        print(f"[curriculum] rung {k}: {cfg.summary()} -> {run_dir}", flush=True)
        with trainer:
            result = trainer.learn()
        result["run_dir"] = str(run_dir)
        if result["interrupted"]:
            return result
        previous = trainer.model
    return result
