"""Scene drawing, shared by the renderer and every figure: arena, obstacles, robots, goals, trails.

Each function draws onto a matplotlib ``Axes`` that the caller owns (matplotlib is imported lazily,
only for its patches), so :class:`stressbot_gym.render.figure.Renderer`, the benchmark figures and the
evaluation plots draw scenes the same way.  :func:`draw_scene` composes the parts in the renderer's
order; the parts can be used alone (e.g. trails and goals of a plan without an arena).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from stressbot_gym.types import Circle, FloatArray

__all__ = ["draw_arena", "draw_robots", "draw_scene", "draw_trails", "pattern_colors", "require_matplotlib"]

OBSTACLE_STYLE = {"fc": "0.55", "ec": "0.3"}


def require_matplotlib() -> Any:
    """The matplotlib module, or an ``ImportError`` that says how to install it."""
    try:
        import matplotlib
    except ImportError as e:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("drawing needs matplotlib: pip install matplotlib") from e
    return matplotlib


def pattern_colors(groups: np.ndarray) -> np.ndarray:
    """One RGB colour per robot, a function of its group pattern (robots with equal patterns share one)."""
    matplotlib = require_matplotlib()
    m, _n = groups.shape
    codes = (groups.astype(np.int64) * (1 << np.arange(m - 1, -1, -1))[:, None]).sum(axis=0)
    cmap = matplotlib.colormaps["hsv"]
    return np.array([cmap((c - 1) / max(2**m - 2, 1) * 0.9)[:3] for c in codes])


def draw_arena(
    ax: Any,
    arena_size: tuple[float, float],
    obstacles: Sequence[Circle] = (),
    polygons: Sequence[Sequence[tuple[float, float]]] = (),
    *,
    pad: float = 0.0,
) -> None:
    """The arena's outline, its obstacles, and equal-aspect limits ``pad`` beyond the arena."""
    require_matplotlib()
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon, Rectangle

    w, h = arena_size
    ax.set_xlim(-pad, w + pad)
    ax.set_ylim(-pad, h + pad)
    ax.set_aspect("equal")
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=1.5, ec="0.2"))
    for x, y, r in obstacles:
        ax.add_patch(CirclePatch((x, y), r, **OBSTACLE_STYLE))
    for poly in polygons:
        ax.add_patch(Polygon(poly, closed=True, **OBSTACLE_STYLE))


def draw_trails(
    ax: Any,
    trails: FloatArray,
    colors: Sequence[Any] | np.ndarray | None = None,
    *,
    lw: float = 0.8,
    alpha: float = 0.6,
    starts: bool = False,
    goals: FloatArray | None = None,
    labels: bool = False,
) -> list[Any]:
    """Every robot's path ``trails`` of shape ``(T, n, 2)``; returns the colour used for each robot.

    ``colors=None`` takes matplotlib's colour cycle.  ``starts`` marks row 0 with a dot, ``goals``
    ``(n, 2)`` adds a cross per robot in its colour, ``labels`` names the lines ``R1, R2, ...`` for a
    legend.
    """
    P = np.asarray(trails, dtype=np.float64)
    used: list[Any] = []
    for j in range(P.shape[1]):
        kw: dict[str, Any] = {"lw": lw}
        if colors is not None:
            kw["color"] = colors[j]
        if alpha != 1.0:
            kw["alpha"] = alpha
        if labels:
            kw["label"] = f"R{j + 1}"
        (line,) = ax.plot(P[:, j, 0], P[:, j, 1], "-", **kw)
        c = line.get_color()
        used.append(c)
        if starts:
            ax.plot(*P[0, j], "o", color=c, ms=4)
        if goals is not None:
            ax.plot(*goals[j], "x", color=c, ms=7, mew=2)
    return used


def draw_robots(
    ax: Any,
    positions: FloatArray,
    headings: FloatArray,
    robot_radius: float,
    colors: Sequence[Any] | np.ndarray,
    *,
    goals: FloatArray | None = None,
    labels: bool = True,
) -> None:
    """Each robot as its footprint disc with a heading tick (and its goal as a cross in its colour)."""
    require_matplotlib()
    from matplotlib.patches import Circle as CirclePatch

    R = robot_radius
    for j in range(positions.shape[0]):
        c = colors[j]
        if goals is not None:
            ax.plot(*goals[j], marker="x", color=c, ms=7, mew=2)
        ax.add_patch(CirclePatch(positions[j], R, fc=(*c, 0.5), ec=c, lw=1))
        tip = positions[j] + 1.6 * R * np.array([np.cos(headings[j]), np.sin(headings[j])])
        ax.plot([positions[j, 0], tip[0]], [positions[j, 1], tip[1]], "-", color="k", lw=1.2)
        if labels:
            ax.annotate(f"R{j + 1}", positions[j], fontsize=6, ha="center", va="center")


def draw_scene(
    ax: Any,
    scenario: Any,
    positions: FloatArray,
    headings: FloatArray,
    goals: FloatArray | None = None,
    trail: FloatArray | None = None,
    colors: Sequence[Any] | np.ndarray | None = None,
) -> None:
    """A whole scene of ``scenario`` (``env.unwrapped.scenario``): arena, obstacles, trail, goals, robots.

    ``trail`` is ``(T, n, 2)`` past positions; ``colors`` default to the robots' group patterns.
    Robots are labelled, and trails drawn at full width, when there are at most 30 of them; larger
    swarms (up to 254 robots on one figure) get thin trails and no labels.
    """
    colors = pattern_colors(scenario.groups) if colors is None else colors
    R = scenario.robot_radius
    draw_arena(ax, scenario.arena_size, scenario.obstacles, getattr(scenario, "polygons", ()), pad=2 * R)
    if trail is not None and len(trail) > 1:
        draw_trails(ax, trail, colors, lw=0.8 if positions.shape[0] <= 30 else 0.3)
    draw_robots(ax, positions, headings, R, colors, goals=goals, labels=positions.shape[0] <= 30)
