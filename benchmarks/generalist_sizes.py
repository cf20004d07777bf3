"""Success against swarm size: the generalist (and whatever else is named) on swarms of 1 to 30 robots.

    nice -n 10 .venv/bin/python -m benchmarks.generalist_sizes                      # the shipped generalist
    .venv/bin/python -m benchmarks.generalist_sizes --policies runs/gen_s0/model.zip runs/gen_s1/model.zip \\
        --sizes 3 5 14 --episodes 20 --figure docs/_static/generalist_sizes.png
    .venv/bin/python -m benchmarks.generalist_sizes --policies generalist ncca --sizes 14 30 --episodes 10

Every size ``n`` is Random5Easy's task at its density (the ladder's easy dynamics, r = u_max / 2 pi and
goal tolerance 1.0, arena side ``sqrt(80 n)``, starts and goals sampled over all of it) with the fewest
groups Table I allows (``min_groups(n)``), so only the swarm size changes along the axis.  Where a
registered id is exactly that task (``StressBot-Random5Easy-v0`` at 5, ``-Random14Easy-v0`` at 14,
``-Random30Easy-v0`` at 30) it is played as registered, with its own step limit; every other size is
``StressBot-Random5Easy-v0`` with those overrides and a step limit interpolated linearly in ``n``
between the registered ones (:func:`step_limit`).

Every policy plays episodes ``reset(seed=seed + i)``, ``i < --episodes`` (held out: training uses seeds
from 100000, its periodic evaluation 900000000 on) through evaluate.py's own sweep, one resumable
evaluate.py folder per size under ``--out``; ``sizes.csv`` holds the table (success, collisions per
episode, steps and wall time per episode, per policy and size), rewritten after every size, and
``--figure`` (default ``<out>/success_vs_n.png``) plots success against ``n``.  Models named by path are
grouped as the seeds of one recipe when ``--seed-groups`` is given (the table then also shows their mean
and 95 % t interval).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import harness
from stressbot_gym.agents.registry import REGISTRY
from stressbot_gym.evaluation.stats import iqm, t_mean_half_width
from stressbot_gym.sim.groups import min_groups
from stressbot_gym.usage import UsageError, report_usage_error, sigterm_as_interrupt

DEFAULT_SIZES = (1, 2, 3, 5, 8, 14, 20, 30)
BASE = "StressBot-Random5Easy-v0"
FIELDS = ("n", "env_id", "policy", "episodes", "success", "collisions", "steps", "time_s")
OVER_FIELDS = ("n", "policy", "seeds", "success", "success_hw", "success_iqm", "collisions", "time_s")
"""The columns of ``sizes_over_seeds.csv``: per size and group of seed models, the mean success, its 95 %
t half-width and IQM over the seeds, the mean collisions per episode and the median of the seeds'
median wall time per episode [s]."""


def registered_sizes() -> dict[int, tuple[str, int]]:
    """``{n: (id, step limit)}`` of the registered ids that are exactly the size axis' task."""
    import gymnasium as gym

    import stressbot_gym  # noqa: F401  (registers the ids)

    out: dict[int, tuple[str, int]] = {}
    for n, env_id in ((5, BASE), (14, "StressBot-Random14Easy-v0"), (30, "StressBot-Random30Easy-v0")):
        if env_id in gym.registry:
            out[n] = (env_id, int(gym.spec(env_id).max_episode_steps))
    return out


def step_limit(n: int, known: dict[int, tuple[str, int]]) -> int:
    """The step limit of size ``n``: linear in ``n`` through the registered sizes' limits (and, below the
    smallest, its limit per robot times ``n``, at least 50)."""
    xs = sorted(known)
    ys = [known[x][1] for x in xs]
    if n <= xs[0]:
        return max(50, round(ys[0] * n / xs[0]))
    if n >= xs[-1] and len(xs) > 1:
        slope = (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])
        return round(ys[-1] + slope * (n - xs[-1]))
    return round(float(np.interp(n, xs, ys)))


def size_task(n: int, known: dict[int, tuple[str, int]]) -> tuple[str, dict[str, Any], int | None]:
    """``(env id, env kwargs, max_steps)`` of size ``n``."""
    if n in known:
        return known[n][0], {}, None
    side = float(np.sqrt(80.0 * n))
    kwargs = {"n_robots": int(n), "n_groups": min_groups(n), "arena_size": [side, side]}
    return BASE, kwargs, step_limit(n, known)


def sweep_size(
    n: int, specs: Sequence[str], args: argparse.Namespace, known: dict[int, tuple[str, int]]
) -> tuple[list[dict], dict[str, str], bool]:
    """Play the missing episodes of ``specs`` on size ``n`` in its evaluate.py folder ``<out>/n<n>``."""
    env_id, kwargs, max_steps = size_task(n, known)
    return harness.sweep_folder(Path(args.out) / f"n{n}", env_id, specs, args, kwargs, max_steps)


def _metrics(rows: list[dict], label: str) -> dict[str, float]:
    mine = [r for r in rows if r["policy"] == label]
    if not mine:
        return {
            "episodes": 0,
            "success": math.nan,
            "collisions": math.nan,
            "steps": math.nan,
            "time_s": math.nan,
        }
    # a success counts only without a collision in the episode (the project's rule for RL figures)
    ok = [bool(r["success"]) and float(r["collisions"]) == 0 for r in mine]
    return {
        "episodes": len(mine),
        "success": float(np.mean(ok)),
        "collisions": float(np.mean([float(r["collisions"]) for r in mine])),
        "steps": float(np.median([float(r["steps"]) for r in mine])),
        "time_s": float(np.median([float(r["wall_time_s"]) for r in mine])),
    }


