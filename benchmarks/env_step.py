"""Steps per second of ``env.unwrapped.step`` with collisions on, and memory over 10^6 steps.

    .venv/bin/python -m benchmarks.env_step            # full run (about 3 minutes)
    .venv/bin/python -m benchmarks.env_step --ratio    # only the CartPole ratio (about 30 s)
    .venv/bin/python -m benchmarks.env_step --quick    # smoke run

First, the ratio to CartPole (issue #25, goal >= 0.2): ``StressBot-Random5-v0`` and ``CartPole-v1``
(both ``gym.make(id).unwrapped``, random actions from their own seeded action spaces, reset on
termination) are timed alternately in the same process, after a warm-up of each; the ratio of every
repeat's pair is taken and the median of those ratios printed, so machine load, which moves both
rates, largely cancels.

Random actions are drawn up front so that only the env is timed.  Each swarm
lives in a square arena at the density of the paper's 5 robots in 20 x 20, with
two circular obstacles, in ``collision="stop"`` mode.  Goal (issue #2):
>= 20,000 steps/s at n = 6 and >= 1,000 at n = 254 on the 2-core reference
machine, with flat memory.  Medians over repeats (the machines are noisy).
"""

from __future__ import annotations

import resource
import time
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

import stressbot_gym  # noqa: F401  (registers the ids)
from benchmarks import harness
from benchmarks.harness import Column
from stressbot_gym.envs import StressBotEnv


def make_env(n: int) -> StressBotEnv:
    side = float(np.sqrt(80.0 * n))
    obstacles = [(0.3 * side, 0.6 * side, 0.1 * side), (0.7 * side, 0.3 * side, 0.05 * side)]
    # turning_radius 1 keeps robots wandering rather than spinning on the spot
    return StressBotEnv(
        n_robots=n, arena_size=(side, side), obstacles=obstacles, collision="stop", turning_radius=1.0
    )


def run(env: StressBotEnv, n_steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    groups = rng.integers(0, env.scenario.n_groups, n_steps)
    us = rng.uniform(0.0, env.scenario.u_max, (n_steps, 1))
    env.reset(seed=seed)
    step = env.step
    t0 = time.perf_counter()
    for g, u in zip(groups.tolist(), us, strict=True):
        if step((g, u))[2]:
            env.reset()
    return n_steps / (time.perf_counter() - t0)


def rate_of(env: gym.Env, n_steps: int, seed: int) -> float:
    """Steps per second of ``env.step`` on ``n_steps`` actions of its seeded action space."""
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(n_steps)]
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    t0 = time.perf_counter()
    for a in actions:
        if step(a)[2]:
            reset()
    return n_steps / (time.perf_counter() - t0)


def cartpole_ratio(n_steps: int, repeats: int) -> None:
    """Print the rates of Random5 and CartPole and the median ratio of side-by-side repeats."""
    ours = gym.make("StressBot-Random5-v0").unwrapped
    cart = gym.make("CartPole-v1").unwrapped
    for env in (ours, cart):
        rate_of(env, min(n_steps, 2_000), seed=0)  # warm-up (and the kernels' first call)
    rates = harness.alternate(
        {
            "StressBot-Random5-v0": lambda s: rate_of(ours, n_steps, s),
            "CartPole-v1": lambda s: rate_of(cart, n_steps, s),
        },
        repeats,
    )
    ratios = [a / b for a, b in zip(*rates.values(), strict=True)]
    table = harness.Columns(
        Column("env.unwrapped.step", 24, align="<"),
        Column("steps/s (median)", 17, ",.0f"),
        Column("min", 9, ",.0f"),
        Column("max", 9, ",.0f"),
    )
    table.print_header()
    for name, rs in rates.items():
        table.print_row(name, harness.median(rs), min(rs), max(rs))
    note = f"median of {repeats}; {min(ratios):.3f} - {max(ratios):.3f}; goal >= 0.2"
    print(harness.ratio_line("ratio Random5 / CartPole", harness.median(ratios), ".3f", note=note) + "\n")


def rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = harness.parser(__doc__, full_doc=True, repeats=5, quick="few steps, for a smoke run")
    ap.add_argument("--ratio", action="store_true", help="only the ratio to CartPole")
    args = ap.parse_args(argv)
    cartpole_ratio(1_000 if args.quick else 20_000, 1 if args.quick else max(args.repeats, 7))
    if args.ratio:
        return 0
    sizes = (6, 30, 62, 254)
    goal = {6: 20_000, 254: 1_000}
    table = harness.Columns(
        Column("n", 5),
        Column("steps/s (median)", 17, ",.0f"),
        Column("min", 9, ",.0f"),
        Column("max", 9, ",.0f"),
        Column("goal", 8),
    )
    table.print_header()
    for n in sizes:
        env = make_env(n)
        steps = (200 if args.quick else 20_000) // max(1, n // 30)
        run(env, min(steps, 500), seed=0)  # warm-up
        rates = [run(env, steps, seed=s) for s in range(1 if args.quick else args.repeats)]
        g = goal.get(n)
        table.print_row(n, harness.median(rates), min(rates), max(rates), f">={g:,}" if g else "-")
    total = 10_000 if args.quick else 1_000_000
    env = make_env(6)
    checkpoints = {}
    chunk = total // 10
    for i in range(10):
        run(env, chunk, seed=100 + i)
        checkpoints[(i + 1) * chunk] = rss_mib()
    first, last = checkpoints[chunk], checkpoints[total]
    print(f"\nmax RSS after {chunk:,} steps: {first:.1f} MiB; after {total:,} steps: {last:.1f} MiB (n = 6)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
