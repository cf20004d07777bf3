"""Training throughput (env steps per second, rollouts and updates included) of train.py's setup.

    .venv/bin/python benchmarks/train_throughput.py            # PPO, default rung: batched vs dummy
    .venv/bin/python benchmarks/train_throughput.py --n-envs 8 --vec-env batched dummy subproc
    .venv/bin/python benchmarks/train_throughput.py --quick     # smoke run
    .venv/bin/python benchmarks/train_throughput.py --algo dqn --vec-env batched dummy --steps 20000
    .venv/bin/python benchmarks/train_throughput.py --hyperparams n_envs:8 n_steps:256 batch_size:256

Each configuration builds the model exactly as ``python train.py`` would (the same library,
:mod:`stressbot_gym.training`, the same hyperparameter file, adapter and torch threads; ``--n-envs`` and
``--hyperparams`` as in train.py), so the vector-env kinds differ in nothing but the envs: the same
hyperparameters, in the same run. Each one runs one warm-up ``learn`` (a rollout, or the off-policy
``learning_starts`` plus 1,000 steps; it also loads the batched env's compiled kernels), then times
``model.learn`` over ``--steps`` env steps, ``--repeats`` times; the median is printed, with its ratio
to ``dummy`` (the reference machine has 2 shared cores, so single runs are noisy). Goal (issue #11):
PPO with the default configuration >= 30,000 env steps/s batched, and >= 2.5x dummy. Results are also
written as CSV to ``results/benchmarks/``.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from stressbot_gym.training.config import DEFAULT_ENV, OFF_POLICY, VEC_ENVS, build_config
from stressbot_gym.training.trainer import Trainer

ROOT = Path(__file__).resolve().parent.parent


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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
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
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="16,384 steps, 1 repeat")
    args = p.parse_args()
    if args.quick:
        args.steps, args.repeats = 16_384, 1
    env = args.env or DEFAULT_ENV
    print(f"{args.algo} on {env}, {args.steps:,} steps x {args.repeats} per row (median of the repeats)")
    print(f"{'vec_env':8} {'n_envs':>6} {'median steps/s':>15} {'x dummy':>8}   runs")
    medians: dict[str, float] = {}
    rows = []
    # dummy first, so that every later row can print its ratio to it
    for vec in sorted(args.vec_env, key=lambda v: v != "dummy"):
        n_envs, rates = measure(
            args.algo, args.env, args.n_envs, vec, args.steps, args.repeats, args.hyperparams
        )
        medians[vec] = med = statistics.median(rates)
        rows.append({"algo": args.algo, "env": env, "n_envs": n_envs, "vec_env": vec, "median": round(med)})
        ratio = f"{med / medians['dummy']:.2f}" if "dummy" in medians else "-"
        runs = " ".join(f"{r:,.0f}" for r in rates)
        print(f"{vec:8} {n_envs:>6} {med:>15,.0f} {ratio:>8}   {runs}", flush=True)
    if "dummy" in medians and "batched" in medians:
        print(f"batched / dummy: {medians['batched'] / medians['dummy']:.2f}x")
    out = ROOT / "results" / "benchmarks"
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f"train_throughput_{args.algo}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
