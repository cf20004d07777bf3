"""Fill numba's on-disk cache before the test workers start (``bash scripts/test.sh`` runs it).

The kernels are compiled with ``cache=True``, so a compiled kernel is written under ``__pycache__`` and
every later process loads it in milliseconds; on a fresh checkout each kernel takes seconds to compile,
and every test worker would compile all of them itself. The kernels fall in two independent sets, so
``--part 1`` and ``--part 2`` run side by side, one per core::

    python scripts/warm_jit.py --part 1 & python scripts/warm_jit.py --part 2 & wait

Part 1: the single env's step kernel and the NC solver's kernels. Part 2: the batched vector env and the
RL options' live masks and path field. Nothing here is a test: a failure is left to the tests to report.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import stressbot_gym  # noqa: F401  (registers the ids)


def _steps(env: gym.Env | gym.vector.VectorEnv, n: int = 3) -> None:
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(n):
        env.step(env.action_space.sample())
    env.close()


def part_1() -> None:
    from stressbot_gym.planning import solve_min_effort
    from stressbot_gym.sim.groups import group_matrix

    _steps(gym.make("StressBot-Random5-v0"))
    starts = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]])
    goals = np.array([[3.0, 1.0], [3.0, 3.0], [2.0, 0.5]])
    solve_min_effort(starts, np.zeros(3), goals, group_matrix(3, 3), n_steps=8, seed=0)


def part_2() -> None:
    _steps(gym.make_vec("StressBot-Random5-v0", 2, vectorization_mode="vector_entry_point"))
    _steps(gym.make("StressBot-Random5Easy-Live8Safe-v0"))
    _steps(gym.make("StressBot-Random5Easy-PathSafe-v0"))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", type=int, choices=(1, 2), required=True)
    part = p.parse_args().part
    t0 = time.perf_counter()
    (part_1 if part == 1 else part_2)()
    print(f"[warm_jit] part {part}: {time.perf_counter() - t0:.1f} s", flush=True)


if __name__ == "__main__":
    main()
