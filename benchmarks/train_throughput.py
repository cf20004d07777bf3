"""Training throughput (env steps per second, rollouts and updates included) of train.py's setup.

    .venv/bin/python -m benchmarks.train_throughput            # PPO, default rung: batched vs dummy
    .venv/bin/python -m benchmarks.train_throughput --n-envs 8 --vec-env batched dummy subproc
    .venv/bin/python -m benchmarks.train_throughput --quick     # smoke run
    .venv/bin/python -m benchmarks.train_throughput --algo dqn --vec-env batched dummy --steps 20000
    .venv/bin/python -m benchmarks.train_throughput --hyperparams n_envs:8 n_steps:256 batch_size:256

Each configuration builds the model exactly as ``python train.py`` would (the same library,
:mod:`stressbot_gym.training`, the same hyperparameter file, adapter and torch threads; ``--n-envs`` and
``--hyperparams`` as in train.py), so the vector-env kinds differ in nothing but the envs: the same
hyperparameters, in the same run. Each one runs one warm-up ``learn`` (a rollout, or the off-policy
``learning_starts`` plus 1,000 steps; it also loads the batched env's compiled kernels), then times
``model.learn`` over ``--steps`` env steps, ``--repeats`` times; the median is printed, with its ratio
to ``dummy`` (the reference machine has 2 shared cores, so single runs are noisy). Goal (issue #11):
PPO with the default configuration >= 30,000 env steps/s batched, and >= 2.5x dummy. Results are also
written as CSV to ``results/benchmarks/``.

The RL option stack (issue 12: egocentric observation, collision-aware clip, action mask), side by side
in one run: the batched option env (:mod:`stressbot_gym.options.vector` through ``make_sb3_vec_env``)
against ``N`` wrapped single envs in a ``DummyVecEnv`` (``make_vec_env`` of ``gym.make(option id)``, as
``benchmarks.rl_ablation`` trains), first env steps alone (each step asks for the masks, as
``MaskablePPO``'s rollout does, and takes a random allowed action), then sb3-contrib ``MaskablePPO``
training with rl_ablation's settings (``torch.set_num_threads(1)``); the two kinds alternate within
every repeat::

    .venv/bin/python -m benchmarks.train_throughput --option-stack           # ThreeRobots, N = 8
    .venv/bin/python -m benchmarks.train_throughput --option-stack --option-n-envs 8 64 \
        --env StressBot-Random5Easy-v0
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks import harness
from benchmarks.harness import Column
from stressbot_gym.training.config import DEFAULT_ENV, OFF_POLICY, VEC_ENVS, build_config
from stressbot_gym.training.trainer import Trainer


def measure(
    algo: str,
    env: str | None,
    n_envs: int | None,
    vec_env: str,
    steps: int,
    repeats: int,
    hyperparams: Sequence[str] | None = None,
) -> tuple[int, list[float]]:
    """``(n_envs, env steps per second of repeats timed learn calls of steps steps each)``."""
    config = build_config(
        algo=algo, env=env, n_envs=n_envs, vec_env=vec_env, hyperparams=hyperparams, eval_episodes=0
    )
    rates = []
    with tempfile.TemporaryDirectory() as tmp, Trainer(config, Path(tmp), progress=False) as trainer:
        trainer.build_new()
        model = trainer.model
        warm = getattr(model, "n_steps", 1) * config.n_envs
        if algo in OFF_POLICY:
            warm = int(config.hyperparams.get("learning_starts", 100)) + 1000
        model.learn(warm, reset_num_timesteps=False)
        for _ in range(repeats):
            t0 = time.perf_counter()
            model.learn(steps, reset_num_timesteps=False)
            rates.append(steps / (time.perf_counter() - t0))
    return config.n_envs, rates


def _option_venv(kind: str, env_id: str, n_envs: int, seed: int) -> Any:
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from stressbot_gym.integrations.sb3 import make_sb3_vec_env

    if kind == "dummy":
        return make_vec_env(lambda: gym.make(env_id), n_envs=n_envs, seed=seed)
    venv = VecMonitor(make_sb3_vec_env(env_id, n_envs))
    venv.seed(seed)
    return venv


def option_env_rate(kind: str, env_id: str, n_envs: int, steps: int, seed: int = 0) -> float:
    """Env steps per second of ``steps`` masked random steps of every sub-env (masks included)."""
    import numpy as np
    from sb3_contrib.common.maskable.utils import get_action_masks

    venv = _option_venv(kind, env_id, n_envs, seed)
    venv.reset()
    u = np.random.default_rng(seed).random((steps, n_envs))
    t0 = time.perf_counter()
    for k in range(steps):
        masks = get_action_masks(venv)
        # a uniform choice among the allowed actions of each sub-env
        cum = masks.cumsum(axis=1)
        pick = (u[k] * cum[:, -1]).astype(np.int64)
        venv.step((cum <= pick[:, None]).sum(axis=1))
    rate = steps * n_envs / (time.perf_counter() - t0)
    venv.close()
    return rate


def option_train_rate(kind: str, env_id: str, n_envs: int, steps: int, seed: int = 0) -> float:
    """Env steps per second of ``MaskablePPO.learn`` (rl_ablation's settings) after one warm-up rollout."""
    import torch

    from benchmarks.rl_ablation import build_model

    torch.set_num_threads(1)
    venv = _option_venv(kind, env_id, n_envs, seed)
    model = build_model("maskppo", venv, seed)
    model.learn(model.n_steps * n_envs, reset_num_timesteps=False)
    done = model.num_timesteps
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)  # whole rollouts: may run past steps
    rate = (model.num_timesteps - done) / (time.perf_counter() - t0)
    venv.close()
    return rate


