"""Rendering of a swarm with matplotlib (imported lazily; headless-safe).

``rgb_array`` draws on an off-screen Agg canvas and returns an ``(H, W, 3)``
uint8 array, so it works without a display and with
``gymnasium.wrappers.RecordVideo``.  ``human`` opens a matplotlib window when an
interactive backend is available and otherwise warns once and draws off-screen.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from stressbot_gym.scenarios import Scenario
from stressbot_gym.types import FloatArray


def _require_matplotlib() -> Any:
    try:
        import matplotlib
    except ImportError as e:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("rendering needs matplotlib: pip install matplotlib") from e
    return matplotlib


def pattern_colors(groups: np.ndarray) -> np.ndarray:
    """One RGB colour per robot, a function of its group pattern (robots with equal patterns share one)."""
    matplotlib = _require_matplotlib()
    m, _n = groups.shape
    codes = (groups.astype(np.int64) * (1 << np.arange(m - 1, -1, -1))[:, None]).sum(axis=0)
    cmap = matplotlib.colormaps["hsv"]
    return np.array([cmap((c - 1) / max(2**m - 2, 1) * 0.9)[:3] for c in codes])


class Renderer:
    """Draws arena, obstacles, robots (disc + heading tick, coloured by group pattern), goals and trails."""

    def __init__(self, scenario: Scenario, mode: str, size_px: int = 512) -> None:
        matplotlib = _require_matplotlib()
        self.scenario = scenario
        self.mode = mode
        self.colors = pattern_colors(scenario.groups)
        from matplotlib.figure import Figure

        dpi = 100
        self._human = None
        if mode == "human":
            import matplotlib.pyplot as plt

            if matplotlib.get_backend().lower() in ("agg", "pdf", "svg", "ps", "cairo", "template"):
                import warnings

                warnings.warn(
                    "render_mode='human' needs an interactive matplotlib backend and a display; "
                    "drawing off-screen instead",
                    stacklevel=3,
                )
                self.fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
            else:
                plt.ion()
                self.fig = plt.figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
                self._human = plt
        else:
            self.fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
        if self._human is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.09, 0.07, 0.87, 0.86))

    def draw(
        self,
        positions: FloatArray,
        headings: FloatArray,
        goals: FloatArray,
        trail: Iterable[FloatArray],
        step: int,
        travel: float,
    ) -> np.ndarray | None:
        from matplotlib.patches import Circle, Polygon, Rectangle

        sc, ax = self.scenario, self.ax
        ax.clear()
        w, h = sc.arena_size
        R = sc.robot_radius
        pad = 2 * R
        ax.set_xlim(-pad, w + pad)
        ax.set_ylim(-pad, h + pad)
        ax.set_aspect("equal")
        ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=1.5, ec="0.2"))
        for x, y, r in sc.obstacles:
            ax.add_patch(Circle((x, y), r, fc="0.55", ec="0.3"))
        for poly in sc.polygons:
            ax.add_patch(Polygon(poly, closed=True, fc="0.55", ec="0.3"))
        tr = np.asarray(list(trail))
        if len(tr) > 1:
            for j in range(sc.n_robots):
                ax.plot(tr[:, j, 0], tr[:, j, 1], "-", color=self.colors[j], lw=0.8, alpha=0.6)
        for j in range(sc.n_robots):
            c = self.colors[j]
            ax.plot(*goals[j], marker="x", color=c, ms=7, mew=2)
            ax.add_patch(Circle(positions[j], R, fc=(*c, 0.5), ec=c, lw=1))
            tip = positions[j] + 1.6 * R * np.array([np.cos(headings[j]), np.sin(headings[j])])
            ax.plot([positions[j, 0], tip[0]], [positions[j, 1], tip[1]], "-", color="k", lw=1.2)
            if sc.n_robots <= 30:
                ax.annotate(f"R{j + 1}", positions[j], fontsize=6, ha="center", va="center")
        ax.tick_params(labelsize=7)
        ax.set_title(f"step {step}   travel {travel:.2f}", fontsize=9)
        if self._human is not None:
            self.fig.canvas.draw_idle()
            self._human.pause(0.001)
            return None
        self.fig.canvas.draw()
        if self.mode == "human":
            return None
        buf = np.asarray(self.fig.canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    def close(self) -> None:
        if self._human is not None:
            self._human.close(self.fig)
