"""Train a stable-baselines3 agent on a StressBot env (argument parsing over :mod:`stressbot_gym.training`).

Installed (``pip install .``), the same tool is ``stressbot-train``, with the same arguments; from a
checkout it is ``python train.py``::

    python train.py                                   # PPO on the default rung, saved under runs/train/
    python train.py --algo sac --env StressBot-OneRobot-v0 -n 200000
    python train.py --algo dqn --env StressBot-TwoRobots-v0 --hyperparams learning_rate:1e-3 batch_size:128
    python train.py --env StressBot-v0 --env-kwargs n_robots:2 goal_tolerance:0.5 arena_size:[10,10]
    python train.py --resume runs/train/ppo_StressBot-TwoRobots-Discrete-v0_s0     # continue a run
    python train.py --vec-env dummy                   # SB3's DummyVecEnv of single envs (same results)
    python train.py --seeds 0 1 2 [--backend ray]     # a run per seed + held-out statistics over seeds
    python train.py --env StressBot-Random5Easy-Discrete-v0 --pretrain ncca --pretrain-episodes 200
    python train.py --env StressBot-ObstaclesEasy-Discrete-v0 --curriculum StressBot-Random5Easy-Discrete-v0 \
        --curriculum-steps 500000 -n 500000            # rung by rung, each from the last one's policy

Algorithms ``ppo``, ``a2c``, ``dqn``, ``sac``, ``td3``, trained through an action adapter
(:mod:`stressbot_gym.envs.adapters`; ``discrete`` for PPO/A2C/DQN, ``box`` for SAC/TD3 by default), and
``maskable_ppo`` (sb3-contrib's ``MaskablePPO``, extra ``contrib``), trained on an RL option id
(``StressBot-X-EgoSafe-v0``; a native id stands for it) with its collision-free action masks::

    python train.py --algo maskable_ppo --env StressBot-ThreeRobots-EgoSafe-v0

The training envs are one batched :class:`~stressbot_gym.envs.vector.StressBotVectorEnv` behind SB3's
``VecEnv`` interface (``--vec-env batched``, the default; bit-equal to ``dummy``'s single envs, so a run
trains the same model either way). Hyperparameters come from ``stressbot_gym/hyperparams/<algo>.yml``
(rl-zoo3's layout, read as data; see :mod:`stressbot_gym.training.hyperparams`), overridden by
``--hyperparams key:value``. The run folder and what it holds: :mod:`stressbot_gym.training.runs`.
``--pretrain ncca`` clones NC-CA demonstrations into the policy before RL
(:mod:`stressbot_gym.training.imitation`, demonstrations cached in ``runs/demos``); ``--curriculum ID ...``
trains those rungs first, each run in ``<run>.rung<k>`` and continued from the previous rung's policy
(:mod:`stressbot_gym.training.curriculum`; the same command again reuses finished rungs and resumes an
interrupted one). Ctrl-C / SIGTERM saves a checkpoint and exits with status 130; ``--resume RUN``
continues from it. Bad input is one line on stderr, exit status 2, and nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from stressbot_gym.training import multiseed
from stressbot_gym.training.config import (
    DEFAULT_ALGO,
    DEFAULT_CHECKPOINT_FREQ,
    DEFAULT_DEVICE,
    DEFAULT_ENV,
    DEFAULT_EVAL_EPISODES,
    DEFAULT_EVAL_FREQ,
    DEFAULT_THREADS,
    DEFAULT_VEC_ENV,
    RESUME_CHANGEABLE,
    RESUME_FIXED,
    VEC_ENVS,
    build_config,
)
from stressbot_gym.training.runs import default_run_dir
from stressbot_gym.training.trainer import Trainer, dry_run, resume_run, start_run
from stressbot_gym.usage import ArgumentParser, UsageError, report_usage_error

PROG = "train.py"
"""The name errors and help give when run as ``python train.py``; ``stressbot-train`` gives its own."""
CONFIG_OPTIONS = (*RESUME_FIXED, *RESUME_CHANGEABLE)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's defaults in the help, but not ``None`` / ``False`` (the help text says those)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The command line of train.py (see the module docstring)."""
    p = ArgumentParser(
        prog=prog,
        description="Train an SB3 agent (PPO, A2C, DQN, SAC, TD3, MaskablePPO) on a StressBot env.",
        formatter_class=HelpFormatter,
    )
    p.add_argument("--algo", help=f"ppo | a2c | dqn | sac | td3 | maskable_ppo (default {DEFAULT_ALGO})")
    p.add_argument("--env", help=f"native, adapter or RL option (-EgoSafe-) env id (default {DEFAULT_ENV})")
    p.add_argument("--adapter", help="discrete | multidiscrete | box (default: discrete, box for SAC/TD3)")
    p.add_argument("--n-bins", type=int, help="bins of u for the discrete adapters (default 7)")
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY:VALUE", help="env options, e.g. n_robots:3")
    p.add_argument("-n", "--total-steps", type=int, help="env steps in all (default: n_timesteps of the yml)")
    p.add_argument("--n-envs", type=int, help="parallel envs (default: n_envs of the yml, else 8)")
    p.add_argument(
        "--vec-env",
        choices=VEC_ENVS,
        help=f"{' | '.join(VEC_ENVS)} (default {DEFAULT_VEC_ENV}: one StressBotVectorEnv, bit-equal to "
        "dummy's single envs and several times faster; see benchmarks/train_throughput.py)",
    )
    p.add_argument("--seed", type=int, help="seed of the model and the training envs (default 0)")
    p.add_argument("--conf-file", help="hyperparameter YAML (default stressbot_gym/hyperparams/<algo>.yml)")
    p.add_argument("--hyperparams", nargs="*", metavar="KEY:VALUE", help="override hyperparameters")
    p.add_argument("--out", help="run folder (default runs/train/<algo>_<adapter id>_s<seed>)")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a run folder train.py made (refused for any other folder, or one holding other files)",
    )
    p.add_argument(
        "--resume",
        nargs="?",
        const="",
        metavar="RUN",
        help="continue the run in RUN (default: the default folder)",
    )
    # No argparse defaults for what --resume may change: None means "not given", so a resume keeps the
    # run's saved value; build_config applies these defaults to a new run.
    p.add_argument(
        "--eval-freq", type=int, help=f"env steps between evaluations (default {DEFAULT_EVAL_FREQ})"
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        help=f"episodes per evaluation, 0: none (default {DEFAULT_EVAL_EPISODES})",
    )
    p.add_argument(
        "--checkpoint-freq",
        type=int,
        help=f"env steps between checkpoints (default {DEFAULT_CHECKPOINT_FREQ})",
    )
    p.add_argument(
        "--threads", type=int, help=f"torch threads (default {DEFAULT_THREADS}: fastest for these small nets)"
    )
    p.add_argument(
        "--device", help=f"torch device: cpu, cuda, cuda:N, mps or auto (default {DEFAULT_DEVICE})"
    )
    p.add_argument("--pretrain", metavar="EXPERT", help="behaviour cloning from EXPERT (ncca) before RL")
    p.add_argument("--pretrain-episodes", type=int, help="expert demonstration episodes (default 200)")
    p.add_argument("--pretrain-epochs", type=int, help="behaviour cloning epochs (default 20)")
    p.add_argument(
        "--pretrain-execute",
        choices=("expert", "label"),
        help="demos execute the expert's own input (default) or its projection on the bins",
    )
    p.add_argument("--dagger-rounds", type=int, help="DAgger rounds after cloning (default 0)")
    p.add_argument(
        "--curriculum",
        nargs="+",
        metavar="ID",
        help="rungs trained before --env, each continuing from the previous rung's policy",
    )
    p.add_argument("--curriculum-steps", type=int, help="env steps per earlier rung (default: its yml's)")
    p.add_argument("--dry-run", action="store_true", help="check everything, build the model, write nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    multiseed.add_arguments(p)
    return p


def open_trainer(args: argparse.Namespace) -> Trainer | None:
    """The trainer of a new or resumed run, everything checked and the folder locked (None: dry run)."""
    if args.resume is None:
        config = build_config(**{k: getattr(args, k) for k in CONFIG_OPTIONS})
        run_dir = Path(args.out) if args.out else default_run_dir(config)
        if args.dry_run:
            dry_run(config, run_dir)
            print(f"dry run, nothing written: {config.summary()} -> {run_dir}\n{config.to_dict()}")
            return None
        trainer = start_run(config, run_dir, overwrite=args.overwrite, progress=not args.no_progress)
        print(f"training {config.summary()} -> {run_dir}", flush=True)
        return trainer
    # A plain --resume finds the folder from --algo/--env/--adapter/--seed, so those may be given.
    locating = ("algo", "env", "adapter", "seed") if not (args.resume or args.out) else ()
    dropped = [
        "--" + k.replace("_", "-") for k in RESUME_FIXED if getattr(args, k) is not None and k not in locating
    ]
    dropped += [flag for flag, on in (("--overwrite", args.overwrite), ("--dry-run", args.dry_run)) if on]
    if dropped:
        raise UsageError(
            f"--resume reuses the run's settings; drop {', '.join(dropped)}"
            " (only --total-steps, --vec-env, --threads, --device, --eval-*, --checkpoint-freq, --no-progress"
            " change)"
        )
    if args.resume or args.out:
        run_dir = Path(args.resume or args.out)
    else:  # plain --resume: the run that the same command line without --resume would start
        run_dir = default_run_dir(build_config(**{k: getattr(args, k) for k in locating}))
    changes = {k: getattr(args, k) for k in RESUME_CHANGEABLE}
    trainer = resume_run(run_dir, not args.no_progress, **changes)
    done, total = int(trainer.model.num_timesteps), trainer.config.total_steps
    print(f"resuming {run_dir} at step {done:,} of {total:,}", flush=True)
    return trainer


def expert_factory(name: str) -> Any:
    """``(env, seed) -> policy`` for ``--pretrain NAME`` (the library takes the expert from the caller)."""
    from stressbot_gym.agents.registry import make_policy

    # check_values=False: the learner's observation may be egocentric; the expert reads the exact state.
    return lambda env, seed: make_policy(name, env, seed=seed, check_values=False)


def run_one(args: argparse.Namespace) -> tuple[dict[str, Any], str] | None:
    """One run, new (cloned first with ``--pretrain``) or resumed: ``(result, how to resume)``."""
    trainer = open_trainer(args)
    if trainer is None:
        return None
    with trainer:
        if trainer.config.pretrain and args.resume is None:
            from stressbot_gym.training.imitation import pretrain_trainer

            report = pretrain_trainer(
                trainer, expert_factory(trainer.config.pretrain["expert"]), progress=not args.no_progress
            )
            print(f"pretrained: {report['bc']} on {report['cloned_steps']:,} expert steps", flush=True)
        result = trainer.learn()
    return result, f"python train.py --resume {trainer.run_dir}"


def run_curriculum(args: argparse.Namespace) -> tuple[dict[str, Any], str] | None:
    """``--curriculum``: every rung checked first, then trained in order (None: dry run)."""
    from stressbot_gym.training import curriculum

    if args.resume is not None or args.pretrain is not None:
        raise UsageError("--curriculum takes neither --resume (run it again instead) nor --pretrain")
    options = {k: getattr(args, k) for k in CONFIG_OPTIONS}
    rungs = [
        build_config(**{**options, "env": rung, "total_steps": args.curriculum_steps})
        for rung in args.curriculum
    ]
    configs = [*rungs, build_config(**options)]
    final_dir = Path(args.out) if args.out else default_run_dir(configs[-1])
    curriculum.check_rungs(configs)
    if args.dry_run:
        for cfg, run_dir in zip(configs, curriculum.rung_dirs(final_dir, configs), strict=True):
            print(f"dry run, nothing written: {cfg.summary()} -> {run_dir}")
        return None
    result = curriculum.run_curriculum(
        configs, final_dir, overwrite=args.overwrite, progress=not args.no_progress
    )
    return result, "the same command again"


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Run the CLI; returns the exit status (0 done, 2 bad input, 130 interrupted)."""
    try:
        args = build_parser(prog).parse_args(argv)
    except SystemExit as e:  # --help (0) or a one-line argparse error (2)
        return int(e.code or 0)
    try:
        if args.seeds is not None:
            if args.curriculum or args.pretrain:
                raise UsageError(
                    "--seeds does not combine with --curriculum or --pretrain yet; run one seed at a time "
                    "(--seed S)"
                )
            from stressbot_gym.agents.registry import REGISTRY

            return multiseed.main(args, CONFIG_OPTIONS, REGISTRY)
        multiseed.check_without_seeds(args)
        outcome = run_curriculum(args) if args.curriculum else run_one(args)
    except UsageError as e:
        return report_usage_error(prog, e)
    if outcome is None:
        return 0
    result, resume_hint = outcome
    if result["interrupted"]:
        print(
            f"\ninterrupted at step {result['num_timesteps']:,}; checkpoint saved in {result['checkpoint']}\n"
            f"continue with: {resume_hint}",
            file=sys.stderr,
        )
        return 130
    best = result.get("best") or {}
    best_msg = f"; best {best.get('success_rate', float('nan')):.1%} success at step {best.get('step')}"
    print(
        f"done: {result['num_timesteps']:,} steps in {result['train_time_s']:.0f} s; model {result['model']}"
        + (best_msg if best else ""),
        flush=True,
    )
    return 0


def console_main() -> None:
    """The ``stressbot-train`` console script (``pip install`` puts it on PATH)."""
    sys.exit(main(prog="stressbot-train"))


if __name__ == "__main__":
    sys.exit(main())
