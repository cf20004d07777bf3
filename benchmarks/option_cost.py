"""What the RL options cost per step as the swarm grows: features, collision-free masks, live masks.

    python -m benchmarks.option_cost                 # n = 3, 5, 14, 30, 62 (about 4 minutes)
    python -m benchmarks.option_cost --n 5,30 --quick

For each swarm size ``n`` (``StressBot-ThreeRobots-v0`` for n = 3, ``StressBot-Random5-v0`` for 5, the
large-swarm ids ``StressBot-Random<n>-v0`` above) and each option stack, the single env
``make_rl_env(id, options)`` plays seeded random allowed actions (an action the mask allows, drawn
up front from a seeded generator).  Printed per step, medians over ``--repeats``:

* ``step``: the whole ``env.step`` of the option stack (native step, egocentric features, clip);
* ``mask``: one ``action_masks()`` call (0 for the stacks without a mask);
* ``batched``: the same stack as one :class:`~stressbot_gym.options.vector.StressBotRLVectorEnv` of
  ``--num-envs`` envs, per env-step, its masks included.

The stacks: ``Ego`` (egocentric observation only), ``EgoSafe`` (the collision-aware clip and the
collision-free mask), ``LiveSafe`` (one step of look-ahead), ``Live8Safe`` (eight) and ``Generalist``
(Live8Safe padded to 8 groups, what the generalist plays: docs/generalist.md; single env only, the
batched option env refuses ``pad_groups``, so its batched cell is ``-``).  The figures
are in docs/performance.md.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

import stressbot_gym  # noqa: F401  (registers the ids)
from benchmarks import harness
from benchmarks.harness import Column
from stressbot_gym.options import EGO_SAFE, LIVE8_SAFE, LIVE_SAFE, RLOptions, make_rl_env
from stressbot_gym.options.rl_options import GENERALIST
from stressbot_gym.options.vector import StressBotRLVectorEnv

STACKS: dict[str, RLOptions] = {
    "Ego": RLOptions(observation="egocentric"),
    "EgoSafe": EGO_SAFE,
    "LiveSafe": LIVE_SAFE,
    "Live8Safe": LIVE8_SAFE,
    "Generalist": GENERALIST,
}
"""The option stacks timed, by name."""


def env_id(n: int) -> str:
    """The registered id of swarm size ``n`` (3, 5, or a large-swarm size)."""
    return {3: "StressBot-ThreeRobots-v0", 5: "StressBot-Random5-v0"}.get(n, f"StressBot-Random{n}-v0")


def single(n: int, options: RLOptions, steps: int, seed: int) -> tuple[float, float]:
    """``(ms per step, ms per mask)`` of ``steps`` seeded random allowed actions on the single env."""
    env = make_rl_env(env_id(n), options)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    masks = env.get_wrapper_attr("action_masks") if options.mask else None
    n_actions = int(env.action_space.n)
    t_mask = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        if masks is not None:
            t = time.perf_counter()
            allowed = np.flatnonzero(masks())
            t_mask += time.perf_counter() - t
            action = int(allowed[rng.integers(allowed.size)])
        else:
            action = int(rng.integers(n_actions))
        if any(env.step(action)[2:4]):
            env.reset()
    total = time.perf_counter() - t0
    env.close()
    return 1e3 * total / steps, 1e3 * t_mask / steps


def batched(n: int, options: RLOptions, num_envs: int, steps: int, seed: int) -> float:
    """Milliseconds per env-step of the batched option env, its masks included."""
    venv = StressBotRLVectorEnv(num_envs, env_id(n), options)
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n_actions = int(venv.single_action_space.n)
    t0 = time.perf_counter()
    for _ in range(steps):
        if options.mask:
            allowed = venv.action_masks()
            pick = rng.random(allowed.shape) * allowed
            actions = pick.argmax(axis=1)
        else:
            actions = rng.integers(n_actions, size=num_envs)
        venv.step(actions)
    total = time.perf_counter() - t0
    venv.close()
    return 1e3 * total / (steps * num_envs)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = harness.parser(__doc__, full_doc=True, repeats=3, quick="few steps, for a smoke run")
    ap.add_argument("--n", default="3,5,14,30,62", help="swarm sizes, comma separated")
    ap.add_argument("--num-envs", type=int, default=32, help="envs of the batched option env (default 32)")
    args = ap.parse_args(argv)
    try:
        sizes = [int(x) for x in args.n.split(",")]
    except ValueError:
        ap.error(f"--n must be integers separated by commas, got {args.n!r}")
    if any(n not in (3, 5, 14, 30, 62, 126, 254) for n in sizes):
        ap.error(f"--n takes 3, 5, 14, 30, 62, 126 or 254 (a registered swarm), got {args.n!r}")
    if args.num_envs < 1:
        ap.error(f"--num-envs must be >= 1, got {args.num_envs}")
    repeats = 1 if args.quick else args.repeats
    table = harness.Columns(
        Column("n", 4),
        Column("stack", 10, align="<"),
        Column("step [ms]", 10, ".3f"),
        Column("mask [ms]", 10, ".3f"),
        Column(f"batched x{args.num_envs} [ms/env-step]", 27, ".3f"),
    )
    table.print_header()
    for n in sizes:
        steps = 50 if args.quick else max(100, 4000 // n)
        for name, options in STACKS.items():
            single(n, options, min(steps, 50), seed=0)  # warm-up: the kernels' first calls
            runs = [single(n, options, steps, seed=s) for s in range(repeats)]
            b_steps = 5 if args.quick else max(10, 400 // n)
            per_env: list[float] = []
            if not options.pad_groups:
                batched(n, options, args.num_envs, 2, seed=0)  # warm-up
                per_env = [batched(n, options, args.num_envs, b_steps, seed=s) for s in range(repeats)]
            table.print_row(
                n,
                name,
                harness.median([r[0] for r in runs]),
                harness.median([r[1] for r in runs]),
                harness.median(per_env) if per_env else "-",
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
