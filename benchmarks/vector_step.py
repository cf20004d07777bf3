"""Env-steps per second of the batched vector env, beside CartPoleVectorEnv and the single env.

    .venv/bin/python -m benchmarks.vector_step            # full run (a few minutes)
    .venv/bin/python -m benchmarks.vector_step --quick    # smoke run

Everything is measured in this one run, side by side, on one core: random actions are drawn up
front so that only ``step`` is timed (autoresets included); each figure is the median over
``--repeats`` repeats.  Rows:

* ``ObstaclesA`` (5 robots, 2 obstacles, ``collision="stop"``) as ``StressBotVectorEnv`` at N = 1024
  (goal >= 1,000,000 env-steps/s), gymnasium's ``CartPoleVectorEnv`` at N = 1024 (goal: ratio >= 0.08)
  and the single ``StressBotEnv`` (goal: ratio >= 40);
* N = 64 swarms of n = 254 robots (m = 8) with obstacles, the scenario of :mod:`benchmarks.env_step`
  (goal >= 20,000 env-steps/s);
* memory of N = 65,536 Random5 swarms: the state arrays' bytes and the growth of the resident set
  (goal <= 1 GiB).

``--json PATH`` also writes the figures to PATH.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

from benchmarks import harness
from benchmarks.env_step import make_env
from benchmarks.harness import Column
from stressbot_gym.envs import StressBotEnv
from stressbot_gym.envs.vector import StressBotVectorEnv
from stressbot_gym.registration import SCENARIOS


def rate_vector(envs: Any, steps: int, seed: int) -> float:
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    actions = [envs.action_space.sample() for _ in range(steps)]
    step = envs.step
    t0 = time.perf_counter()
    for a in actions:
        step(a)
    return steps * envs.num_envs / (time.perf_counter() - t0)


def rate_single(env: StressBotEnv, steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    groups = rng.integers(0, env.scenario.n_groups, steps).tolist()
    us = rng.uniform(0.0, env.scenario.u_max, (steps, 1))
    env.reset(seed=seed)
    step = env.step
    t0 = time.perf_counter()
    for g, u in zip(groups, us, strict=True):
        if step((g, u))[2]:
            env.reset()
    return steps / (time.perf_counter() - t0)


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def median_rate(fn: Any, repeats: int) -> float:
    return harness.median(fn(seed) for seed in range(repeats))


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = harness.parser(__doc__, full_doc=True, repeats=5, quick="few steps, for a smoke run")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    reps = 1 if args.quick else args.repeats
    k = 10 if args.quick else 200
    obstacles_a = dict(SCENARIOS["StressBot-ObstaclesA-v0"][0])
    limit = SCENARIOS["StressBot-ObstaclesA-v0"][1]

    batched = StressBotVectorEnv(1024, max_episode_steps=limit, **obstacles_a)
    rate_vector(batched, 5, seed=99)  # compile / warm up
    cartpole = CartPoleVectorEnv(num_envs=1024)
    single = StressBotEnv(**obstacles_a)
    rates = {
        "ObstaclesA, StressBotVectorEnv, N = 1024": median_rate(lambda s: rate_vector(batched, k, s), reps),
        "CartPoleVectorEnv, N = 1024": median_rate(lambda s: rate_vector(cartpole, 5 * k, s), reps),
        "ObstaclesA, single StressBotEnv": median_rate(lambda s: rate_single(single, 20 * k, s), reps),
    }
    big_kwargs = {
        f: getattr(make_env(254).config, f)
        for f in ("n_robots", "arena_size", "obstacles", "collision", "turning_radius")
    }
    big = StressBotVectorEnv(64, **big_kwargs)
    rate_vector(big, 2, seed=99)
    rates["n = 254 (m = 8), obstacles, StressBotVectorEnv, N = 64"] = median_rate(
        lambda s: rate_vector(big, max(k // 4, 5), s), reps
    )

    ours, cart, one = (rates[key] for key in list(rates)[:3])
    goals = {
        "ObstaclesA, StressBotVectorEnv, N = 1024": ">= 1,000,000",
        "n = 254 (m = 8), obstacles, StressBotVectorEnv, N = 64": ">= 20,000",
    }
    table = harness.Columns(
        Column("configuration", 56, align="<"), Column("env-steps/s (median)", 21, ",.0f"), Column("goal", 13)
    )
    table.print_header()
    for key, r in rates.items():
        table.print_row(key, r, goals.get(key, "-"))
    print(
        "\n"
        + harness.ratio_line(
            "ratio batched / CartPoleVectorEnv", ours / cart, ".3f", note="goal >= 0.08", width=34
        )
    )
    print(harness.ratio_line("ratio batched / single env", ours / one, ".1f", "x", "goal >= 40x", width=34))

    before = rss_bytes()
    mem = StressBotVectorEnv(65_536, **dict(SCENARIOS["StressBot-Random5-v0"][0]))
    mem.reset(seed=0)
    for _ in range(3):
        mem.step(mem.action_space.sample())
    grown = rss_bytes() - before
    arrays = mem.unwrapped.sim.nbytes
    print(
        f"\nN = 65,536 Random5: state arrays {arrays / 2**20:,.1f} MiB, resident set grew by "
        f"{grown / 2**20:,.1f} MiB (goal <= 1,024 MiB)"
    )
    if args.json is not None:
        out = {"rates": rates, "ratio_cartpole": ours / cart, "ratio_single": ours / one}
        out |= {"mem_arrays_bytes": arrays, "mem_rss_growth_bytes": grown}
        harness.write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