def grouped(table: list[dict[str, Any]], groups: dict[str, list[str]]) -> list[dict[str, Any]]:
    """Per size and group of seed models: the mean success and its 95 % t half-width over the seeds."""
    out = []
    for n in sorted({r["n"] for r in table}):
        for name, members in groups.items():
            rows = [
                r for r in table if r["n"] == n and r["policy"] in members and not math.isnan(r["success"])
            ]
            if not rows:
                continue
            mean, half = t_mean_half_width([r["success"] for r in rows])
            col, _ = t_mean_half_width([r["collisions"] for r in rows])
            out.append({"n": n, "policy": name, "seeds": len(rows), "success": mean, "success_hw": half,
                        "success_iqm": iqm([r["success"] for r in rows]), "collisions": col,
                        "time_s": float(np.median([r["time_s"] for r in rows]))})  # fmt: skip
    return out


def plot(singles: list[dict[str, Any]], over_seeds: list[dict[str, Any]], path: Path) -> Path:
    """Success against ``n``: each group of seeds as its mean with a 95 % t band, each other policy as
    its own line."""
    plt = harness.pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name in sorted({r["policy"] for r in over_seeds}):
        rows = sorted((r for r in over_seeds if r["policy"] == name), key=lambda r: r["n"])
        ns = [r["n"] for r in rows]
        mean = np.array([r["success"] for r in rows]) * 100
        hw = np.nan_to_num(np.array([r["success_hw"] for r in rows]) * 100)
        ax.plot(ns, mean, marker="o", label=f"{name} (mean of {rows[0]['seeds']} seeds, 95 % t)")
        ax.fill_between(ns, np.clip(mean - hw, 0, 100), np.clip(mean + hw, 0, 100), alpha=0.2)
    for name in sorted({r["policy"] for r in singles}):
        rows = sorted((r for r in singles if r["policy"] == name and not math.isnan(r["success"])),
                      key=lambda r: r["n"])  # fmt: skip
        ax.plot(
            [r["n"] for r in rows], [r["success"] * 100 for r in rows], marker="s", linestyle="--", label=name
        )
    ax.set_xscale("log")
    ax.set_xlabel("robots n (log scale)")
    ax.set_ylabel("success, collision-free [%]")
    ax.set_ylim(-2, 102)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("held-out success against swarm size (easy dynamics, Random5Easy's density)", fontsize=9)
    return harness.save_figure(fig, path)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.generalist_sizes", description=__doc__.splitlines()[0]
    )
    p.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES), help="swarm sizes n (1..254)")
    p.add_argument(
        "--policies", nargs="+", default=["generalist"], help="names or model paths (evaluate.py's)"
    )
    p.add_argument(
        "--seed-groups", nargs="+", default=[], metavar="NAME=PATH,PATH",
        help="name a group of model paths (seeds of one recipe): their mean and interval, in the figure too",
    )  # fmt: skip
    p.add_argument("--episodes", type=int, default=30, help="held-out episodes per policy and size")
    p.add_argument("--seed", type=int, default=0, help="episode i is reset(seed=seed + i)")
    p.add_argument("--workers", type=int, default=1, help="evaluation worker processes")
    p.add_argument("--out", default="results/generalist_sizes", help="output folder")
    p.add_argument("--figure", default=None, help="the figure's path (default <out>/success_vs_n.png)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def _groups(items: Sequence[str], specs: Sequence[str]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for item in items:
        name, sep, paths = item.partition("=")
        members = [p for p in paths.split(",") if p]
        if not sep or not name or not members or any(m not in specs for m in members):
            raise UsageError(f"--seed-groups takes NAME=PATH,PATH with paths among --policies, got {item!r}")
        out[name] = members
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; 0 done, 2 bad input, 130 interrupted."""
    args = build_parser().parse_args(argv)
    args.progress = not args.no_progress
    table: list[dict[str, Any]] = []
    interrupted = False
    over: list[dict[str, Any]] = []
    label_groups: dict[str, list[str]] = {}
    with sigterm_as_interrupt():
        try:
            if args.episodes < 1 or args.workers < 1 or any(not 1 <= n <= 254 for n in args.sizes):
                raise UsageError("--episodes and --workers must be >= 1 and every size in 1..254")
            groups = _groups(args.seed_groups, args.policies)
            known = registered_sizes()
            for n in sorted(set(args.sizes)):
                rows, labels, interrupted = sweep_size(n, args.policies, args, known)
                env_id, _, _ = size_task(n, known)
                for label in labels.values():
                    table.append({"n": n, "env_id": env_id, "policy": label, **_metrics(rows, label)})
                harness.write_csv(Path(args.out) / "sizes.csv", table, FIELDS)
                if interrupted:
                    break
            label_groups = {name: [REGISTRY.label(m) for m in members] for name, members in groups.items()}
            over = grouped(table, label_groups)
            harness.write_csv(Path(args.out) / "sizes_over_seeds.csv", over, OVER_FIELDS)
        except UsageError as e:
            return report_usage_error("generalist_sizes.py", e)
        except KeyboardInterrupt:
            interrupted = True
    print("\n".join(harness.markdown(table, FIELDS[:1] + FIELDS[2:])))
    if over:
        print()
        print("\n".join(harness.markdown(over, OVER_FIELDS)))
    if table and not interrupted:
        fig = plot([r for r in table if not any(r["policy"] in g for g in label_groups.values())], over,
                   Path(args.figure or Path(args.out) / "success_vs_n.png"))  # fmt: skip
        print(f"figure: {fig}")
    if interrupted:
        print("interrupted: run the same command again to finish", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
