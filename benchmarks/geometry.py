"""Micro-benchmark of :meth:`CollisionWorld.sweep`: median microseconds per call.

Each call is one env-like step: a random group of about half the robots drives one ``u`` drawn from
``[0, 3.5]`` along random headings.  The arena is scaled with ``n`` to keep the density of 5 robots in
20 x 20 and holds two circular obstacles (radii 2 and 1, as in the paper's Sec. V).  The state evolves
with the sweep's own output, so later steps include robots resting in contact after a stop.

Run: ``.venv/bin/python -m benchmarks.geometry [--repeats 5] [--calls 2000]``
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from benchmarks import harness
from benchmarks.harness import Column
from stressbot_gym.sim.constants import FOOTPRINT_RADIUS, U_MAX
from stressbot_gym.sim.geometry import CollisionWorld
from stressbot_gym.types import CollisionMode, FloatArray

ROBOT_RADIUS = FOOTPRINT_RADIUS


def make_world(n: int) -> CollisionWorld:
    """An arena of 5-robots-in-20x20 density for ``n`` robots with two circular obstacles."""
    side = 20.0 * math.sqrt(n / 5.0)
    obstacles = [(0.35 * side, 0.6 * side, 2.0), (0.7 * side, 0.3 * side, 1.0)]
    return CollisionWorld((side, side), ROBOT_RADIUS, obstacles)


def random_start(world: CollisionWorld, n: int, rng: np.random.Generator) -> FloatArray:
    """Non-overlapping start positions by rejection sampling."""
    w, h = world.arena_size
    pts: list[FloatArray] = []
    while len(pts) < n:
        p = rng.uniform((0.0, 0.0), (w, h))
        if world.point_clearance(p[None])[0] < 0.0:
            continue
        if pts and np.min(np.linalg.norm(np.asarray(pts) - p, axis=1)) < 2.0 * ROBOT_RADIUS:
            continue
        pts.append(p)
    return np.asarray(pts)


def bench(n: int, mode: CollisionMode, calls: int, repeats: int, seed: int = 0) -> tuple[float, float]:
    """``(median us per sweep, contacts per step)`` over ``repeats`` runs of ``calls`` steps."""
    rng = np.random.default_rng(seed)
    world = make_world(n)
    pos = random_start(world, n, rng)
    medians: list[float] = []
    contacts = 0
    for _ in range(repeats):
        # Inputs are drawn before timing so only the sweep is measured.
        members = rng.random((calls, n)) < 0.5
        u = rng.uniform(0.0, U_MAX, calls)
        heading = rng.uniform(0.0, 2.0 * math.pi, (calls, n))
        disp = (members * u[:, None])[:, :, None] * np.stack((np.cos(heading), np.sin(heading)), axis=2)
        times = np.empty(calls)
        for k in range(calls):
            d = disp[k]
            t0 = time.perf_counter()
            res = world.sweep(pos, d, mode)
            times[k] = time.perf_counter() - t0
            contacts += res.n_collisions
            if mode != "pass":
                pos = res.positions
        medians.append(float(np.median(times)))
    return harness.median(medians) * 1e6, contacts / (calls * repeats)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    parser = harness.parser(__doc__, repeats=5)
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--sizes", type=int, nargs="*", default=[6, 30, 62, 254])
    args = parser.parse_args(argv)
    table = harness.Columns(
        Column("n", 5),
        Column("arena", 7, ".1f"),
        Column("stop us", 9, ".1f"),
        Column("pass us", 9, ".1f"),
        Column("contacts/step", 14, ".3f"),
    )
    table.print_header()
    for n in args.sizes:
        stop_us, rate = bench(n, "stop", args.calls, args.repeats)
        pass_us, _ = bench(n, "pass", args.calls, args.repeats)
        side = make_world(n).arena_size[0]
        table.print_row(n, side, stop_us, pass_us, rate)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
