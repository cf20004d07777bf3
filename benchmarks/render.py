"""Milliseconds per ``rgb_array`` frame: the numpy rasteriser against the matplotlib renderer.

    .venv/bin/python -m benchmarks.render            # full run (about a minute)
    .venv/bin/python -m benchmarks.render --quick    # smoke run

Both draw the same 600 x 600 frames of the swarms of :mod:`benchmarks.env_step` (n = 6, 30, 254 in
arenas at the paper's density, two obstacles) with full trails: the env first takes
``trail_length`` random steps, then each frame follows one more random step (untimed), as when a
video is recorded.  Only the draw call is timed.  Goal (issue 15): <= 5 ms a frame at n = 30 for
the rasteriser.  Medians over frames (the machines are noisy).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from benchmarks import harness
from benchmarks.env_step import make_env
from benchmarks.harness import Column
from stressbot_gym.envs import StressBotEnv
from stressbot_gym.render.figure import Renderer
from stressbot_gym.render.raster import RasterRenderer

SIZE_PX = 600
GOAL_MS = {30: 5.0}


def random_step(env: StressBotEnv, rng: np.random.Generator) -> None:
    sc = env.scenario
    if env.step((int(rng.integers(sc.n_groups)), rng.uniform(0.0, sc.u_max, 1)))[2]:
        env.reset()


def time_frames(
    env: StressBotEnv, renderer: RasterRenderer | Renderer, frames: int, seed: int
) -> list[float]:
    """Milliseconds of ``renderer.draw`` over ``frames`` consecutive steps of a warmed-up episode."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(env.scenario.trail_length):
        random_step(env, rng)
    out = []
    for _ in range(frames):
        random_step(env, rng)
        t0 = time.perf_counter()
        renderer.draw(env.positions, env.headings, env.goals, env._trail, env.steps, env.travel)
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = harness.parser(__doc__, full_doc=True, quick="few frames, for a smoke run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[6, 30, 254])
    args = ap.parse_args(argv)
    raster_frames, mpl_frames = (5, 2) if args.quick else (200, 20)
    print(f"{SIZE_PX} x {SIZE_PX} px, trail_length 200; medians over {raster_frames} / {mpl_frames} frames")
    table = harness.Columns(
        Column("n", 5),
        Column("raster ms", 10, ".2f"),
        Column("matplotlib ms", 14, ".1f"),
        Column("ratio", 7),
        Column("goal", 8),
    )
    table.print_header()
    for n in args.sizes:
        env = make_env(n)
        raster = RasterRenderer(env.scenario, SIZE_PX)
        mpl = Renderer(env.scenario, "rgb_array", size_px=SIZE_PX)
        r = harness.median(time_frames(env, raster, raster_frames, seed=0))
        m = harness.median(time_frames(env, mpl, mpl_frames, seed=0))
        g = GOAL_MS.get(n)
        table.print_row(n, r, m, f"{m / r:.0f}x", f"<={g:g} ms" if g else "-")
        mpl.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