def option_stack(env: str, n_envs: Sequence[int], env_steps: int, train_steps: int, repeats: int) -> None:
    """The option-stack table (see the module docstring); also written to results/benchmarks/."""
    import os

    from stressbot_gym.options.vector import is_rl_id
    from stressbot_gym.registration import rl_option_id

    env_id = env if is_rl_id(env) else rl_option_id(env, "EgoSafe")
    load0 = os.getloadavg()
    print(f"option stack {env_id}: {repeats} repeats, kinds alternating; load {load0[0]:.2f} {load0[1]:.2f}")
    table = harness.Columns(
        Column("measure", 10, align="<"),
        Column("n_envs", 6),
        Column("dummy steps/s", 14, ",.0f"),
        Column("batched steps/s", 16, ",.0f"),
        Column("ratio", 6, ".2f"),
        Column("runs", 0, align="<", gap="   "),
    )
    table.print_header()
    rows = []
    for n in n_envs:
        for what, fn, steps in (
            ("env", option_env_rate, env_steps),
            ("maskppo", option_train_rate, train_steps),
        ):
            if what == "env":  # warm-up: the batched kernels compile (or load from numba's cache)
                fn("batched", env_id, n, max(steps // n // 20, 1))
            count = steps if what == "maskppo" else steps // n
            rates = harness.alternate(
                {kind: lambda _r, kind=kind: fn(kind, env_id, n, count) for kind in ("dummy", "batched")},  # noqa: B023
                repeats,
            )
            d, b = harness.median(rates["dummy"]), harness.median(rates["batched"])
            runs = " | ".join(" ".join(f"{r:,.0f}" for r in rates[k]) for k in ("dummy", "batched"))
            table.print_row(what, n, d, b, b / d, runs)
            rows.append({"env": env_id, "measure": what, "n_envs": n, "dummy": round(d), "batched": round(b)})
    load1 = os.getloadavg()
    print(f"load at the end {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    harness.write_csv(harness.RESULTS / "train_throughput_option_stack.csv", rows)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    p = harness.parser(__doc__, repeats=3, quick="16,384 steps, 1 repeat")
    p.add_argument("--algo", default="ppo")
    p.add_argument("--env", default=None, help=f"env id (default: train.py's, {DEFAULT_ENV})")
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: the yml's n_envs)")
    p.add_argument(
        "--vec-env",
        nargs="+",
        default=["batched", "dummy"],
        choices=VEC_ENVS,
        help="kinds to compare (subproc starts one process per env: with PPO's 256, add --n-envs 8)",
    )
    p.add_argument("--hyperparams", nargs="*", metavar="KEY:VALUE", help="override, as in train.py")
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="timed env steps (default 200,000; 20,480 with --option-stack)",
    )
    p.add_argument(
        "--option-stack",
        action="store_true",
        help="the RL option stack (EgoSafe ids): batched vs DummyVecEnv, env steps and MaskablePPO",
    )
    p.add_argument(
        "--option-n-envs", type=int, nargs="+", default=[8], help="n_envs of --option-stack (default 8)"
    )
    p.add_argument(
        "--env-steps", type=int, default=40_000, help="--option-stack: env steps per env-rate repeat"
    )
    args = p.parse_args(argv)
    given_steps = args.steps
    if args.steps is None:
        args.steps = 200_000
    if args.quick:
        args.steps, args.repeats = 16_384, 1
    if args.option_stack:
        steps = args.steps if given_steps is not None else 20_480
        env_steps = 4_096 if args.quick else args.env_steps
        env = args.env or "StressBot-ThreeRobots-v0"
        option_stack(env, args.option_n_envs, env_steps, steps, args.repeats)
        return 0
    env = args.env or DEFAULT_ENV
    print(f"{args.algo} on {env}, {args.steps:,} steps x {args.repeats} per row (median of the repeats)")
    table = harness.Columns(
        Column("vec_env", 8, align="<"),
        Column("n_envs", 6),
        Column("median steps/s", 15, ",.0f"),
        Column("x dummy", 8),
        Column("runs", 0, align="<", gap="   "),
    )
    table.print_header()
    medians: dict[str, float] = {}
    rows = []
    # dummy first, so that every later row can print its ratio to it
    for vec in sorted(args.vec_env, key=lambda v: v != "dummy"):
        n_envs, rates = measure(
            args.algo, args.env, args.n_envs, vec, args.steps, args.repeats, args.hyperparams
        )
        medians[vec] = med = harness.median(rates)
        rows.append({"algo": args.algo, "env": env, "n_envs": n_envs, "vec_env": vec, "median": round(med)})
        ratio = f"{med / medians['dummy']:.2f}" if "dummy" in medians else "-"
        table.print_row(vec, n_envs, med, ratio, " ".join(f"{r:,.0f}" for r in rates))
    if "dummy" in medians and "batched" in medians:
        print(harness.ratio_line("batched / dummy", medians["batched"] / medians["dummy"], ".2f", "x"))
    harness.write_csv(harness.RESULTS / f"train_throughput_{args.algo}.csv", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
