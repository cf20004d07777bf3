"""Training throughput (env steps per second, rollouts and updates included) of train.py's setup.

    .venv/bin/python benchmarks/train_throughput.py             # PPO, default rung, dummy vs subproc (~2 min)
    .venv/bin/python benchmarks/train_throughput.py --quick     # smoke run
    .venv/bin/python benchmarks/train_throughput.py --algo dqn --n-envs 2 4 8 --vec-env dummy

Each configuration builds the model exactly as ``python train.py`` would, with the same library
(:mod:`stressbot_gym.training`, importable once the package is installed: scripts/setup.sh) and the same
hyperparameter file, adapter and torch threads; it runs one warm-up rollout, then
times ``model.learn`` over ``--steps`` env steps, ``--repeats`` times; the
median is printed (the reference machine has 2 shared cores, so single runs are
noisy).  Goal (issue #5): >= 2,000 env steps/s for PPO with the default
parallel envs.  Results are also written as CSV to ``results/benchmarks/``.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import tempfile
import time
from pathlib import Path

from stressbot_gym.training.config import DEFAULT_ENV, OFF_POLICY, build_config
from stressbot_gym.training.trainer import Trainer

ROOT = Path(__file__).resolve().parent.parent


def measure(algo: str, env: str | None, n_envs: int, vec_env: str, steps: int, repeats: int) -> list[float]:
    """Env steps per second of ``repeats`` timed ``learn`` calls of ``steps`` steps each."""
    config = build_config(algo=algo, env=env, n_envs=n_envs, vec_env=vec_env, eval_episodes=0)
    rates = []
    with tempfile.TemporaryDirectory() as tmp, Trainer(config, Path(tmp), progress=False) as trainer:
        trainer.build_new()
        model = trainer.model
        warm = getattr(model, "n_steps", 1) * n_envs
        if algo in OFF_POLICY:
            warm = int(config.hyperparams.get("learning_starts", 100)) + 1000
        model.learn(warm, reset_num_timesteps=False)
        for _ in range(repeats):
            t0 = time.perf_counter()
            model.learn(steps, reset_num_timesteps=False)
            rates.append(steps / (time.perf_counter() - t0))
    return rates


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", default="ppo")
    p.add_argument("--env", default=None, help=f"env id (default: train.py's, {DEFAULT_ENV})")
    p.add_argument("--n-envs", type=int, nargs="+", default=[8])
    p.add_argument("--vec-env", nargs="+", default=["dummy", "subproc"], choices=["dummy", "subproc"])
    p.add_argument("--steps", type=int, default=50_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="4,096 steps, 1 repeat")
    args = p.parse_args()
    if args.quick:
        args.steps, args.repeats = 4096, 1
    rows = []
    print(f"{'algo':5} {'env':32} {'n_envs':>6} {'vec_env':8} {'median steps/s':>15} {'runs':>30}")
    for n_envs in args.n_envs:
        for vec in args.vec_env:
            rates = measure(args.algo, args.env, n_envs, vec, args.steps, args.repeats)
            med = statistics.median(rates)
            env = args.env or DEFAULT_ENV
            runs = " ".join(f"{r:,.0f}" for r in rates)
            print(f"{args.algo:5} {env:32} {n_envs:>6} {vec:8} {med:>15,.0f} {runs:>30}", flush=True)
            rows.append(
                {"algo": args.algo, "env": env, "n_envs": n_envs, "vec_env": vec, "median": round(med)}
            )
    out = ROOT / "results" / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f"train_throughput_{args.algo}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
