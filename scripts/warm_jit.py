"""Fill numba's on-disk cache before the test workers start (``bash scripts/test.sh`` runs it).

The kernels are compiled with ``cache=True``, so a compiled kernel is written under ``__pycache__`` and
every later process loads it in milliseconds; on a fresh checkout each kernel takes seconds to compile,
and every test worker would compile all of them itself. The kernels fall in two independent sets, so
``--part 1`` and ``--part 2`` run side by side, one per core::

    python scripts/warm_jit.py --part 1 & python scripts/warm_jit.py --part 2 & wait

Part 1: the single env's step and reset kernels (``batched/step_kernels.py`` on ``sim/contact_kernels.py``:
every registered id and the option kinds that change the kernels' argument types) and the NC solver's
kernels (relaxed, adjoint, NC-CA's clearance term) and the RL options' one-step masks (``free_inputs``).
Part 2: the batched vector env's kernels on every id, in ``"pass"`` / ``"terminate"`` mode and with the
uncertainty options (their actuation runs in python, then the ``displace`` kernel), the deep live mask and
the path field. Nothing here is a test: a failure is left to the tests to report.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import stressbot_gym  # noqa: F401  (registers the ids)

# A circle and a polygon: the obstacle kinds that give the kernels other argument types (values do not).
SHAPES = {"n_robots": 6, "arena_size": (10.0, 10.0), "obstacles": [(5.0, 7.0, 0.6)]}
SHAPES["polygons"] = [[(1.0, 1.0), (2.2, 1.2), (1.6, 2.3)]]
CONFIGS = (
    {},
    {"detailed_info": True},
    {"collision": "pass"},
    {"collision": "terminate"},
    {"pfsm_error_rate": 0.2, "drive_noise": 0.2, "turn_noise": 0.2, "turning_radius_spread": 0.3},
)


def _steps(env: gym.Env | gym.vector.VectorEnv, n: int = 3) -> None:
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if isinstance(env, gym.Env) and (terminated or truncated):
            env.reset()
    env.close()


def _native_ids() -> list[str]:
    from stressbot_gym.registration import registered_ids

    return [i for i in registered_ids() if i != "StressBot-v0"]


def _masked(*masks: bool | str) -> None:
    from stressbot_gym.options.wrappers import make_rl_env

    for mask in masks:
        env = make_rl_env(
            "StressBot-ObstaclesEasy-v0", mask=mask, observation="egocentric", collision_aware="clip"
        )
        env.reset(seed=0)
        for _ in range(3):
            env.step(int(np.flatnonzero(env.get_wrapper_attr("action_masks")())[0]))


def part_1() -> None:
    from stressbot_gym.agents.ncca import NCCAPolicy
    from stressbot_gym.planning import solve_min_effort
    from stressbot_gym.planning.nc import NC_SCALE_OPTIONS
    from stressbot_gym.sim.groups import group_matrix

    for env_id in _native_ids():
        _steps(gym.make(env_id))
    for config in CONFIGS:
        _steps(gym.make("StressBot-v0", **SHAPES, **config))
    starts = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0]])
    goals = np.array([[3.0, 1.0], [3.0, 3.0], [2.0, 0.5]])
    for options in ({}, NC_SCALE_OPTIONS):
        solve_min_effort(starts, np.zeros(3), goals, group_matrix(3, 3), n_steps=8, seed=0, **options)
    env = gym.make("StressBot-ObstaclesA-v0")
    obs, _ = env.reset(seed=0)
    NCCAPolicy(env, seed=0).predict(obs)  # NC with the clearance term and its path gradients
    _masked(True, "live")


def part_2() -> None:
    for env_id in _native_ids():
        _steps(gym.make_vec(env_id, 2, vectorization_mode="vector_entry_point"))
    for config in CONFIGS[2:]:
        _steps(gym.make_vec("StressBot-v0", 2, vectorization_mode="vector_entry_point", **SHAPES, **config))
    _masked("steerable")
    for env_id in ("StressBot-Random5Easy-Live8Safe-v0", "StressBot-Random5Easy-PathSafe-v0"):
        _steps(gym.make(env_id))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", type=int, choices=(1, 2), required=True)
    part = p.parse_args().part
    t0 = time.perf_counter()
    (part_1 if part == 1 else part_2)()
    print(f"[warm_jit] part {part}: {time.perf_counter() - t0:.1f} s", flush=True)


if __name__ == "__main__":
    main()
