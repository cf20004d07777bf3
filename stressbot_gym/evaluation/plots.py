"""The figures of an evaluation: bar charts of the summary and each policy's path on the shared episode.

Matplotlib runs headless (``Agg``); figures are written atomically through :mod:`stressbot_gym.io`.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym.evaluation.runner import make_env
from stressbot_gym.io import atomic_write_bytes


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, dpi=100, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_metrics(summary: Sequence[dict[str, Any]], path: Path, title: str) -> None:
    """A bar chart per metric, one bar per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("success_rate", "success rate", None),
        ("travel_mean", "travel (mean; dot = median)", "travel_median"),
        ("steps_mean", "steps per episode", None),
        ("collisions_mean", "collisions per episode", None),
        ("timeout_rate", "time-out rate", None),
        ("policy_time_mean_s", "policy time per episode [s]", None),
    ]
    labels = [s["policy"] for s in summary]
    x = np.arange(len(labels))
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    colors = plt.get_cmap("tab10")(np.arange(len(labels)) % 10)
    for ax, (key, name, extra) in zip(axes.ravel(), panels, strict=True):
        vals = np.array([s[key] for s in summary], dtype=float)
        ax.bar(x, np.nan_to_num(vals), color=colors)
        if extra:
            ax.plot(x, [s[extra] for s in summary], "ko", ms=4)
        for xi, v in zip(x, vals, strict=True):
            ax.annotate("-" if math.isnan(v) else f"{v:.3g}", (xi, 0 if math.isnan(v) else v), ha="center",
                        va="bottom", fontsize=8)  # fmt: skip
        ax.set_title(name, fontsize=10)
        ax.set_xticks(x, labels, rotation=20, ha="right", fontsize=8)
        if key.endswith("rate"):
            ax.set_ylim(0, 1.05)
        if key == "policy_time_mean_s" and np.nanmax(np.nan_to_num(vals)) > 0:
            ax.set_yscale("log")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def plot_trajectory(
    config: dict[str, Any], label: str, traj: dict[str, Any], row: dict[str, Any], path: Path
) -> None:
    """The robots' paths on the shared episode, with starts, goals, obstacles and the arena."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from stressbot_gym.render.scene import draw_arena, draw_trails, pattern_colors

    env = make_env(config)
    try:
        sc = env.unwrapped.scenario
    finally:
        env.close()
    pos, goals = traj["positions"], traj["goals"]
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_arena(ax, sc.arena_size, sc.obstacles, sc.polygons, pad=0.5)
    colors = draw_trails(ax, pos, pattern_colors(sc.groups), lw=1, alpha=0.8, starts=True, goals=goals)
    for j, c in enumerate(colors):  # final footprints and the goal tolerance the episode had to meet
        ax.add_patch(Circle(tuple(pos[-1, j]), sc.robot_radius, color=c, alpha=0.5))
        ax.add_patch(Circle(tuple(goals[j]), sc.goal_tolerance, fill=False, ec=c, ls="--", lw=1))
    outcome = "success" if row["success"] else ("time-out" if row["timed_out"] else "failure")
    ax.set_title(
        f"{label} on {config['env_id']}, episode {row['episode']} (seed {row['seed']})\n"
        f"{outcome}, {row['steps']} steps, travel {row['travel']:.2f}, {row['collisions']} collisions",
        fontsize=9,
    )
    ax.text(
        0.01, 0.01, "o start   x goal (dashed: tolerance)   disc: final", transform=ax.transAxes, fontsize=7
    )
    fig.tight_layout()
    _save(fig, path)


def plot_learning_curves(
    curves: dict[str, tuple[Sequence[float], Sequence[float]]], path: Path, title: str
) -> None:
    """Success rate of the periodic training evaluations against env steps, one line per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    for label, (steps, success) in curves.items():
        ax.plot(steps, success, marker=".", label=label)
    ax.set(
        xlabel="env steps", ylabel="success rate (training-time evaluation)", ylim=(-0.02, 1.02), title=title
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    _save(fig, path)
